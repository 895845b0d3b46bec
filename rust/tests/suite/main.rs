//! The integration tests: each module is a file of tests beside this one,
//! `common` their shared scenes. They are compiled into the library's test
//! binary (`src/lib.rs`, `#[cfg(test)] mod suite`) and use the crate only
//! through `granrs::` paths, as a user would. Run one file's tests with
//! `cargo test --lib suite::NAME::` (e.g. `suite::graded::`).

mod adaptive;
mod boundary_damping;
mod common;
mod convergence;
mod docs;
mod extensions;
mod extremes;
mod fuzz;
mod graded;
mod granules;
mod hostile;
mod modal_pair;
mod physics;
mod precompression;
mod reliability;
mod response;
mod streaming;
mod threads;
mod units;
mod validation;
