//! A sweep's points in batches (`crate::sweep`): the grid checked up front,
//! one point's scene, and a chunk of points run off the GIL on a pool of
//! the threads asked for, its summaries handed back as one Arrow table (and
//! the tables asked for, each one Arrow table of all the chunk's points with
//! a `point` column).

use std::collections::HashMap;
use std::sync::Arc;

use super::arrow::ArrowTable;
use arrow_array::builder::{
    ArrayBuilder, BooleanBuilder, Float64Builder, Int64Builder, ListBuilder, StringBuilder,
};
use arrow_array::{ArrayRef, RecordBatch};
use arrow_schema::{Field, Schema};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::Value;

use super::convert::{guard, table_batch, to_py_err};
use super::runs::run_scene;
use super::watch::{progress_callable, watched};
use crate::error::{Error, RunError};
use crate::sweep::{check, run_points, Base, Grid, PointRun};

fn json(what: &str, text: &str) -> PyResult<Value> {
    serde_json::from_str(text).map_err(|e| PyValueError::new_err(format!("{what}: not JSON: {e}")))
}

/// The base scene (given and normalized JSON) and the grid (keys, and one
/// JSON list of values per key).
fn inputs(
    py: Python<'_>,
    given: &str,
    normalized: &str,
    keys: Vec<String>,
    values: &str,
) -> PyResult<(Base, Grid)> {
    let base = Base {
        given: json("given", given)?,
        normalized: json("normalized", normalized)?,
    };
    let Value::Array(lists) = json("values", values)? else {
        return Err(PyValueError::new_err("values: a JSON list of lists"));
    };
    let lists = lists
        .into_iter()
        .map(|l| match l {
            Value::Array(v) => Ok(v),
            _ => Err(PyValueError::new_err("values: a JSON list of lists")),
        })
        .collect::<PyResult<Vec<_>>>()?;
    let grid = Grid::new(keys, lists).map_err(|e| to_py_err(py, Error::Scene(e)))?;
    Ok((base, grid))
}

/// `work` on a pool of `threads` threads (None: the global pool, one
/// thread per core).
fn on_pool<T: Send>(threads: Option<usize>, work: impl FnOnce() -> T + Send) -> PyResult<T> {
    match threads {
        None => Ok(work()),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map(|pool| pool.install(work))
            .map_err(|e| PyRuntimeError::new_err(format!("granrs: no thread pool: {e}"))),
    }
}

/// Every point of the grid validated: `[(index, SceneError)]` of those
/// refused.
#[pyfunction]
#[pyo3(signature = (given, normalized, keys, values, threads = None))]
pub(super) fn sweep_check<'py>(
    py: Python<'py>,
    given: &str,
    normalized: &str,
    keys: Vec<String>,
    values: &str,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyList>> {
    let (base, grid) = inputs(py, given, normalized, keys, values)?;
    let refused = py.detach(|| on_pool(threads, || guard(|| Ok(check(&base, &grid)))))?;
    let refused = refused.map_err(|e| to_py_err(py, e))?;
    let list = PyList::empty(py);
    for (i, e) in refused {
        list.append((i, to_py_err(py, Error::Scene(e)).into_value(py)))?;
    }
    Ok(list)
}

/// Point `index`'s scene as JSON (the given keys, edits applied) and the
/// keys dropped there (a sweep over `boundary.kind`); raises SceneError if
/// the point is refused.
#[pyfunction]
pub(super) fn sweep_point(
    py: Python<'_>,
    given: &str,
    normalized: &str,
    keys: Vec<String>,
    values: &str,
    index: usize,
) -> PyResult<(String, Vec<String>)> {
    let (base, grid) = inputs(py, given, normalized, keys, values)?;
    let (edited, dropped) = guard(|| {
        let (v, dropped) = base.edited(&grid, index)?;
        crate::scene::Scene::from_value(v.clone())?;
        Ok((v, dropped))
    })
    .map_err(|e| to_py_err(py, e))?;
    Ok((edited.to_string(), dropped))
}

/// Run points `start..stop` of the grid on `threads` threads (None: one
/// per core). Returns `(summary, tables)`: the summary an Arrow table of
/// one row per point (`point`, the summary fields, `dropped` in a sweep
/// over `boundary.kind`, `status`, `error`), `tables` {name: [Arrow
/// table]} of the tables named in `tables` (None: every recorded one),
/// each table a `point` column then the table's own. `progress(done,
/// total)` is called every 50 ms with the points finished; Ctrl-C (or an
/// exception of `progress`) stops the chunk and is raised.
#[pyfunction]
#[pyo3(signature = (given, normalized, keys, values, start, stop, threads = None, tables = None, progress = None))]
#[allow(clippy::too_many_arguments)]
pub(super) fn sweep_chunk<'py>(
    py: Python<'py>,
    given: &str,
    normalized: &str,
    keys: Vec<String>,
    values: &str,
    start: usize,
    stop: usize,
    threads: Option<usize>,
    tables: Option<Vec<String>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let progress = progress_callable(py, progress)?;
    let (base, grid) = inputs(py, given, normalized, keys, values)?;
    let stop = stop.min(grid.len());
    let start = start.min(stop);
    let sweeps_kind = grid.keys.iter().any(|k| k == "boundary.kind");
    let keep = |name: &str| tables.as_ref().is_none_or(|t| t.iter().any(|n| n == name));
    let runs = watched(py, progress, (stop - start).max(1) as u64, |w| {
        on_pool(threads, || {
            run_points(&base, &grid, start..stop, &keep, &|scene| {
                let r = run_scene(scene, w, false);
                w.finish_one();
                r
            })
        })
    })??;
    if let Some(e) = runs.iter().find_map(|r| match &r.outcome {
        Err(e @ Error::Run(RunError::Interrupted { .. })) => Some(e.clone()),
        _ => None,
    }) {
        return Err(to_py_err(py, e));
    }
    let (summary, per_table) = chunk_arrow(runs, sweeps_kind)?;
    let d = PyDict::new(py);
    for (name, groups) in per_table {
        let list = PyList::empty(py);
        for batches in groups {
            let schema = batches[0].schema();
            list.append(ArrowTable::try_new(batches, schema)?.into_pyobject(py)?)?;
        }
        d.set_item(name, list)?;
    }
    let schema = summary.schema();
    let summary = ArrowTable::try_new(vec![summary], schema)?;
    Ok((summary.into_pyobject(py)?, d)
        .into_pyobject(py)?
        .into_any())
}

/// Tables of a chunk by name: runs of batches with one schema each.
type ChunkTables = Vec<(&'static str, Vec<Vec<RecordBatch>>)>;

fn chunk_arrow(runs: Vec<PointRun>, sweeps_kind: bool) -> PyResult<(RecordBatch, ChunkTables)> {
    let n = runs.len();
    let mut points = Int64Builder::with_capacity(n);
    let mut status = StringBuilder::new();
    let mut error = StringBuilder::new();
    let mut dropped = StringBuilder::new();
    // the summary fields as columns, in the order first seen; a row
    // without a field (a refused point) leaves a null
    let mut columns: Vec<(String, Vec<Option<Value>>)> = Vec::new();
    let mut where_is: HashMap<String, usize> = HashMap::new();
    let mut per_table: ChunkTables = Vec::new();
    for (row, run) in runs.into_iter().enumerate() {
        points.append_value(run.index as i64);
        if run.dropped.is_empty() {
            dropped.append_null();
        } else {
            dropped.append_value(run.dropped.join(", "));
        }
        match run.outcome {
            Ok((summary, tables)) => {
                status.append_value("ok");
                error.append_null();
                for (k, v) in summary.fields {
                    let c = *where_is.entry(k).or_insert_with_key(|k| {
                        columns.push((k.clone(), Vec::with_capacity(n)));
                        columns.len() - 1
                    });
                    let column = &mut columns[c].1;
                    column.resize(row, None);
                    column.push((!v.is_null()).then_some(v));
                }
                for t in tables {
                    let name = t.name;
                    let batch = table_batch(t, Some(run.index as i64))?;
                    let groups = match per_table.iter_mut().find(|(n, _)| *n == name) {
                        Some((_, g)) => g,
                        None => {
                            per_table.push((name, Vec::new()));
                            &mut per_table.last_mut().expect("pushed").1
                        }
                    };
                    match groups.last_mut() {
                        Some(g) if g[0].schema() == batch.schema() => g.push(batch),
                        _ => groups.push(vec![batch]),
                    }
                }
            }
            Err(e) => {
                let kind = if matches!(e, Error::Scene(_)) {
                    "refused"
                } else {
                    "failed"
                };
                status.append_value(kind);
                error.append_value(format!("{kind}: {e}"));
            }
        }
    }
    let mut fields = vec![Field::new("point", arrow_schema::DataType::Int64, false)];
    let mut arrays: Vec<ArrayRef> = vec![Arc::new(points.finish())];
    for (name, mut column) in columns {
        // the sweep table's own columns win over summary fields of their names
        if matches!(
            name.as_str(),
            "point" | "status" | "error" | "dropped" | "granrs_version"
        ) {
            continue;
        }
        column.resize(n, None);
        let array = json_column(&column.iter().map(Option::as_ref).collect::<Vec<_>>());
        fields.push(Field::new(name, array.data_type().clone(), true));
        arrays.push(array);
    }
    if sweeps_kind {
        fields.push(Field::new("dropped", arrow_schema::DataType::Utf8, true));
        arrays.push(Arc::new(dropped.finish()));
    }
    for (name, b) in [("status", &mut status), ("error", &mut error)] {
        fields.push(Field::new(name, arrow_schema::DataType::Utf8, true));
        arrays.push(Arc::new(b.finish()));
    }
    let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), arrays)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok((batch, per_table))
}

/// One typed column from JSON values (None: null), as the sweep table types
/// them: booleans, integers, floats, strings, lists of numbers or of
/// strings; anything else as JSON text. A column of nulls only is Float64.
fn json_column(values: &[Option<&Value>]) -> ArrayRef {
    let present: Vec<&Value> = values.iter().flatten().copied().collect();
    let int = |v: &Value| v.is_i64() || v.is_u64();
    if !present.is_empty() && present.iter().all(|v| v.is_boolean()) {
        return scalars(values, BooleanBuilder::new(), |b, v| {
            b.append_option(v.and_then(Value::as_bool))
        });
    }
    if !present.is_empty() && present.iter().all(|v| int(v)) {
        return scalars(values, Int64Builder::new(), |b, v| {
            b.append_option(v.and_then(Value::as_i64))
        });
    }
    if present.iter().all(|v| v.is_number()) {
        return scalars(values, Float64Builder::new(), |b, v| {
            b.append_option(v.and_then(Value::as_f64))
        });
    }
    if present.iter().all(|v| v.is_string()) {
        return scalars(values, StringBuilder::new(), |b, v| {
            b.append_option(v.and_then(Value::as_str))
        });
    }
    if present.iter().all(|v| v.is_array()) {
        let all: Vec<&Value> = present
            .iter()
            .filter_map(|v| v.as_array())
            .flatten()
            .collect();
        if !all.is_empty() && all.iter().all(|v| int(v)) {
            return lists(values, Int64Builder::new(), |b, x| {
                b.append_option(x.as_i64())
            });
        }
        if !all.is_empty() && all.iter().all(|v| v.is_number()) {
            return lists(values, Float64Builder::new(), |b, x| {
                b.append_option(x.as_f64())
            });
        }
        if all.iter().all(|v| v.is_string()) {
            return lists(values, StringBuilder::new(), |b, x| {
                b.append_option(x.as_str())
            });
        }
    }
    scalars(values, StringBuilder::new(), |b, v| {
        b.append_option(v.map(|v| v.to_string()))
    })
}

/// A column of one value (or null) per row, each appended by `push`.
fn scalars<B: ArrayBuilder>(
    values: &[Option<&Value>],
    mut b: B,
    push: impl Fn(&mut B, Option<&Value>),
) -> ArrayRef {
    values.iter().for_each(|v| push(&mut b, *v));
    b.finish()
}

/// A column of lists (null where a row holds no array), each element
/// appended by `push`.
fn lists<B: ArrayBuilder>(
    values: &[Option<&Value>],
    inner: B,
    push: impl Fn(&mut B, &Value),
) -> ArrayRef {
    let mut b = ListBuilder::new(inner);
    for v in values {
        match v.and_then(Value::as_array) {
            Some(a) => {
                a.iter().for_each(|x| push(b.values(), x));
                b.append(true);
            }
            None => b.append(false),
        }
    }
    Arc::new(b.finish())
}
