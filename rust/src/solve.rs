//! The run: compile-time work done, this advances a `State` step by step,
//! watches energy and finiteness, records the tables and sums up. A run
//! either keeps its tables in memory or streams them to its observer in
//! chunks (bounded memory however long the run), and may hand the observer
//! checkpoints from which `resume` continues it.

use std::time::Instant;

use serde_json::{json, Map, Value};

use crate::checkpoint::{Bookkeeping, Checkpoint};
use crate::error::RunError;
use crate::model::{BoundaryModel, Model};
use crate::record::{Recorder, Table};
use crate::scheme::extrapolated::ESTIMATE_ORDER;
use crate::solver::Solver;
use crate::state::State;
use crate::stepper::Stepper;

/// Told how far the run is now and then; returning false stops it
/// (Ctrl-C). Called every few hundred steps, so it must be cheap. A
/// streaming observer also receives the rows as they are recorded, and
/// checkpoints.
pub trait Observer {
    fn tick(&mut self, t: f64, t_end: f64) -> bool;
    /// Rows per table after which the recorded rows are handed to `rows`
    /// (None: the tables stay in memory and come back in the `Output`).
    fn stream_rows(&self) -> Option<usize> {
        None
    }
    /// A chunk of recorded rows, in scene units; false stops the run.
    fn rows(&mut self, _tables: Vec<Table>) -> bool {
        true
    }
    /// Steps between checkpoints (None: no checkpoints).
    fn checkpoint_every(&self) -> Option<u64> {
        None
    }
    /// A checkpoint, taken right after every row before it was handed to
    /// `rows`; false stops the run.
    fn checkpoint(&mut self, _cp: &Checkpoint) -> bool {
        true
    }
}

pub struct Silent;

impl Observer for Silent {
    fn tick(&mut self, _t: f64, _t_end: f64) -> bool {
        true
    }
}

/// What a run produced: the tables the scene asked for (empty when they
/// were streamed) and the summary.
#[derive(Debug, Clone)]
pub struct Output {
    pub tables: Vec<Table>,
    pub stats: Map<String, Value>,
}

impl Output {
    pub fn table(&self, name: &str) -> Option<&Table> {
        self.tables.iter().find(|t| t.name == name)
    }
    pub fn stat(&self, name: &str) -> f64 {
        self.stats
            .get(name)
            .and_then(Value::as_f64)
            .unwrap_or(f64::NAN)
    }
}

const TICK_EVERY: u64 = 256;

fn non_finite(model: &Model, s: &State, stepper: &Stepper) -> String {
    for (c, ch) in model.chains.iter().enumerate() {
        for (i, g) in ch.range().enumerate() {
            for (name, x) in [("u", s.u[g]), ("v", s.v[g]), ("force", s.f[g])] {
                if !x.is_finite() {
                    return format!("{name} of chain {c}, granule {i}");
                }
            }
        }
    }
    if let Some(k) = stepper.non_finite_mode() {
        return format!("mode {k} of the boundary");
    }
    "boundary energy".to_string()
}

/// Run a compiled scene from t = 0.
pub fn run(
    model: &Model,
    solver: &Solver,
    observer: &mut dyn Observer,
) -> Result<Output, RunError> {
    crate::plan::probe(model, solver, observer.stream_rows())?;
    let mut s = State::new(model);
    let mut stepper = Stepper::new(model, solver, &mut s)?;
    let e0 = s.total_energy();
    let power = (0..model.chains.len())
        .map(|c| s.boundary_force(model, c) * s.wdot_c[c])
        .collect();
    let book = Bookkeeping {
        steps: 0,
        e0,
        eb0: s.e_boundary,
        dev_max: 0.0,
        work: 0.0,
        power,
        wall_seconds: 0.0,
        p_balance: balance_powers(model, &s),
        w0: s.w_c.clone(),
        p_boundary: s.p_diss_boundary,
    };
    let mut rec = Recorder::new(model, solver, observer.stream_rows(), &book.w0)?;
    rec.record(model, &s);
    if rec.wants_field() {
        rec.record_field(model, &s, |q| stepper.modal_displacement(&s, q));
    }
    advance(model, solver, s, stepper, book, rec, observer)
}

/// Continue a run from a checkpoint; the rows recorded up to it are the
/// caller's (a resumed streamed run hands on only the rows after it).
pub fn resume(
    model: &Model,
    solver: &Solver,
    cp: &Checkpoint,
    observer: &mut dyn Observer,
) -> Result<Output, RunError> {
    crate::plan::probe(model, solver, observer.stream_rows())?;
    let mut s = State::new(model);
    let mut stepper = Stepper::new(model, solver, &mut s)?;
    cp.restore(model, solver, &mut s, &mut stepper)?;
    let mut rec = Recorder::new(model, solver, observer.stream_rows(), &cp.book.w0)?;
    rec.resume_counts(&cp.rows);
    advance(model, solver, s, stepper, cp.book.clone(), rec, observer)
}

/// Whether the run keeps an energy balance beyond conservation (drives or
/// damping): total + dissipated = E0 + work.
fn has_balance(model: &Model) -> bool {
    model.drives.is_some() || model.dissipates()
}

/// Drive power on the chains' first granules (all of it, and of the
/// time-dependent part alone) and the dissipated power, at the state's time.
fn balance_powers(model: &Model, s: &State) -> [f64; 3] {
    let (mut p, mut p_dyn) = (0.0, 0.0);
    if let Some(drives) = &model.drives {
        for (c, d) in model.chains.iter().zip(drives) {
            let v = s.v[c.offset];
            let fd = d.dynamic(s.t);
            p += (d.f0 + fd) * v;
            p_dyn += fd * v;
        }
    }
    [p, p_dyn, s.p_diss]
}

/// Chains', interfaces' and boundary's energies above the static state
/// (of a precompressed scene; without one they are the energies, as every
/// static term is 0 and the boundary starts at rest). The conserved energy
/// is then H = E - sum_c F0_c u_0c (the static force as a potential), and
/// H - H(t = 0) = E_in. Its linear part is shared out along the load path
/// (each contact takes -F0 times its overlap's change, the boundary -F0
/// times its deflection's),
/// so that every part is its own energy's excess over the static one minus
/// the static force's work through it: zero at rest, and of second order
/// in the departure from equilibrium (the static force's work on the
/// boundary is not transmitted energy).
fn dynamic_partition(model: &Model, s: &State, book: &Bookkeeping) -> Partition {
    let nc = model.chains.len();
    let mut p = Partition {
        chains: Vec::with_capacity(nc),
        interfaces: Vec::with_capacity(nc),
        boundary: s.e_boundary - book.eb0,
    };
    for (c, ch) in model.chains.iter().enumerate() {
        let f0 = model.drives.as_ref().map_or(0.0, |d| d[c].f0);
        let w0 = book.w0.get(c).copied().unwrap_or(0.0);
        // at t = 0 every granule of the chain stands at w0
        let (du_first, du_last) = (s.u[ch.offset] - w0, s.u[ch.last()] - w0);
        let dw = s.w_c[c] - w0;
        let inner: f64 = (ch.offset..ch.last())
            .map(|i| crate::precompression::static_energy(f0, model.k[i]))
            .sum();
        let last = crate::precompression::static_energy(f0, model.k[ch.last()]);
        p.chains
            .push(s.kinetic[c] + s.potential[c] - inner - f0 * (du_first - du_last));
        p.interfaces
            .push(s.interface[c] - last - f0 * (du_last - dw));
        p.boundary -= f0 * dw;
    }
    p
}

/// The energies above the static state, per chain and of the boundary
/// (`dynamic_partition`).
struct Partition {
    chains: Vec<f64>,
    interfaces: Vec<f64>,
    boundary: f64,
}

/// |E + D - W - E0|: the departure from the energy balance.
#[inline]
fn balance_deviation(s: &State, e: f64, e0: f64, balance: bool) -> f64 {
    if balance {
        (e + s.dissipated - s.work - e0).abs()
    } else {
        (e - e0).abs()
    }
}

#[allow(clippy::too_many_arguments)]
fn advance(
    model: &Model,
    solver: &Solver,
    mut s: State,
    mut stepper: Stepper,
    mut book: Bookkeeping,
    mut rec: Recorder,
    observer: &mut dyn Observer,
) -> Result<Output, RunError> {
    let clock = Instant::now();
    let wall0 = book.wall_seconds;
    let e_in = model.e_in();
    let every = model.output.every;
    let field_every = model.output.field.as_ref().map(|f| f.1);
    let checkpoint_every = observer.checkpoint_every();
    let t_end = solver.t_end(model);
    let mut n = book.steps;
    let balance = has_balance(model);
    // a drive's work is known only as the run goes: its bound is on the
    // estimate of `e_in_estimate`
    let e_in = if balance { model.e_in_estimate() } else { e_in };
    let within = solver.max_energy_error * e_in * (1.0 - 1e-12);
    // Whether a step that ended at t (from t_prev, the n-th) is kept by a
    // table of every k-th step: fixed steps count steps; variable ones
    // (adaptive, graded) keep the first step past each multiple of k
    // nominal steps - a grid in time, so their rows are the plan's (the
    // uniform run's) whatever steps they take, and evenly spaced
    let variable = stepper.is_variable();
    let grid = solver.dt;
    let due = |n: u64, t_prev: f64, t: f64, k: u64| {
        if variable {
            let span = k as f64 * grid;
            (t / span).floor() > (t_prev / span).floor()
        } else {
            n.is_multiple_of(k)
        }
    };
    let mut last = stepper.done(solver, n, &s, t_end);
    while !last {
        let t_prev = s.t;
        stepper.step(model, &mut s, t_end)?;
        n += 1;
        let h = s.t - t_prev;
        last = stepper.done(solver, n, &s, t_end);
        let e = s.total_energy();
        if !e.is_finite() {
            return Err(RunError::NonFinite {
                t: s.t,
                what: non_finite(model, &s, &stepper),
            });
        }
        // The largest |E - E0| is kept and divided by e_in once, at the end
        // (the same number as the largest quotient: the division is
        // monotone). A deviation up to `within` is inside the bound for
        // certain, so the per-step check needs no division, whose latency
        // at the end of the step's dependency chain was ~10% of a step of a
        // short chain.
        if balance {
            // trapezoid sums: second order, like the schemes with a drive
            // or damping (docs/model.md, Energy balance)
            let p = balance_powers(model, &s);
            s.work += 0.5 * h * (book.p_balance[0] + p[0]);
            s.work_dynamic += 0.5 * h * (book.p_balance[1] + p[1]);
            s.dissipated += 0.5 * h * (book.p_balance[2] + p[2]);
            s.dissipated_boundary += 0.5 * h * (book.p_boundary + s.p_diss_boundary);
            book.p_balance = p;
            book.p_boundary = s.p_diss_boundary;
        }
        let dev = balance_deviation(&s, e, book.e0, balance);
        book.dev_max = book.dev_max.max(dev);
        if dev > within && dev / e_in > solver.max_energy_error {
            return Err(RunError::EnergyBound {
                t: s.t,
                error: dev / e_in,
                bound: solver.max_energy_error,
            });
        }
        for (c, p) in book.power.iter_mut().enumerate() {
            let pn = s.boundary_force(model, c) * s.wdot_c[c];
            book.work += 0.5 * h * (*p + pn);
            *p = pn;
        }
        let mut recorded = false;
        if due(n, t_prev, s.t, every) || last {
            rec.record(model, &s);
            recorded = true;
        }
        if let Some(fe) = field_every {
            if due(n, t_prev, s.t, fe) || last {
                rec.record_field(model, &s, |q| stepper.modal_displacement(&s, q));
                recorded = true;
            }
        }
        // a chunk can only fill on a step that recorded
        if recorded && rec.chunk_full() && !observer.rows(rec.take_chunk()?) {
            return Err(RunError::Interrupted { t: s.t });
        }
        if let Some(ce) = checkpoint_every {
            if n.is_multiple_of(ce) && !last {
                if rec.is_streaming() && !observer.rows(rec.take_chunk()?) {
                    return Err(RunError::Interrupted { t: s.t });
                }
                book.steps = n;
                book.wall_seconds = wall0 + clock.elapsed().as_secs_f64();
                let cp = Checkpoint::take(model, solver, &s, &stepper, &book, rec.counts());
                if !observer.checkpoint(&cp) {
                    return Err(RunError::Interrupted { t: s.t });
                }
            }
        }
        if n.is_multiple_of(TICK_EVERY) && !observer.tick(s.t, t_end) {
            return Err(RunError::Interrupted { t: s.t });
        }
    }
    if rec.is_streaming() && !observer.rows(rec.take_chunk()?) {
        return Err(RunError::Interrupted { t: s.t });
    }
    observer.tick(t_end, t_end);
    book.steps = n;
    let wall = wall0 + clock.elapsed().as_secs_f64();
    let coarser = match &stepper {
        Stepper::Extrapolated(x) => Some(x.coarser()),
        _ => None,
    };
    let mut stats = summarize(model, solver, &s, coarser.as_ref(), &book, wall);
    stepper.report(model, solver, &s, n, &mut stats);
    Ok(Output {
        tables: rec.finish(),
        stats,
    })
}

/// The run's summary; `coarser`, for an extrapolated run, is the same
/// extrapolation one level coarser (from H and 2H): it differs from the
/// run's by (2^p - 1) times the run's error for an error ~ h^p
/// (`scheme::extrapolated::ESTIMATE_ORDER`), which gives each fraction's
/// estimate.
fn summarize(
    model: &Model,
    solver: &Solver,
    s: &State,
    coarser: Option<&State>,
    book: &Bookkeeping,
    wall: f64,
) -> Map<String, Value> {
    let (e_in, e0, eb0, work, steps) = (model.e_in(), book.e0, book.eb0, book.work, book.steps);
    let balance = has_balance(model);
    // E_in: the kinetic energy given at t = 0 plus the work of the
    // time-dependent drive (a precompression's static force is apart)
    let e_in = if balance { e_in + s.work_dynamic } else { e_in };
    // a scene only precompressed: errors relative to its static energy
    let e_norm = if e_in > 0.0 || !balance {
        e_in
    } else {
        model.e_static
    };
    let err_max = book.dev_max / e_norm;
    let u = &model.scale;
    let eu = u.energy();
    let chains_end: Vec<f64> = (0..model.chains.len())
        .map(|c| s.kinetic[c] + s.potential[c])
        .collect();
    let e_chains: f64 = chains_end.iter().sum();
    let e_iface: f64 = s.interface.iter().sum();
    // the fractions: of the energies above the static state (without a
    // precompression, the energies themselves: every static term is 0)
    let part = dynamic_partition(model, s, book);
    let (f_chains, f_iface): (f64, f64) = (part.chains.iter().sum(), part.interfaces.iter().sum());
    let is_modal = matches!(
        model.boundary,
        BoundaryModel::Modal(_) | BoundaryModel::Response(_)
    );
    let num = |x: f64| if x.is_finite() { json!(x) } else { Value::Null };
    let per = |v: Vec<f64>| Value::Array(v.into_iter().map(|x| json!(x * eu)).collect());
    let mut m = Map::new();
    let mut put = |k: &str, v: Value| {
        m.insert(k.to_string(), v);
    };
    put(
        "name",
        model.name.clone().map_or(Value::Null, Value::String),
    );
    put("e_in", num(e_in * eu));
    put("e_boundary_end", num(s.e_boundary * eu));
    put("e_chains_end", num(e_chains * eu));
    put("e_interface_end", num(e_iface * eu));
    put("transmitted_fraction", num(part.boundary / e_in));
    put("reflected_fraction", num(f_chains / e_in));
    put("interface_fraction", num(f_iface / e_in));
    if let Some(c) = coarser {
        let cp = dynamic_partition(model, c, book);
        let divisor = ESTIMATE_ORDER.exp2() - 1.0;
        let pairs = [
            ("transmitted", part.boundary, cp.boundary),
            ("reflected", f_chains, cp.chains.iter().sum()),
            ("interface", f_iface, cp.interfaces.iter().sum()),
        ];
        for (name, a, b) in pairs {
            put(
                &format!("{name}_fraction_error"),
                num((a - b).abs() / e_in / divisor),
            );
        }
    }
    if model.chains.len() > 1 {
        // per chain, above the static state like the totals (the energy
        // table's per-chain columns hold the energies themselves)
        for (c, (ch, ifc)) in part.chains.iter().zip(&part.interfaces).enumerate() {
            put(&format!("reflected_fraction_{c}"), num(ch / e_in));
            put(&format!("interface_fraction_{c}"), num(ifc / e_in));
        }
    }
    put("energy_error", num(err_max));
    put(
        "energy_error_end",
        num(balance_deviation(s, s.total_energy(), e0, balance) / e_norm),
    );
    put("e_dissipated_end", num(s.dissipated * eu));
    if model.boundary_damped() {
        put("e_dissipated_boundary_end", num(s.dissipated_boundary * eu));
    }
    if balance {
        put("work_drive", num(s.work * eu));
        put("work_dynamic", num(s.work_dynamic * eu));
        put("e_static", num(model.e_static * eu));
        put("e_static_boundary", num(eb0 * eu));
    }
    put(
        "flux_error",
        num(if is_modal {
            (work - (s.e_boundary - eb0)).abs() / e_in
        } else {
            0.0
        }),
    );
    put("boundary_work", num(work * eu));
    put("steps", json!(steps));
    put("modes", json!(model.modes()));
    put("modes_considered", json!(model.modes_considered()));
    put("modes_merged", json!(model.modes_merged()));
    put("granules", json!(model.granules()));
    put("chains", json!(model.chains.len()));
    put("wall_seconds", num(wall));
    put("method", json!(solver.method.name()));
    put("dt", num(solver.dt * u.time));
    put("t_end", num(s.t * u.time));
    put(
        "units",
        json!(if model.units == crate::scene::Units::Si {
            "si"
        } else {
            "scaled"
        }),
    );
    put("boundary_kind", json!(model.boundary.kind_name()));
    put("breather_granules", json!(model.output.breather_granules));
    put(
        "representation_choice",
        model
            .representation_choice
            .clone()
            .map_or(Value::Null, Value::String),
    );
    put(
        "e_in_per_chain",
        per(model.chains.iter().map(|c| model.e_in_chain(c)).collect()),
    );
    put("e_chain_end_per_chain", per(chains_end));
    put("e_interface_end_per_chain", per(s.interface.clone()));
    put("contact_time", num(model.contact_time * u.time));
    put(
        "mode_residual",
        model.mode_residual.map_or(Value::Null, num),
    );
    put(
        "method_choice",
        solver
            .method_choice
            .clone()
            .map_or(Value::Null, Value::String),
    );
    put(
        "warnings",
        Value::Array(model.warnings.iter().map(|w| json!(w)).collect()),
    );
    if let BoundaryModel::Modal(set)
    | BoundaryModel::Response(crate::model::ResponseBoundary {
        modes: Some(set), ..
    }) = &model.boundary
    {
        put(
            "mode_counts",
            json!(set.max_index[..set.lengths.len()].to_vec()),
        );
    }
    put("kernel_modes", json!(model.kernel_modes()));
    put("patch_radius", num(model.patch_radius * u.length));
    put("length_unit", num(u.length));
    put("time_unit", num(u.time));
    put("mass_unit", num(u.mass));
    put("energy_unit", num(eu));
    put("force_unit", num(u.force()));
    m
}
