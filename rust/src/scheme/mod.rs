//! Time-stepping schemes (docs/numerics.md). Each advances a `State` under
//! an immutable `Model`; the granules move by velocity Verlet in both, the
//! schemes differ in how the boundary contact couples to the modes.
//!
//! Both keep part of a step pending in their own modal pair so that a step
//! is a single pass over the modal arrays; the boundary energy and contact
//! velocity at the new time follow in closed form from sums the pass
//! accumulates, so no second pass is needed to observe them. The physical
//! pair is exported and imported on demand (field snapshots, the adaptive
//! controller, checkpoints).

pub mod adaptive;
pub mod damping;
pub mod extrapolated;
pub mod graded;
pub mod granules;
pub mod iterative;
pub mod parallel;
pub mod response;
pub mod splitting;

use crate::boundary::ModalState;
use crate::contact::{hertz_force, hertz_potential};
use crate::error::RunError;
use crate::model::{BoundaryModel, Model};
use crate::precompression::StaticDeflection;
use crate::scene::Method;
use crate::solver::Solver;
use crate::state::State;

pub struct Scheme {
    kind: Kind,
    /// Drift-kick-drift composition: (drifts, kicks) as fractions of a step
    /// (`graded6`); None: the fused kick-drift-kick stages.
    dkd: Option<(Vec<f64>, Vec<f64>)>,
    /// The chains' fused passes (`granules`).
    chains: granules::Granules,
    /// The step this scheme's coefficients were built for.
    pub h: f64,
    /// Time is t0 + n h: exact multiples rather than a running sum.
    t0: f64,
    n: u64,
    /// Contact damping on top of the elastic passes, when the model has it.
    damping: Option<damping::Damping>,
    /// The kicks are the exact flows of the damped contact forces
    /// (`Damping::kick`) rather than the elastic passes' kicks with a
    /// predicted closing speed: the graded methods, whose order needs both
    /// sub-flows exact.
    exact_kicks: bool,
    /// The exact kicks carry a dissipating boundary contact's reaction on
    /// the modes (`Damping::kick` with the boundary's Gram matrix): the
    /// modes then take each kick as the impulses it leaves, `impulse`.
    boundary_kicks: bool,
    impulse: Vec<f64>,
    /// Drive forces of the chains at the current stage boundary (scratch).
    ext: Vec<f64>,
}

// One scheme per run, built once and never moved in the step loop: the
// variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
enum Kind {
    Iterative(iterative::Iterative),
    Splitting(splitting::Splitting),
    /// Contact responses: velocity Verlet against the history convolution.
    Response(Box<response::Response>),
    /// Wall or free end: no modes; velocity Verlet (Strang), or its Yoshida
    /// composition for `splitting4`.
    Verlet(Vec<f64>),
}

/// Implicit-solve bookkeeping of a run (iterative scheme).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolveStats {
    pub iterations: u64,
    pub iterations_max: u32,
    pub residual_max: f64,
}

impl Scheme {
    /// The fixed-step scheme of `method` at step `h`. (`adaptive` builds
    /// `splitting4` schemes at its own steps.)
    pub fn new(model: &Model, solver: &Solver, method: Method, h: f64) -> Result<Scheme, RunError> {
        let fractions: Vec<f64> = match method {
            Method::Splitting4 | Method::Adaptive => splitting::yoshida().to_vec(),
            Method::Graded4 => splitting::suzuki5().to_vec(),
            Method::Graded6 => splitting::kahan_li6().to_vec(),
            _ => splitting::STRANG.to_vec(),
        };
        // graded6 as drift-kick-drift: every kick then lies inside the step
        // for any symmetric composition (Yoshida's 6th-order weights, used
        // before, reach 0.16 h beyond it in their stage boundaries), so a
        // step landed on a contact event never evaluates a force on the
        // event's far side.
        let dkd = (method == Method::Graded6).then(|| splitting::dkd(&fractions));
        let kind = match (&model.boundary, method) {
            (BoundaryModel::Modal(set), Method::Iterative) => {
                Kind::Iterative(iterative::Iterative::new(model, solver, set, h))
            }
            (BoundaryModel::Modal(set), _) => {
                let sp = match &dkd {
                    Some(ab) => splitting::Splitting::new_dkd(
                        model,
                        set,
                        ab,
                        h,
                        solver.mollify,
                        solver.threads,
                    ),
                    None => splitting::Splitting::new(
                        model,
                        set,
                        &fractions,
                        h,
                        solver.mollify,
                        solver.threads,
                    ),
                };
                // the graded mesh's repeated step lengths
                Kind::Splitting(if method.is_graded() {
                    sp.with_cache(splitting::STAGE_CACHE_BYTES.min(model.output.max_memory / 8.0))
                } else {
                    sp
                })
            }
            (BoundaryModel::Response(b), _) => Kind::Response(Box::new(
                // the kernel's parameters were checked when the scene compiled
                response::Response::new(model, solver, b, h).map_err(|e| RunError::Internal {
                    message: format!("response kernel: {e}"),
                })?,
            )),
            _ => Kind::Verlet(fractions),
        };
        let damping = damping::Damping::new(model);
        let exact_kicks = method.is_graded() && model.damping.is_some();
        let boundary_kicks = exact_kicks
            && matches!(kind, Kind::Splitting(_))
            && damping.as_ref().is_some_and(|d| d.on_boundary());
        Ok(Scheme {
            kind,
            dkd,
            chains: granules::Granules::new(model),
            h,
            t0: 0.0,
            n: 0,
            damping,
            exact_kicks,
            boundary_kicks,
            impulse: vec![0.0; model.chains.len()],
            ext: vec![0.0; model.chains.len()],
        })
    }

    /// Count steps from the state's time `t` on.
    pub fn start_at(&mut self, t: f64) {
        self.t0 = t;
        self.n = 0;
    }

    /// Forces, energies and the scheme's own modal pair at t = 0.
    pub fn init(&mut self, model: &Model, s: &mut State) {
        self.chains.contacts(s);
        // at t = 0 every boundary is at rest (w = 0, or its static
        // deflection), so its contacts are those of a wall
        self.chains.rigid_contacts(s);
        match &mut self.kind {
            Kind::Iterative(it) => it.init(model, s),
            Kind::Splitting(sp) => sp.init(model, s),
            Kind::Response(r) => r.init(model, s),
            Kind::Verlet(_) => {}
        }
        if let Some(st) = &model.static_boundary {
            self.settle(model, s, st);
        }
        self.drive_at(model, s.t);
        if let Some(d) = &mut self.damping {
            d.open(model, s, 0.0, &self.ext);
            d.apply(s);
        }
        self.chains.finish(s, 0.0);
        if let Some(d) = &self.damping {
            d.finish(model, s);
        }
        self.start_at(s.t);
    }

    /// Start a precompressed boundary at rest under the static forces: the
    /// iterative scheme's first-order hold is exact for a constant force, so
    /// it starts at the continuous static solution; a splitting scheme at
    /// its own discrete equilibrium (`Splitting::settle_static`), with the
    /// chains resting on the deflection that equilibrium gives.
    fn settle(&mut self, model: &Model, s: &mut State, st: &StaticDeflection) {
        match &mut self.kind {
            Kind::Iterative(it) => {
                it.import(model, s, &st.modes);
                s.w_c.copy_from_slice(&st.w);
            }
            Kind::Splitting(sp) => {
                let forces: Vec<f64> = model.chains.iter().map(|c| s.f[c.last()]).collect();
                let w = sp.settle_static(&forces, &st.modes);
                for (ch, &w) in model.chains.iter().zip(&w) {
                    s.u[ch.range()].fill(w);
                }
                s.w_c.copy_from_slice(&w);
            }
            Kind::Response(_) | Kind::Verlet(_) => return,
        }
        // the modal schemes run on modal boundaries only
        let BoundaryModel::Modal(set) = &model.boundary else {
            unreachable!("a modal scheme without a mode set")
        };
        let mut m = ModalState::zeros(st.modes.q.len());
        self.export(model, s, &mut m);
        s.e_boundary = (0..m.q.len())
            .map(|k| {
                let (w, mk) = (set.omega[k], set.mass[k]);
                0.5 * mk * (m.v[k] * m.v[k] + w * w * m.q[k] * m.q[k])
            })
            .sum();
    }

    /// The drive forces at time t, for the next pass (nothing when the
    /// model has no drive).
    #[inline]
    fn drive_at(&mut self, model: &Model, t: f64) {
        if model.drives.is_some() {
            model.drive_forces(t, &mut self.ext);
            self.chains.set_drive(&self.ext);
        }
    }

    pub fn step(&mut self, model: &Model, s: &mut State) -> Result<(), RunError> {
        let h = self.h;
        let t_new = self.t0 + (self.n + 1) as f64 * h;
        self.stages_of(model, s, h, t_new)?;
        self.n += 1;
        s.t = t_new;
        Ok(())
    }

    /// One step of length `h` after one of `prev`, leaving the clock and
    /// the state's time to the caller (the graded schemes' steps vary).
    /// `repeats`: (h, prev) is a pair the caller will take again (modal
    /// coefficients worth caching).
    pub fn step_of(
        &mut self,
        model: &Model,
        s: &mut State,
        (h, prev): (f64, f64),
        repeats: bool,
    ) -> Result<(), RunError> {
        if let Kind::Splitting(sp) = &mut self.kind {
            sp.retime(h, prev, repeats);
        }
        self.stages_of(model, s, h, s.t + h)
    }

    /// The scheme's own modal pair, in place (the graded schemes' trial
    /// steps start again from a saved one).
    pub fn pair_mut(&mut self) -> Option<(&mut Vec<f64>, &mut Vec<f64>)> {
        match &mut self.kind {
            Kind::Splitting(sp) => Some(sp.pair_mut()),
            _ => None,
        }
    }

    /// The stages of one step of length `h` ending at `t_new` (the drive
    /// forces' time; the state's clock is the caller's).
    fn stages_of(
        &mut self,
        model: &Model,
        s: &mut State,
        h: f64,
        t_new: f64,
    ) -> Result<(), RunError> {
        if let Some((drifts, kicks)) = self.dkd.take() {
            let passes = drifts.len();
            // a drive acts at each kick's time: the drifts so far (time is
            // drifted like a coordinate, so the composition keeps its order
            // for a smooth drive; graded meshes land on its kinks)
            let mut t_kick = s.t;
            let mut result = Ok(());
            for (pass, &fraction) in drifts.iter().enumerate() {
                let mut kick = pass.checked_sub(1).map(|i| kicks[i] * h);
                let drift = match &self.kind {
                    Kind::Splitting(sp) => sp.tau(pass),
                    _ => fraction * h,
                };
                if self.boundary_kicks {
                    // a pass without a kick passes nothing to the modes
                    self.impulse.fill(0.0);
                }
                if let Some(kappa) = kick {
                    self.drive_at(model, t_kick);
                    if let (true, Some(d)) = (self.exact_kicks, &mut self.damping) {
                        d.kick(model, s, kappa, &self.ext, gram(&self.kind));
                        if self.boundary_kicks {
                            self.impulse.copy_from_slice(d.impulse());
                        }
                        kick = None;
                    }
                }
                self.chains.kick_drift(s, kick, drift, pass + 1 == passes);
                t_kick += drift;
                let exact = self.boundary_kicks.then_some(&self.impulse[..]);
                result = match &mut self.kind {
                    Kind::Verlet(_) => {
                        self.chains.rigid_contacts(s);
                        Ok(())
                    }
                    kind => boundary_contacts(kind, model, s, pass, self.damping.as_ref(), exact),
                };
                if result.is_err() {
                    break;
                }
            }
            self.dkd = Some((drifts, kicks));
            result?;
            self.drive_at(model, t_new);
            self.close_damped(model, s, 0.0);
            self.close_boundary_power(s);
            return Ok(());
        }
        let stages = match &self.kind {
            Kind::Iterative(_) | Kind::Response(_) => 1,
            Kind::Splitting(sp) => sp.stages(),
            Kind::Verlet(f) => f.len(),
        };
        let mut prev = None;
        // stage boundaries in time, for the drive forces
        let mut t_stage = s.t;
        let extra = self.damping.is_some() || model.drives.is_some();
        if let (true, Kind::Splitting(sp)) = (self.boundary_kicks, &self.kind) {
            // before the forces go back to elastic: the pending half kick
            // is (tau/2) f with the forces the last step ended with
            sp.pending_impulse(model, s, &mut self.impulse);
        }
        if let (true, Some(d)) = (self.exact_kicks, &self.damping) {
            d.elastic(model, s);
        }
        for stage in 0..stages {
            let tau = match &self.kind {
                Kind::Verlet(f) => f[stage] * h,
                Kind::Splitting(sp) => sp.tau(stage),
                Kind::Iterative(_) | Kind::Response(_) => h,
            };
            if extra {
                self.drive_at(model, t_stage);
            }
            match (self.exact_kicks, &mut self.damping) {
                (true, Some(d)) => {
                    // the previous stage's closing half kick and this
                    // one's opening half, at the same positions: one flow
                    let kappa = 0.5 * (prev.unwrap_or(0.0) + tau);
                    d.kick(model, s, kappa, &self.ext, gram(&self.kind));
                    if self.boundary_kicks {
                        // the first stage's modes still hold the last
                        // step's closing half kick
                        for (i, &j) in self.impulse.iter_mut().zip(d.impulse()) {
                            *i = if stage == 0 { *i + j } else { j };
                        }
                    }
                    self.chains.kick_drift(s, None, tau, stage + 1 == stages);
                }
                (false, Some(d)) => {
                    d.open(model, s, tau, &self.ext);
                    self.chains.stage(s, prev, tau, stage + 1 == stages);
                }
                (_, None) => self.chains.stage(s, prev, tau, stage + 1 == stages),
            }
            let exact = self.boundary_kicks.then_some(&self.impulse[..]);
            match &mut self.kind {
                Kind::Verlet(_) => self.chains.rigid_contacts(s),
                kind => boundary_contacts(kind, model, s, stage, self.damping.as_ref(), exact)?,
            }
            if let (false, Some(d)) = (self.exact_kicks, &self.damping) {
                d.apply(s);
            }
            prev = Some(tau);
            t_stage += tau;
        }
        if extra {
            self.drive_at(model, t_new);
        }
        self.close_damped(model, s, prev.unwrap_or(0.0));
        self.close_boundary_power(s);
        Ok(())
    }

    /// The step's closing half kick of the last stage (of step `tau`; 0
    /// for a drift-kick-drift step, which leaves none), the accelerations
    /// and energies; with contact damping its forces at the end velocities
    /// (what the records show) and the dissipated power.
    fn close_damped(&mut self, model: &Model, s: &mut State, tau: f64) {
        match (self.exact_kicks, &mut self.damping) {
            (true, Some(d)) => {
                d.kick(model, s, 0.5 * tau, &self.ext, gram(&self.kind));
                if let (true, Kind::Splitting(sp)) = (self.boundary_kicks, &self.kind) {
                    sp.close_velocity(s, d.impulse());
                }
                d.open(model, s, 0.0, &self.ext);
                d.apply(s);
                if let (true, Kind::Splitting(sp)) = (self.boundary_kicks, &mut self.kind) {
                    d.boundary_law(s);
                    sp.close_exact(model, s, d.impulse());
                }
                self.chains.finish(s, 0.0);
            }
            _ => self.chains.finish(s, tau),
        }
        if let Some(d) = &self.damping {
            d.finish(model, s);
        }
    }

    /// The damped boundary's power at the step's end into the state.
    fn close_boundary_power(&self, s: &mut State) {
        if let Some(p) = self.boundary_power() {
            s.p_diss_boundary = p;
            // the contacts' power (set just above) plus the boundary's
            s.p_diss = if self.damping.is_some() {
                s.p_diss + p
            } else {
                p
            };
        }
    }

    /// Power the damped boundary dissipates at the end of the last step
    /// (None for an undamped one).
    fn boundary_power(&self) -> Option<f64> {
        match &self.kind {
            Kind::Iterative(it) if it.damped() => Some(it.p_boundary),
            Kind::Splitting(sp) if sp.damped() => Some(sp.p_boundary),
            _ => None,
        }
    }

    /// The physical modal pair at the state's time.
    pub fn export(&self, model: &Model, s: &State, out: &mut ModalState) {
        match &self.kind {
            Kind::Iterative(it) => it.export(s, out),
            Kind::Splitting(sp) => sp.export(model, s, out),
            Kind::Response(_) | Kind::Verlet(_) => {}
        }
    }

    /// Continue from a physical modal pair (the state's forces are those at
    /// its time).
    pub fn import(&mut self, model: &Model, s: &State, from: &ModalState) {
        match &mut self.kind {
            Kind::Iterative(it) => it.import(model, s, from),
            Kind::Splitting(sp) => sp.import(model, s, from),
            Kind::Response(_) | Kind::Verlet(_) => {}
        }
        self.start_at(s.t);
    }

    /// Physical modal displacements at the state's time, into `out`.
    pub fn modal_displacement(&mut self, s: &State, out: &mut [f64]) {
        match &mut self.kind {
            Kind::Iterative(it) => it.modal_displacement(s, out),
            Kind::Splitting(sp) => sp.modal_displacement(out),
            Kind::Response(r) => r.modal_displacement(out),
            Kind::Verlet(_) => {}
        }
    }

    /// The first mode whose stored pair is not finite, if any.
    pub fn non_finite_mode(&self) -> Option<usize> {
        let (q, v) = match &self.kind {
            Kind::Iterative(it) => it.pair(),
            Kind::Splitting(sp) => sp.pair(),
            Kind::Response(_) | Kind::Verlet(_) => return None,
        };
        q.iter()
            .zip(v)
            .position(|(a, b)| !(a.is_finite() && b.is_finite()))
    }

    /// The scheme's own stored state as two arrays (their meaning is the
    /// scheme's: a modal pair, or a response run's force history and work).
    pub fn stored(&self) -> (Vec<f64>, Vec<f64>) {
        match &self.kind {
            Kind::Iterative(it) => (it.pair().0.to_vec(), it.pair().1.to_vec()),
            Kind::Splitting(sp) => (sp.pair().0.to_vec(), sp.pair().1.to_vec()),
            Kind::Response(r) => r.stored(),
            Kind::Verlet(_) => (Vec::new(), Vec::new()),
        }
    }

    /// The response kernel's error estimate and image count, if the
    /// boundary is a response.
    pub fn kernel_info(&self) -> Option<(f64, usize, f64)> {
        match &self.kind {
            Kind::Response(r) => Some((r.kernel_error(), r.images(), r.kernel_seconds)),
            _ => None,
        }
    }

    /// (t0, n): the state's time is t0 + n h.
    pub fn clock(&self) -> (f64, u64) {
        (self.t0, self.n)
    }

    /// Continue exactly from a stored pair and clock taken by `stored_pair`
    /// and `clock` (a checkpoint); `s` is the state at that time.
    pub fn restore(
        &mut self,
        model: &Model,
        s: &State,
        q: &[f64],
        v: &[f64],
        clock: (f64, u64),
        stats: SolveStats,
    ) -> Result<(), String> {
        let same = |(a, b): (&[f64], &[f64])| {
            if (a.len(), b.len()) == (q.len(), v.len()) {
                Ok(())
            } else {
                Err(format!("it holds {} modes, the scene {}", q.len(), a.len()))
            }
        };
        match &mut self.kind {
            Kind::Iterative(it) => {
                same(it.pair())?;
                it.restore(model, s, q, v, stats)
            }
            Kind::Splitting(sp) => {
                same(sp.pair())?;
                sp.restore(q, v)
            }
            Kind::Response(r) => r.restore(model, s, q, v, stats)?,
            Kind::Verlet(_) => same((&[], &[]))?,
        }
        (self.t0, self.n) = clock;
        Ok(())
    }

    pub fn stats(&self) -> SolveStats {
        match &self.kind {
            Kind::Iterative(it) => it.stats,
            Kind::Response(r) => r.stats,
            _ => SolveStats::default(),
        }
    }
}

/// The boundary's part of a stage. Out of line: inlined into `step` (as
/// the Python extension's build did), the modal passes' setup ran every
/// step of every scheme, ~50 ns a step of a 20-granule chain on a free end.
///
/// `exact`: the stage's opening kick as each chain's impulse on the modes
/// (the exact kicks, which take a dissipating boundary contact's law
/// themselves); otherwise such a contact's law is part of the boundary
/// solve.
#[inline(never)]
fn boundary_contacts(
    kind: &mut Kind,
    model: &Model,
    s: &mut State,
    stage: usize,
    damping: Option<&damping::Damping>,
    exact: Option<&[f64]>,
) -> Result<(), RunError> {
    let damping = damping.filter(|d| d.on_boundary() && exact.is_none());
    match kind {
        Kind::Iterative(it) => it.advance_modes(model, s, damping),
        Kind::Splitting(sp) => {
            sp.advance_modes(model, s, stage, damping, exact);
            Ok(())
        }
        Kind::Response(r) => r.advance(model, s, damping),
        Kind::Verlet(_) => Ok(()),
    }
}

/// The boundary's Gram matrix for the exact kicks (a modal boundary
/// stepped by the splitting; None otherwise).
fn gram(kind: &Kind) -> Option<&nalgebra::DMatrix<f64>> {
    match kind {
        Kind::Splitting(sp) => Some(sp.gram()),
        _ => None,
    }
}

/// The boundary contacts' Hunt-Crossley side for `solve_boundary`, from
/// the granules' predicted speeds: each chain's closing speed is its last
/// granule's predicted speed minus the boundary's `wdot_free + C F`. The
/// scratch `v` (predicted speeds, then the offsets) and `rates` (the
/// solution's closing speeds) have one entry per chain.
pub(crate) struct BoundaryClosing {
    v: Vec<f64>,
    rates: Vec<f64>,
}

impl BoundaryClosing {
    pub fn new(chains: usize) -> BoundaryClosing {
        BoundaryClosing {
            v: vec![0.0; chains],
            rates: vec![0.0; chains],
        }
    }

    /// The closing side of a solve whose boundary velocity at chain j's
    /// contact is `wdot_free[j] + sum_i c[j, i] F_i`.
    pub fn closing<'a>(
        &'a mut self,
        model: &Model,
        s: &State,
        d: &'a damping::Damping,
        wdot_free: impl Fn(usize) -> f64,
        c: &'a nalgebra::DMatrix<f64>,
    ) -> (crate::contact::Closing<'a>, &'a mut [f64]) {
        let alpha = d.boundary_closing(model, s, &mut self.v);
        for (j, v) in self.v.iter_mut().enumerate() {
            *v -= wdot_free(j);
        }
        (
            crate::contact::Closing {
                alpha,
                rate: &self.v,
                c,
            },
            &mut self.rates,
        )
    }
}

/// The end-of-step boundary forces of every chain against the boundary's
/// instantaneous compliance `d` (`contact::solve_contacts`, started from
/// the forces in `f`), set into the state; the solve's statistics are kept,
/// and a solve that did not converge stops the run.
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve_boundary(
    model: &Model,
    s: &mut State,
    d: &nalgebra::DMatrix<f64>,
    x: &[f64],
    kb: &[f64],
    f: &mut [f64],
    overlap: &mut [f64],
    closing: Option<(crate::contact::Closing, &mut [f64])>,
    (tol, max_it): (f64, u32),
    stats: &mut SolveStats,
) -> Result<(), RunError> {
    let mut closing = closing;
    let info = match &mut closing {
        None => crate::contact::solve_contacts(d, x, kb, f, overlap, tol, max_it),
        Some((closing, rates)) => {
            crate::contact::solve_contacts_damped(d, x, kb, closing, f, overlap, rates, tol, max_it)
        }
    };
    for (j, fj) in f.iter_mut().enumerate() {
        // the state's force is recomputed from d; keep the two identical
        let (alpha, rate) = closing
            .as_ref()
            .map_or((0.0, 0.0), |(c, rates)| (c.alpha[j], rates[j]));
        *fj = set_boundary_contact_hc(model, s, j, overlap[j], alpha, rate);
    }
    // converged: the residual the solve was asked for, or 1e-6 when it asked
    // for less (a solve that stalls on round-off short of 1e-12 is kept)
    if !info.residual.is_finite() || info.residual > tol.max(1e-6) {
        let chain = (0..x.len())
            .max_by(|&a, &b| x[a].total_cmp(&x[b]))
            .unwrap_or(0);
        return Err(RunError::Contact {
            t: s.t,
            chain,
            residual: info.residual,
        });
    }
    stats.iterations += u64::from(info.iterations);
    stats.iterations_max = stats.iterations_max.max(info.iterations);
    stats.residual_max = stats.residual_max.max(info.residual);
    Ok(())
}

/// Set the boundary contact of chain `c` from its overlap.
#[inline]
pub(crate) fn set_boundary_contact(model: &Model, s: &mut State, c: usize, d: f64) -> f64 {
    set_boundary_contact_hc(model, s, c, d, 0.0, 0.0)
}

/// The same with the Hunt-Crossley law of constant `alpha` at closing
/// speed `rate` (alpha 0: elastic); the interface keeps the elastic
/// potential.
#[inline]
pub(crate) fn set_boundary_contact_hc(
    model: &Model,
    s: &mut State,
    c: usize,
    d: f64,
    alpha: f64,
    rate: f64,
) -> f64 {
    let last = model.chains[c].last();
    let f_el = hertz_force(model.k[last], d);
    let f = if alpha > 0.0 {
        crate::contact::hc_force(f_el, alpha, rate)
    } else {
        f_el
    };
    s.d[last] = d;
    s.f[last] = f;
    s.interface[c] = hertz_potential(f_el, d);
    f
}
