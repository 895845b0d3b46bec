//! The blocking calls: scenes in and out (normalised JSON, TOML, dotted
//! keys set, the built-ins and the key reference), what a scene compiles to, and runs -
//! one, or many on all cores - off the GIL while this thread watches for
//! Ctrl-C and reports progress to the callable it is given.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use serde_json::Value;

use super::convert::{guard, json_to_py, output_to_py, parse, to_py_err};
use super::watch::{progress_callable, watched, Watch, WatchObserver};
use crate::error::{Error, RunError, SceneError};
use crate::scene::Scene;
use crate::solve::Output;
use crate::{builtin, compile, plan, simulate_with};

/// A run of one scene, watched: the same compile, memory check and run as
/// `granrs::simulate`.
pub(super) fn run_scene(
    scene: &Scene,
    watch: &Watch,
    report_progress: bool,
) -> Result<Output, Error> {
    guard(|| simulate_with(scene, &mut WatchObserver(watch, report_progress)))
}

/// Validate a scene; return it as JSON with every default filled in.
#[pyfunction]
pub(super) fn normalize_scene(py: Python<'_>, scene_json: &str) -> PyResult<String> {
    Ok(parse(py, scene_json)?.to_json())
}

/// The given scene `given_json` with dotted keys set (`values_json`: a
/// list of [key, value] pairs, in order), as JSON; `reference_json` is its
/// normalized form (`crate::sweep::assign`). Refused as a SceneError
/// naming the key.
#[pyfunction]
pub(super) fn assign_values(
    py: Python<'_>,
    given_json: &str,
    reference_json: &str,
    values_json: &str,
) -> PyResult<String> {
    let read = |text: &str| -> Result<Value, Error> {
        serde_json::from_str(text)
            .map_err(|e| Error::Scene(SceneError::new("", format!("not valid JSON: {e}"))))
    };
    guard(|| {
        let mut given = read(given_json)?;
        let reference = read(reference_json)?;
        let Value::Array(pairs) = read(values_json)? else {
            return Err(Error::Scene(SceneError::new(
                "",
                "values: not a list of [key, value]",
            )));
        };
        for pair in &pairs {
            let (Some(key), Some(value)) = (pair.get(0).and_then(|k| k.as_str()), pair.get(1))
            else {
                return Err(Error::Scene(SceneError::new(
                    "",
                    "values: not a list of [key, value]",
                )));
            };
            crate::sweep::assign(&mut given, key, value, &reference)?;
        }
        Ok(given.to_string())
    })
    .map_err(|e| to_py_err(py, e))
}

#[pyfunction]
pub(super) fn scene_to_toml(py: Python<'_>, scene_json: &str) -> PyResult<String> {
    Ok(parse(py, scene_json)?.to_toml())
}

#[pyfunction]
pub(super) fn builtin_scenes(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for (name, text) in builtin::SCENES {
        d.set_item(*name, *text)?;
    }
    Ok(d)
}

/// The scene key reference (docs/scene.md), generated from the schema.
#[pyfunction]
pub(super) fn scene_reference() -> String {
    crate::schema::reference_markdown()
}

/// What the scene compiles to, without running it: the model, the solver
/// and the memory plan.
#[pyfunction]
pub(super) fn compile_scene<'py>(py: Python<'py>, scene_json: &str) -> PyResult<Bound<'py, PyAny>> {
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
            "work_estimate": plan::work_estimate(&m, &sv),
            "modes": m.modes(),
            "modes_considered": m.modes_considered(),
            "modes_merged": m.modes_merged(),
            "chains": m.chains.len(),
            "granules": m.granules(),
            "contact_time": m.contact_time * u.time,
            "warnings": m.warnings,
            "boundary_kind": m.boundary.kind_name(),
            "representation_choice": m.representation_choice,
            "method_choice": sv.method_choice,
            "mode_residual": m.mode_residual,
            "extrapolation": sv.extrapolate.then_some("richardson"),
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

/// Run one scene: (tables, stats). `progress(done, total)`, when given, is
/// called every 50 ms with the run's parts per million done (total
/// 1_000_000).
#[pyfunction]
#[pyo3(signature = (scene_json, progress = None))]
pub(super) fn simulate<'py>(
    py: Python<'py>,
    scene_json: &str,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let progress = progress_callable(py, progress)?;
    let scene = parse(py, scene_json)?;
    match watched(py, progress, 1_000_000, |w| run_scene(&scene, w, true))? {
        Ok(out) => output_to_py(py, out),
        Err(e) => Err(to_py_err(py, e)),
    }
}

/// Run many scenes on all cores. Each entry is (tables, stats), or the
/// exception (SceneError / RunError) of a point that was refused or failed.
/// `progress(done, total)`, when given, is called every 50 ms with the
/// points finished of all.
#[pyfunction]
#[pyo3(signature = (scene_jsons, progress = None))]
pub(super) fn simulate_many<'py>(
    py: Python<'py>,
    scene_jsons: Vec<String>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyList>> {
    let progress = progress_callable(py, progress)?;
    let n = scene_jsons.len() as u64;
    let results: Vec<Result<Output, Error>> = watched(py, progress, n.max(1), |w| {
        scene_jsons
            .par_iter()
            .map(|js| {
                let r = guard(|| Ok(Scene::from_json_str(js)?))
                    .and_then(|scene| run_scene(&scene, w, false));
                w.finish_one();
                r
            })
            .collect()
    })?;
    let list = PyList::empty(py);
    for r in results {
        match r {
            Ok(out) => list.append(output_to_py(py, out)?)?,
            Err(e @ Error::Run(RunError::Interrupted { .. })) => return Err(to_py_err(py, e)),
            Err(e) => list.append(to_py_err(py, e).into_value(py))?,
        }
    }
    Ok(list)
}
