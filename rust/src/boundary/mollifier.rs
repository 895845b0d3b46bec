//! The splitting schemes' mollifier: how much of each mode a step keeps in
//! the contact coupling, and the compliance a step takes out with it. A
//! property of a mode set and a step alone, so that the compiler (the
//! filter's warning) and the solver (a preset's choice of method) ask it
//! without reaching into the schemes.

use super::ModalSet;

/// Weight of mode k in the contact coupling of the mollified splitting:
/// exp(-(w h / 2)^8) - 1 to O((w h)^8) (so `splitting4` keeps its order) for
/// resolved modes, and zero long before w h reaches pi, where the explicit
/// kicks of an impulse method resonate with the modes' own rotation. Modes a
/// step cannot resolve are left out of the contact instead of driven
/// unstably; as h -> 0 every mode comes back.
pub fn mollifier(wh: f64) -> f64 {
    (-(0.5 * wh).powi(8)).exp()
}

/// Per chain, a contact's static compliance sum_k phi_k^2 / (M_k w_k^2)
/// and the part of it the mollifier at step `h` takes out of the coupling
/// (each mode enters it with the weight m(w h)^2).
fn mollified_compliance(set: &ModalSet, h: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
    set.phi.iter().map(move |phi| {
        let (mut all, mut lost) = (0.0, 0.0);
        for ((p, w), m) in phi.iter().zip(&set.omega).zip(&set.mass) {
            let c = p * p / (m * w * w);
            if c.is_finite() {
                all += c;
                lost += c * (1.0 - mollifier(w * h).powi(2));
            }
        }
        (all, lost)
    })
}

/// The largest share, over the chains, of a contact's static compliance
/// that the mollifier at step `h` takes out of the coupling. A boundary
/// whose compliance lives in modes far faster than the step (a very light
/// or stiff one) then acts as a wall: a stiff-light plate's transmitted
/// fraction came out 0 against 0.063 from `iterative`.
pub fn filtered_compliance(set: &ModalSet, h: f64) -> f64 {
    mollified_compliance(set, h)
        .filter(|&(all, _)| all > 0.0)
        .fold(0.0, |worst, (all, lost)| worst.max(lost / all))
}

/// The largest compliance, over the chains, that the mollifier at step `h`
/// takes out of the coupling (scaled, not a share: a plate's few slow modes
/// hold nearly all of its static compliance, while what the contact feels
/// of the fast ones is against its own, `Model::contact_compliance`).
pub fn lost_compliance(set: &ModalSet, h: f64) -> f64 {
    mollified_compliance(set, h).fold(0.0, |worst, (_, lost)| worst.max(lost))
}
