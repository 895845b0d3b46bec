//! Static precompression (docs/model.md, Precompression): a static force F0
//! pushes granule 0 towards the boundary for all t, and the run starts from
//! the equilibrium under it. Every contact of the chain then carries F0, so
//! its static overlap is d0 = (F0/k)^(2/3); granule displacements are
//! measured from that configuration (the model's gaps are shifted by -d0).

/// d0 = (F0/k)^(2/3), the overlap at which a Hertz contact carries F0.
pub fn static_overlap(f0: f64, k: f64) -> f64 {
    if f0 > 0.0 && k > 0.0 {
        (f0 / k).powf(2.0 / 3.0)
    } else {
        0.0
    }
}
