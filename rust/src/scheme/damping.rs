//! Contact dissipation at run time (docs/model.md, Contact dissipation):
//! the Hunt-Crossley law (`contact::hc_force`) applied on top of the
//! elastic passes, which stay as they are.
//!
//! After a stage's elastic contact forces are known, each damped contact
//! adds its viscous part, with the closing speed d' predicted at the end of
//! the stage (v + (tau/2) a of the stage's opening kick: an O(tau^2) error,
//! so velocity Verlet and the Strang splitting stay second order; the
//! Yoshida composition drops to second order too). At the end of a step
//! the chains' elastic energy is recomputed from the overlaps (the passes
//! sum F d, which now holds the viscous part) and the dissipated power
//! (F - k d^(3/2)) d' at the step's end velocities is set into the state.

use crate::contact::hc_force;
use crate::model::Model;
use crate::state::State;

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
