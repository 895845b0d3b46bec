//! granrs: strongly nonlinear waves in granular chains striking flexible
//! boundaries.
//!
//! A validated [`Scene`] (what the user wrote) compiles into an immutable
//! [`Model`] (only what the scene needs) and a [`Solver`] (how it is
//! integrated); the run advances a mutable [`State`] and returns an
//! [`Output`] of tables and a summary.

pub mod boundary;
pub mod builtin;
pub mod chain;
pub mod checkpoint;
pub mod compile;
pub mod contact;
pub mod error;
pub mod excitation;
pub mod medium;
pub mod metrics;
pub mod model;
pub mod plan;
pub mod precompression;
pub mod record;
pub mod response;
pub mod scene;
pub mod schema;
pub mod scheme;
pub mod simd;
pub mod solve;
pub mod solver;
pub mod special;
pub mod state;
pub mod stepper;
pub mod sweep;
pub mod units;

#[cfg(feature = "python")]
mod python;

pub use compile::compile;
pub use error::{Error, RunError, SceneError};
pub use model::Model;
pub use scene::Scene;
pub use solve::{resume, run, Observer, Output, Silent};
pub use solver::Solver;
pub use state::State;

/// Compile and run a scene in memory with no observer.
pub fn simulate(scene: &Scene) -> Result<Output, Error> {
    simulate_with(scene, &mut Silent)
}

/// Compile a scene, check that its tables fit in memory
/// (`output.max_memory`) and run it, told how far it is by `observer`: the
/// one in-memory run of the library and the Python bindings.
pub fn simulate_with(scene: &Scene, observer: &mut dyn Observer) -> Result<Output, Error> {
    let (model, solver) = compile(scene)?;
    plan::check_in_memory(&model, &solver)?;
    Ok(run(&model, &solver, observer)?)
}

// The integration tests are compiled into this crate's own test binary,
// not into binaries of their own (`autotests = false`): a binary of its own
// links the crate built a second time, without `cfg(test)`, and on the
// test command's 2-core machine that second optimised build of granrs took
// as long as the first (the test build 160 s -> 69 s, fresh clone). The
// files keep to the public API through `granrs::` paths.
#[cfg(test)]
extern crate self as granrs;
#[cfg(test)]
#[path = "../tests/convolution_alloc.rs"]
mod convolution_alloc;
#[cfg(test)]
#[path = "../tests/suite/main.rs"]
mod suite;
