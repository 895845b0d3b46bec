//! The resource plan of a run, estimated before anything large is allocated:
//! the modal coefficients of the scheme, the field evaluator and the tables
//! held in memory. A plan above `output.max_memory` is refused with the key
//! to change, so that no scene can reach an allocation failure (an abort
//! that would take a Python interpreter, or a whole sweep, with it).

use crate::error::{RunError, SceneError};
use crate::model::{BoundaryModel, Model};
use crate::scene::{Method, Scene};
use crate::solver::Solver;

const F64: f64 = 8.0;

/// Bytes of the boundary's compiled modes and of the scheme's per-mode
/// coefficients (blocks of every stage, participations, the modal pair),
/// or of a response boundary's kernel and history.
pub fn modes_bytes(model: &Model, solver: &Solver) -> f64 {
    if let BoundaryModel::Response(_) = &model.boundary {
        // no modes: the kernel's coefficients and the history convolution's
        // transformed blocks, one more coefficient than steps
        let nc = model.chains.len();
        return solver
            .runs()
            .iter()
            .map(|&(_, steps)| {
                let n = steps as usize + 1;
                crate::response::kernel::kernel_bytes(nc, n) as f64
                    + crate::response::convolution::History::bytes(3 * nc, nc, n) as f64
            })
            .sum();
    }
    let BoundaryModel::Modal(set) = &model.boundary else {
        return 0.0;
    };
    let n = set.len() as f64;
    let nc = model.chains.len() as f64;
    // the set: omega, mass, index, phi per chain
    let set_bytes = n * (3.0 + nc) * F64;
    // the energy-normalised pair (`scheme::iterative`, `scheme::splitting`):
    // its two scale factors a mode besides the coefficients
    let several = if nc > 1.0 { nc } else { 0.0 };
    let per_mode = match solver.method {
        // 8 coefficients a mode, one more per chain with several chains, the
        // correction pair, the participations and the scales
        Method::Iterative => (8.0 + several + 2.0 + nc + 2.0 + 2.0) * F64,
        // 4 coefficients a mode and stage
        Method::Splitting => (4.0 + nc + 6.0) * F64,
        Method::Splitting4 => (3.0 * 4.0 + nc + 6.0) * F64,
        // a few ladder levels of splitting4 are live in a run, each with its
        // own modal pair, plus the physical snapshots the controller keeps
        Method::Adaptive => 8.0 * (3.0 * 7.0 + nc + 4.0) * F64 + 6.0 * F64,
        // one set of stage coefficients (rebuilt for each step length) and
        // the pair saved at the start of a trial step
        Method::Graded4 => (5.0 * 4.0 + nc + 8.0) * F64,
        Method::Graded6 => (7.0 * 4.0 + nc + 8.0) * F64,
    };
    // an extrapolated run keeps a scheme for each of its runs
    set_bytes + n * per_mode * solver.runs().len() as f64
}

/// Bytes of the per-granule working set: the model's arrays, the state, the
/// scheme's and controller's copies of it. Measured, as peak RSS over
/// granules of a 10^7-granule chain on a wall with no tables (`cargo build
/// --release --example` of a run, under `/usr/bin/time -f %M`): 157 B a
/// granule for the fixed steps, 258 for graded6, 321 for adaptive; these
/// counts of f64 round them up.
pub fn granules_bytes(model: &Model, solver: &Solver) -> f64 {
    let per = match solver.method {
        Method::Iterative | Method::Splitting | Method::Splitting4 => 21.0,
        Method::Graded4 | Method::Graded6 => 34.0,
        Method::Adaptive => 42.0,
    };
    per * F64 * model.granules() as f64
}

/// The part of a plan that does not depend on what is recorded: modes (or
/// kernel and history), the field evaluator and the granules' working set.
pub fn fixed_bytes(model: &Model, solver: &Solver) -> f64 {
    modes_bytes(model, solver) + field_eval_bytes(model) + granules_bytes(model, solver)
}

/// The steps a run will take, as far as they can be told before it: the
/// fixed steps exactly; `adaptive`, which couples every kept mode to the
/// contacts unfiltered, resolves the fastest one - about t_end w_max / 2
/// steps when that is more than its largest step gives (a 6 x 6 plate of
/// density 1e-12, kept w_max = 1.2e6, took 7.7e6 accepted steps over t_end
/// = 10, the estimate 6.2e6). The graded methods' extra mesh steps near
/// events are not counted (graded6 at dt 0.01: 1386 steps for 1000 nominal
/// on that plate, 40 for 30 on a 10^7-granule wall chain at dt 0.1).
pub fn steps_estimate(model: &Model, solver: &Solver) -> f64 {
    let steps = solver.steps as f64;
    if solver.method != Method::Adaptive {
        return steps;
    }
    let set = match &model.boundary {
        BoundaryModel::Modal(set) => Some(set),
        BoundaryModel::Response(b) => b.modes.as_ref(),
        _ => None,
    };
    let w_max = set.map_or(0.0, |s| s.omega.iter().cloned().fold(0.0, f64::max));
    // its explicit damping kicks resolve the fastest damped contact's
    // relaxation time mu / (1.5 alpha k d^(1/2)) at its peak overlap (a
    // Hunt-Crossley alpha of 4e11 took minutes over 56 nominal steps)
    let tau = damping_time(model);
    steps
        .max((model.t_end * w_max / 2.0).ceil())
        .max((model.t_end / tau).ceil())
}

/// The shortest relaxation time of a damped contact (infinite without
/// damping), at twice the largest impact speed as `Model::contact_time`.
fn damping_time(model: &Model) -> f64 {
    let Some(alpha) = &model.damping else {
        return f64::INFINITY;
    };
    let v = 2.0 * model.chains.iter().map(|c| c.velocity).fold(0.0, f64::max);
    let mut tau = f64::INFINITY;
    for ch in &model.chains {
        for g in ch.range() {
            let (a, k) = (alpha.get(g).copied().unwrap_or(0.0), model.k[g]);
            if !(a > 0.0 && k > 0.0) {
                continue;
            }
            let mu = if g < ch.last() {
                let (m1, m2) = (model.mass[g], model.mass[g + 1]);
                m1 * m2 / (m1 + m2)
            } else {
                model.mass[g]
            };
            let d = crate::contact::peak_overlap(mu, v.max(1e-300), k);
            tau = tau.min(mu / (1.5 * a * k * d.sqrt()));
        }
    }
    tau
}

/// Work of a run in units of one pass over its degrees of freedom: the
/// estimated steps, times the passes a step takes (composition stages;
/// `adaptive`: three steps of its base, for the step doubling), times the
/// modes and granules (and one). The fuzz run's "long" class is above 2e7.
pub fn work_estimate(model: &Model, solver: &Solver) -> f64 {
    let passes = match solver.method {
        Method::Iterative | Method::Splitting => 1.0,
        Method::Splitting4 => 3.0,
        Method::Graded4 => 5.0,
        Method::Graded6 => 9.0,
        Method::Adaptive if model.damping.is_none() && model.drives.is_none() => 27.0,
        Method::Adaptive => 9.0,
    };
    // an extrapolated run steps at H/2, H and 2H: 3.5 times the steps of H
    let runs = if solver.extrapolate { 3.5 } else { 1.0 };
    runs * steps_estimate(model, solver) * passes * (model.modes() + model.granules() + 1) as f64
}

/// Bytes of the field evaluator (two sine tables, the mode grid and the
/// result) - independent of the number of snapshots.
pub fn field_eval_bytes(model: &Model) -> f64 {
    let (Some((grid, _)), Some(set)) = (&model.output.field, model.boundary.field_modes()) else {
        return 0.0;
    };
    // a response run's field modes keep a complex sum each
    let sums = match model.boundary {
        BoundaryModel::Response(_) => 2.0 * F64 * set.len() as f64,
        _ => 0.0,
    };
    let mx = set.max_index[0].max(1) as f64;
    let my = if grid.len() == 2 {
        set.max_index[1].max(1) as f64
    } else {
        1.0
    };
    let gx = grid[0] as f64;
    let gy = grid.get(1).map_or(1.0, |&g| g as f64);
    (gx * mx + my * gy + mx * my + gx * my + gx * gy) * F64 + sums
}

/// Rows kept per table over the whole run, and bytes per row.
pub fn table_rows(model: &Model, solver: &Solver) -> Vec<(&'static str, f64, f64)> {
    let o = &model.output;
    let nc = model.chains.len() as f64;
    // adaptive and graded runs keep their rows on the time grid of the
    // nominal step (`solve::advance`), so these are theirs too
    let records = crate::record::records_of(solver.steps, o.every) as f64;
    let mut out = Vec::new();
    if o.energy {
        let cols = 6.0 + if nc > 1.0 { 3.0 * nc } else { 0.0 };
        out.push(("energy", records, cols * F64));
    }
    if o.interface {
        out.push(("interface", records * nc, 8.5 * F64));
    }
    if o.granules {
        out.push(("granules", records * model.granules() as f64, 5.0 * F64));
    }
    if let Some((grid, every)) = &o.field {
        let snaps = crate::record::records_of(solver.steps, *every) as f64;
        let pts: f64 = grid.iter().map(|&g| g as f64).product();
        out.push(("field", snaps * pts, 4.0 * F64));
    }
    out
}

pub fn tables_bytes(model: &Model, solver: &Solver) -> f64 {
    table_rows(model, solver)
        .iter()
        .map(|(_, rows, b)| rows * b)
        .sum()
}

/// Plans below this are not probed.
const PROBE_BYTES: f64 = 16.0 * 1024.0 * 1024.0;

/// Whether the machine can give the run its plan, asked before anything
/// large is allocated: one fallible reservation of the plan's bytes (whose
/// per-granule counts are rounded up from measured peaks), released at once. Reserving
/// address space touches no page, so this costs nothing where it succeeds;
/// where it fails (an address-space limit, a machine smaller than
/// `output.max_memory`) the run stops cleanly instead of aborting in the
/// middle of building its state. A streamed run plans for the chunks it
/// holds (two), not for its whole tables.
pub fn probe(model: &Model, solver: &Solver, chunk: Option<usize>) -> Result<(), RunError> {
    let tables = match chunk {
        None => tables_bytes(model, solver),
        // what the recorder reserves for a chunk (whole records: a field
        // snapshot, a row of every granule), one filling and one handed on
        Some(rows) => table_rows(model, solver)
            .iter()
            .map(|&(name, total, row)| {
                let per = crate::record::per_record(model, name);
                let records = (total / per as f64).round() as u64;
                2.0 * crate::record::capacity(records, per, Some(rows)) as f64 * row
            })
            .sum(),
    };
    // less the model's own per-granule arrays (mass, 1/mass, k, gap), which
    // the plan counts and which exist already
    let bytes = fixed_bytes(model, solver) + tables - 4.0 * F64 * model.granules() as f64;
    if bytes.is_nan() || bytes >= isize::MAX as f64 {
        return Err(RunError::Memory {
            what: "the run's plan".into(),
            bytes,
        });
    }
    // a plan this small is not worth the map and unmap of a trial block
    // (a few us, a tenth of a sweep point's work around its steps)
    if bytes < PROBE_BYTES {
        return Ok(());
    }
    let mut v: Vec<u8> = Vec::new();
    v.try_reserve_exact(bytes as usize)
        .map_err(|_| RunError::Memory {
            what: "the run's plan (modes, granules and tables)".into(),
            bytes,
        })?;
    Ok(())
}

fn gb(x: f64) -> String {
    format!("{:.3} GB", x / 1e9)
}

/// Refuse a plan whose fixed part (modes, field evaluator) exceeds the limit.
pub fn check(scene: &Scene, model: &Model, solver: &Solver) -> Result<(), SceneError> {
    let limit = model.output.max_memory;
    if let BoundaryModel::Response(b) = &model.boundary {
        if b.modes.is_none() {
            // the finest run's kernel is the longest and finest
            let (dt, steps) = solver.runs()[0];
            crate::response::kernel::validate(&b.medium, &b.geometry, dt, steps as usize + 1)
                .map_err(|e| {
                    SceneError::new(
                        "boundary.kernel",
                        format!(
                            "the exact kernel cannot be built: {}",
                            e.render(&model.scale, model.units == crate::scene::Units::Si)
                        ),
                    )
                })?;
        }
    }
    let modes = modes_bytes(model, solver);
    let field = field_eval_bytes(model);
    let granules = granules_bytes(model, solver);
    if modes + field + granules > limit {
        // the part that dominates names the key to change
        let response = matches!(model.boundary, BoundaryModel::Response(_));
        if granules > modes.max(field) {
            let longest = (0..model.chains.len())
                .max_by_key(|&c| model.chains[c].len)
                .unwrap_or(0);
            let key = format!("chains.{longest}.granules");
            return Err(SceneError::new(
                key,
                format!(
                    "the run would need {} for its {} granules (and {} for the rest), above output.max_memory = {}: use fewer granules or raise output.max_memory",
                    gb(granules),
                    model.granules(),
                    gb(modes + field),
                    gb(limit)
                ),
            )
            .with_allowed(format!("a plan of at most {}", gb(limit))));
        }
        let key = if field > modes {
            "output.field_grid"
        } else if response {
            "t_end"
        } else if scene
            .boundary
            .flexible()
            .is_some_and(|f| f.omega_max.is_some())
        {
            "boundary.omega_max"
        } else {
            "boundary.modes"
        };
        let (what, remedy) = if response {
            (
                "its response kernel and history",
                "shorten the run or raise solver.dt",
            )
        } else {
            ("its modes", "use fewer modes")
        };
        return Err(SceneError::new(
            key,
            format!(
                "the run would need {} for {what} and {} for the field evaluator, above output.max_memory = {}: {remedy} or a coarser field grid, or raise output.max_memory",
                gb(modes),
                gb(field),
                gb(limit)
            ),
        )
        .with_allowed(format!("a plan of at most {}", gb(limit))));
    }
    Ok(())
}

/// Refuse an in-memory run whose tables would exceed the limit (a streamed
/// run holds only one chunk of each table and is not limited by this).
pub fn check_in_memory(model: &Model, solver: &Solver) -> Result<(), SceneError> {
    let limit = model.output.max_memory;
    let fixed = fixed_bytes(model, solver);
    let tables = tables_bytes(model, solver);
    if fixed + tables > limit {
        let (name, _, _) = table_rows(model, solver)
            .into_iter()
            .max_by(|a, b| (a.1 * a.2).total_cmp(&(b.1 * b.2)))
            .unwrap_or(("energy", 0.0, 0.0));
        let key = match name {
            "field" => "output.field_every",
            "granules" => "output.granules",
            _ => "output.every",
        };
        return Err(SceneError::new(
            key,
            format!(
                "the tables of this run would take {} in memory (largest: {name}), above output.max_memory = {}: record less often, turn tables off, write the run to a folder (granrs run --out streams its tables), or raise output.max_memory",
                gb(tables),
                gb(limit)
            ),
        )
        .with_allowed(format!("tables of at most {}", gb(limit - fixed))));
    }
    Ok(())
}
