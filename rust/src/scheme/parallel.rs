//! A modal pass over a large mode set, split over threads.
//!
//! Modes are independent within a pass; only the sums over modes (contact
//! displacement, velocity, energy) couple them. A set above `CHUNK` vectors
//! is cut into chunks of `CHUNK` whatever the thread count, each chunk's
//! partial sums are kept, and they are added in chunk order: the result is
//! the same to the last bit on one thread or many. A set of at most `CHUNK`
//! vectors is one chunk, summed exactly as a plain loop would.
//!
//! Threads are worth it only when a pass takes long against the cost of
//! handing work to other threads (a wake-up, ~10 microseconds a step): from
//! `PARALLEL_MODES` modes on, each scheme then keeps a pool of
//! `solver.threads` threads of its own (a sweep's points, one thread each,
//! never share one).

use rayon::prelude::*;
use wide::f64x4;

use crate::simd::LANES;

/// Vectors (of LANES modes) per chunk: 16,384 modes, ~1.6 MB of
/// coefficients and state, about one core's L2.
pub const CHUNK: usize = 4096;

/// Mode sets at least this large are split over `solver.threads`.
pub const PARALLEL_MODES: usize = 65_536;

/// The threads a set of `modes` modes runs its passes on.
pub fn parallel(modes: usize, threads: usize) -> usize {
    if modes >= PARALLEL_MODES {
        threads.max(1)
    } else {
        1
    }
}

/// Partial sums of each chunk, kept between steps (no allocation per step).
pub struct Partials<const S: usize> {
    parts: Vec<[f64x4; S]>,
    pool: Option<rayon::ThreadPool>,
}

impl<const S: usize> Partials<S> {
    pub fn new(vectors: usize, threads: usize) -> Self {
        Partials {
            parts: vec![[f64x4::ZERO; S]; vectors.div_ceil(CHUNK).max(1)],
            // without a pool (threads = 1, or none could be started) the
            // chunks run in order on the caller: the same sums
            pool: (threads > 1)
                .then(|| {
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .ok()
                })
                .flatten(),
        }
    }

    /// Run `pass` over (q, v, coefficients) chunk by chunk and return the
    /// sums it returns, added in chunk order.
    pub fn run<B: Sync>(
        &mut self,
        q: &mut [[f64; LANES]],
        v: &mut [[f64; LANES]],
        blocks: &[B],
        pass: impl Fn(&mut [[f64; LANES]], &mut [[f64; LANES]], &[B]) -> [f64x4; S] + Sync,
    ) -> [f64x4; S] {
        if q.len() <= CHUNK {
            return pass(q, v, blocks);
        }
        if let Some(pool) = &self.pool {
            let parts = &mut self.parts;
            pool.install(|| {
                q.par_chunks_mut(CHUNK)
                    .zip(v.par_chunks_mut(CHUNK))
                    .zip(blocks.par_chunks(CHUNK))
                    .zip(parts.par_iter_mut())
                    .for_each(|(((q, v), b), p)| *p = pass(q, v, b));
            });
        } else {
            let work = q
                .chunks_mut(CHUNK)
                .zip(v.chunks_mut(CHUNK))
                .zip(blocks.chunks(CHUNK));
            for (((q, v), b), p) in work.zip(self.parts.iter_mut()) {
                *p = pass(q, v, b);
            }
        }
        let mut total = [f64x4::ZERO; S];
        for p in &self.parts {
            for (t, x) in total.iter_mut().zip(p) {
                *t += *x;
            }
        }
        total
    }
}
