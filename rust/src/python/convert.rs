//! What crosses between the engine and Python: every engine error becomes
//! its Python exception here and nowhere else, panics are caught before
//! they reach the FFI boundary, and JSON values and tables become Python
//! objects and Arrow tables.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Arc;

use super::arrow::ArrowTable;
use arrow_array::{ArrayRef, Float64Array, Int32Array, Int64Array, RecordBatch};
use arrow_schema::{DataType, Field, Schema};
use pyo3::create_exception;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::Value;

use crate::error::{Error, RunError as CoreRunError};
use crate::record::{ColumnData, Table};
use crate::scene::Scene;
use crate::solve::Output;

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

/// A scene from its JSON, or the Python exception of its refusal.
pub(crate) fn parse(py: Python<'_>, scene_json: &str) -> PyResult<Scene> {
    guard(|| Ok(Scene::from_json_str(scene_json)?)).map_err(|e| to_py_err(py, e))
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

/// One record batch of a table, the column buffers moved into Arrow without
/// copying; with `point`, led by a constant `point` column (a sweep's
/// tables of many points in one dataset).
pub(crate) fn table_batch(t: Table, point: Option<i64>) -> PyResult<RecordBatch> {
    let mut fields = Vec::new();
    let mut arrays: Vec<ArrayRef> = Vec::new();
    if let Some(p) = point {
        let rows = t.num_rows();
        fields.push(Field::new("point", DataType::Int64, false));
        arrays.push(Arc::new(Int64Array::from(vec![p; rows])));
    }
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
    RecordBatch::try_new(Arc::new(Schema::new(fields)), arrays)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

fn table_to_arrow(t: Table) -> PyResult<ArrowTable> {
    let batch = table_batch(t, None)?;
    let schema = batch.schema();
    ArrowTable::try_new(vec![batch], schema)
}

/// {table name: Arrow table}.
pub(crate) fn tables_to_py(py: Python<'_>, tables: Vec<Table>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for t in tables {
        let name = t.name;
        d.set_item(name, table_to_arrow(t)?)?;
    }
    Ok(d)
}

/// (tables, stats) of a run.
pub(crate) fn output_to_py(py: Python<'_>, out: Output) -> PyResult<Bound<'_, PyAny>> {
    let tables = tables_to_py(py, out.tables)?;
    let stats = json_to_py(py, &Value::Object(out.stats))?;
    Ok((tables, stats).into_pyobject(py)?.into_any())
}

/// The summary rules' constants and key lists (`crate::metrics`), which
/// `granrs.metrics` takes from here so that both summaries share them.
pub(super) fn metrics_constants(py: Python<'_>) -> PyResult<Bound<'_, pyo3::types::PyDict>> {
    use crate::metrics as k;
    let d = pyo3::types::PyDict::new(py);
    d.set_item("PRIMARY_PULSE_FRACTION", k::PRIMARY_PULSE_FRACTION)?;
    d.set_item(
        "BREATHER_LIFETIME_THRESHOLD",
        k::BREATHER_LIFETIME_THRESHOLD,
    )?;
    d.set_item("ATTACHED_GAP_FACTOR", k::ATTACHED_GAP_FACTOR)?;
    d.set_item("MIN_FREQUENCY_SAMPLES", k::MIN_FREQUENCY_SAMPLES)?;
    d.set_item("MIN_FREQUENCY_CYCLES", k::MIN_FREQUENCY_CYCLES)?;
    d.set_item("SUMMARY_KEYS", k::SUMMARY_KEYS.to_vec())?;
    d.set_item("BREATHER_KEYS", k::BREATHER_KEYS.to_vec())?;
    Ok(d)
}
