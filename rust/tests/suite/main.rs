//! The integration tests, one binary (one link of the crate and its
//! dependencies, not twenty): each module is a file of tests beside this
//! one, `common` their shared scenes. Run one file's tests with
//! `cargo test --test suite NAME::` (e.g. `graded::`).
//! `convolution_alloc` stays a binary of its own: it sets the global
//! allocator.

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
