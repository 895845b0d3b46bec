//! The SIMD layout of the passes, in one place: modes (and granules) are
//! processed LANES at a time (f64x4: AVX on x86-64, two SSE/NEON registers
//! elsewhere), the per-mode and per-granule arrays are padded to whole
//! lanes, and sums over modes are kept as LANES partial sums - a fixed,
//! documented order of summation.

use wide::f64x4;

pub const LANES: usize = 4;

/// Arrays are padded to whole lanes so the passes need no remainder loop:
/// modal arrays with inert modes (cos = 1, every other coefficient 0: they
/// stay at rest and add nothing), the state's granule arrays with inert
/// granules (no mass, no contact).
pub fn padded(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

pub fn pad(v: &mut Vec<f64>, value: f64) {
    v.resize(padded(v.len()), value);
}

/// Modes 4b..4b+4 of a padded array as one vector.
pub fn lanes(v: &[f64], b: usize) -> f64x4 {
    f64x4::from(
        <[f64; LANES]>::try_from(&v[b * LANES..(b + 1) * LANES]).expect("padded to whole lanes"),
    )
}

/// A modal pair in whole lanes (the arrays are padded), and the chains'
/// boundary forces broadcast into `splat` for a multi-chain pass.
pub fn modal_lanes<'a>(
    q: &'a mut [f64],
    v: &'a mut [f64],
    forces: &[f64],
    splat: &mut [f64x4],
) -> (&'a mut [[f64; LANES]], &'a mut [[f64; LANES]]) {
    for (fs, &f) in splat.iter_mut().zip(forces) {
        *fs = f64x4::splat(f);
    }
    let (q, _) = q.as_chunks_mut::<LANES>();
    let (v, _) = v.as_chunks_mut::<LANES>();
    let nb = q.len();
    (q, &mut v[..nb])
}
