//! The granules' part of a step: velocity Verlet over every chain at once.
//!
//! All chains lie end to end in the state's arrays (padded to whole lanes,
//! see `State::new`), and a stage is one pass over them: the closing half
//! kick of the previous stage, the opening half kick and the drift of this
//! one, and the inter-granule contacts at the new positions. A step of S
//! stages is S such passes and a last one (`finish`) for the closing kick,
//! the accelerations and the energies; the boundary contacts, one per
//! chain, are the scheme's business between the passes.
//!
//! Chains are told apart by coefficients, not by loops: the contact
//! constant is 0 at a chain's last granule (its right neighbour is the
//! next chain's first), and a lane mask cuts the left force of a chain's
//! first granule. The only per-chain work is what is per chain anyway: the
//! boundary contact and the energy sums the state keeps per chain.
//!
//! Every position, velocity, force and overlap is bit-identical to the
//! per-contact loops this replaced: each is the same IEEE expression
//! (no fused multiply-adds, max(d, 0) gives +0 where `d > 0` failed,
//! NaN included). Only the energy sums differ: they are kept in LANES
//! partial sums (a different order of summation, ~1e-16 relative).
//!
//! Cost per granule and stage, 8-byte words (the hardware bound, measured
//! on the 2.0 GHz Xeon this was tuned on, is worked out in
//! benchmarks/bench_schemes.py, which prints it beside each figure):
//!   stage pass: 1 sqrt, 12 flops (kicks 4, drift 2, a 3, contact 5, max);
//!     reads u, v, f or a, k, inv_m (+ gap) = 5-6 words, writes u, v, f
//!     (+ d in the last stage) = 3-4 words.
//!   finish: 7 flops (a 2, kick 2, kinetic 2 with a fused multiply-add,
//!     potential 1, times 2/5 once per chain); reads f, d, v, inv_m, m = 5
//!     words, writes a, v = 2 words.
//! The sqrt dominates: on this core `vsqrtpd` retires ~0.55 ns per double
//! on 4-wide vectors and ~1.3 ns on 8-wide ones, so the pass is 4 wide.

use wide::f64x4;

use crate::contact::hertz_force;
use crate::model::Model;
// Granule arrays of the state are padded to whole lanes too, so the passes
// need no remainder loop (the padding is inert: no mass, no contact).
use crate::simd::{padded, LANES};
use crate::state::State;

/// Lane masks: lane j all ones where bit j of the index is set.
const MASKS: [f64x4; 16] = {
    let mut m = [f64x4::ZERO; 16];
    let mut i = 0;
    while i < 16 {
        let mut lanes = [0.0f64; LANES];
        let mut j = 0;
        while j < LANES {
            if i & (1 << j) != 0 {
                lanes[j] = f64::from_bits(u64::MAX);
            }
            j += 1;
        }
        m[i] = f64x4::new(lanes);
        i += 1;
    }
    m
};

/// Per block of LANES granules: what the passes need of the model.
pub struct Granules {
    /// Contact constant between granule g and g+1 of the same chain; 0 at a
    /// chain's last granule and in the padding.
    k: Vec<f64x4>,
    gap: Vec<f64x4>,
    /// 0 in the padding.
    inv_m: Vec<f64x4>,
    m: Vec<f64x4>,
    /// Lane masks per block: lanes whose left neighbour is in the same
    /// chain, and lanes whose right contact is an inter-granule one. (A
    /// vector each, not a byte into MASKS: one load against four uops, and
    /// the stage pass is as close to its uop bound as to its sqrt bound.)
    has_left: Vec<f64x4>,
    interior: Vec<f64x4>,
    /// Any non-zero gap: otherwise the pass skips that stream (d - 0 = d).
    gaps: bool,
    /// Flat index of each chain's first and last granule, the blocks that
    /// hold a first one (in order, once each), and the chains' boundary
    /// forces kept across a stage pass (which writes 0 there).
    first: Vec<usize>,
    last: Vec<usize>,
    first_blocks: Vec<usize>,
    f_last: Vec<f64>,
    /// Per chain: its last granule, boundary contact constant and gap.
    ends: Vec<(usize, f64, f64)>,
    /// Drive forces on the chains' first granules, per block (0 elsewhere),
    /// added to their left force where it is cut; only when the model has
    /// drives (`set_drive`), so an undriven pass is the same expression.
    ext: Vec<f64x4>,
    driven: bool,
}

#[inline(always)]
fn load(x: &[f64; LANES]) -> f64x4 {
    f64x4::from(*x)
}

/// [p3, c0, c1, c2]: each lane's left neighbour.
#[inline(always)]
fn from_left(prev: f64x4, cur: f64x4) -> f64x4 {
    let (p, c) = (prev.to_array(), cur.to_array());
    f64x4::from([p[3], c[0], c[1], c[2]])
}

/// [c1, c2, c3, n0]: each lane's right neighbour.
#[inline(always)]
fn from_right(cur: f64x4, next: f64x4) -> f64x4 {
    let (c, n) = (cur.to_array(), next.to_array());
    f64x4::from([c[1], c[2], c[3], n[0]])
}

impl Granules {
    pub fn new(model: &Model) -> Granules {
        let n = model.granules();
        let np = padded(n);
        let nb = np / LANES;
        let mut k = vec![0.0; np];
        let mut gap = vec![0.0; np];
        let mut inv_m = vec![0.0; np];
        let mut m = vec![0.0; np];
        let mut has_left = vec![0u8; nb];
        let mut interior = vec![0u8; nb];
        for ch in &model.chains {
            for g in ch.range() {
                inv_m[g] = model.inv_mass[g];
                m[g] = model.mass[g];
                if g != ch.offset {
                    has_left[g / LANES] |= 1 << (g % LANES);
                }
                if g != ch.last() {
                    k[g] = model.k[g];
                    gap[g] = model.gap[g];
                    interior[g / LANES] |= 1 << (g % LANES);
                }
            }
        }
        let blocks = |v: &[f64]| -> Vec<f64x4> {
            v.chunks_exact(LANES)
                .map(|c| f64x4::from(<[f64; LANES]>::try_from(c).unwrap()))
                .collect()
        };
        let masks =
            |bits: &[u8]| -> Vec<f64x4> { bits.iter().map(|&i| MASKS[i as usize]).collect() };
        Granules {
            k: blocks(&k),
            gaps: gap.iter().any(|&x| x != 0.0),
            gap: blocks(&gap),
            inv_m: blocks(&inv_m),
            m: blocks(&m),
            has_left: masks(&has_left),
            interior: masks(&interior),
            ends: model
                .chains
                .iter()
                .map(|c| (c.last(), model.k[c.last()], model.gap[c.last()]))
                .collect(),
            first: model.chains.iter().map(|c| c.offset).collect(),
            last: model.chains.iter().map(|c| c.last()).collect(),
            first_blocks: {
                let mut b: Vec<usize> = model.chains.iter().map(|c| c.offset / LANES).collect();
                b.dedup();
                b
            },
            f_last: vec![0.0; model.chains.len()],
            ext: vec![f64x4::ZERO; nb],
            driven: model.drives.is_some(),
        }
    }

    /// The drive forces (per chain, on its first granule) that the next
    /// pass's accelerations include.
    pub fn set_drive(&mut self, f: &[f64]) {
        for (&g, &fc) in self.first.iter().zip(f) {
            let mut lanes = self.ext[g / LANES].to_array();
            lanes[g % LANES] = fc;
            self.ext[g / LANES] = f64x4::from(lanes);
        }
    }

    /// One stage of step `tau`: close the previous stage (`prev` = its step,
    /// `None` for the first stage, whose accelerations are the state's),
    /// kick and drift, then the inter-granule contacts at the new positions
    /// (with their overlaps when `last`: earlier stages' are never seen).
    pub fn stage(&mut self, s: &mut State, prev: Option<f64>, tau: f64, last: bool) {
        let (hc, hh) = (0.5 * prev.unwrap_or(0.0), 0.5 * tau);
        self.pass(s, prev.is_some(), hc, hh, tau, last);
    }

    /// A pass of a drift-kick-drift composition: the kick `kick` (None for
    /// the step's first pass, which only drifts) with the state's forces,
    /// then the drift, then the contacts at the new positions. The step
    /// ends with `finish(s, 0.0)`: no kick is left pending.
    pub fn kick_drift(&mut self, s: &mut State, kick: Option<f64>, drift: f64, last: bool) {
        self.pass(s, kick.is_some(), kick.unwrap_or(0.0), 0.0, drift, last);
    }

    /// The closing kick `hc` (with the forces in the state, when `close`),
    /// the opening kick `hh` (with the same accelerations) and the drift.
    fn pass(&mut self, s: &mut State, close: bool, hc: f64, hh: f64, tau: f64, last: bool) {
        match (close, last, self.gaps) {
            (false, false, false) => self.stage_pass::<false, false, false>(s, hc, hh, tau),
            (false, false, true) => self.stage_pass::<false, false, true>(s, hc, hh, tau),
            (false, true, false) => self.stage_pass::<false, true, false>(s, hc, hh, tau),
            (false, true, true) => self.stage_pass::<false, true, true>(s, hc, hh, tau),
            (true, false, false) => self.stage_pass::<true, false, false>(s, hc, hh, tau),
            (true, false, true) => self.stage_pass::<true, false, true>(s, hc, hh, tau),
            (true, true, false) => self.stage_pass::<true, true, false>(s, hc, hh, tau),
            (true, true, true) => self.stage_pass::<true, true, true>(s, hc, hh, tau),
        }
    }

    /// Inter-granule contacts (forces and overlaps) at the state's positions.
    pub fn contacts(&mut self, s: &mut State) {
        // a zero step: v + 0 a = v and u + 0 v = u for finite values, and
        // the first stage reads the state's accelerations, so nothing moves
        if self.gaps {
            self.stage_pass::<false, true, true>(s, 0.0, 0.0, 0.0)
        } else {
            self.stage_pass::<false, true, false>(s, 0.0, 0.0, 0.0)
        }
    }

    // CLOSE: accelerations from the state's forces and the previous stage's
    // closing kick first; D: store the overlaps; GAP: subtract the gaps.
    #[inline(never)]
    fn stage_pass<const CLOSE: bool, const D: bool, const GAP: bool>(
        &mut self,
        s: &mut State,
        hc: f64,
        hh: f64,
        tau: f64,
    ) {
        for (fl, &g) in self.f_last.iter_mut().zip(&self.last) {
            *fl = s.f[g];
        }
        let (hc, hh) = (f64x4::splat(hc), f64x4::splat(hh));
        let tau = f64x4::splat(tau);
        let nb = self.k.len();
        let (u, _) = s.u.as_chunks_mut::<LANES>();
        let (v, _) = s.v.as_chunks_mut::<LANES>();
        let (a, _) = s.a.as_chunks::<LANES>();
        let (f, _) = s.f.as_chunks_mut::<LANES>();
        let (d, _) = s.d.as_chunks_mut::<LANES>();
        let (u, v, a, f, d) = (
            &mut u[..nb],
            &mut v[..nb],
            &a[..nb],
            &mut f[..nb],
            &mut d[..nb],
        );
        let (k, gap, inv_m, has_left) = (
            &self.k[..nb],
            &self.gap[..nb],
            &self.inv_m[..nb],
            &self.has_left[..nb],
        );
        let (ext, driven) = (&self.ext[..nb], self.driven);
        // 1 sqrt, 5 flops: d = u_g - u_g+1 - gap, F = k d sqrt(d) on d >= 0
        let contact =
            |b: usize, uc: f64x4, un: f64x4, f: &mut [[f64; LANES]], d: &mut [[f64; LANES]]| {
                let mut x = uc - from_right(uc, un);
                if GAP {
                    x -= gap[b];
                }
                let xp = x.fast_max(f64x4::ZERO);
                f[b] = (k[b] * xp * xp.sqrt()).to_array();
                if D {
                    d[b] = x.to_array();
                }
            };
        // lane 3 of the previous block's old forces: the left force of lane 0
        let mut f_prev = f64x4::ZERO;
        let mut u_prev = f64x4::ZERO;
        // `edge`: the block holds a chain's first granule, whose left force
        // is cut (and it may be block 0, which has no block before it)
        let mut block = |b: usize, edge: bool| {
            // 3 flops (a) + 2 (closing kick) + 2 (opening kick) + 2 (drift)
            let acc = if CLOSE {
                let fc = load(&f[b]);
                let mut left = from_left(f_prev, fc);
                if edge {
                    left &= has_left[b];
                    if driven {
                        left += ext[b];
                    }
                }
                f_prev = fc;
                (left - fc) * inv_m[b]
            } else {
                load(&a[b])
            };
            let mut vb = load(&v[b]);
            if CLOSE {
                vb += hc * acc;
            }
            vb += hh * acc;
            let ub = load(&u[b]) + tau * vb;
            v[b] = vb.to_array();
            u[b] = ub.to_array();
            // the contacts of the block before, now that its right
            // neighbours have moved (their old forces are already read)
            if !edge || b > 0 {
                contact(b - 1, u_prev, ub, f, d);
            }
            u_prev = ub;
        };
        let mut b = 0;
        for &e in &self.first_blocks {
            while b < e {
                block(b, false);
                b += 1;
            }
            if b == e {
                block(b, true);
                b += 1;
            }
        }
        while b < nb {
            block(b, false);
            b += 1;
        }
        if nb > 0 {
            // the last granule is a chain's last: no right contact
            contact(nb - 1, u_prev, f64x4::ZERO, f, d);
        }
        for (&fl, &g) in self.f_last.iter().zip(&self.last) {
            s.f[g] = fl;
        }
    }

    /// Close the step's last stage (of step `tau`) with the boundary forces
    /// in place: accelerations, the half kick, and each chain's kinetic and
    /// inter-granule potential energy.
    #[inline(never)]
    pub fn finish(&self, s: &mut State, tau: f64) {
        let hh = f64x4::splat(0.5 * tau);
        let nb = self.k.len();
        let (v, _) = s.v.as_chunks_mut::<LANES>();
        let (a, _) = s.a.as_chunks_mut::<LANES>();
        let (f, _) = s.f.as_chunks::<LANES>();
        let (d, _) = s.d.as_chunks::<LANES>();
        let (v, a, f, d) = (&mut v[..nb], &mut a[..nb], &f[..nb], &d[..nb]);
        let (inv_m, m, has_left, interior) = (
            &self.inv_m[..nb],
            &self.m[..nb],
            &self.has_left[..nb],
            &self.interior[..nb],
        );
        let (ext, driven) = (&self.ext[..nb], self.driven);
        let mut f_prev = f64x4::ZERO;
        // 7 flops; adds the block's kinetic (x2) and potential (x5/2)
        // energy per lane to `acc`. `edge`: the block holds a chain's first
        // or last granule.
        let mut block = |b: usize, edge: bool, acc: &mut (f64x4, f64x4)| {
            let fc = load(&f[b]);
            let mut left = from_left(f_prev, fc);
            if edge {
                left &= has_left[b];
                if driven {
                    left += ext[b];
                }
            }
            f_prev = fc;
            let ab = (left - fc) * inv_m[b];
            let vb = load(&v[b]) + hh * ab;
            a[b] = ab.to_array();
            v[b] = vb.to_array();
            // F d from the force already taken; a chain's last lane holds
            // its boundary contact, which is the interface's
            let fi = if edge { fc & interior[b] } else { fc };
            acc.0 = (m[b] * vb).mul_add(vb, acc.0);
            acc.1 = fi.mul_add(load(&d[b]), acc.1);
        };
        // Blocks in order, each chain's first and last blocks masked; a block
        // that holds the end of a chain splits its lanes between that chain
        // and the following ones (`rest`). Two partial sums each on the
        // blocks between, alternating: one chain of dependent adds would
        // bound the pass at an add latency per block.
        let mut b = 0;
        let mut rest = (f64x4::ZERO, f64x4::ZERO);
        for (c, (&first, &last)) in self.first.iter().zip(&self.last).enumerate() {
            let lb = last / LANES;
            // the lanes left over from the block before are this chain's,
            // unless the chain also ends in that block
            let mut e = if b > lb {
                (f64x4::ZERO, f64x4::ZERO)
            } else {
                std::mem::replace(&mut rest, (f64x4::ZERO, f64x4::ZERO))
            };
            let mut e2 = (f64x4::ZERO, f64x4::ZERO);
            if b == first / LANES && b < lb {
                block(b, true, &mut e);
                b += 1;
            }
            while b + 1 < lb {
                block(b, false, &mut e);
                block(b + 1, false, &mut e2);
                b += 2;
            }
            if b < lb {
                block(b, false, &mut e);
                b += 1;
            }
            if b == lb {
                block(b, true, &mut rest);
                b += 1;
            }
            let mine = MASKS[(1 << (last % LANES + 1)) - 1];
            let ke = e.0 + e2.0 + (rest.0 & mine);
            let pe = e.1 + e2.1 + (rest.1 & mine);
            rest = (rest.0 & !mine, rest.1 & !mine);
            s.kinetic[c] = 0.5 * ke.reduce_add();
            s.potential[c] = 0.4 * pe.reduce_add();
        }
    }
}

impl Granules {
    /// Boundary contacts with a wall (w = 0) or none (k = 0 on a free end,
    /// where the force is 0 whatever the overlap: no sqrt). Runs once a
    /// stage, so its per-call cost shows on short chains: the chains' ends
    /// are looked up once, in `new`.
    #[inline]
    pub fn rigid_contacts(&self, s: &mut State) {
        for (c, &(last, k, gap)) in self.ends.iter().enumerate() {
            // w_c is 0 but on a precompressed boundary at t = 0 (u - 0 is u)
            let d = s.u[last] - s.w_c[c] - gap;
            let f = if k == 0.0 { 0.0 } else { hertz_force(k, d) };
            s.d[last] = d;
            s.f[last] = f;
            s.interface[c] = if f == 0.0 {
                0.0
            } else {
                crate::contact::hertz_potential(f, d)
            };
        }
    }
}
