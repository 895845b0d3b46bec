//! Richardson extrapolation of a fixed-step scheme (docs/numerics.md,
//! "Extrapolated runs"): the same scheme runs in step at H/2, H and 2H, and
//! the run's state is (4 x(H/2) - x(H)) / 3 after every step of H. The
//! second-order error c h^2 of the iterative scheme cancels; what remains
//! is measured at order ~3 on the reference scene (the Hertz onsets and
//! releases add terms that depend on where an event falls between steps,
//! which no uniform-step extrapolation removes). The 2H run is only for the
//! error estimate: the same extrapolation one level coarser differs from
//! the run's by about (2^p - 1) times the run's own error.
//!
//! Every recorded quantity (energies, forces, positions, the boundary's
//! contact motion, field modes) is the extrapolated one, so tables, summary
//! and energy balance describe one solution. Integrals the run keeps itself
//! (work of drives, dissipated energy, boundary flux) are summed from the
//! extrapolated powers by the run's trapezoid rule at H.

use super::Scheme;
use crate::error::RunError;
use crate::model::{BoundaryModel, Model};
use crate::scheme::response::{kernel_for, steps_to_coarsen};
use crate::solver::Solver;
use crate::state::State;

/// The order assumed for the error estimate of the extrapolated value
/// (halving by halving 2.4-3.4 from H = 0.04 to 0.000625 on the reference scene,
/// docs/numerics.md).
pub const ESTIMATE_ORDER: f64 = 3.0;

/// One of the runs kept in step: its scheme and its own state.
struct Twin {
    scheme: Scheme,
    s: State,
}

impl Twin {
    fn new(model: &Model, solver: &Solver, h: f64, steps: u64) -> Result<Twin, RunError> {
        let sv = Solver {
            dt: h,
            steps,
            ..solver.clone()
        };
        let mut s = State::new(model);
        let mut scheme = Scheme::new(model, &sv, solver.method, h)?;
        scheme.init(model, &mut s);
        Ok(Twin { scheme, s })
    }

    fn step(&mut self, model: &Model) -> Result<(), RunError> {
        self.scheme.step(model, &mut self.s)
    }
}

pub struct Extrapolated {
    fine: Twin,
    coarse: Twin,
    /// At 2H: a step every other step of the run (the run's step count is
    /// even), for the estimate only.
    coarsest: Twin,
    n: u64,
    scratch: Vec<f64>,
    /// Building the three runs: their kernels, nearly all of it.
    kernel_seconds: f64,
}

impl Extrapolated {
    /// The three runs at t = 0, and the run's state `s` (all equal there).
    pub fn new(model: &Model, solver: &Solver, s: &mut State) -> Result<Extrapolated, RunError> {
        let (h, n) = (solver.dt, solver.steps);
        let clock = std::time::Instant::now();
        if let BoundaryModel::Response(b) = &model.boundary {
            // the finest kernel, long enough that the others are it
            // coarsened (`kernel_for`)
            let steps = steps_to_coarsen(n as usize / 2 + 1, 2);
            kernel_for(b, 0.5 * h, steps).map_err(|e| RunError::Internal {
                message: format!("response kernel: {e}"),
            })?;
        }
        let fine = Twin::new(model, solver, 0.5 * h, 2 * n)?;
        let coarse = Twin::new(model, solver, h, n)?;
        let coarsest = Twin::new(model, solver, 2.0 * h, n / 2)?;
        let kernel_seconds = clock.elapsed().as_secs_f64();
        combine(s, &fine.s, &coarse.s);
        s.t = fine.s.t;
        Ok(Extrapolated {
            fine,
            coarse,
            coarsest,
            n: 0,
            scratch: Vec::new(),
            kernel_seconds,
        })
    }

    pub fn step(&mut self, model: &Model, s: &mut State) -> Result<(), RunError> {
        self.fine.step(model)?;
        self.fine.step(model)?;
        self.coarse.step(model)?;
        self.n += 1;
        if self.n.is_multiple_of(2) {
            self.coarsest.step(model)?;
        }
        combine(s, &self.fine.s, &self.coarse.s);
        s.t = self.coarse.s.t;
        Ok(())
    }

    /// The extrapolation one level coarser, (4 x(H) - x(2H)) / 3, at the
    /// end of the run (after an even number of steps).
    pub fn coarser(&self) -> State {
        let mut c = self.coarse.s.clone();
        combine(&mut c, &self.coarse.s, &self.coarsest.s);
        c
    }

    /// Field modes of the run: the extrapolation of the two runs' modes.
    pub fn modal_displacement(&mut self, out: &mut [f64]) {
        self.scratch.resize(out.len(), 0.0);
        let (fine, coarse) = (&mut self.fine, &mut self.coarse);
        fine.scheme.modal_displacement(&fine.s, out);
        coarse
            .scheme
            .modal_displacement(&coarse.s, &mut self.scratch);
        for (x, &c) in out.iter_mut().zip(&self.scratch) {
            *x = richardson(*x, c);
        }
    }

    pub fn non_finite_mode(&self) -> Option<usize> {
        self.fine
            .scheme
            .non_finite_mode()
            .or_else(|| self.coarse.scheme.non_finite_mode())
    }

    /// The fine run's scheme (its solve statistics and kernel).
    pub fn fine_scheme(&self) -> &Scheme {
        &self.fine.scheme
    }

    /// The stepper's part of a checkpoint: per run (fine, coarse,
    /// coarsest) its state's arrays and scalars end to end, its scheme's
    /// stored pair and its clock and solve statistics.
    pub fn save(&self) -> (u64, Vec<(&'static str, Vec<f64>)>) {
        const NAMES: [[&str; 4]; 3] = [
            ["fine_state", "fine_q", "fine_v", "fine_clock"],
            ["coarse_state", "coarse_q", "coarse_v", "coarse_clock"],
            [
                "coarsest_state",
                "coarsest_q",
                "coarsest_v",
                "coarsest_clock",
            ],
        ];
        let mut out = Vec::new();
        for (t, names) in self.twins().into_iter().zip(NAMES) {
            let mut state: Vec<f64> =
                t.s.arrays()
                    .iter()
                    .flat_map(|a| a.iter().copied())
                    .collect();
            state.extend([t.s.t, t.s.e_boundary, t.s.p_diss, t.s.p_diss_boundary]);
            let (q, v) = t.scheme.stored();
            let (t0, n) = t.scheme.clock();
            let st = t.scheme.stats();
            let clock = vec![
                t0,
                n as f64,
                st.iterations as f64,
                st.iterations_max as f64,
                st.residual_max,
            ];
            out.extend([
                (names[0], state),
                (names[1], q),
                (names[2], v),
                (names[3], clock),
            ]);
        }
        (self.n, out)
    }

    /// Continue from `save`'s arrays (a freshly built stepper of the scene).
    pub fn restore(&mut self, model: &Model, n: u64, arrays: &[Vec<f64>]) -> Result<(), String> {
        if arrays.len() != 12 {
            return Err("truncated data".into());
        }
        for (t, a) in [&mut self.fine, &mut self.coarse, &mut self.coarsest]
            .into_iter()
            .zip(arrays.chunks_exact(4))
        {
            let [state, q, v, clock] = a else {
                unreachable!("chunks of four")
            };
            let mut pos = 0;
            for dst in t.s.arrays_mut() {
                let src = state
                    .get(pos..pos + dst.len())
                    .ok_or("its states do not fit the scene")?;
                dst.copy_from_slice(src);
                pos += dst.len();
            }
            let [time, e_boundary, p_diss, p_boundary] = state[pos..] else {
                return Err("its states do not fit the scene".into());
            };
            (t.s.t, t.s.e_boundary, t.s.p_diss, t.s.p_diss_boundary) =
                (time, e_boundary, p_diss, p_boundary);
            let [t0, steps, iterations, it_max, residual] = clock[..] else {
                return Err("truncated data".into());
            };
            let stats = super::SolveStats {
                iterations: iterations as u64,
                iterations_max: it_max as u32,
                residual_max: residual,
            };
            t.scheme
                .restore(model, &t.s, q, v, (t0, steps as u64), stats)?;
        }
        self.n = n;
        Ok(())
    }

    fn twins(&self) -> [&Twin; 3] {
        [&self.fine, &self.coarse, &self.coarsest]
    }

    /// Seconds spent building the three runs (their kernels).
    pub fn kernel_seconds(&self) -> f64 {
        self.kernel_seconds
    }
}

/// x(h/2) extrapolated against x(h) for an error c h^2.
#[inline]
fn richardson(fine: f64, coarse: f64) -> f64 {
    fine + (fine - coarse) / 3.0
}

/// `out` = the extrapolation of every physical quantity the schemes set.
fn combine(out: &mut State, fine: &State, coarse: &State) {
    for (o, (f, c)) in out
        .arrays_mut()
        .into_iter()
        .zip(fine.arrays().into_iter().zip(coarse.arrays()))
    {
        for (x, (&a, &b)) in o.iter_mut().zip(f.iter().zip(c.iter())) {
            *x = richardson(a, b);
        }
    }
    out.e_boundary = richardson(fine.e_boundary, coarse.e_boundary);
    out.p_diss = richardson(fine.p_diss, coarse.p_diss);
    out.p_diss_boundary = richardson(fine.p_diss_boundary, coarse.p_diss_boundary);
}
