//! The thin PyO3 layer: JSON scenes in, Arrow tables and a summary dict out;
//! every engine error becomes its Python exception here and nowhere else.
//! The run happens on a worker thread without the GIL while this thread
//! watches for Ctrl-C and draws the progress bar.

use std::io::Write;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use arrow_array::{ArrayRef, Float64Array, Int32Array, RecordBatch};
use arrow_schema::{DataType, Field, Schema};
use pyo3::create_exception;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use pyo3_arrow::PyTable;
use rayon::prelude::*;
use serde_json::Value;

use crate::error::{Error, RunError as CoreRunError};
use crate::record::{ColumnData, Table};
use crate::solve::{Observer, Output};
use crate::{builtin, compile, plan, run, Scene};

create_exception!(
    granrs._core,
    SceneError,
    PyValueError,
    "A scene refused before any work started: `.key` (dotted), `.value`, `.allowed`."
);
create_exception!(
    granrs._core,
    RunError,
    PyRuntimeError,
    "A run that failed while stepping: `.t` (scene time, or None) and `.reason`."
);

/// The Python exception of an engine error, with its fields as attributes
/// (the one place where errors cross into Python).
pub(crate) fn to_py_err(py: Python<'_>, e: Error) -> PyErr {
    let err = match &e {
        Error::Scene(se) => {
            let err = SceneError::new_err(se.to_string());
            let v = err.value(py);
            let _ = v.setattr("key", se.key.clone());
            let _ = v.setattr("value", se.value.clone());
            let _ = v.setattr("allowed", se.allowed.clone());
            let _ = v.setattr("message", se.message.clone());
            err
        }
        Error::Run(CoreRunError::Interrupted { .. }) => PyKeyboardInterrupt::new_err(e.to_string()),
        Error::Run(re) => {
            let err = RunError::new_err(re.to_string());
            let v = err.value(py);
            let _ = v.setattr("t", re.time());
            let _ = v.setattr("reason", re.reason());
            err
        }
    };
    err
}

fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "panic".into())
}

/// Run `f` with panics caught: nothing unwinds across the FFI boundary, and
/// a bug surfaces as a RunError (an Exception), never as a PanicException.
pub(crate) fn guard<T>(f: impl FnOnce() -> Result<T, Error>) -> Result<T, Error> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => Err(Error::Run(CoreRunError::Internal {
            message: panic_message(p),
        })),
    }
}

fn parse(py: Python<'_>, scene_json: &str) -> PyResult<Scene> {
    guard(|| Ok(Scene::from_json_str(scene_json)?)).map_err(|e| to_py_err(py, e))
}

/// Shared between the worker and the watching thread.
struct Watch {
    cancel: AtomicBool,
    /// Progress in parts per million (single run) or finished points (many).
    done: AtomicU64,
}

struct WatchObserver<'a>(&'a Watch, bool);

impl Observer for WatchObserver<'_> {
    fn tick(&mut self, t: f64, t_end: f64) -> bool {
        if self.1 {
            self.0
                .done
                .store((1e6 * t / t_end) as u64, Ordering::Relaxed);
        }
        !self.0.cancel.load(Ordering::Relaxed)
    }
}

/// Run `work` off the GIL; poll Ctrl-C and draw progress (done/total) after
/// two seconds when asked.
fn watched<T: Send>(
    py: Python<'_>,
    progress: bool,
    total: u64,
    unit: &str,
    work: impl FnOnce(&Watch) -> T + Send,
) -> PyResult<T> {
    let watch = Arc::new(Watch {
        cancel: AtomicBool::new(false),
        done: AtomicU64::new(0),
    });
    let mut interrupted: Option<PyErr> = None;
    let result = py.detach(|| {
        std::thread::scope(|sc| {
            let w = watch.clone();
            // The worker says when it is done, so a short run returns at once
            // instead of on the watcher's next tick.
            let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
            let handle = sc.spawn(move || {
                let out = work(&w);
                let _ = done_tx.send(());
                out
            });
            let start = Instant::now();
            let mut drawn = false;
            loop {
                match done_rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(()) | Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                }
                if interrupted.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        watch.cancel.store(true, Ordering::Relaxed);
                        interrupted = Some(e);
                    }
                }
                let el = start.elapsed().as_secs_f64();
                if progress && el > 2.0 {
                    let done = watch.done.load(Ordering::Relaxed).min(total);
                    let frac = done as f64 / total as f64;
                    let eta = if frac > 0.0 {
                        el * (1.0 - frac) / frac
                    } else {
                        f64::NAN
                    };
                    let bar: String = (0..30)
                        .map(|i| if (i as f64) < 30.0 * frac { '#' } else { '.' })
                        .collect();
                    let count = if unit.is_empty() {
                        format!("{:5.1}%", 100.0 * frac)
                    } else {
                        format!("{done}/{total} {unit}")
                    };
                    eprint!("\r[{bar}] {count}  {el:6.1}s elapsed, ETA {eta:6.1}s ");
                    let _ = std::io::stderr().flush();
                    drawn = true;
                }
            }
            if drawn {
                eprintln!();
            }
            handle.join()
        })
    });
    if let Some(e) = interrupted {
        return Err(e);
    }
    result.map_err(|_| PyRuntimeError::new_err("granrs: internal error (a worker thread panicked)"))
}

fn run_scene(scene: &Scene, watch: &Watch, report_progress: bool) -> Result<Output, Error> {
    guard(|| {
        let (model, solver) = compile(scene)?;
        plan::check_in_memory(&model, &solver)?;
        let mut obs = WatchObserver(watch, report_progress);
        Ok(run(&model, &solver, &mut obs)?)
    })
}

pub(crate) fn json_to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let list = PyList::empty(py);
            for x in a {
                list.append(json_to_py(py, x)?)?;
            }
            list.into_any()
        }
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// One record batch per table, the column buffers moved into Arrow without
/// copying.
pub(crate) fn table_to_arrow(t: Table) -> PyResult<PyTable> {
    let mut fields = Vec::new();
    let mut arrays: Vec<ArrayRef> = Vec::new();
    for c in t.columns {
        match c.data {
            ColumnData::F64(v) => {
                fields.push(Field::new(c.name, DataType::Float64, false));
                arrays.push(Arc::new(Float64Array::from(v)));
            }
            ColumnData::I32(v) => {
                fields.push(Field::new(c.name, DataType::Int32, false));
                arrays.push(Arc::new(Int32Array::from(v)));
            }
        }
    }
    let schema = Arc::new(Schema::new(fields));
    let batch = RecordBatch::try_new(schema.clone(), arrays)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    PyTable::try_new(vec![batch], schema)
}

fn output_to_py<'py>(py: Python<'py>, out: Output) -> PyResult<Bound<'py, PyAny>> {
    let tables = PyDict::new(py);
    for t in out.tables {
        let name = t.name;
        tables.set_item(name, table_to_arrow(t)?)?;
    }
    let stats = json_to_py(py, &Value::Object(out.stats))?;
    Ok((tables, stats).into_pyobject(py)?.into_any())
}

/// Validate a scene; return it as JSON with every default filled in.
#[pyfunction]
fn normalize_scene(py: Python<'_>, scene_json: &str) -> PyResult<String> {
    Ok(parse(py, scene_json)?.to_json())
}

#[pyfunction]
fn scene_to_toml(py: Python<'_>, scene_json: &str) -> PyResult<String> {
    Ok(parse(py, scene_json)?.to_toml())
}

#[pyfunction]
fn builtin_scenes(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for (name, text) in builtin::SCENES {
        d.set_item(*name, *text)?;
    }
    Ok(d)
}

/// The scene key reference (docs/scene.md), generated from the schema.
#[pyfunction]
fn scene_reference() -> String {
    crate::schema::reference_markdown()
}

/// What the scene compiles to, without running it: the model, the solver
/// and the memory plan.
#[pyfunction]
fn compile_scene<'py>(py: Python<'py>, scene_json: &str) -> PyResult<Bound<'py, PyAny>> {
    let scene = parse(py, scene_json)?;
    let info = guard(|| {
        let (m, sv) = compile(&scene)?;
        let u = m.scale;
        let tables: serde_json::Map<String, Value> = plan::table_rows(&m, &sv)
            .into_iter()
            .map(|(name, rows, per)| {
                (
                    name.to_string(),
                    serde_json::json!({"rows": rows, "bytes": rows * per}),
                )
            })
            .collect();
        Ok(serde_json::json!({
            "method": sv.method.name(),
            "dt": sv.dt * u.time,
            "steps": sv.steps,
            "steps_estimate": plan::steps_estimate(&m, &sv),
            "modes": m.modes(),
            "modes_considered": m.modes_considered(),
            "modes_merged": m.modes_merged(),
            "chains": m.chains.len(),
            "granules": m.granules(),
            "contact_time": m.contact_time * u.time,
            "warnings": m.warnings,
            "patch_radius": m.patch_radius * u.length,
            "records": crate::record::records(&m, &sv),
            "memory_modes": plan::modes_bytes(&m, &sv),
            "memory_field": plan::field_eval_bytes(&m),
            "memory_granules": plan::granules_bytes(&m, &sv),
            "memory_tables": plan::tables_bytes(&m, &sv),
            "max_memory": m.output.max_memory,
            "tables": tables,
            "length_unit": u.length,
            "time_unit": u.time,
            "mass_unit": u.mass,
            "energy_unit": u.energy(),
        }))
    })
    .map_err(|e| to_py_err(py, e))?;
    json_to_py(py, &info)
}

/// Run one scene: (tables, stats).
#[pyfunction]
#[pyo3(signature = (scene_json, progress = false))]
fn simulate<'py>(py: Python<'py>, scene_json: &str, progress: bool) -> PyResult<Bound<'py, PyAny>> {
    let scene = parse(py, scene_json)?;
    match watched(py, progress, 1_000_000, "", |w| run_scene(&scene, w, true))? {
        Ok(out) => output_to_py(py, out),
        Err(e) => Err(to_py_err(py, e)),
    }
}

/// Run many scenes on all cores. Each entry is (tables, stats), or the
/// exception (SceneError / RunError) of a point that was refused or failed.
#[pyfunction]
#[pyo3(signature = (scene_jsons, progress = false))]
fn simulate_many<'py>(
    py: Python<'py>,
    scene_jsons: Vec<String>,
    progress: bool,
) -> PyResult<Bound<'py, PyList>> {
    let n = scene_jsons.len() as u64;
    let results: Vec<Result<Output, Error>> = watched(py, progress, n.max(1), "points", |w| {
        scene_jsons
            .par_iter()
            .map(|js| {
                let r = guard(|| Ok(Scene::from_json_str(js)?))
                    .and_then(|scene| run_scene(&scene, w, false));
                w.done.fetch_add(1, Ordering::Relaxed);
                r
            })
            .collect()
    })?;
    let list = PyList::empty(py);
    for r in results {
        match r {
            Ok(out) => list.append(output_to_py(py, out)?)?,
            Err(e @ Error::Run(CoreRunError::Interrupted { .. })) => return Err(to_py_err(py, e)),
            Err(e) => list.append(to_py_err(py, e).into_value(py))?,
        }
    }
    Ok(list)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let scene_error = py.get_type::<SceneError>();
    for attr in ["key", "value", "allowed", "message"] {
        scene_error.setattr(attr, py.None())?;
    }
    let run_error = py.get_type::<RunError>();
    run_error.setattr("t", py.None())?;
    run_error.setattr("reason", py.None())?;
    m.add("SceneError", scene_error)?;
    m.add("RunError", run_error)?;
    m.add_function(wrap_pyfunction!(normalize_scene, m)?)?;
    m.add_function(wrap_pyfunction!(scene_to_toml, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_scenes, m)?)?;
    m.add_function(wrap_pyfunction!(scene_reference, m)?)?;
    m.add_function(wrap_pyfunction!(compile_scene, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_many, m)?)?;
    m.add_function(wrap_pyfunction!(crate::python_stream::start_run, m)?)?;
    m.add_class::<crate::python_stream::Run>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
