//! The algorithm, apart from the problem: which scheme advances the compiled
//! `Model`, at what step and tolerance. A scene's `[solver]` table (or its
//! accuracy preset) becomes a `Solver`; the same model may be solved by
//! several (step halving, method comparisons) without compiling again.

use crate::error::SceneError;
use crate::model::{BoundaryModel, Model};
use crate::scene::{
    Accuracy, Method, Scene, DEFAULT_ITERATION_TOLERANCE, DEFAULT_MAX_ENERGY_ERROR,
    DEFAULT_MAX_ITERATIONS,
};

#[derive(Debug, Clone, PartialEq)]
pub struct Solver {
    pub method: Method,
    /// Fixed-step methods: the step. `adaptive`: the largest step, dividing
    /// t_end.
    pub dt: f64,
    /// Fixed-step methods: steps to t_end (the run ends at steps * dt).
    pub steps: u64,
    /// Local error tolerance of `adaptive` (on the graded mesh: per fastest
    /// contact time).
    pub tolerance: f64,
    pub iteration_tolerance: f64,
    pub max_iterations: u32,
    /// Filter the contact coupling of modes with w h ~ 1 and above in the
    /// splitting schemes (see `boundary::mollifier`).
    pub mollify: bool,
    pub max_energy_error: f64,
    /// Threads inside one run (`scheme::parallel`).
    pub threads: usize,
    /// Run the scheme at dt/2, dt and 2 dt in step and extrapolate
    /// (`scheme::extrapolated`; the balanced and reference presets on a
    /// response boundary, or on modes they step with `iterative`). `steps`
    /// is then even.
    pub extrapolate: bool,
    /// Why the preset steps a modal boundary with `iterative` rather than
    /// its explicit method (`Solver::quasi_static_modes`), when it does.
    pub method_choice: Option<String>,
}

/// Steps per fastest contact of the presets when they run the iterative
/// scheme (a response boundary; modes their explicit methods cannot
/// follow, `Solver::quasi_static_modes`), chosen from the measured errors
/// of the reference scene on the response path (docs/accuracy.md, "The
/// presets"; Tc = 1.8; docs/numerics.md, "Extrapolated runs"): `fast` runs
/// the iterative scheme at Tc/60 (transmitted fraction 5e-5 off);
/// `balanced` and `reference` extrapolate it from steps of Tc/150 and
/// Tc/3600 and their halves (4e-9 and 2e-12 off; the extrapolated energy
/// balance 1.5e-7 and 5e-11). Coarser `reference` steps were off by up to
/// 5e-11 with their estimate 5-9 times too small: the event terms no
/// uniform step removes.
pub const ITERATIVE_STEPS_FAST: f64 = 60.0;
pub const ITERATIVE_STEPS_BALANCED: f64 = 150.0;
pub const ITERATIVE_STEPS_REFERENCE: f64 = 3600.0;

/// Largest share of the boundary contact's compliance (`ContactScales`)
/// that the modes a plate or string preset leaves out may hold, as their
/// static compliance (`boundary::residual_compliance`). The transmitted
/// fraction moved by 0.05 to 0.55 times that share as modes were added (an
/// SI plate, the scaled plate and string of docs/numerics.md, Accuracy
/// presets), so these are the presets' targets 1e-3, 1e-5 and 1e-6 over
/// 0.5.
pub const RESIDUAL_FAST: f64 = 2e-3;
pub const RESIDUAL_BALANCED: f64 = 2e-5;
pub const RESIDUAL_REFERENCE: f64 = 2e-6;

/// The share of the boundary contact's compliance a preset may leave out
/// (`RESIDUAL_*`).
pub fn residual_allowed(accuracy: Accuracy) -> f64 {
    match accuracy {
        Accuracy::Fast => RESIDUAL_FAST,
        Accuracy::Balanced => RESIDUAL_BALANCED,
        Accuracy::Reference => RESIDUAL_REFERENCE,
    }
}

/// Steps per fastest contact of the fixed-step accuracy presets, and the
/// refusal limit (also the largest step `adaptive` may take).
pub const STEPS_PER_CONTACT_FAST: f64 = 20.0;
pub const STEPS_PER_CONTACT_BALANCED: f64 = 200.0;
pub const STEPS_PER_CONTACT_MIN: f64 = 10.0;
/// Steps per fastest contact of `reference` when it chooses a fixed-step
/// method (on a damped modal boundary, which `adaptive` does not take):
/// `splitting` there errs 2.3e-7 in the reference scene's
/// transmitted fraction (docs/accuracy.md, section 4).
pub const STEPS_PER_CONTACT_REFERENCE_FIXED: f64 = 1000.0;
/// Local tolerance of the `reference` preset (adaptive; an error per
/// fastest contact time on the graded mesh).
pub const REFERENCE_TOLERANCE: f64 = 1e-10;
/// Local error tolerance of `adaptive` when the scene gives none.
pub const DEFAULT_TOLERANCE: f64 = 1e-8;
/// Most steps a fixed-step run may plan.
pub const MAX_STEPS: f64 = 1e11;

impl Solver {
    /// The solver a scene asks for, checked against its compiled model (the
    /// step must resolve the fastest contact).
    pub fn for_scene(scene: &Scene, model: &Model) -> Result<Solver, SceneError> {
        let sv = &scene.solver;
        // Measured on the reference scene (docs/accuracy.md, section 4):
        // fast ~7e-5, balanced ~2e-7, reference ~1e-11 relative energy
        // error (adaptive on the graded mesh; ~4e-9 before it).
        let quasi_static = Solver::quasi_static_modes(scene, model);
        let method = if quasi_static.is_some() {
            Method::Iterative
        } else {
            scene.method()
        };
        let (per_contact, preset_tol) = match sv.accuracy() {
            Accuracy::Fast => (STEPS_PER_CONTACT_FAST, DEFAULT_TOLERANCE),
            Accuracy::Balanced => (STEPS_PER_CONTACT_BALANCED, DEFAULT_TOLERANCE),
            // a fixed step where the preset's adaptive method does not run
            Accuracy::Reference if sv.method.is_none() && method != Method::Adaptive => {
                (STEPS_PER_CONTACT_REFERENCE_FIXED, REFERENCE_TOLERANCE)
            }
            Accuracy::Reference => (STEPS_PER_CONTACT_MIN, REFERENCE_TOLERANCE),
        };
        // a response boundary (or modes run as one) left to its preset:
        // the preset's step (or the scene's, when it names the preset too),
        // extrapolated above `fast`
        let chosen = (scene.is_response() || quasi_static.is_some())
            && sv.method.is_none()
            && (sv.dt.is_none() || sv.accuracy.is_some());
        let extrapolate = chosen && sv.accuracy() != Accuracy::Fast;
        let per_contact = if chosen {
            match sv.accuracy() {
                Accuracy::Fast => ITERATIVE_STEPS_FAST,
                Accuracy::Balanced => ITERATIVE_STEPS_BALANCED,
                Accuracy::Reference => ITERATIVE_STEPS_REFERENCE,
            }
        } else {
            per_contact
        };
        let tu = model.scale.time;
        let t_contact = model.contact_time;
        let largest_safe = t_contact / STEPS_PER_CONTACT_MIN;
        let t_end = model.t_end;
        let dt = match sv.dt {
            // adaptive: dt is the largest step it may take; it adapts below it
            Some(dt) if method == Method::Adaptive => (dt / tu).min(largest_safe),
            None if method == Method::Adaptive => largest_safe,
            Some(dt) => {
                let dt = dt / tu;
                if dt > largest_safe * (1.0 + 1e-12) {
                    let safe = floor_significant(largest_safe * tu, 4);
                    return Err(SceneError::new(
                        "solver.dt",
                        format!(
                            "= {}: cannot resolve the fastest contact (estimated duration {:.4e}); the largest safe step is {:e}",
                            sv.dt.unwrap(),
                            t_contact * tu,
                            safe
                        ),
                    )
                    .with_allowed(format!("(0, {safe:e}]")));
                }
                dt
            }
            None => t_contact / per_contact,
        };
        let mut steps_f = (t_end / dt - 1e-9).ceil().max(1.0);
        if extrapolate {
            // the 2 dt run of the estimate lands on t_end too
            steps_f += steps_f % 2.0;
        }
        if steps_f.is_nan() || steps_f > MAX_STEPS {
            let key = if sv.dt.is_some() {
                "solver.dt"
            } else {
                "t_end"
            };
            return Err(SceneError::new(
                key,
                format!("t_end / dt = {steps_f:.3e} steps: at most {MAX_STEPS:e}; use a larger step or a shorter run"),
            ));
        }
        let dt = match method {
            // the largest step divides t_end, so the ladder lands on it exactly
            Method::Adaptive => t_end / steps_f,
            // a preset's step is a bound, not a value the user chose: shorten
            // it so the run ends exactly at t_end
            _ if sv.dt.is_none() => t_end / steps_f,
            _ => dt,
        };
        Ok(Solver {
            method,
            dt,
            steps: steps_f as u64,
            tolerance: sv.tolerance.unwrap_or(if sv.method.is_none() {
                preset_tol
            } else {
                DEFAULT_TOLERANCE
            }),
            iteration_tolerance: sv
                .iteration_tolerance
                .unwrap_or(DEFAULT_ITERATION_TOLERANCE),
            max_iterations: sv
                .max_iterations
                .map_or(DEFAULT_MAX_ITERATIONS, |m| m as u32),
            mollify: sv.mollify.unwrap_or(true)
                && matches!(
                    method,
                    Method::Splitting | Method::Splitting4 | Method::Graded4 | Method::Graded6
                ),
            max_energy_error: sv.max_energy_error.unwrap_or(DEFAULT_MAX_ENERGY_ERROR),
            threads: sv.threads.map_or_else(
                || std::thread::available_parallelism().map_or(1, |n| n.get()),
                |t| t as usize,
            ),
            extrapolate,
            method_choice: quasi_static,
        })
    }

    /// Why a modal boundary left to its preset runs `iterative`, if it
    /// does: the modes the preset's explicit method cannot follow at its
    /// step (w h >~ 2, which the splitting schemes' mollifier takes out of
    /// the contact; `adaptive` would shrink its step to follow them, so for
    /// `reference` at the rate of its fixed step, Tc/1000) hold more of
    /// the contact's compliance than the preset's mode rule leaves out of
    /// the boundary (`residual_allowed`). Their loss is an error of
    /// first order in the step (a plate's modes above w hold
    /// 2 / (pi w Z) of it): an SI plate at the `balanced` step came out
    /// 3.5e-4 off. `iterative` advances each mode exactly under a force
    /// held linear over the step, so a mode far faster than the step
    /// follows it quasi-statically with its whole compliance. A method, a
    /// tolerance or `mollify` given keeps the preset's method.
    fn quasi_static_modes(scene: &Scene, model: &Model) -> Option<String> {
        let sv = &scene.solver;
        let BoundaryModel::Modal(set) = &model.boundary else {
            return None;
        };
        if sv.method.is_some() || sv.mollify.is_some() || sv.tolerance.is_some() {
            return None;
        }
        let accuracy = sv.accuracy();
        let per_contact = match accuracy {
            Accuracy::Fast => STEPS_PER_CONTACT_FAST,
            Accuracy::Balanced => STEPS_PER_CONTACT_BALANCED,
            Accuracy::Reference => STEPS_PER_CONTACT_REFERENCE_FIXED,
        };
        let h = match sv.dt {
            Some(dt) if accuracy != Accuracy::Reference => dt / model.scale.time,
            _ => model.contact_time / per_contact,
        };
        let share = crate::boundary::mollifier::lost_compliance(set, h) / model.contact_compliance;
        let allowed = residual_allowed(accuracy);
        (share > allowed).then(|| {
            format!(
                "iterative: the modes {} cannot follow at a step of {} hold {share:.1e} of the boundary contact's compliance (the {} preset leaves out at most {allowed:e}); iterative keeps their quasi-static response at any step",
                scene.method().name(),
                crate::units::shown(h, model.scale.time, "s", model.units),
                accuracy.name(),
            )
        })
    }

    /// Where the run ends: steps * dt for fixed steps (>= t_end), t_end for
    /// adaptive and the graded methods (whose steps vary).
    pub fn t_end(&self, model: &Model) -> f64 {
        if self.method == Method::Adaptive || self.method.is_graded() {
            model.t_end
        } else {
            self.steps as f64 * self.dt
        }
    }

    /// (step, steps) of every run the solver makes: one, or for an
    /// extrapolated run the fine, the run's own and the coarsest.
    pub fn runs(&self) -> Vec<(f64, u64)> {
        if self.extrapolate {
            vec![
                (0.5 * self.dt, 2 * self.steps),
                (self.dt, self.steps),
                (2.0 * self.dt, self.steps / 2),
            ]
        } else {
            vec![(self.dt, self.steps)]
        }
    }

    /// The same solver at half the step (accuracy checks).
    pub fn halved(&self) -> Solver {
        Solver {
            dt: 0.5 * self.dt,
            steps: 2 * self.steps,
            ..self.clone()
        }
    }
}

/// x rounded down to `digits` significant digits, so that a printed bound
/// can be pasted back and is accepted.
fn floor_significant(x: f64, digits: i32) -> f64 {
    if !(x.is_finite() && x != 0.0) {
        return x;
    }
    let e = (x.abs().log10().floor() as i32).saturating_sub(digits - 1);
    let p = 10f64.powi(e);
    let y = (x / p).floor() * p;
    // near the ends of the doubles p or x / p leaves the range: x as it is
    if y.is_finite() && y != 0.0 {
        y
    } else {
        x
    }
}
