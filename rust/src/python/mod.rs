//! The Python extension module `granrs._core` (PyO3): JSON scenes in,
//! Arrow tables and a summary dict out. This file only registers what the
//! others define: `arrow` (the Arrow table class handed to Python),
//! `convert` (errors, JSON and Arrow across the boundary),
//! `watch` (cancellation and progress shared with a run's thread), `runs`
//! (the blocking calls), `stream` (a streamed run) and `sweep` (a sweep's
//! points in batches).

mod arrow;
mod convert;
mod runs;
mod stream;
mod sweep;
mod watch;

use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let scene_error = py.get_type::<convert::SceneError>();
    for attr in ["key", "value", "allowed", "message"] {
        scene_error.setattr(attr, py.None())?;
    }
    let run_error = py.get_type::<convert::RunError>();
    run_error.setattr("t", py.None())?;
    run_error.setattr("reason", py.None())?;
    m.add("SceneError", scene_error)?;
    m.add("RunError", run_error)?;
    m.add_function(wrap_pyfunction!(runs::normalize_scene, m)?)?;
    m.add_function(wrap_pyfunction!(runs::scene_to_toml, m)?)?;
    m.add_function(wrap_pyfunction!(runs::assign_values, m)?)?;
    m.add_function(wrap_pyfunction!(runs::builtin_scenes, m)?)?;
    m.add_function(wrap_pyfunction!(runs::scene_reference, m)?)?;
    m.add_function(wrap_pyfunction!(runs::compile_scene, m)?)?;
    m.add_function(wrap_pyfunction!(runs::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(runs::simulate_many, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_check, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_point, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_chunk, m)?)?;
    m.add_function(wrap_pyfunction!(stream::start_run, m)?)?;
    m.add_class::<stream::Run>()?;
    m.add_class::<arrow::ArrowTable>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("METRICS", convert::metrics_constants(m.py())?)?;
    Ok(())
}
