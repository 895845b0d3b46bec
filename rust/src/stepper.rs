//! What advances a run step by step: fixed steps of one scheme, the adaptive
//! controller, or the graded event mesh (docs/numerics.md). Each kind owns
//! its part of a run's life: building and starting, a step, the modal
//! displacement a field snapshot needs, its save and restore (the stepper's
//! part of a checkpoint, which `checkpoint` only encodes) and its keys of
//! the summary.

use serde::{Deserialize, Serialize};
use serde_json::{json, Map, Value};

use crate::error::RunError;
use crate::model::{BoundaryModel, Model};
use crate::scene::Method;
use crate::scheme::adaptive::{Adaptive, GradedAdaptive};
use crate::scheme::extrapolated::Extrapolated;
use crate::scheme::graded::Graded;
use crate::scheme::{Scheme, SolveStats};
use crate::solver::Solver;
use crate::state::State;

/// Fixed steps of one scheme, or the adaptive controller.
#[allow(clippy::large_enum_variant)] // one per run, never moved while stepping
pub(crate) enum Stepper {
    Fixed(Scheme),
    /// `adaptive` on scenes the graded event mesh does not take (contact
    /// damping, drives): step doubling on `splitting4`.
    Adaptive(Box<Adaptive>),
    /// `adaptive` on the graded event mesh.
    AdaptiveGraded(Box<GradedAdaptive>),
    /// The graded event mesh (`graded4`, `graded6`).
    Graded(Box<Graded>),
    /// Fixed steps at H/2, H and 2H in step, extrapolated (the balanced
    /// and reference presets on a response boundary).
    Extrapolated(Box<Extrapolated>),
}

/// The stepper's part of a checkpoint: a fixed-step scheme's stored pair
/// and time count, or the adaptive controller's physical pair and ladder
/// position. The arrays follow the state's in the checkpoint, named and in
/// the order `Stepper::save` gives them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum StepperHeader {
    Fixed {
        t0: f64,
        n: u64,
        stats: (u64, u32, f64),
    },
    Adaptive {
        level: usize,
        accepted: u64,
        rejected: u64,
        h_min: f64,
        h_max: f64,
    },
    /// The graded event mesh: the last step's length and the counts; its
    /// per-contact state (closed, onset, relative acceleration) follows the
    /// stored pair among the arrays.
    Graded {
        prev: f64,
        counts: (u64, u64, u64, u64),
    },
    /// `adaptive` on the graded event mesh: the mesh's part as `Graded`, and the
    /// controller's position (level, accepted, rejected, halves, h_min,
    /// h_max).
    AdaptiveGraded {
        prev: f64,
        counts: (u64, u64, u64, u64),
        position: (usize, u64, u64, u64, f64, f64),
    },
    /// Runs extrapolated in step: the steps of H taken; each run's state,
    /// stored pair and clock follow among the arrays.
    Extrapolated { n: u64 },
}

/// The graded mesh's arrays: its scheme's stored pair and the per-contact
/// state.
fn graded_arrays(g: &Graded) -> Vec<(&'static str, Vec<f64>)> {
    let (q, v) = g.scheme().stored();
    let (closed, onset, arel) = g.contact_arrays();
    vec![
        ("scheme_q", q),
        ("scheme_v", v),
        ("closed", closed),
        ("onset", onset),
        ("arel", arel),
    ]
}

fn restore_graded(
    g: &mut Graded,
    arrays: &[Vec<f64>],
    prev: f64,
    counts: (u64, u64, u64, u64),
) -> Result<(), String> {
    let [q, v, closed, onset, arel] = arrays else {
        return Err("truncated data".into());
    };
    g.restore(q, v, (closed, onset, arel), prev, counts)
}

impl Stepper {
    /// The stepper the solver asks for, started from the state at t = 0.
    pub(crate) fn new(model: &Model, solver: &Solver, s: &mut State) -> Result<Stepper, RunError> {
        Ok(if solver.extrapolate {
            Stepper::Extrapolated(Box::new(Extrapolated::new(model, solver, s)?))
        } else if solver.method == Method::Adaptive && GradedAdaptive::takes(model) {
            let mut a = GradedAdaptive::new(model, solver, s)?;
            a.init(model, s);
            Stepper::AdaptiveGraded(Box::new(a))
        } else if solver.method == Method::Adaptive {
            let mut a = Adaptive::new(model, solver, s);
            a.init(model, s)?;
            Stepper::Adaptive(Box::new(a))
        } else if solver.method.is_graded() {
            let mut g = Graded::new(model, solver, s)?;
            g.init(model, s);
            Stepper::Graded(Box::new(g))
        } else {
            let mut sc = Scheme::new(model, solver, solver.method, solver.dt)?;
            sc.init(model, s);
            Stepper::Fixed(sc)
        })
    }

    /// One step (a fixed one, or the next the controller or mesh takes,
    /// ending at t_end at the latest).
    #[inline]
    pub(crate) fn step(
        &mut self,
        model: &Model,
        s: &mut State,
        t_end: f64,
    ) -> Result<(), RunError> {
        match self {
            Stepper::Fixed(sc) => sc.step(model, s),
            Stepper::Adaptive(a) => a.step(model, s, t_end),
            Stepper::AdaptiveGraded(a) => a.step(model, s, t_end),
            Stepper::Graded(g) => g.step(model, s, t_end),
            Stepper::Extrapolated(x) => x.step(model, s),
        }
    }

    /// Whether the steps vary (adaptive, graded): such runs record on the
    /// time grid of the nominal step rather than by step count.
    pub(crate) fn is_variable(&self) -> bool {
        !matches!(self, Stepper::Fixed(_) | Stepper::Extrapolated(_))
    }

    /// Whether a run that took `n` steps to `s` has ended: fixed steps
    /// after the solver's count, the others at t_end.
    #[inline]
    pub(crate) fn done(&self, solver: &Solver, n: u64, s: &State, t_end: f64) -> bool {
        match self {
            Stepper::Fixed(_) | Stepper::Extrapolated(_) => n == solver.steps,
            _ => s.t >= t_end,
        }
    }

    pub(crate) fn modal_displacement(&mut self, s: &State, q: &mut [f64]) {
        match self {
            Stepper::Fixed(sc) => sc.modal_displacement(s, q),
            Stepper::Adaptive(a) => a.modal_displacement(s, q),
            Stepper::AdaptiveGraded(a) => a.graded_mut().scheme_mut().modal_displacement(s, q),
            Stepper::Graded(g) => g.scheme_mut().modal_displacement(s, q),
            Stepper::Extrapolated(x) => x.modal_displacement(q),
        }
    }

    pub(crate) fn non_finite_mode(&self) -> Option<usize> {
        match self {
            Stepper::Fixed(sc) => sc.non_finite_mode(),
            Stepper::Adaptive(a) => a
                .modes()
                .q
                .iter()
                .zip(&a.modes().v)
                .position(|(x, y)| !(x.is_finite() && y.is_finite())),
            Stepper::Graded(g) => g.scheme().non_finite_mode(),
            Stepper::AdaptiveGraded(a) => a.graded().scheme().non_finite_mode(),
            Stepper::Extrapolated(x) => x.non_finite_mode(),
        }
    }

    /// The stepper's part of a checkpoint: its header and its named arrays.
    pub(crate) fn save(&self) -> (StepperHeader, Vec<(&'static str, Vec<f64>)>) {
        match self {
            Stepper::Fixed(sc) => {
                let (q, v) = sc.stored();
                let (t0, n) = sc.clock();
                let st = sc.stats();
                (
                    StepperHeader::Fixed {
                        t0,
                        n,
                        stats: (st.iterations, st.iterations_max, st.residual_max),
                    },
                    vec![("scheme_q", q), ("scheme_v", v)],
                )
            }
            Stepper::AdaptiveGraded(a) => {
                let g = a.graded();
                let st = g.stats;
                (
                    StepperHeader::AdaptiveGraded {
                        prev: g.prev(),
                        counts: (st.steps, st.events, st.landings, st.discarded),
                        position: a.position(),
                    },
                    graded_arrays(g),
                )
            }
            Stepper::Graded(g) => {
                let st = g.stats;
                (
                    StepperHeader::Graded {
                        prev: g.prev(),
                        counts: (st.steps, st.events, st.landings, st.discarded),
                    },
                    graded_arrays(g),
                )
            }
            Stepper::Extrapolated(x) => {
                let (n, arrays) = x.save();
                (StepperHeader::Extrapolated { n }, arrays)
            }
            Stepper::Adaptive(a) => {
                let (level, accepted, rejected, h_min, h_max) = a.position();
                (
                    StepperHeader::Adaptive {
                        level,
                        accepted,
                        rejected,
                        h_min,
                        h_max,
                    },
                    vec![
                        ("modes_q", a.modes().q.clone()),
                        ("modes_v", a.modes().v.clone()),
                    ],
                )
            }
        }
    }

    /// Continue from a saved part (`save`) into a freshly built stepper of
    /// the same scene, whose state `s` is already restored; the error says
    /// why the saved part does not fit.
    pub(crate) fn restore(
        &mut self,
        model: &Model,
        s: &State,
        header: &StepperHeader,
        arrays: &[Vec<f64>],
    ) -> Result<(), String> {
        if let (Stepper::Extrapolated(x), StepperHeader::Extrapolated { n }) = (&mut *self, header)
        {
            return x.restore(model, *n, arrays);
        }
        let (q, v) = match arrays {
            [q, v, ..] => (q, v),
            _ => return Err("truncated data".into()),
        };
        match (self, header) {
            (Stepper::Fixed(sc), StepperHeader::Fixed { t0, n, stats }) => {
                let stats = SolveStats {
                    iterations: stats.0,
                    iterations_max: stats.1,
                    residual_max: stats.2,
                };
                sc.restore(model, s, q, v, (*t0, *n), stats)
            }
            (
                Stepper::Adaptive(a),
                StepperHeader::Adaptive {
                    level,
                    accepted,
                    rejected,
                    h_min,
                    h_max,
                },
            ) => a.restore(q, v, (*level, *accepted, *rejected, *h_min, *h_max)),
            (Stepper::Graded(g), StepperHeader::Graded { prev, counts }) => {
                restore_graded(g, arrays, *prev, *counts)
            }
            (
                Stepper::AdaptiveGraded(a),
                StepperHeader::AdaptiveGraded {
                    prev,
                    counts,
                    position,
                },
            ) => {
                restore_graded(a.graded_mut(), arrays, *prev, *counts)?;
                a.restore_position(*position)
            }
            _ => Err("written by another method".into()),
        }
    }

    /// The stepper's keys of the summary, after `n` steps ending at `s`.
    pub(crate) fn report(
        &self,
        model: &Model,
        solver: &Solver,
        s: &State,
        n: u64,
        stats: &mut Map<String, Value>,
    ) {
        // the keys of either adaptive controller: (rejected, h_min, h_max, base)
        let mut adaptive = |rejected: u64, h_min: f64, h_max: f64, base: &str| {
            let tu = model.scale.time;
            stats.insert("rejected_steps".into(), json!(rejected));
            stats.insert("dt_min".into(), json!(h_min * tu));
            stats.insert("dt_max".into(), json!(h_max * tu));
            stats.insert("dt".into(), json!(s.t / n.max(1) as f64 * tu));
            stats.insert("tolerance".into(), json!(solver.tolerance));
            stats.insert("adaptive_base".into(), json!(base));
        };
        match self {
            Stepper::Adaptive(a) => adaptive(a.rejected, a.h_min, a.h_max, "splitting4"),
            Stepper::AdaptiveGraded(a) => {
                adaptive(a.rejected, a.h_min, a.h_max, "graded6");
                let st = a.graded().stats;
                stats.insert("events".into(), json!(st.events));
                stats.insert("landings".into(), json!(st.landings));
                stats.insert("discarded_steps".into(), json!(st.discarded));
            }
            Stepper::Graded(g) => {
                let st = g.stats;
                // the steps a uniform run at the nominal step would take
                let nominal = (s.t / solver.dt - 1e-9).ceil().max(1.0) as u64;
                stats.insert("events".into(), json!(st.events));
                stats.insert("landings".into(), json!(st.landings));
                stats.insert(
                    "extra_steps".into(),
                    json!(st.steps.saturating_sub(nominal)),
                );
                stats.insert("discarded_steps".into(), json!(st.discarded));
            }
            Stepper::Extrapolated(x) => {
                fixed_report(x.fine_scheme(), model, solver, 2 * n, stats);
                stats.insert("extrapolation".into(), json!("richardson"));
                stats.insert("dt_fine".into(), json!(0.5 * solver.dt * model.scale.time));
                if x.fine_scheme().kernel_info().is_some() {
                    stats.insert("kernel_seconds".into(), json!(x.kernel_seconds()));
                }
            }
            Stepper::Fixed(sc) => fixed_report(sc, model, solver, n, stats),
        }
    }
}

/// A fixed-step scheme's keys of the summary after `n` steps.
fn fixed_report(
    sc: &Scheme,
    model: &Model,
    solver: &Solver,
    n: u64,
    stats: &mut Map<String, Value>,
) {
    let st = sc.stats();
    let solves = if solver.method == Method::Iterative
        && matches!(model.boundary, BoundaryModel::Modal(_))
    {
        n as f64
    } else {
        0.0
    };
    stats.insert(
        "iterations_mean".into(),
        json!(if solves > 0.0 {
            st.iterations as f64 / solves
        } else {
            0.0
        }),
    );
    stats.insert("iterations_max".into(), json!(st.iterations_max));
    stats.insert("residual_max".into(), json!(st.residual_max));
    if let Some((err, images, seconds)) = sc.kernel_info() {
        stats.insert("kernel_error".into(), json!(err));
        stats.insert("kernel_images".into(), json!(images));
        stats.insert("kernel_seconds".into(), json!(seconds));
        warn_of_kernel(err, stats);
    }
}

/// Above this relative error estimate of its response kernel a run's
/// summary warns: the kernels of practice estimate 1e-16 to 1e-11, and an
/// estimate this large means the quadrature did not resolve the medium
/// (as a plate on a stiff foundation, w0 a^2 / sqrt(D / rho h) >> 1).
pub const KERNEL_ERROR_WARN: f64 = 1e-6;

/// A warning in the summary when the response kernel's own error estimate
/// is above `KERNEL_ERROR_WARN`: every figure of the run carries an error
/// of that order.
fn warn_of_kernel(err: f64, stats: &mut Map<String, Value>) {
    if err > KERNEL_ERROR_WARN {
        let text = format!(
            "the response kernel's own error estimate is {err:.2e} (relative): the run's figures carry an error of that order; a bounded boundary with boundary.representation = \"modes\" runs without that kernel"
        );
        if let Some(Value::Array(w)) = stats.get_mut("warnings") {
            w.push(json!(text));
        }
    }
}
