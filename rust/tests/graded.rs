//! The graded event mesh (`graded4`, `graded6`, docs/numerics.md): observed
//! orders through Hertz contact events, against analytic values.

mod common;
use common::*;

use granrs::contact::HERTZ_DURATION;

/// Two equal spheres (m = k = v = 1, free ends): Tc = 2.9432752 d_max / v,
/// d_max = (5 mu v^2 / (4 k))^(2/5), mu = 1/2 (Johnson, Contact Mechanics,
/// 1985, section 11.4).
fn pair_contact_time() -> f64 {
    let d_max = (5.0 * 0.5 / 4.0f64).powf(0.4);
    HERTZ_DURATION * d_max
}

/// Phase error of the struck granule at t_end > Tc: the centre of mass moves
/// at v/2 throughout, both granules are at v Tc / 2 at the release, and the
/// struck one then stays there (the velocities are exchanged), so its exact
/// final position is v Tc / 2.
fn pair_phase_error(method: &str, n: f64) -> (f64, granrs::solve::Output) {
    let tc = pair_contact_time();
    let toml = edit(
        &free_pair_toml(tc / n, 1.5 * tc),
        &[
            ("solver", "method", &format!("\"{method}\"")),
            ("output", "every", "1000000000"),
        ],
    );
    let out = run(&toml);
    let u = col(&out, "granules", "u");
    let rows = u.len();
    let u0 = u[rows - 2];
    ((u0 - 0.5 * tc).abs(), out)
}

#[test]
fn explore_pair() {
    for m in ["graded6"] {
        let mut prev = f64::NAN;
        for n in [20.0, 40.0, 80.0, 160.0, 320.0, 640.0] {
            let (e, out) = pair_phase_error(m, n);
            eprintln!(
                "{m} n={n} err={e:.3e} ratio={:.2} steps={} events={} landings={} extra={} discarded={}",
                (prev / e).log2(),
                out.stat("steps"),
                out.stat("events"),
                out.stat("landings"),
                out.stat("extra_steps"),
                out.stat("discarded_steps"),
            );
            prev = e;
        }
    }
}
