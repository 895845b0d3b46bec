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

use nalgebra::DMatrix;

use crate::contact::hc_force;
use crate::model::{BoundaryModel, Model};
use crate::state::State;

/// Where a damped contact sits.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Site {
    /// between granules g and g + 1
    Inner,
    /// a chain's last granule on a wall
    Wall,
    /// chain c's last granule on a flexible boundary: the scheme's boundary
    /// solve takes the law (its closing speed needs the boundary's
    /// velocity, which the solve's force changes)
    Flexible(usize),
}

/// The damped contacts of a model and the scratch of the stage fix-up.
#[derive(Debug, Clone)]
pub struct Damping {
    /// (flat index g, alpha, site): the contact between g and g+1, or the
    /// boundary contact of a chain's last granule.
    contacts: Vec<(usize, f64, Site)>,
    /// Per chain: the alpha of its flexible boundary contact (0: elastic).
    flexible: Vec<f64>,
    /// Whether any of them dissipates (asked at every stage).
    on_boundary: bool,
    /// (tau/2) a of the stage's opening kick, per granule.
    dv: Vec<f64>,
    /// The exact kick's scratch (`kick`), per granule: the contact force's
    /// velocity coefficient, the force at the kick's start, and the series'
    /// current and next terms.
    gamma: Vec<f64>,
    force: Vec<f64>,
    term: Vec<f64>,
    image: Vec<f64>,
    /// The exact kick's boundary rows, per chain (`kick` with a Gram
    /// matrix): the force on the boundary at the piece's start, the viscous
    /// force of the current term, the contact velocity's current and next
    /// terms, and the impulse each boundary contact passed over the kick.
    boundary_force: Vec<f64>,
    boundary_p: Vec<f64>,
    w_term: Vec<f64>,
    w_image: Vec<f64>,
    impulse: Vec<f64>,
}

/// A term of the exact kick's series below this fraction of the largest
/// speed ends it (round-off level). With kappa |A| <= 1/2 (`kick` cuts the
/// kick into pieces so) the k-th term is below 2^-k / k! of the first, so
/// the cap is never reached.
const SERIES_TOL: f64 = 1e-17;
const SERIES_MAX: usize = 60;

/// The closing speed of contact `g` (of granule g and g+1, or of the last
/// granule and a wall).
#[inline]
fn rate(s: &State, g: usize, site: Site) -> f64 {
    match site {
        Site::Inner => s.v[g] - s.v[g + 1],
        Site::Wall => s.v[g],
        Site::Flexible(c) => s.v[g] - s.wdot_c[c],
    }
}

/// The contact velocities' term of the exact kick from the boundary forces
/// `f` (per chain) over `scale`: gram f scale into `out` and onto W
/// (`s.wdot_c`), f scale onto each contact's impulse; its largest size.
fn boundary_term(
    gram: &DMatrix<f64>,
    f: &[f64],
    scale: f64,
    out: &mut [f64],
    s: &mut State,
    impulse: &mut [f64],
) -> f64 {
    let mut largest = 0.0f64;
    for j in 0..f.len() {
        let mut w = 0.0;
        for (i, &fi) in f.iter().enumerate() {
            w += gram[(j, i)] * fi;
        }
        out[j] = scale * w;
        s.wdot_c[j] += out[j];
        impulse[j] += scale * f[j];
        largest = largest.max(out[j].abs());
    }
    largest
}

impl Damping {
    pub fn new(model: &Model) -> Option<Damping> {
        let alpha = model.damping.as_ref()?;
        let mut contacts = Vec::new();
        let mut flexible = vec![0.0; model.chains.len()];
        let wall = matches!(model.boundary, BoundaryModel::Wall);
        for (c, ch) in model.chains.iter().enumerate() {
            for g in ch.range() {
                let site = match (g == ch.last(), wall) {
                    (false, _) => Site::Inner,
                    (true, true) => Site::Wall,
                    (true, false) => Site::Flexible(c),
                };
                if alpha[g] > 0.0 && model.k[g] > 0.0 {
                    contacts.push((g, alpha[g], site));
                    if let Site::Flexible(c) = site {
                        flexible[c] = alpha[g];
                    }
                }
            }
        }
        let n = model.granules() + 1;
        let nc = model.chains.len();
        Some(Damping {
            boundary_force: vec![0.0; nc],
            boundary_p: vec![0.0; nc],
            w_term: vec![0.0; nc],
            w_image: vec![0.0; nc],
            impulse: vec![0.0; nc],
            contacts,
            on_boundary: flexible.iter().any(|&a| a > 0.0),
            flexible,
            dv: vec![0.0; n],
            gamma: vec![0.0; n],
            force: vec![0.0; n],
            term: vec![0.0; n],
            image: vec![0.0; n],
        })
    }

    /// The damped contacts' elastic forces k d^(3/2) back into the state,
    /// from the overlaps it holds (a step's end left the Hunt-Crossley ones
    /// there, for its records).
    pub fn elastic(&self, model: &Model, s: &mut State) {
        for &(g, _, _) in &self.contacts {
            let d = s.d[g];
            s.f[g] = if d > 0.0 {
                model.k[g] * d * d.sqrt()
            } else {
                0.0
            };
        }
    }

    /// The exact flow for a time `kappa` (negative in a backward stage) of
    /// the velocities at fixed positions, v' = (F_left - F_right + drive)
    /// / m, with each damped contact's Hunt-Crossley force F = f_el (1 +
    /// 3/2 alpha d'), the elastic forces `f_el` those in the state. F is
    /// affine in v, v' = y0 + A (v - v0), so the flow is v0 + sum_k
    /// kappa^(k+1) / (k+1)! A^k y0: a kick the composition methods can
    /// take as one of their two exact sub-flows, so that they keep their
    /// order (docs/numerics.md, Graded event mesh). A contact whose force
    /// the law clips to zero at the kick's start is held at zero through
    /// it. Allocation-free; `ext` the drive force on each chain's granule 0.
    ///
    /// `gram`: the boundary's sum_k phi_i phi_j / M over the modes the
    /// scheme couples (a modal boundary), when a boundary contact
    /// dissipates. Its force then depends on the boundary's contact
    /// velocity, which the same force moves along phi at fixed modal
    /// displacements: the contact velocities `s.wdot_c` join the flow as
    /// one more velocity per chain, W' = gram F, and the impulse of each
    /// boundary contact over the kick is left in `impulse` for the modes.
    pub fn kick(
        &mut self,
        model: &Model,
        s: &mut State,
        kappa: f64,
        ext: &[f64],
        gram: Option<&DMatrix<f64>>,
    ) {
        let n = model.granules();
        let gram = gram.filter(|_| self.on_boundary);
        debug_assert!(
            gram.is_some() || !self.on_boundary,
            "a dissipating flexible boundary contact needs the boundary's Gram matrix"
        );
        // F = base + gamma d', fixed through the kick: `force` holds base
        self.gamma[..n].fill(0.0);
        self.force[..n].copy_from_slice(&s.f[..n]);
        self.impulse.fill(0.0);
        for &(g, alpha, site) in &self.contacts {
            let f_el = s.f[g];
            if f_el > 0.0 {
                let gamma = 1.5 * alpha * f_el;
                if f_el + gamma * rate(s, g, site) > 0.0 {
                    self.gamma[g] = gamma;
                } else {
                    self.force[g] = 0.0;
                }
            }
        }
        // |A| (its row-sum norm) bounds the series' ratio: pieces short
        // enough that kappa |A| <= 1/2 keep it to ~50 terms at most, however
        // overdamped the contact (the flow of an autonomous system composes
        // exactly)
        let mut norm = 0.0f64;
        for ch in &model.chains {
            let mut left = 0.0;
            for g in ch.range() {
                norm = norm.max(2.0 * (left + self.gamma[g]) * model.inv_mass[g]);
                left = self.gamma[g];
            }
        }
        if let Some(p) = gram {
            for j in 0..model.chains.len() {
                let row: f64 = (0..model.chains.len())
                    .map(|i| p[(j, i)].abs() * self.gamma[model.chains[i].last()])
                    .sum();
                norm = norm.max(2.0 * row);
            }
        }
        // (NaN compares false: one piece, and the run's guards see it)
        let pieces = (2.0 * kappa.abs() * norm).ceil();
        let pieces = if pieces > 1.0 {
            pieces.min(1e6) as usize
        } else {
            1
        };
        let piece = kappa / pieces as f64;
        for _ in 0..pieces {
            self.flow(model, s, piece, ext, gram);
        }
    }

    /// Per chain, the impulse its boundary contact passed to the boundary
    /// over the last `kick` with a Gram matrix.
    pub fn impulse(&self) -> &[f64] {
        &self.impulse
    }

    /// One piece of `kick`: the series from the accelerations at the
    /// current velocities. With `gram` the boundary's contact velocities
    /// are one more velocity per chain (`kick`): the last granule's
    /// contact closes at v - W, and W moves by `gram` times the boundary
    /// forces; the impulse of each boundary force is summed term by term,
    /// the integral of the series (kappa / (k + 2) times the viscous force
    /// of its k-th term). Without it W stays out (0 in the closing speed).
    fn flow(
        &mut self,
        model: &Model,
        s: &mut State,
        kappa: f64,
        ext: &[f64],
        gram: Option<&DMatrix<f64>>,
    ) {
        let mut vmax = 0.0f64;
        for (c, ch) in model.chains.iter().enumerate() {
            let w = if gram.is_some() { s.wdot_c[c] } else { 0.0 };
            let mut left = ext.get(c).copied().unwrap_or(0.0);
            for g in ch.range() {
                let rate = if g == ch.last() {
                    s.v[g] - w
                } else {
                    s.v[g] - s.v[g + 1]
                };
                let f = self.force[g] + self.gamma[g] * rate;
                self.term[g] = kappa * (left - f) * model.inv_mass[g];
                left = f;
            }
            self.boundary_force[c] = left;
            for g in ch.range() {
                s.v[g] += self.term[g];
                vmax = vmax.max(s.v[g].abs());
            }
        }
        if let Some(p) = gram {
            boundary_term(
                p,
                &self.boundary_force,
                kappa,
                &mut self.w_term,
                s,
                &mut self.impulse,
            );
            for w in &s.wdot_c[..model.chains.len()] {
                vmax = vmax.max(w.abs());
            }
        }
        if self.contacts.is_empty() {
            return;
        }
        for k in 1..SERIES_MAX {
            // the next term, kappa / (k + 1) A term, into `image` (it reads
            // the right neighbour's old term), then the two swap
            let scale = kappa / (k + 1) as f64;
            let mut tmax = 0.0f64;
            for (c, ch) in model.chains.iter().enumerate() {
                let w = if gram.is_some() { self.w_term[c] } else { 0.0 };
                let mut left = 0.0;
                for g in ch.range() {
                    let rate = if g == ch.last() {
                        self.term[g] - w
                    } else {
                        self.term[g] - self.term[g + 1]
                    };
                    let p = self.gamma[g] * rate;
                    let next = scale * (left - p) * model.inv_mass[g];
                    self.image[g] = next;
                    s.v[g] += next;
                    tmax = tmax.max(next.abs());
                    left = p;
                }
                self.boundary_p[c] = left;
            }
            if let Some(p) = gram {
                let wmax = boundary_term(
                    p,
                    &self.boundary_p,
                    scale,
                    &mut self.w_image,
                    s,
                    &mut self.impulse,
                );
                tmax = tmax.max(wmax);
                std::mem::swap(&mut self.w_term, &mut self.w_image);
            }
            std::mem::swap(&mut self.term, &mut self.image);
            if tmax <= SERIES_TOL * vmax || tmax == 0.0 {
                break;
            }
        }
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
    /// closing speeds predicted at the stage's end (a flexible boundary
    /// contact has its law from the boundary solve already).
    pub fn apply(&self, s: &mut State) {
        for &(g, alpha, site) in &self.contacts {
            let f_el = s.f[g];
            if f_el > 0.0 {
                let rate = match site {
                    Site::Inner => (s.v[g] + self.dv[g]) - (s.v[g + 1] + self.dv[g + 1]),
                    Site::Wall => s.v[g] + self.dv[g],
                    Site::Flexible(_) => continue,
                };
                s.f[g] = hc_force(f_el, alpha, rate);
            }
        }
    }

    /// At a step's end of the exact kicks: each flexible boundary contact's
    /// Hunt-Crossley force at the end velocities, from its elastic force in
    /// the state (what `apply` does for the other contacts).
    pub fn boundary_law(&self, s: &mut State) {
        for &(g, alpha, site) in &self.contacts {
            if let Site::Flexible(_) = site {
                let f_el = s.f[g];
                if f_el > 0.0 {
                    s.f[g] = hc_force(f_el, alpha, rate(s, g, site));
                }
            }
        }
    }

    /// For a boundary solve: per chain the alpha of its flexible boundary
    /// contact (all 0: none dissipates) and, into `v`, its last granule's
    /// speed predicted at the stage's end (as `apply` predicts it).
    pub fn boundary_closing(&self, model: &Model, s: &State, v: &mut [f64]) -> &[f64] {
        for (c, ch) in model.chains.iter().enumerate() {
            v[c] = s.v[ch.last()] + self.dv[ch.last()];
        }
        &self.flexible
    }

    /// Whether some chain's flexible boundary contact dissipates.
    pub fn on_boundary(&self) -> bool {
        self.on_boundary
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
        for &(g, alpha, site) in &self.contacts {
            let d = s.d[g];
            if d > 0.0 {
                let f_el = model.k[g] * d * d.sqrt();
                let rate = rate(s, g, site);
                p += (hc_force(f_el, alpha, rate) - f_el) * rate;
            }
        }
        s.p_diss = p;
    }
}
