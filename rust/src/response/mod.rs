//! Boundaries as contact responses (no modes): the kernels h_ij(t), their
//! first-order-hold coefficients, and the fast history convolution that
//! steps the chains against them (docs/numerics.md).

pub mod convolution;
pub mod density;
pub mod hold;
pub mod kernel;
pub mod modal;
pub mod plate;
pub mod quadrature;
pub mod series;
pub mod statics;
pub mod wave;
