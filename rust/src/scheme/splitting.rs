//! Symplectic Strang splitting, kick(h/2) - exact drift (free granules,
//! rotating modes) - kick(h/2), and its 4th-order Yoshida composition
//! S(w1 h) S(w0 h) S(w1 h), w1 = 1/(2 - 2^(1/3)), w0 = 1 - 2 w1 (Yoshida,
//! Phys. Lett. A 150 (1990) 262). Explicit, time-reversible, bounded energy
//! error.
//!
//! Stored pair: q = the modal displacement, v~ = the modal velocity before
//! the closing half kick of the last stage, v = v~ + (tau_last/2M) f. The
//! closing half kick of one stage and the opening one of the next are a
//! single kick in the next stage's pass, so a stage is one pass over the
//! modes.

use std::collections::HashMap;

use nalgebra::DMatrix;
use wide::f64x4;

use super::damping::Damping;
use super::parallel::{parallel, Partials};
use super::set_boundary_contact;
use crate::boundary::mollifier::mollifier;
use crate::boundary::{ModalSet, ModalState};
use crate::model::Model;
use crate::simd::{lanes, modal_lanes, pad, padded, LANES};
use crate::special::free_flow;
use crate::state::State;

/// Stage fractions of one step: Strang, and Yoshida's triple jump.
pub const STRANG: [f64; 1] = [1.0];
pub fn yoshida() -> [f64; 3] {
    let w1 = 1.0 / (2.0 - 2f64.powf(1.0 / 3.0));
    [w1, 1.0 - 2.0 * w1, w1]
}

/// A composition of Strang stages of weights g as drift-kick-drift:
/// drifts g0/2, (g0 + g1)/2, ..., g_last/2 around kicks g0, g1, ...
pub fn dkd(g: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = g.len();
    let drifts = (0..=n)
        .map(|i| match i {
            0 => 0.5 * g[0],
            i if i == n => 0.5 * g[n - 1],
            i => 0.5 * (g[i - 1] + g[i]),
        })
        .collect();
    (drifts, g.to_vec())
}

/// Suzuki's 5-stage 4th-order composition S(p) S(p) S(1 - 4p) S(p) S(p),
/// p = 1/(4 - 4^(1/3)) (Suzuki, Phys. Lett. A 146 (1990) 319): two more
/// stages than the triple jump and an error constant ~60x smaller, its
/// stages all shorter than a step.
pub fn suzuki5() -> [f64; 5] {
    let p = 1.0 / (4.0 - 4f64.powf(1.0 / 3.0));
    [p, p, 1.0 - 4.0 * p, p, p]
}

/// Kahan and Li's 9-stage symmetric 6th-order composition (W. Kahan and
/// R.-C. Li, Math. Comp. 66 (1997) 1089, their s9odr6a; also in Hairer,
/// Lubich and Wanner, Geometric Numerical Integration, 2nd ed., V.3.2).
/// Against Yoshida's 7-stage one (Phys. Lett. A 150 (1990) 262, solution
/// A), which `graded6` used before: two more stages and an error ~10x
/// smaller at the same step on every graded test (two spheres, dimer,
/// reference scene), so ~1.2x less work at equal error; and its stage
/// boundaries stay inside the step (cumulative fractions 0.02 to 0.98,
/// Yoshida's -0.16 to 1.16).
pub fn kahan_li6() -> [f64; 9] {
    let g = [
        0.392_161_444_007_314_1,
        0.332_599_136_789_359_43,
        -0.706_246_172_557_639_3,
        0.082_213_596_293_550_8,
        0.798_543_990_934_83,
    ];
    [g[0], g[1], g[2], g[3], g[4], g[3], g[2], g[1], g[0]]
}

/// Per-mode coefficients of one stage, LANES modes at a time (one memory
/// stream; see the note on `iterative::Block`).
///
/// The stored pair is energy-normalised, x = sqrt(M) w q, y = sqrt(M) v~:
/// the drift is the rotation [[c, s], [-s, c]], the energy 0.5 (x^2 + y^2),
/// and a stage's kick (kick/M) f phi on v is (kick f) gy on y with the
/// stage's scalar kick length: four coefficients (32 B) a mode instead of
/// seven. gx, gy = phi / (sqrt(M) (w, 1)) give the contact sums (phi = 1
/// for several chains, each chain's phi in `chain_phi`).
#[derive(Clone, Copy, Default)]
#[repr(C, align(32))]
struct Block {
    c: f64x4,
    /// sin(w tau), or w s of the damped free flow (= ws / w)
    s: f64x4,
    gx: f64x4,
    gy: f64x4,
}

/// The damped modes' extra coefficients of a stage (only when the
/// boundary dissipates): the velocity's own decay, gamma for the
/// dissipated power gamma M v^2 = gamma y^2 and gamma gy (chain 0) for its
/// cross term with the pending half kick y = y~ + (tau/2) f gy.
#[derive(Clone, Copy, Default)]
#[repr(C, align(32))]
struct DampBlock {
    cv: f64x4,
    g: f64x4,
    gp: f64x4,
}

/// One stage: its step and its coefficients (the fused kick that opens it
/// is (tau_previous/2 + tau/2) / M).
#[derive(Clone)]
struct Stage {
    tau: f64,
    /// The kick pending after the stage's pass is (pending/2M) f: the
    /// stage's tau in a kick-drift-kick composition, 0 in a drift-kick-drift
    /// one (which ends on a drift).
    pending: f64,
    /// The fused kick's length that opens the stage (its kick on v is
    /// (kick/M) f).
    kick: f64,
    blocks: Vec<Block>,
    /// Damped boundary: the blocks with their damping, for one chain, or
    /// the damping alone, for several (empty when undamped).
    dblocks: Vec<(Block, DampBlock)>,
    damp: Vec<DampBlock>,
}

pub struct Splitting {
    /// The stored pair (x, y~) (see `Block`), padded to whole lanes.
    q: Vec<f64>,
    v: Vec<f64>,
    /// sqrt(M) w and sqrt(M) per mode: physical pair = stored / scale
    /// (padded with 1).
    scale_q: Vec<f64>,
    scale_v: Vec<f64>,
    stages: Vec<Stage>,
    /// Several chains: phi of chain j for the modes of block b at
    /// `chain_phi[b * chains + j]`.
    chain_phi: Vec<f64x4>,
    acc: Vec<[f64x4; 2]>,
    f_splat: Vec<f64x4>,
    half_m: Vec<f64>,
    phi: Vec<Vec<f64>>,
    /// sum_k phi_i phi_j / M
    p: DMatrix<f64>,
    f_old: Vec<f64>,
    /// damped boundary contacts: the last granules' predicted speeds
    v_pred: Vec<f64>,
    acc_w: Vec<f64>,
    acc_s: Vec<f64>,
    /// chunked sums of a single-chain pass (`scheme::parallel`)
    partials: Partials<4>,
    /// What `retime` needs: the modes' frequencies, the stage
    /// fractions, and the (step, previous step) the stages were built for.
    omega: Vec<f64>,
    fractions: Vec<f64>,
    timed: (f64, f64),
    /// Drift-kick-drift: the kicks' fractions (`fractions` then holds the
    /// drifts, one more).
    dkd_kicks: Option<Vec<f64>>,
    /// Stage sets of earlier step lengths (by their bits) that the graded
    /// mesh takes again (its steps come from a ladder of lengths), up to
    /// `cache_entries`; whether the current set may join them; a spare set
    /// to rebuild into.
    cache: HashMap<u64, Vec<Stage>>,
    cache_entries: usize,
    timed_cacheable: bool,
    spare: Option<Vec<Stage>>,
    partials_d: Partials<6>,
    /// Damped boundary: gamma M per mode, sum gamma phi^2 / M (chain 0),
    /// the pass's sums of gamma M v~^2 and gamma phi v~, and the
    /// dissipated power at the end of the last stage.
    gm: Vec<f64>,
    p_const: f64,
    acc_d: f64,
    acc_g: f64,
    pub p_boundary: f64,
    /// Damped boundary: each mode's 2 zeta w, for `retime` (empty when
    /// undamped).
    gamma: Vec<f64>,
    /// The energy sum of the last pass, and per chain the closing kick's
    /// impulse beyond the pending (tau/2) f (`close_exact`).
    e_partial: f64,
    rest: Vec<f64>,
}

/// The damped single-chain pass: `pass_chunk` with the velocity's own
/// decay, and the sums of gamma y~^2 and gamma gy y~.
#[inline(always)]
fn pass_chunk_damped(
    q: &mut [[f64; LANES]],
    v: &mut [[f64; LANES]],
    blocks: &[(Block, DampBlock)],
    kf: f64x4,
) -> [f64x4; 6] {
    let mut acc = [f64x4::ZERO; 6];
    for b in 0..q.len() {
        let (k, d) = &blocks[b];
        let (xo, yo) = (f64x4::from(q[b]), f64x4::from(v[b]));
        let yh = kf.mul_add(k.gy, yo);
        let xn = k.c.mul_add(xo, k.s * yh);
        let yn = d.cv.mul_add(yh, -(k.s * xo));
        q[b] = xn.to_array();
        v[b] = yn.to_array();
        acc[0] = k.gx.mul_add(xn, acc[0]);
        acc[1] = k.gy.mul_add(yn, acc[1]);
        acc[2] = xn.mul_add(xn, acc[2]);
        acc[3] = yn.mul_add(yn, acc[3]);
        acc[4] = d.g.mul_add(yn * yn, acc[4]);
        acc[5] = d.gp.mul_add(yn, acc[5]);
    }
    acc
}

/// The single-chain pass over some modes (kf: the stage's kick length times
/// the force): the new pair, and the partial sums of phi q, phi v, x^2 and
/// y^2, each on its own accumulator.
#[inline(always)]
fn pass_chunk(
    q: &mut [[f64; LANES]],
    v: &mut [[f64; LANES]],
    blocks: &[Block],
    kf: f64x4,
) -> [f64x4; 4] {
    let mut acc = [f64x4::ZERO; 4];
    for b in 0..q.len() {
        let k = &blocks[b];
        let (xo, yo) = (f64x4::from(q[b]), f64x4::from(v[b]));
        let yh = kf.mul_add(k.gy, yo);
        let xn = k.c.mul_add(xo, k.s * yh);
        let yn = k.c.mul_add(yh, -(k.s * xo));
        q[b] = xn.to_array();
        v[b] = yn.to_array();
        acc[0] = k.gx.mul_add(xn, acc[0]);
        acc[1] = k.gy.mul_add(yn, acc[1]);
        acc[2] = xn.mul_add(xn, acc[2]);
        acc[3] = yn.mul_add(yn, acc[3]);
    }
    acc
}

/// sin and cos of w tau for the modes of block b (padding: 0 and 1). A set
/// that is built for one step (`once`: the landings on contact events and
/// their Newton trials, up to ~1e3 sets a run, where libm's calls took a
/// sixth of a graded membrane run) takes a vector polynomial, four at a
/// time, good to about 2 ulp; a set that is cached takes libm's, nearly
/// correctly rounded. Why not the polynomial everywhere: its rotations'
/// norm errors have a sign, and a cached set applied ~1e5 times turns them
/// into an energy drift (measured: the energy error's round-off floor on
/// the work-precision membrane at dt 0.0016 rose from 6e-13 to 3e-12); a
/// set used once adds one rounding-sized error. Lanes past `VECTOR_MAX`
/// take libm's either way.
#[inline]
fn rotation(omega: &[f64], b: usize, tau: f64, n: usize, once: bool) -> (f64x4, f64x4) {
    const VECTOR_MAX: f64 = 1e5;
    let mut x = [0.0; LANES];
    for (l, xl) in x.iter_mut().enumerate() {
        let k = b * LANES + l;
        if k < n {
            *xl = omega[k] * tau;
        }
    }
    if once && x.iter().all(|x| x.abs() < VECTOR_MAX) {
        return f64x4::from(x).sin_cos();
    }
    let (mut sn, mut c) = ([0.0; LANES], [1.0; LANES]);
    for l in 0..LANES {
        if b * LANES + l < n {
            (sn[l], c[l]) = x[l].sin_cos();
        }
    }
    (f64x4::from(sn), f64x4::from(c))
}

/// The damped free flow's (c, s, cv) of block b over tau (`damped_stage`;
/// padding 1, 0, 1).
fn damped_lanes(omega: &[f64], gamma: &[f64], b: usize, tau: f64) -> (f64x4, f64x4, f64x4) {
    let (mut c, mut sn, mut cv) = ([1.0; LANES], [0.0; LANES], [1.0; LANES]);
    for l in 0..LANES {
        let k = b * LANES + l;
        if k < omega.len() {
            let f = free_flow(omega[k], gamma[k], tau);
            (c[l], sn[l], cv[l]) = (f.cq, omega[k] * f.s, f.cv);
        }
    }
    (f64x4::from(c), f64x4::from(sn), f64x4::from(cv))
}

/// Bytes the graded schemes may spend on cached stage coefficients.
pub const STAGE_CACHE_BYTES: f64 = 32e6;

impl Splitting {
    pub fn new(
        model: &Model,
        set: &ModalSet,
        fractions: &[f64],
        h: f64,
        mollify: bool,
        threads: usize,
    ) -> Self {
        let nc = model.chains.len();
        let n = set.len();
        let phi_eff: Vec<Vec<f64>> = if mollify {
            set.phi
                .iter()
                .map(|p| {
                    p.iter()
                        .zip(&set.omega)
                        .map(|(p, w)| p * mollifier(w * h))
                        .collect()
                })
                .collect()
        } else {
            set.phi.clone()
        };
        let set = &ModalSet {
            phi: phi_eff,
            ..set.clone()
        };
        let mut p = DMatrix::zeros(nc, nc);
        for k in 0..n {
            for j in 0..nc {
                for i in 0..nc {
                    p[(j, i)] += set.phi[j][k] * set.phi[i][k] / set.mass[k];
                }
            }
        }
        let mut half_m: Vec<f64> = set.mass.iter().map(|m| 0.5 * m).collect();
        let mut phi = set.phi.clone();
        pad(&mut half_m, 0.0);
        phi.iter_mut().for_each(|v| pad(v, 0.0));
        // every mode set is of sine modes on a held boundary: w > 0, so the
        // normalisation sqrt(M) w is invertible
        for (k, (&w, &m)) in set.omega.iter().zip(&set.mass).enumerate() {
            assert!(w > 0.0 && m > 0.0, "mode {k}: w = {w}, M = {m}");
        }
        let mut scale_q: Vec<f64> = set
            .omega
            .iter()
            .zip(&set.mass)
            .map(|(w, m)| m.sqrt() * w)
            .collect();
        let mut scale_v: Vec<f64> = set.mass.iter().map(|m| m.sqrt()).collect();
        pad(&mut scale_q, 1.0);
        pad(&mut scale_v, 1.0);
        // the contact sums' coefficients (phi = 1 for several chains)
        let p0 = |k: usize| if nc == 1 { phi[0][k] } else { 1.0 };
        let mut gx: Vec<f64> = (0..n).map(|k| p0(k) / scale_q[k]).collect();
        let mut gy: Vec<f64> = (0..n).map(|k| p0(k) / scale_v[k]).collect();
        pad(&mut gx, 0.0);
        pad(&mut gy, 0.0);
        let stages = fractions
            .iter()
            .enumerate()
            .map(|(i, &w)| {
                let tau = w * h;
                let prev = fractions[(i + fractions.len() - 1) % fractions.len()] * h;
                if !set.gamma.is_empty() {
                    return damped_stage(set, tau, prev, &gx, &gy, nc);
                }
                let mut c: Vec<f64> = set.omega.iter().map(|w| (w * tau).cos()).collect();
                let mut sn: Vec<f64> = set.omega.iter().map(|w| (w * tau).sin()).collect();
                pad(&mut c, 1.0);
                pad(&mut sn, 0.0);
                let blocks = (0..c.len() / LANES)
                    .map(|b| {
                        let lane = |v: &[f64]| lanes(v, b);
                        Block {
                            c: lane(&c),
                            s: lane(&sn),
                            gx: lane(&gx),
                            gy: lane(&gy),
                        }
                    })
                    .collect();
                Stage {
                    tau,
                    pending: tau,
                    kick: 0.5 * (prev + tau),
                    blocks,
                    dblocks: Vec::new(),
                    damp: Vec::new(),
                }
            })
            .collect();
        // threads (a pool) only for the single-chain pass the boundary takes:
        // several chains' passes stay on one thread
        let damped = !set.gamma.is_empty();
        let pass_threads = |used: bool| {
            if used && nc == 1 {
                parallel(n, threads)
            } else {
                1
            }
        };
        let mut gm: Vec<f64> = set
            .gamma
            .iter()
            .zip(&set.mass)
            .map(|(g, m)| g * m)
            .collect();
        let p_const = (0..set.gamma.len())
            .map(|k| set.gamma[k] * set.phi[0][k] * set.phi[0][k] / set.mass[k])
            .sum();
        if !gm.is_empty() {
            pad(&mut gm, 0.0);
        }
        let nb = half_m.len() / LANES;
        let chain_phi = if nc > 1 {
            (0..nb * nc)
                .map(|i| {
                    let (b, j) = (i / nc, i % nc);
                    lanes(&phi[j], b)
                })
                .collect()
        } else {
            Vec::new()
        };
        Splitting {
            q: vec![0.0; half_m.len()],
            v: vec![0.0; half_m.len()],
            scale_q,
            scale_v,
            stages,
            chain_phi,
            acc: vec![[f64x4::ZERO; 2]; nc],
            f_splat: vec![f64x4::ZERO; nc],
            half_m,
            phi,
            p,
            f_old: vec![0.0; nc],
            v_pred: vec![0.0; nc],
            acc_w: vec![0.0; nc],
            acc_s: vec![0.0; nc],
            partials: Partials::new(padded(n) / LANES, pass_threads(!damped)),
            omega: set.omega.clone(),
            fractions: fractions.to_vec(),
            timed: (h, h),
            dkd_kicks: None,
            cache: HashMap::new(),
            cache_entries: 0,
            timed_cacheable: false,
            spare: None,
            partials_d: Partials::new(padded(n) / LANES, pass_threads(damped)),
            gm,
            p_const,
            acc_d: 0.0,
            acc_g: 0.0,
            p_boundary: 0.0,
            gamma: set.gamma.clone(),
            e_partial: 0.0,
            rest: vec![0.0; nc],
        }
    }

    /// Keep up to `bytes` of stage sets for `retime` to reuse.
    pub fn with_cache(mut self, bytes: f64) -> Self {
        let per_set = (self.stages.len() * self.half_m.len() / LANES) as f64
            * std::mem::size_of::<Block>() as f64;
        self.cache_entries = (bytes / per_set.max(1.0)).floor().min(4096.0) as usize;
        self
    }

    /// The drift-kick-drift composition (drifts, kicks) of `dkd`: a pass per
    /// drift, each opened by the kick before it (none before the first).
    pub fn new_dkd(
        model: &Model,
        set: &ModalSet,
        (drifts, kicks): &(Vec<f64>, Vec<f64>),
        h: f64,
        mollify: bool,
        threads: usize,
    ) -> Self {
        let mut sp = Splitting::new(model, set, drifts, h, mollify, threads);
        sp.dkd_kicks = Some(kicks.clone());
        sp.timed = (f64::NAN, f64::NAN);
        sp.retime(h, h, false);
        sp
    }

    /// The stages for a step of `h` after one of `prev` (the graded
    /// schemes' steps vary): the first stage's fused kick closes the
    /// previous step's last stage, so it depends on both; every rotation
    /// depends on h alone. The same expressions as `new`, written into the
    /// stages in place (no allocation); a no-op when the stages already
    /// hold (h, prev), only the first kick when they hold h.
    ///
    /// `cacheable`: the length h will come again (ladder lengths): its set
    /// is kept for reuse while the cache has room (allocation then,
    /// bounded).
    pub fn retime(&mut self, h: f64, prev: f64, cacheable: bool) {
        // drift-kick-drift stages do not depend on the step before
        let dkd = self.dkd_kicks.is_some();
        let key = (h, if dkd { 0.0 } else { prev });
        if self.timed == key {
            return;
        }
        // the rotations depend on h alone: the step before sets only the
        // first stage's fused kick, a number
        if self.timed.0 != h {
            self.set_for(h, prev, cacheable);
        } else if cacheable && !self.timed_cacheable {
            // a set built for one step is not kept as it is (`rotation`)
            self.rebuild(h, prev, false);
            self.timed_cacheable = true;
        }
        self.timed = key;
        if !dkd {
            let last = self.fractions[self.fractions.len() - 1];
            self.stages[0].kick = 0.5 * (last * prev + self.stages[0].tau);
        }
    }

    /// The stage set of a step of h, from the cache or rebuilt (the current
    /// one joins the cache if it may and there is room).
    fn set_for(&mut self, h: f64, prev: f64, cacheable: bool) {
        let old_key = self.timed.0.to_bits();
        if let Some(set) = self.cache.remove(&h.to_bits()) {
            let old = std::mem::replace(&mut self.stages, set);
            if self.timed_cacheable {
                self.cache.insert(old_key, old);
            } else {
                self.spare = Some(old);
            }
            self.timed_cacheable = true;
            return;
        }
        if self.timed_cacheable && self.cache.len() < self.cache_entries {
            let fresh = self.spare.take().unwrap_or_else(|| self.stages.clone());
            let old = std::mem::replace(&mut self.stages, fresh);
            self.cache.insert(old_key, old);
        }
        self.timed_cacheable = cacheable;
        self.rebuild(h, prev, !cacheable);
    }

    /// `once`: the set serves one step (a landing or its trials), and may
    /// take the faster, less exact rotations (`rotation`).
    fn rebuild(&mut self, h: f64, prev: f64, once: bool) {
        let ns = self.fractions.len();
        let n = self.omega.len();
        for i in 0..ns {
            let tau = self.fractions[i] * h;
            // the fused kick's length: half the stages either side of it, or
            // the drift-kick-drift kick before this drift
            let kick_len = match &self.dkd_kicks {
                Some(k) => i.checked_sub(1).map_or(0.0, |i| k[i] * h),
                None if i == 0 => 0.5 * (self.fractions[ns - 1] * prev + tau),
                None => 0.5 * (self.fractions[i - 1] * h + tau),
            };
            // compositions repeat their fractions (Suzuki's: two distinct
            // of five; Kahan-Li's drifts: five of ten): the rotation of an
            // earlier stage of the same length is copied, not recomputed
            let same = (0..i).find(|&j| self.fractions[j] == self.fractions[i]);
            let (done, rest) = self.stages.split_at_mut(i);
            let stage = &mut rest[0];
            stage.tau = tau;
            stage.pending = if self.dkd_kicks.is_some() { 0.0 } else { tau };
            stage.kick = kick_len;
            if !self.gamma.is_empty() {
                // a damped boundary: each mode's exact damped free flow
                // (`damped_stage`), forwards or backwards, in place
                for b in 0..stage.blocks.len() {
                    let (c, sn, cv) = match same {
                        Some(j) => (done[j].blocks[b].c, done[j].blocks[b].s, done[j].damp[b].cv),
                        None => damped_lanes(&self.omega, &self.gamma, b, tau),
                    };
                    (stage.blocks[b].c, stage.blocks[b].s) = (c, sn);
                    stage.damp[b].cv = cv;
                    if let Some(d) = stage.dblocks.get_mut(b) {
                        (d.0.c, d.0.s, d.1.cv) = (c, sn, cv);
                    }
                }
                continue;
            }
            for (b, blk) in stage.blocks.iter_mut().enumerate() {
                if let Some(j) = same {
                    let from = &done[j].blocks[b];
                    (blk.c, blk.s) = (from.c, from.s);
                    continue;
                }
                (blk.s, blk.c) = rotation(&self.omega, b, tau, n, once);
            }
        }
    }

    pub fn damped(&self) -> bool {
        !self.gm.is_empty()
    }

    pub fn stages(&self) -> usize {
        self.stages.len()
    }

    /// Between the stored velocity and the physical one: v = v~ +
    /// (tau_last/2M) f, f the forces at the state's time. `sign` = +1 to
    /// physical, -1 back.
    fn convert_pending(&self, model: &Model, s: &State, v: &mut [f64], sign: f64) {
        let tau_last = self.stages.last().unwrap().pending;
        for (j, ch) in model.chains.iter().enumerate() {
            let f = sign * 0.25 * tau_last * s.f[ch.last()];
            if f != 0.0 {
                for ((v, &p), &hm) in v.iter_mut().zip(&self.phi[j]).zip(&self.half_m) {
                    if hm > 0.0 {
                        *v += f * p / hm;
                    }
                }
            }
        }
    }

    pub fn export(&self, model: &Model, s: &State, out: &mut ModalState) {
        let n = out.q.len();
        self.modal_displacement(&mut out.q);
        for (o, (y, sv)) in out.v.iter_mut().zip(self.v.iter().zip(&self.scale_v)) {
            *o = y / sv;
        }
        self.convert_pending(model, s, &mut out.v[..n], 1.0);
    }

    pub fn import(&mut self, model: &Model, s: &State, from: &ModalState) {
        let n = from.q.len();
        for ((x, q), sq) in self.q.iter_mut().zip(&from.q).zip(&self.scale_q) {
            *x = q * sq;
        }
        let mut v = std::mem::take(&mut self.v);
        v[..n].copy_from_slice(&from.v);
        self.convert_pending(model, s, &mut v, -1.0);
        for (y, sv) in v.iter_mut().zip(&self.scale_v) {
            *y *= sv;
        }
        self.v = v;
    }

    /// Physical modal displacements, into `out`.
    pub fn modal_displacement(&self, out: &mut [f64]) {
        for (o, (x, sq)) in out.iter_mut().zip(self.q.iter().zip(&self.scale_q)) {
            *o = x / sq;
        }
    }

    pub fn pair(&self) -> (&[f64], &[f64]) {
        (&self.q, &self.v)
    }

    pub fn pair_mut(&mut self) -> (&mut Vec<f64>, &mut Vec<f64>) {
        (&mut self.q, &mut self.v)
    }

    /// The (step, previous step) the stages hold.
    pub fn timed(&self) -> (f64, f64) {
        self.timed
    }

    pub fn restore(&mut self, q: &[f64], v: &[f64]) {
        self.q.copy_from_slice(q);
        self.v.copy_from_slice(v);
    }

    pub fn tau(&self, stage: usize) -> f64 {
        self.stages[stage].tau
    }

    /// At rest at t = 0; the boundary forces (from `Scheme::init`) give the
    /// pending half kick of the stored pair.
    pub fn init(&mut self, model: &Model, s: &mut State) {
        self.q.fill(0.0);
        let mut v = std::mem::take(&mut self.v);
        v.fill(0.0);
        self.convert_pending(model, s, &mut v, -1.0);
        for (y, sv) in v.iter_mut().zip(&self.scale_v) {
            *y *= sv;
        }
        self.v = v;
        s.w_c.fill(0.0);
        s.wdot_c.fill(0.0);
        s.e_boundary = 0.0;
    }

    /// One stage's pass and the boundary contacts at its end. `exact`: the
    /// kick that opens the stage is given as each chain's impulse (the
    /// exact kicks of the graded methods, `Damping::kick`), and the kick
    /// that closes it is the caller's too: the contact velocities and the
    /// boundary energy are left at the drift's end, for the next kick or
    /// `close_exact`.
    pub fn advance_modes(
        &mut self,
        model: &Model,
        s: &mut State,
        stage: usize,
        damping: Option<&Damping>,
        exact: Option<&[f64]>,
    ) {
        let nc = model.chains.len();
        let kick = match exact {
            Some(impulse) => {
                self.f_old.copy_from_slice(impulse);
                1.0
            }
            None => {
                for (j, ch) in model.chains.iter().enumerate() {
                    self.f_old[j] = s.f[ch.last()];
                }
                self.stages[stage].kick
            }
        };
        let damped = self.damped();
        let e_partial = self.pass(stage, kick);
        for (j, ch) in model.chains.iter().enumerate() {
            let d = s.u[ch.last()] - self.acc_w[j] - model.gap[ch.last()];
            set_boundary_contact(model, s, j, d);
            self.f_old[j] = s.f[ch.last()];
            s.w_c[j] = self.acc_w[j];
        }
        if exact.is_some() {
            self.e_partial = e_partial;
            s.wdot_c[..nc].copy_from_slice(&self.acc_s[..nc]);
            s.e_boundary = e_partial;
            return;
        }
        // v = v~ + (tau/2M) f in closed form (see the module doc of `scheme`)
        let tau = self.stages[stage].pending;
        if let Some(d) = damping {
            self.damped_contacts(model, s, d, tau);
        }
        let mut e = e_partial;
        for j in 0..nc {
            let mut wd = self.acc_s[j];
            for i in 0..nc {
                wd += 0.5 * tau * self.p[(j, i)] * self.f_old[i];
                e += 0.125 * tau * tau * self.f_old[j] * self.f_old[i] * self.p[(j, i)];
            }
            e += 0.5 * tau * self.f_old[j] * self.acc_s[j];
            s.wdot_c[j] = wd;
        }
        s.e_boundary = e;
        if damped {
            self.p_boundary = self.power_with(0.5 * tau, &self.f_old);
        }
    }

    /// sum_k phi_i phi_j / M over the modes the contacts couple to (the
    /// mollified ones): the boundary's inverse mass at its contacts.
    pub fn gram(&self) -> &DMatrix<f64> {
        &self.p
    }

    /// Per chain, the impulse still pending in the stored pair at a step's
    /// start (the previous step's closing half kick, (tau/2) f with the
    /// forces in the state; none after a drift-kick-drift step), into
    /// `out`.
    pub fn pending_impulse(&self, model: &Model, s: &State, out: &mut [f64]) {
        let half = match self.dkd_kicks {
            Some(_) => 0.0,
            None => 0.5 * self.fractions[self.fractions.len() - 1] * self.timed.1,
        };
        for (o, ch) in out.iter_mut().zip(&model.chains) {
            *o = half * s.f[ch.last()];
        }
    }

    /// The contact velocities at the end of a step of exact kicks, after
    /// the closing kick passed `impulse` (per chain) to the boundary.
    pub fn close_velocity(&self, s: &mut State, impulse: &[f64]) {
        let nc = impulse.len();
        for j in 0..nc {
            let mut wd = self.acc_s[j];
            for (i, &ji) in impulse.iter().enumerate() {
                wd += self.p[(j, i)] * ji;
            }
            s.wdot_c[j] = wd;
        }
    }

    /// The end of a step of exact kicks, once the boundary forces at its
    /// end are in the state: the boundary's energy and dissipated power
    /// with the closing kick's `impulse` on the modes, and the stored pair
    /// made to hold as pending what `convert_pending` takes it to, (tau/2)
    /// f with those forces, the rest of the impulse passed to it (one pass
    /// over the modal velocities; a kick-drift-kick step only).
    pub fn close_exact(&mut self, model: &Model, s: &mut State, impulse: &[f64]) {
        let nc = impulse.len();
        let mut e = self.e_partial;
        for j in 0..nc {
            e += impulse[j] * self.acc_s[j];
            for i in 0..nc {
                e += 0.5 * impulse[j] * impulse[i] * self.p[(j, i)];
            }
        }
        s.e_boundary = e;
        if self.damped() {
            self.p_boundary = self.power_with(1.0, impulse);
        }
        let half = 0.5 * self.stages[self.stages.len() - 1].pending;
        let mut any = false;
        for (j, ch) in model.chains.iter().enumerate() {
            self.rest[j] = impulse[j] - half * s.f[ch.last()];
            any |= self.rest[j] != 0.0;
        }
        if !any {
            return;
        }
        for k in 0..self.v.len() {
            let mut x = 0.0;
            for (j, &c) in self.rest.iter().enumerate() {
                x += c * self.phi[j][k];
            }
            self.v[k] += x / self.scale_v[k];
        }
    }

    /// The damped modes' power sum gamma M v^2 with the impulses `scale`
    /// `forces` (per chain) on the stored velocities, v = v~ + phi J / M:
    /// a stage's closing half kick (`scale` tau/2, the forces in `f_old`)
    /// or an exact kick's impulses (`scale` 1). In closed form from the
    /// pass's sums for one chain, by a second pass for several.
    fn power_with(&self, scale: f64, forces: &[f64]) -> f64 {
        if self.phi.len() == 1 {
            let j = scale * forces[0];
            return self.acc_d + 2.0 * j * self.acc_g + j * j * self.p_const;
        }
        let half = 0.5 * scale;
        let mut p = 0.0;
        for k in 0..self.gm.len() {
            if self.half_m[k] == 0.0 {
                continue;
            }
            let mut x = 0.0;
            for (j, &f) in forces.iter().enumerate() {
                x += f * self.phi[j][k];
            }
            let v = self.v[k] / self.scale_v[k] + half * x / self.half_m[k];
            p += self.gm[k] * v * v;
        }
        p
    }

    /// Hunt-Crossley boundary contacts: F = F_el (1 + 3/2 alpha d') with
    /// d' the last granule's predicted speed minus the contact point's,
    /// acc_s + (tau/2) P F. At fixed overlaps F is linear in itself; one
    /// chain solves it exactly, several by Gauss-Seidel sweeps (P is a
    /// positive Gram matrix, so they converge).
    fn damped_contacts(&mut self, model: &Model, s: &mut State, d: &Damping, tau: f64) {
        let nc = model.chains.len();
        let alpha = d.boundary_closing(model, s, &mut self.v_pred);
        let (v_pred, acc_s, p) = (&self.v_pred, &self.acc_s, &self.p);
        let state: &State = s;
        crate::contact::gauss_seidel(&mut self.f_old, 1e-15, 100, |j, f| {
            let last = model.chains[j].last();
            let f_el = crate::contact::hertz_force(model.k[last], state.d[last]);
            if alpha[j] == 0.0 || f_el == 0.0 {
                return (f[j], Default::default());
            }
            let mut r = v_pred[j] - acc_s[j];
            for i in (0..nc).filter(|&i| i != j) {
                r -= 0.5 * tau * p[(j, i)] * f[i];
            }
            let g = 1.5 * alpha[j] * f_el;
            let fj = ((f_el + g * r) / (1.0 + g * 0.5 * tau * p[(j, j)])).max(0.0);
            (fj, Default::default())
        });
        for (j, ch) in model.chains.iter().enumerate() {
            s.f[ch.last()] = self.f_old[j];
        }
    }

    /// One stage's pass over the stored pair with the forces in `f_old`,
    /// kicked for `kick` (the stage's fused kick, or 1 when `f_old` holds
    /// impulses): the pass's energy sum (its other sums are left in `acc_*`).
    fn pass(&mut self, stage: usize, kick: f64) -> f64 {
        match (self.phi.len() == 1, self.damped()) {
            (true, false) => self.pass_single(stage, kick),
            (true, true) => self.pass_single_damped(stage, kick),
            (false, false) => self.pass_multi::<false>(stage, kick),
            (false, true) => self.pass_multi::<true>(stage, kick),
        }
    }

    /// Start the stored pair at the scheme's own equilibrium under the
    /// constant contact forces `forces`, and return the contact
    /// displacements there. A composition of exact rotations and kicks
    /// holds a mode still not at f/(M w^2) but at that times a factor of
    /// its stages (x cot x, x = w h/2, for Strang), so started from the
    /// continuous static solution every mode would ring at O((w h)^2).
    /// Each mode's step is an affine map of its own pair, x -> A x + b f:
    /// three probe steps through the real passes give A and b, and the
    /// fixed point x = (I - A)^-1 b f follows mode by mode (a mode whose
    /// map has no fixed point, w h at a multiple of 2 pi, keeps
    /// `fallback`, the continuous one).
    pub fn settle_static(&mut self, forces: &[f64], fallback: &ModalState) -> Vec<f64> {
        let n = fallback.q.len();
        let step = |me: &mut Self, q: f64, v: f64, f: &[f64]| {
            me.q.fill(q);
            me.v.fill(v);
            me.f_old.copy_from_slice(f);
            for stage in 0..me.stages.len() {
                me.pass(stage, me.stages[stage].kick);
            }
            (me.q[..n].to_vec(), me.v[..n].to_vec())
        };
        let zero = vec![0.0; forces.len()];
        let (bq, bv) = step(self, 0.0, 0.0, forces);
        let (a11, a21) = step(self, 1.0, 0.0, &zero);
        let (a12, a22) = step(self, 0.0, 1.0, &zero);
        self.q.fill(0.0);
        self.v.fill(0.0);
        for k in 0..n {
            let det = (1.0 - a11[k]) * (1.0 - a22[k]) - a12[k] * a21[k];
            let q = ((1.0 - a22[k]) * bq[k] + a12[k] * bv[k]) / det;
            let v = (a21[k] * bq[k] + (1.0 - a11[k]) * bv[k]) / det;
            if q.is_finite() && v.is_finite() && det.abs() > 1e-12 {
                self.q[k] = q;
                self.v[k] = v;
            } else {
                // the stored pair is normalised (`Block`)
                self.q[k] = fallback.q[k] * self.scale_q[k];
                self.v[k] = 0.0;
            }
        }
        self.f_old.copy_from_slice(forces);
        let mut q = vec![0.0; n];
        self.modal_displacement(&mut q);
        self.phi
            .iter()
            .map(|p| p.iter().zip(&q).map(|(p, q)| p * q).sum())
            .collect()
    }

    /// The pass's sums of one chain into the per-chain accumulators; returns
    /// the partial energy E' = (x^2 + y^2) / 2.
    fn keep_sums(&mut self, acc: &[f64x4]) -> f64 {
        self.acc_w[0] = acc[0].reduce_add();
        self.acc_s[0] = acc[1].reduce_add();
        0.5 * (acc[2].reduce_add() + acc[3].reduce_add())
    }

    fn pass_single_damped(&mut self, stage: usize, kick: f64) -> f64 {
        let kf = f64x4::splat(kick * self.f_old[0]);
        let (q, v) = modal_lanes(&mut self.q, &mut self.v, &self.f_old, &mut self.f_splat);
        let nb = q.len();
        let blocks = &self.stages[stage].dblocks[..nb];
        let acc = self.partials_d.run(q, v, blocks, |q, v, blocks| {
            pass_chunk_damped(q, v, blocks, kf)
        });
        self.acc_d = acc[4].reduce_add();
        self.acc_g = acc[5].reduce_add();
        self.keep_sums(&acc)
    }

    fn pass_single(&mut self, stage: usize, kick: f64) -> f64 {
        let kf = f64x4::splat(kick * self.f_old[0]);
        let (q, v) = modal_lanes(&mut self.q, &mut self.v, &self.f_old, &mut self.f_splat);
        let nb = q.len();
        let blocks = &self.stages[stage].blocks[..nb];
        let acc = self
            .partials
            .run(q, v, blocks, |q, v, blocks| pass_chunk(q, v, blocks, kf));
        self.keep_sums(&acc)
    }

    /// The same pass for several chains, four modes at a time: the blocks
    /// hold phi = 1, so the pass forms q, v once per mode and each chain
    /// adds its phi times them.
    fn pass_multi<const DAMPED: bool>(&mut self, stage: usize, kick: f64) -> f64 {
        let nc = self.phi.len();
        let kick = f64x4::splat(kick);
        let (q, v) = modal_lanes(&mut self.q, &mut self.v, &self.f_old, &mut self.f_splat);
        let nb = q.len();
        let blocks = &self.stages[stage].blocks[..nb];
        let cp = &self.chain_phi[..nb * nc];
        let f_old = &self.f_splat[..nc];
        let acc = &mut self.acc[..nc];
        acc.iter_mut().for_each(|a| *a = [f64x4::ZERO; 2]);
        let (mut ax, mut ay) = (f64x4::ZERO, f64x4::ZERO);
        for b in 0..nb {
            let k = &blocks[b];
            let phis = &cp[b * nc..(b + 1) * nc];
            let mut f = f64x4::ZERO;
            for (p, fj) in phis.iter().zip(f_old) {
                f = fj.mul_add(*p, f);
            }
            let (xo, yo) = (f64x4::from(q[b]), f64x4::from(v[b]));
            let yh = (kick * f).mul_add(k.gy, yo);
            // a damped mode's velocity decays by its own factor
            let cv = if DAMPED {
                self.stages[stage].damp[b].cv
            } else {
                k.c
            };
            let xn = k.c.mul_add(xo, k.s * yh);
            let yn = cv.mul_add(yh, -(k.s * xo));
            q[b] = xn.to_array();
            v[b] = yn.to_array();
            let (qn, vn) = (k.gx * xn, k.gy * yn);
            for (p, a) in phis.iter().zip(acc.iter_mut()) {
                a[0] = p.mul_add(qn, a[0]);
                a[1] = p.mul_add(vn, a[1]);
            }
            ax = xn.mul_add(xn, ax);
            ay = yn.mul_add(yn, ay);
        }
        for (j, a) in acc.iter().enumerate() {
            self.acc_w[j] = a[0].reduce_add();
            self.acc_s[j] = a[1].reduce_add();
        }
        0.5 * (ax.reduce_add() + ay.reduce_add())
    }
}

/// One stage of a damped boundary: the modes' exact damped free flow over
/// tau (`special::free_flow`; tau < 0 in Yoshida's middle stage, where the
/// flow grows by e^(zeta w |tau|)).
fn damped_stage(set: &ModalSet, tau: f64, prev: f64, gx: &[f64], gy: &[f64], nc: usize) -> Stage {
    let n = set.len();
    let (mut c, mut cv, mut sn) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for k in 0..n {
        let w = set.omega[k];
        let f = free_flow(w, set.gamma[k], tau);
        c.push(f.cq);
        cv.push(f.cv);
        // w s = ws / w (both w e^(-sigma tau) S)
        sn.push(w * f.s);
    }
    let mut g = set.gamma.clone();
    // gamma gy of chain 0 (gy = phi_0 / sqrt(M) for one chain)
    let mut gp: Vec<f64> = set
        .gamma
        .iter()
        .zip(&set.phi[0])
        .zip(&set.mass)
        .map(|((g, p), m)| g * p / m.sqrt())
        .collect();
    pad(&mut c, 1.0);
    pad(&mut cv, 1.0);
    for v in [&mut sn, &mut g, &mut gp] {
        pad(v, 0.0);
    }
    let nb = c.len() / LANES;
    let blocks: Vec<Block> = (0..nb)
        .map(|b| {
            let lane = |v: &[f64]| lanes(v, b);
            Block {
                c: lane(&c),
                s: lane(&sn),
                gx: lane(gx),
                gy: lane(gy),
            }
        })
        .collect();
    let damp: Vec<DampBlock> = (0..nb)
        .map(|b| DampBlock {
            cv: lanes(&cv, b),
            g: lanes(&g, b),
            gp: lanes(&gp, b),
        })
        .collect();
    let dblocks = if nc == 1 {
        blocks.iter().copied().zip(damp.iter().copied()).collect()
    } else {
        Vec::new()
    };
    Stage {
        tau,
        pending: tau,
        kick: 0.5 * (prev + tau),
        blocks,
        dblocks,
        damp,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The one-step rotations against libm's sin and cos: within 2 ulp of
    /// the larger of |value| and 1e-300, over angles from 1e-8 to 6e4 rad;
    /// cached sets, lanes past the vector range and the padding (0 and 1)
    /// are libm's exactly.
    #[test]
    fn rotations_match_libm() {
        let omega: Vec<f64> = (0..4096)
            .map(|i| {
                let f = f64::from(i);
                1e-8 * 10f64.powf(12.3 * f / 4096.0) * (1.0 + 0.37 * f64::from(i % 7))
            })
            .collect();
        let n = omega.len();
        let mut worst: f64 = 0.0;
        for tau in [1.0, -0.6, 0.013] {
            for b in 0..n / LANES {
                let (s, c) = rotation(&omega, b, tau, n, true);
                let (sc, cc) = rotation(&omega, b, tau, n, false);
                let (s, c, sc, cc) = (s.to_array(), c.to_array(), sc.to_array(), cc.to_array());
                for l in 0..LANES {
                    let (es, ec) = (omega[b * LANES + l] * tau).sin_cos();
                    assert_eq!((sc[l], cc[l]), (es, ec));
                    for (got, want) in [(s[l], es), (c[l], ec)] {
                        let ulp = f64::EPSILON * want.abs().max(1e-300);
                        worst = worst.max((got - want).abs() / ulp);
                    }
                }
            }
        }
        assert!(worst <= 2.0, "{worst} ulp");
        let (s, c) = rotation(&[3e5, 1.0], 0, 1.0, 2, true);
        assert_eq!(s.to_array()[0], 3e5f64.sin());
        assert_eq!(c.to_array()[0], 3e5f64.cos());
        assert_eq!((s.to_array()[3], c.to_array()[3]), (0.0, 1.0));
    }
}
