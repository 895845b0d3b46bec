//! `adaptive`: error-controlled steps for reference solutions and for users
//! who want a tolerance instead of a step.
//!
//! Step doubling on `splitting4`: one step of h and two of h/2 from the same
//! state; their difference / (2^4 - 1) estimates the local error of the
//! pair, which is kept. Steps come from the ladder h0 / 2^j, so every level's
//! modal coefficients are computed once (lazily) and reused. A step across
//! which a contact opens or closes is non-smooth: there the difference itself
//! (not /15) must meet the tolerance, so the controller halves the step onto
//! the event - it is located, to the step that the tolerance needs, rather
//! than stepped over.

use super::graded::{self, Graded, Memo};
use super::Scheme;
use crate::boundary::ModalState;
use crate::error::RunError;
use crate::model::Model;
use crate::scene::Method;
use crate::solver::Solver;
use crate::state::State;

/// Deepest level of the ladder: h0 / 2^48.
pub const MAX_LEVEL: usize = 48;

pub struct Adaptive {
    solver: Solver,
    levels: Vec<Option<Scheme>>,
    /// The physical modal pair at the state's time, and the controller's
    /// copies of it (start of the step, the single big step).
    modes: ModalState,
    modes_start: ModalState,
    modes_big: ModalState,
    h0: f64,
    level: usize,
    tol: f64,
    u_ref: f64,
    v_ref: f64,
    e_ref: f64,
    start: State,
    big: State,
    pub accepted: u64,
    pub rejected: u64,
    pub h_min: f64,
    pub h_max: f64,
}

impl Adaptive {
    pub fn new(model: &Model, solver: &Solver, s: &State) -> Adaptive {
        let v_ref = model.speed_scale();
        let modes = ModalState::zeros(model.modes());
        Adaptive {
            solver: solver.clone(),
            levels: (0..=MAX_LEVEL).map(|_| None).collect(),
            modes_start: modes.clone(),
            modes_big: modes.clone(),
            modes,
            // the solver's largest step divides t_end, so the ladder lands on
            // it exactly
            h0: solver.dt,
            level: 0,
            tol: solver.tolerance,
            u_ref: v_ref * model.contact_time,
            v_ref,
            e_ref: model.energy_scale(),
            start: s.clone(),
            big: s.clone(),
            accepted: 0,
            rejected: 0,
            h_min: f64::INFINITY,
            h_max: 0.0,
        }
    }

    fn h(&self, level: usize) -> f64 {
        self.h0 / (1u64 << level) as f64
    }

    fn accept(&mut self, h: f64) {
        self.accepted += 1;
        self.h_min = self.h_min.min(h);
        self.h_max = self.h_max.max(h);
    }

    fn scheme(&mut self, model: &Model, level: usize) -> Result<&mut Scheme, RunError> {
        let h = self.h(level);
        if self.levels[level].is_none() {
            self.levels[level] = Some(Scheme::new(model, &self.solver, Method::Adaptive, h)?);
        }
        Ok(self.levels[level].as_mut().expect("just built"))
    }

    pub fn init(&mut self, model: &Model, s: &mut State) -> Result<(), RunError> {
        let mut modes = std::mem::take(&mut self.modes);
        let sc = self.scheme(model, 0)?;
        sc.init(model, s);
        sc.export(model, s, &mut modes);
        self.modes = modes;
        Ok(())
    }

    pub fn modes(&self) -> &ModalState {
        &self.modes
    }

    /// (level, accepted, rejected, h_min, h_max), for a checkpoint.
    pub fn position(&self) -> (usize, u64, u64, f64, f64) {
        (
            self.level,
            self.accepted,
            self.rejected,
            self.h_min,
            self.h_max,
        )
    }

    pub fn restore(
        &mut self,
        q: &[f64],
        v: &[f64],
        pos: (usize, u64, u64, f64, f64),
    ) -> Result<(), String> {
        if q.len() != self.modes.q.len() || v.len() != self.modes.v.len() || pos.0 >= MAX_LEVEL {
            return Err(format!(
                "it holds {} modes, the scene {}",
                q.len(),
                self.modes.q.len()
            ));
        }
        self.modes.q.copy_from_slice(q);
        self.modes.v.copy_from_slice(v);
        (
            self.level,
            self.accepted,
            self.rejected,
            self.h_min,
            self.h_max,
        ) = pos;
        Ok(())
    }

    pub fn modal_displacement(&self, _s: &State, out: &mut [f64]) {
        out.copy_from_slice(&self.modes.q[..out.len()]);
    }

    /// `n` steps at `level`, from and back to the physical modal pair.
    fn advance(
        &mut self,
        model: &Model,
        s: &mut State,
        level: usize,
        n: u32,
    ) -> Result<(), RunError> {
        let mut modes = std::mem::take(&mut self.modes);
        let sc = self.scheme(model, level)?;
        sc.import(model, s, &modes);
        for _ in 0..n {
            sc.step(model, s)?;
        }
        sc.export(model, s, &mut modes);
        self.modes = modes;
        Ok(())
    }

    fn difference(&self, a: &State, b: &State) -> f64 {
        let mut d = 0.0f64;
        for (x, y) in a.u.iter().zip(&b.u) {
            d = d.max((x - y).abs() / self.u_ref);
        }
        for (x, y) in a.v.iter().zip(&b.v) {
            d = d.max((x - y).abs() / self.v_ref);
        }
        for (x, y) in a.w_c.iter().zip(&b.w_c) {
            d = d.max((x - y).abs() / self.u_ref);
        }
        d.max((a.e_boundary - b.e_boundary).abs() / self.e_ref)
    }

    /// One accepted step, ending at or before `t_end`.
    pub fn step(&mut self, model: &Model, s: &mut State, t_end: f64) -> Result<(), RunError> {
        loop {
            let remaining = t_end - s.t;
            while self.level < MAX_LEVEL - 1 && self.h(self.level) > remaining * (1.0 + 1e-12) {
                self.level += 1;
            }
            let (level, h) = (self.level, self.h(self.level));
            let t0 = s.t;
            if t0 + 0.5 * h <= t0 && remaining - h <= 1e-12 * t_end.abs() {
                // the last step, with no half step to compare it with (a
                // run of a few subnormals): take it as it is
                self.advance(model, s, level, 1)?;
                s.t = t_end;
                self.accept(h);
                return Ok(());
            }
            self.start.clone_from(s);
            self.modes_start.clone_from(&self.modes);
            self.advance(model, s, level, 1)?;
            std::mem::swap(&mut self.big, s);
            std::mem::swap(&mut self.modes_big, &mut self.modes);
            s.clone_from(&self.start);
            self.modes.clone_from(&self.modes_start);
            self.advance(model, s, level + 1, 2)?;
            let event = self
                .start
                .d
                .iter()
                .zip(&s.d)
                .any(|(a, b)| (*a > 0.0) != (*b > 0.0));
            let err = self.difference(&self.big, s) / if event { 1.0 } else { 15.0 };
            if !err.is_finite() || err > self.tol {
                if level + 2 >= MAX_LEVEL {
                    return Err(RunError::StepTooSmall {
                        t: self.start.t,
                        h_min: h,
                    });
                }
                s.clone_from(&self.start);
                self.modes.clone_from(&self.modes_start);
                self.level += 1;
                self.rejected += 1;
                continue;
            }
            s.t = if remaining - h <= 1e-12 * t_end.abs() {
                t_end
            } else {
                self.start.t + h
            };
            self.accept(h);
            // error ~ h^5 per step: doubling the step costs 32x. (Jumping
            // several levels at once, down on rejection or up on a small
            // error, was tried: more rejections and a looser error.)
            if !event && err < self.tol / 32.0 && self.level > 0 {
                self.level -= 1;
            }
            return Ok(());
        }
    }
}

/// Deepest rung of `GradedAdaptive`'s nominal steps (its halves use rungs
/// `RUNGS` further down, which the ladder must hold).
const DEEPEST: usize = graded::RUNGS_MAX - 2 * graded::RUNGS as usize;
/// Most the nominal step grows after one step (rungs: an octave).
const GROW_RUNGS: usize = graded::RUNGS as usize;
/// Round-off of a difference of two states, in ulps of their size.
const ROUNDOFF: f64 = 16.0;
/// The smallest positive f64 (a subnormal).
const SUBNORMAL: f64 = f64::from_bits(1);
/// Aim below the bound by this factor (fewer rejections).
const SAFETY: f64 = 0.5;

/// `adaptive` on the graded event mesh (`scheme::graded`): its nominal step
/// is chosen per step, from a ladder h0 2^(-k/8), by step doubling on
/// `graded6`.
///
/// A step: the graded step at the current nominal step h (the mesh of the
/// windows, event detection and landing all as in `graded6`; its length L
/// is h outside the windows and shorter inside), then two steps of L/2 from
/// the same start. Their difference times 2^6/(2^6 - 1) estimates the local
/// error of the step of L; the step is accepted when that is at most
/// `tolerance` times h over the fastest contact time - an error per unit of
/// nominal step, so that the global error, a sum of local ones over
/// ~T / h steps, follows the tolerance with slope 1 (an error per step
/// would give slope p / (p + 1)). The bound is on the nominal step, not on
/// L: the mesh makes every window step err O(h^7) however short it is.
///
/// Of an accepted step the two halves are kept (local extrapolation: 2^6
/// times more accurate for the same work) unless the step landed on an
/// event - there the landed step, whose overlap is zero to round-off, keeps
/// the contact bookkeeping exact - or unless the halves end with an overlap
/// on the other side of zero than the step's bookkeeping says.
///
/// Why step doubling on `graded6`, not the `graded4` / `graded6` pair: the
/// pair's difference estimates the order-4 error, so propagating the
/// order-6 solution against it overestimates the error by a growing factor
/// and the achieved error would follow tolerance^(6/4); propagating the
/// order-4 solution pays the order-6 step for a 4th-order result. Measured
/// in docs/accuracy.md (section 1).
pub struct GradedAdaptive {
    graded: Graded,
    memo: Memo,
    top: f64,
    level: usize,
    tol: f64,
    /// The bound is tol h / contact_time.
    contact_time: f64,
    u_ref: f64,
    v_ref: f64,
    e_ref: f64,
    big: State,
    big_q: Vec<f64>,
    big_v: Vec<f64>,
    pub accepted: u64,
    pub rejected: u64,
    /// Accepted steps whose two halves were kept.
    pub halves: u64,
    pub h_min: f64,
    pub h_max: f64,
}

impl GradedAdaptive {
    pub fn new(model: &Model, solver: &Solver, s: &State) -> Result<GradedAdaptive, RunError> {
        let base = Solver {
            method: Method::Graded6,
            ..solver.clone()
        };
        let graded = Graded::new(model, &base, s)?;
        let v_ref = model.speed_scale();
        Ok(GradedAdaptive {
            graded,
            memo: Memo::default(),
            top: solver.dt,
            level: 0,
            tol: solver.tolerance,
            contact_time: model.contact_time,
            u_ref: v_ref * model.contact_time,
            v_ref,
            e_ref: model.energy_scale(),
            big: s.clone(),
            big_q: Vec::new(),
            big_v: Vec::new(),
            accepted: 0,
            rejected: 0,
            halves: 0,
            h_min: f64::INFINITY,
            h_max: 0.0,
        })
    }

    /// Scenes with contact damping or a drive (pulse, force table,
    /// precompression) keep the `splitting4` controller (`Adaptive`): on
    /// the graded controller a damped run's state is closer (1.9e-13
    /// against 3e-8 at tolerance 1e-11, docs/numerics.md), but the energy
    /// balance, a trapezoid sum of the dissipated power or the drive's
    /// work at its few long steps, reads worse: 3.8e-5 against 7.7e-8
    /// (damped, 1e-11), 2.3e-4 against 5.7e-5 (a pulse, 1e-10).
    pub fn takes(model: &Model) -> bool {
        model.damping.is_none() && model.drives.is_none()
    }

    pub fn init(&mut self, model: &Model, s: &mut State) {
        self.graded.init(model, s);
        if let Some((q, v)) = self.graded.scheme_mut().pair_mut() {
            self.big_q = q.clone();
            self.big_v = v.clone();
        }
    }

    pub fn graded(&self) -> &Graded {
        &self.graded
    }

    pub fn graded_mut(&mut self) -> &mut Graded {
        &mut self.graded
    }

    /// The nominal step of rung k (`graded::rung`: a ladder length exactly).
    fn rung(&self, k: usize) -> f64 {
        graded::rung(self.top, k)
    }

    /// (level, accepted, rejected, halves, h_min, h_max), for a checkpoint.
    pub fn position(&self) -> (usize, u64, u64, u64, f64, f64) {
        (
            self.level,
            self.accepted,
            self.rejected,
            self.halves,
            self.h_min,
            self.h_max,
        )
    }

    pub fn restore_position(
        &mut self,
        (level, accepted, rejected, halves, h_min, h_max): (usize, u64, u64, u64, f64, f64),
    ) -> Result<(), String> {
        if level > DEEPEST {
            return Err(format!("its step level {level} is past the ladder"));
        }
        (
            self.level,
            self.accepted,
            self.rejected,
            self.halves,
            self.h_min,
            self.h_max,
        ) = (level, accepted, rejected, halves, h_min, h_max);
        Ok(())
    }

    /// The relative difference of two states: u, v, the boundary's contact
    /// displacement and energy, each over its scale, less the round-off
    /// each value carries (`ROUNDOFF` ulps of it), which no step can
    /// remove: without that, a tolerance near round-off would shrink the
    /// step without end where the values are large (the granules' u grows
    /// as they move).
    fn difference(&self, a: &State, b: &State) -> f64 {
        let mut d = 0.0f64;
        let mut at = |x: f64, y: f64, scale: f64| {
            // (subnormal values carry an absolute round-off, one subnormal)
            let noise = ROUNDOFF * (f64::EPSILON * x.abs().max(y.abs())).max(SUBNORMAL);
            d = d.max(((x - y).abs() - noise).max(0.0) / scale);
        };
        for (x, y) in a.u.iter().zip(&b.u) {
            at(*x, *y, self.u_ref);
        }
        for (x, y) in a.v.iter().zip(&b.v) {
            at(*x, *y, self.v_ref);
        }
        for (x, y) in a.w_c.iter().zip(&b.w_c) {
            at(*x, *y, self.u_ref);
        }
        at(a.e_boundary, b.e_boundary, self.e_ref);
        d
    }

    fn accept(&mut self, len: f64) {
        self.accepted += 1;
        self.h_min = self.h_min.min(len);
        self.h_max = self.h_max.max(len);
    }

    /// One accepted step, ending at or before `t_end`.
    pub fn step(&mut self, model: &Model, s: &mut State, t_end: f64) -> Result<(), RunError> {
        let p = self.graded.order();
        let gain = f64::from(1 << p);
        loop {
            let h = self.rung(self.level);
            self.graded.save(&mut self.memo);
            self.graded.set_nominal(h);
            let landings = self.graded.stats.landings;
            self.graded.step(model, s, t_end)?;
            let landed = self.graded.stats.landings > landings;
            let (t0, t1) = (self.graded.start().0.t, s.t);
            let len = self.graded.prev();
            if t1 >= t_end && !(t0 + 0.5 * len > t0 && t0 + 0.5 * len < t1) {
                // the last step, with no half step strictly inside (a run of
                // a few subnormals): nothing to compare it with, and no
                // shorter step to take instead
                self.accept(len);
                return Ok(());
            }
            // the step as taken, aside
            self.big.copy_from(s);
            if let Some((q, v)) = self.graded.scheme_mut().pair_mut() {
                self.big_q.copy_from_slice(q);
                self.big_v.copy_from_slice(v);
            }
            // the same step as two halves
            self.graded.restart(s);
            let half = 0.5 * len;
            let repeats = self.graded.on_ladder(len);
            let before = self.memo.prev();
            let sc = self.graded.scheme_mut();
            sc.step_of(model, s, (half, before), repeats)?;
            s.t = t0 + half;
            let sc = self.graded.scheme_mut();
            sc.step_of(model, s, (half, half), repeats)?;
            s.t = t1;
            let err = self.difference(&self.big, s) * gain / (gain - 1.0);
            let bound = self.tol * h / self.contact_time;
            // (a bound that underflows, in a run of subnormal length, still
            // takes an error of zero)
            let ratio = if err == 0.0 { 0.0 } else { err / bound };
            if !ratio.is_finite() || ratio > 1.0 {
                if self.level >= DEEPEST {
                    return Err(RunError::StepTooSmall { t: t0, h_min: len });
                }
                self.graded.restart(s);
                self.graded.recall(&self.memo);
                self.rejected += 1;
                let down = if ratio.is_finite() {
                    rungs(ratio / SAFETY, p).max(1) as usize
                } else {
                    GROW_RUNGS
                };
                self.level = (self.level + down).min(DEEPEST);
                continue;
            }
            if landed || !self.graded.consistent(s) {
                s.copy_from(&self.big);
                if let Some((q, v)) = self.graded.scheme_mut().pair_mut() {
                    q.copy_from_slice(&self.big_q);
                    v.copy_from_slice(&self.big_v);
                }
            } else {
                self.graded.took_halves();
                self.halves += 1;
            }
            self.accept(len);
            // the next nominal step from this one's error: err ~ h^(p+1)
            // against a bound ~ h, so ratio ~ h^p
            let up = if ratio > 0.0 {
                (-rungs(ratio / SAFETY, p)).max(0) as usize
            } else {
                GROW_RUNGS
            };
            self.level = self.level.saturating_sub(up.min(GROW_RUNGS));
            return Ok(());
        }
    }
}

/// Rungs to move down (negative: up) so that a ratio of error to bound,
/// ~ h^p, becomes 1: RUNGS log2(ratio) / p, rounded towards the smaller
/// step.
fn rungs(ratio: f64, p: i32) -> i64 {
    (graded::RUNGS * ratio.log2() / f64::from(p)).ceil() as i64
}
