//! Contact dissipation (docs/model.md, Contact dissipation): the
//! Hunt-Crossley law F = k d^(3/2) (1 + (3/2) alpha d'), kept >= 0, and
//! its coefficient of restitution.
//!
//! The law is applied on top of the elastic passes, which stay as they are:
//! after a stage's elastic contact forces are known, each damped contact
//! adds its viscous part, with the closing speed d' predicted at the end of
//! the stage (v + (tau/2) a of the stage's opening kick: an O(tau^2) error,
//! so velocity Verlet and the Strang splitting stay second order; the
//! Yoshida composition drops to second order too). At the end of a step
//! the chains' elastic energy is recomputed from the overlaps (the passes
//! sum F d, which now holds the viscous part) and the dissipated power
//! (F - k d^(3/2)) d' at the step's end velocities is set into the state.

use crate::model::Model;
use crate::state::State;

/// Coefficient of restitution of a Hunt-Crossley impact with alpha times
/// the impact speed = `x`. In d = D y, t = (D/v) s with D = (mu v^2/k)^(2/5)
/// an impact of any mass and Hertz constant is y'' = -max(y^(3/2) (1 + (3/2)
/// x y'), 0), y(0) = 0, y'(0) = 1: e depends on x = alpha v alone (Hunt and
/// Crossley, J. Appl. Mech. 42 (1975) 440, who give e = 1 - alpha v to first
/// order). Integrated here with RK4 to ~1e-10.
pub fn hc_restitution(x: f64) -> f64 {
    let rhs = |y: f64, p: f64| -> f64 {
        if y <= 0.0 {
            0.0
        } else {
            -(y * y.sqrt() * (1.0 + 1.5 * x * p)).max(0.0)
        }
    };
    let h = 2e-4;
    let (mut y, mut p) = (0.0f64, 1.0f64);
    // the elastic impact lasts ~2.94 (HERTZ_DURATION); a damped one is
    // shorter in compression and longer in restitution, bounded by the free
    // flight at the exit speed once the force has vanished
    for _ in 0..5_000_000 {
        let k1 = (p, rhs(y, p));
        let k2 = (
            p + 0.5 * h * k1.1,
            rhs(y + 0.5 * h * k1.0, p + 0.5 * h * k1.1),
        );
        let k3 = (
            p + 0.5 * h * k2.1,
            rhs(y + 0.5 * h * k2.0, p + 0.5 * h * k2.1),
        );
        let k4 = (p + h * k3.1, rhs(y + h * k3.0, p + h * k3.1));
        let yn = y + h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        let pn = p + h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        if yn <= 0.0 && pn < 0.0 {
            // near y = 0 the force ~ y^(3/2) is negligible: the speed at
            // the crossing is pn to O(h y^(3/2))
            return -pn;
        }
        (y, p) = (yn, pn);
    }
    -p
}

/// The Hunt-Crossley alpha that gives restitution `e` at impact speed `v`:
/// the inverse of `hc_restitution` (decreasing in x), found by a secant
/// search on log x started from Hunt and Crossley's first-order x = 1 - e.
pub fn alpha_for_restitution(e: f64, v: f64) -> f64 {
    if e >= 1.0 {
        return 0.0;
    }
    // bracket in log x, then regula falsi (Illinois) on it
    let g = |lx: f64| hc_restitution(lx.exp()) - e;
    let mut a = (1.0 - e).max(1e-14).ln() - 1.0;
    let mut b = a + 2.0;
    let (mut ga, mut gb) = (g(a), g(b));
    while ga < 0.0 {
        a -= 2.0;
        ga = g(a);
    }
    while gb > 0.0 {
        b += 2.0;
        gb = g(b);
    }
    let mut side = 0;
    for _ in 0..100 {
        let c = (a * gb - b * ga) / (gb - ga);
        let gc = g(c);
        if gc.abs() < 1e-12 || (b - a).abs() < 1e-13 {
            return c.exp() / v;
        }
        if (gc > 0.0) == (ga > 0.0) {
            a = c;
            ga = gc;
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        } else {
            b = c;
            gb = gc;
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
        }
    }
    (0.5 * (a + b)).exp() / v
}

/// Hunt-Crossley force of overlap `d`, elastic part `f_el` = k d^(3/2) and
/// closing speed `rate`.
#[inline(always)]
pub fn hc_force(f_el: f64, alpha: f64, rate: f64) -> f64 {
    (f_el * (1.0 + 1.5 * alpha * rate)).max(0.0)
}

/// The damped contacts of a model and the scratch of the stage fix-up.
#[derive(Debug, Clone)]
pub struct Damping {
    /// (flat index g, alpha, boundary contact): the contact between g and
    /// g+1, or the boundary (wall) contact of a chain's last granule.
    contacts: Vec<(usize, f64, bool)>,
    /// (tau/2) a of the stage's opening kick, per granule.
    dv: Vec<f64>,
}

impl Damping {
    pub fn new(model: &Model) -> Option<Damping> {
        let alpha = model.damping.as_ref()?;
        let mut contacts = Vec::new();
        for ch in &model.chains {
            for g in ch.range() {
                let boundary = g == ch.last();
                if alpha[g] > 0.0 && model.k[g] > 0.0 {
                    contacts.push((g, alpha[g], boundary));
                }
            }
        }
        Some(Damping {
            contacts,
            dv: vec![0.0; model.granules() + 1],
        })
    }

    /// Before a stage of step `tau`: the opening kick's (tau/2) a, from the
    /// forces in the state (those the stage opens with) and the drive
    /// forces `ext` on each chain's granule 0.
    pub fn open(&mut self, model: &Model, s: &State, tau: f64, ext: &[f64]) {
        for (c, ch) in model.chains.iter().enumerate() {
            for g in ch.range() {
                let left = if g == ch.offset {
                    ext.get(c).copied().unwrap_or(0.0)
                } else {
                    s.f[g - 1]
                };
                self.dv[g] = 0.5 * tau * (left - s.f[g]) * model.inv_mass[g];
            }
        }
    }

    /// After a stage's elastic contacts: add the viscous parts, with the
    /// closing speeds predicted at the stage's end.
    pub fn apply(&self, s: &mut State) {
        for &(g, alpha, boundary) in &self.contacts {
            let f_el = s.f[g];
            if f_el > 0.0 {
                let rate = if boundary {
                    s.v[g] + self.dv[g]
                } else {
                    (s.v[g] + self.dv[g]) - (s.v[g + 1] + self.dv[g + 1])
                };
                s.f[g] = hc_force(f_el, alpha, rate);
            }
        }
    }

    /// At the end of a step: the chains' elastic energy from the overlaps,
    /// and the dissipated power at the end velocities.
    pub fn finish(&self, model: &Model, s: &mut State) {
        let mut p = 0.0;
        for (c, ch) in model.chains.iter().enumerate() {
            let mut pe = 0.0;
            for g in ch.offset..ch.last() {
                let d = s.d[g];
                if d > 0.0 {
                    pe += model.k[g] * d * d * d.sqrt();
                }
            }
            s.potential[c] = 0.4 * pe;
        }
        for &(g, alpha, boundary) in &self.contacts {
            let d = s.d[g];
            if d > 0.0 {
                let f_el = model.k[g] * d * d.sqrt();
                let rate = if boundary {
                    s.v[g]
                } else {
                    s.v[g] - s.v[g + 1]
                };
                p += (hc_force(f_el, alpha, rate) - f_el) * rate;
            }
        }
        s.p_diss = p;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn restitution_is_one_without_damping_and_falls_with_speed() {
        assert!((hc_restitution(0.0) - 1.0).abs() < 1e-9);
        let mut last = 1.0;
        for x in [1e-3, 1e-2, 0.1, 0.3, 1.0] {
            let e = hc_restitution(x);
            assert!(e < last, "x={x} e={e}");
            last = e;
        }
        // Hunt and Crossley's first order: 1 - e = x + O(x^2)
        let x = 1e-3;
        assert!(((1.0 - hc_restitution(x)) / x - 1.0).abs() < 5e-3);
    }

    #[test]
    fn alpha_inverts_restitution() {
        for (e, v) in [(0.99, 1.0), (0.8, 2.0), (0.5, 0.1), (0.1, 3.0)] {
            let a = alpha_for_restitution(e, v);
            assert!((hc_restitution(a * v) - e).abs() < 1e-9, "e={e} v={v}");
        }
    }
}
