//! The paper's scheme, done efficiently: the boundary force is held linear
//! over a step (first-order hold), each mode is advanced exactly under it
//! (Duhamel), and the unknown end-of-step force solves a scalar equation per
//! chain whose modal sum D is precomputed - so the implicit solve costs O(1).
//!
//! Stored pair: (q~, v~) = the new modal state without the end-of-step force,
//! so q = q~ + a1 f, v = v~ + b1 f with f = sum_j F_j phi_j; the correction
//! is folded into the next step's pass (coefficients alpha, beta below).

use nalgebra::DMatrix;
use wide::f64x4;

use super::damping::Damping;
use super::parallel::{parallel, Partials};
use super::{solve_boundary, BoundaryClosing, SolveStats};
use crate::boundary::{ModalSet, ModalState};
use crate::error::RunError;
use crate::model::Model;
use crate::simd::{lanes, modal_lanes, pad, padded, LANES};
use crate::solver::Solver;
use crate::special::{damped_step, one_minus_cos_over_x2, one_minus_sinc_over_x2, sinc};
use crate::state::State;

/// Per-mode coefficients, LANES modes at a time: one stream through memory
/// instead of eight. (Separate arrays of a power-of-two length start at the
/// same offset within a page and evict each other from L1; interleaving them
/// made the pass ~6x faster.)
///
/// The stored pair is energy-normalised, x = sqrt(M) w q~, y = sqrt(M) v~:
/// the free rotation is then [[c, s], [-s, c]] (one sine instead of sin/w
/// and w sin), the energy 0.5 (x^2 + y^2) needs no coefficient, and eight
/// coefficients (64 B) a mode replace ten.
///
/// One chain: a, b = sqrt(M) (w alpha, beta) phi (the force's reach), gx,
/// gy = phi / (sqrt(M) (w, 1)) (the contact sums), rx, ry = sqrt(M) (w a1,
/// b1) phi (the pending correction, for the energy). Several chains: the
/// same with phi = 1, each chain's phi in `chain_phi`.
#[derive(Clone, Copy, Default)]
#[repr(C, align(32))]
struct Block {
    c: f64x4,
    /// sin(wh) (undamped), or w s of the damped free flow (= ws / w)
    s: f64x4,
    a: f64x4,
    b: f64x4,
    gx: f64x4,
    gy: f64x4,
    rx: f64x4,
    ry: f64x4,
}

/// The damped modes' extra coefficients (only when the boundary
/// dissipates): the velocity's own decay, gamma for the dissipated power
/// gamma M v^2 = gamma y^2, and gamma ry (chain 0) for its cross term with
/// the pending correction y = y~ + ry f.
#[derive(Clone, Copy, Default)]
#[repr(C, align(32))]
struct DampBlock {
    cv: f64x4,
    g: f64x4,
    gr: f64x4,
}

pub struct Iterative {
    /// The stored pair (x~, y~) (see `Block`), padded to whole lanes.
    q: Vec<f64>,
    v: Vec<f64>,
    /// sqrt(M) w and sqrt(M) per mode: physical pair = stored / scale
    /// (padded with 1).
    scale_q: Vec<f64>,
    scale_v: Vec<f64>,
    tol: f64,
    max_it: u32,
    pub stats: SolveStats,
    blocks: Vec<Block>,
    /// several chains: phi of chain j for block b at `chain_phi[b * chains + j]`
    chain_phi: Vec<f64x4>,
    /// per chain: partial sums w, t, r of a multi-chain pass, and the force
    acc: Vec<[f64x4; 3]>,
    f_splat: Vec<f64x4>,
    /// Pending-correction coefficients (q = q~ + a1 f, v = v~ + b1 f) and the
    /// participations, per mode: needed outside the pass (init, field).
    a1: Vec<f64>,
    b1: Vec<f64>,
    phi: Vec<Vec<f64>>,
    /// sum_k phi_i phi_j a1, sum phi_i phi_j b1, sum M phi_i phi_j (b1^2 + w^2 a1^2)
    d: DMatrix<f64>,
    b: DMatrix<f64>,
    qq: DMatrix<f64>,
    // per-chain scratch, and the boundary contacts' Hertz constants
    kb: Vec<f64>,
    closing: BoundaryClosing,
    overlap: Vec<f64>,
    f_old: Vec<f64>,
    f_new: Vec<f64>,
    x: Vec<f64>,
    acc_w: Vec<f64>,
    acc_t: Vec<f64>,
    acc_r: Vec<f64>,
    /// chunked sums of a single-chain pass (`scheme::parallel`)
    partials: Partials<6>,
    /// Boundary dissipation (empty when the boundary is undamped): per
    /// block, and per mode gamma M for the multi-chain power.
    damp: Vec<DampBlock>,
    dblocks: Vec<(Block, DampBlock)>,
    gm: Vec<f64>,
    acc_d: f64,
    acc_g: f64,
    partials_d: Partials<8>,
    /// sum gamma M b1^2 phi^2 (chain 0), and the dissipated power at the
    /// end of the last step.
    p_const: f64,
    pub p_boundary: f64,
}

/// The single-chain pass over some modes: the new pair, and the partial
/// sums of phi q, phi v, x^2, y^2 and the two halves of r (see
/// `advance_modes`). Each sum has its own accumulator: one fused
/// multiply-add a step on each loop-carried chain.
#[inline(always)]
fn pass_chunk(
    q: &mut [[f64; LANES]],
    v: &mut [[f64; LANES]],
    blocks: &[Block],
    f0: f64x4,
) -> [f64x4; 6] {
    let mut acc = [f64x4::ZERO; 6];
    for b in 0..q.len() {
        let k = &blocks[b];
        let (xo, yo) = (f64x4::from(q[b]), f64x4::from(v[b]));
        let xn = k.c.mul_add(xo, k.s.mul_add(yo, k.a * f0));
        let yn = k.c.mul_add(yo, k.s.mul_neg_add(xo, k.b * f0));
        q[b] = xn.to_array();
        v[b] = yn.to_array();
        acc[0] = k.gx.mul_add(xn, acc[0]);
        acc[1] = k.gy.mul_add(yn, acc[1]);
        acc[2] = xn.mul_add(xn, acc[2]);
        acc[3] = yn.mul_add(yn, acc[3]);
        acc[4] = k.rx.mul_add(xn, acc[4]);
        acc[5] = k.ry.mul_add(yn, acc[5]);
    }
    acc
}

/// The damped single-chain pass: as `pass_chunk` with the velocity's own
/// decay cv, and the sums of gamma y~^2 and gamma ry y~ for the dissipated
/// power.
#[inline(always)]
fn pass_chunk_damped(
    q: &mut [[f64; LANES]],
    v: &mut [[f64; LANES]],
    blocks: &[(Block, DampBlock)],
    f0: f64x4,
) -> [f64x4; 8] {
    let mut acc = [f64x4::ZERO; 8];
    for b in 0..q.len() {
        let (k, d) = &blocks[b];
        let (xo, yo) = (f64x4::from(q[b]), f64x4::from(v[b]));
        let xn = k.c.mul_add(xo, k.s.mul_add(yo, k.a * f0));
        let yn = d.cv.mul_add(yo, k.s.mul_neg_add(xo, k.b * f0));
        q[b] = xn.to_array();
        v[b] = yn.to_array();
        acc[0] = k.gx.mul_add(xn, acc[0]);
        acc[1] = k.gy.mul_add(yn, acc[1]);
        acc[2] = xn.mul_add(xn, acc[2]);
        acc[3] = yn.mul_add(yn, acc[3]);
        acc[4] = k.rx.mul_add(xn, acc[4]);
        acc[5] = k.ry.mul_add(yn, acc[5]);
        acc[6] = d.g.mul_add(yn * yn, acc[6]);
        acc[7] = d.gr.mul_add(yn, acc[7]);
    }
    acc
}

impl Iterative {
    pub fn new(model: &Model, solver: &Solver, set: &ModalSet, h: f64) -> Self {
        let n = set.len();
        let nc = model.chains.len();
        // Per-mode coefficients (unnormalised), built here and kept only as
        // blocks.
        let mut c = Vec::with_capacity(n);
        let mut sn = Vec::with_capacity(n);
        let mut alpha = Vec::with_capacity(n);
        let mut beta = Vec::with_capacity(n);
        // threads (a pool) only for the single-chain pass the boundary takes:
        // several chains' passes stay on one thread
        let damped = !set.gamma.is_empty();
        let pass_threads = |used: bool| {
            if used && nc == 1 {
                parallel(n, solver.threads)
            } else {
                1
            }
        };
        let mut me = Iterative {
            q: vec![0.0; padded(n)],
            v: vec![0.0; padded(n)],
            scale_q: Vec::with_capacity(n),
            scale_v: Vec::with_capacity(n),
            tol: solver.iteration_tolerance,
            max_it: solver.max_iterations,
            stats: SolveStats::default(),
            blocks: Vec::new(),
            chain_phi: Vec::new(),
            acc: vec![[f64x4::ZERO; 3]; nc],
            f_splat: vec![f64x4::ZERO; nc],
            a1: Vec::with_capacity(n),
            b1: Vec::with_capacity(n),
            phi: set.phi.clone(),
            d: DMatrix::zeros(nc, nc),
            b: DMatrix::zeros(nc, nc),
            qq: DMatrix::zeros(nc, nc),
            kb: model.chains.iter().map(|c| model.k[c.last()]).collect(),
            closing: BoundaryClosing::new(nc),
            overlap: vec![0.0; nc],
            f_old: vec![0.0; nc],
            f_new: vec![0.0; nc],
            x: vec![0.0; nc],
            acc_w: vec![0.0; nc],
            acc_t: vec![0.0; nc],
            acc_r: vec![0.0; nc],
            partials: Partials::new(padded(n) / LANES, pass_threads(!damped)),
            damp: Vec::new(),
            dblocks: Vec::new(),
            gm: Vec::new(),
            acc_d: 0.0,
            acc_g: 0.0,
            partials_d: Partials::new(padded(n) / LANES, pass_threads(damped)),
            p_const: 0.0,
            p_boundary: 0.0,
        };
        let mut cv = Vec::with_capacity(if damped { n } else { 0 });
        let mut gamma = Vec::with_capacity(if damped { n } else { 0 });
        for k in 0..n {
            let (w, m) = (set.omega[k], set.mass[k]);
            // every mode set is of sine modes on a held boundary: w > 0, so
            // the normalisation sqrt(M) w is invertible
            assert!(w > 0.0 && m > 0.0, "mode {k}: w = {w}, M = {m}");
            let (a1, b1) = if damped {
                // the exact damped step (`special::damped_step`): q and v decay apart
                let g = set.gamma[k];
                let st = damped_step(w, g, m, h);
                let f = st.free;
                c.push(f.cq);
                cv.push(f.cv);
                // w s = ws / w (both w e^(-sigma h) S)
                sn.push(w * f.s);
                alpha.push(f.cq * st.a1 + f.s * st.b1 + st.a0);
                beta.push(-f.ws * st.a1 + f.cv * st.b1 + st.b0);
                me.gm.push(g * m);
                gamma.push(g);
                me.p_const += g * m * st.b1 * st.b1 * set.phi[0][k] * set.phi[0][k];
                (st.a1, st.b1)
            } else {
                let x = w * h;
                let ck = x.cos();
                let sc = sinc(x);
                let (gg0, gg1) = (one_minus_cos_over_x2(x), one_minus_sinc_over_x2(x));
                let a1 = h * h / m * gg1;
                let a0 = h * h / m * (gg0 - gg1);
                let b1 = h / m * gg0;
                let b0 = h / m * (sc - gg0);
                let swk = h * sc;
                let wsk = w * w * h * sc;
                c.push(ck);
                sn.push(x.sin());
                alpha.push(ck * a1 + swk * b1 + a0);
                beta.push(-wsk * a1 + ck * b1 + b0);
                (a1, b1)
            };
            me.a1.push(a1);
            me.b1.push(b1);
            me.scale_q.push(m.sqrt() * w);
            me.scale_v.push(m.sqrt());
            for j in 0..nc {
                let p = set.phi[j][k];
                for i in 0..nc {
                    let pp = p * set.phi[i][k];
                    me.d[(j, i)] += pp * a1;
                    me.b[(j, i)] += pp * b1;
                    me.qq[(j, i)] += pp * m * (b1 * b1 + w * w * a1 * a1);
                }
            }
        }
        // one chain: its phi folded into the coefficients; several: phi = 1
        let p0 = |k: usize| if nc == 1 { set.phi[0][k] } else { 1.0 };
        let mode = |k: usize| {
            let (sq, sv) = (me.scale_q[k], me.scale_v[k]);
            let p = p0(k);
            [
                c[k],
                sn[k],
                sq * alpha[k] * p,
                sv * beta[k] * p,
                p / sq,
                p / sv,
                sq * me.a1[k] * p,
                sv * me.b1[k] * p,
            ]
        };
        let per_mode: Vec<[f64; 8]> = (0..n).map(mode).collect();
        let nb = padded(n) / LANES;
        me.blocks = (0..nb)
            .map(|b| {
                // padding: inert modes (c = 1, the rest 0)
                let lane = |i: usize| {
                    let mut l = [if i == 0 { 1.0 } else { 0.0 }; LANES];
                    for (j, x) in l.iter_mut().enumerate() {
                        if let Some(m) = per_mode.get(b * LANES + j) {
                            *x = m[i];
                        }
                    }
                    f64x4::from(l)
                };
                Block {
                    c: lane(0),
                    s: lane(1),
                    a: lane(2),
                    b: lane(3),
                    gx: lane(4),
                    gy: lane(5),
                    rx: lane(6),
                    ry: lane(7),
                }
            })
            .collect();
        for v in [&mut me.a1, &mut me.b1] {
            pad(v, 0.0);
        }
        for v in [&mut me.scale_q, &mut me.scale_v] {
            pad(v, 1.0);
        }
        for v in me.phi.iter_mut() {
            pad(v, 0.0);
        }
        if damped {
            // gamma ry of chain 0 (ry = sqrt(M) b1 phi_0)
            let mut gr: Vec<f64> = (0..n)
                .map(|k| gamma[k] * me.scale_v[k] * me.b1[k] * set.phi[0][k])
                .collect();
            pad(&mut cv, 1.0);
            pad(&mut gr, 0.0);
            pad(&mut gamma, 0.0);
            pad(&mut me.gm, 0.0);
            me.damp = (0..nb)
                .map(|b| DampBlock {
                    cv: lanes(&cv, b),
                    g: lanes(&gamma, b),
                    gr: lanes(&gr, b),
                })
                .collect();
        }
        if damped && nc == 1 {
            me.dblocks = me
                .blocks
                .iter()
                .copied()
                .zip(me.damp.iter().copied())
                .collect();
        }
        if nc > 1 {
            me.chain_phi = (0..nb * nc)
                .map(|i| lanes(&me.phi[i % nc], i / nc))
                .collect();
        }
        me
    }

    pub fn damped(&self) -> bool {
        !self.damp.is_empty()
    }

    pub fn init(&mut self, model: &Model, s: &mut State) {
        // at rest; the boundary force at t = 0 (from `Scheme::init`; zero
        // unless a scene starts in contact) goes into the pending correction
        self.import(model, s, &ModalState::zeros(self.a1.len()));
        s.w_c.fill(0.0);
        s.wdot_c.fill(0.0);
        s.e_boundary = 0.0;
    }

    /// f_k = sum_j F_j phi_j(k) of the forces at the state's time.
    fn modal_force(&self, k: usize) -> f64 {
        (0..self.phi.len())
            .map(|j| self.f_old[j] * self.phi[j][k])
            .sum()
    }

    pub fn import(&mut self, model: &Model, s: &State, from: &ModalState) {
        for (j, ch) in model.chains.iter().enumerate() {
            self.f_old[j] = s.f[ch.last()];
        }
        for k in 0..from.q.len() {
            let f = self.modal_force(k);
            self.q[k] = (from.q[k] - self.a1[k] * f) * self.scale_q[k];
            self.v[k] = (from.v[k] - self.b1[k] * f) * self.scale_v[k];
        }
    }

    pub fn export(&self, _s: &State, out: &mut ModalState) {
        let n = out.q.len();
        for k in 0..n {
            // f_old is the force at the state's time: the last one solved
            let f = self.modal_force(k);
            out.q[k] = self.q[k] / self.scale_q[k] + self.a1[k] * f;
            out.v[k] = self.v[k] / self.scale_v[k] + self.b1[k] * f;
        }
    }

    pub fn pair(&self) -> (&[f64], &[f64]) {
        (&self.q, &self.v)
    }

    pub fn restore(&mut self, model: &Model, s: &State, q: &[f64], v: &[f64], stats: SolveStats) {
        self.q.copy_from_slice(q);
        self.v.copy_from_slice(v);
        for (j, ch) in model.chains.iter().enumerate() {
            self.f_old[j] = s.f[ch.last()];
        }
        self.stats = stats;
    }

    pub fn modal_displacement(&self, _s: &State, out: &mut [f64]) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.q[k] / self.scale_q[k] + self.a1[k] * self.modal_force(k);
        }
    }

    pub fn advance_modes(
        &mut self,
        model: &Model,
        s: &mut State,
        damping: Option<&Damping>,
    ) -> Result<(), RunError> {
        let nc = model.chains.len();
        for (j, ch) in model.chains.iter().enumerate() {
            self.f_old[j] = s.f[ch.last()];
        }
        let damped = !self.damp.is_empty();
        let e_partial = match (nc == 1, damped) {
            (true, false) => self.pass_single(),
            (true, true) => self.pass_single_damped(),
            (false, false) => self.pass_multi::<false>(),
            (false, true) => self.pass_multi::<true>(),
        };
        for (j, ch) in model.chains.iter().enumerate() {
            self.x[j] = s.u[ch.last()] - self.acc_w[j] - model.gap[ch.last()];
        }
        self.solve_contacts(model, s, damping)?;
        // Observables at t + h in closed form (see module doc).
        let mut e = e_partial;
        for j in 0..nc {
            let fj = self.f_new[j];
            let mut wc = self.acc_w[j];
            let mut wd = self.acc_t[j];
            for i in 0..nc {
                wc += self.d[(j, i)] * self.f_new[i];
                wd += self.b[(j, i)] * self.f_new[i];
                e += 0.5 * fj * self.f_new[i] * self.qq[(j, i)];
            }
            e += fj * self.acc_r[j];
            s.w_c[j] = wc;
            s.wdot_c[j] = wd;
        }
        s.e_boundary = e;
        if damped {
            self.p_boundary = self.dissipated_power();
        }
        self.f_old.copy_from_slice(&self.f_new);
        Ok(())
    }

    /// sum gamma M v^2 at the step's end, v = v~ + b1 f_new: in closed form
    /// from the pass's sums for one chain, by a second pass for several.
    fn dissipated_power(&self) -> f64 {
        let nc = self.phi.len();
        if nc == 1 {
            let f = self.f_new[0];
            return self.acc_d + 2.0 * f * self.acc_g + f * f * self.p_const;
        }
        let mut p = 0.0;
        for k in 0..self.gm.len() {
            let mut f = 0.0;
            for j in 0..nc {
                f += self.f_new[j] * self.phi[j][k];
            }
            let v = self.v[k] / self.scale_v[k] + self.b1[k] * f;
            p += self.gm[k] * v * v;
        }
        p
    }

    /// The pass's sums of one chain into the per-chain accumulators; returns
    /// the partial energy E' = (x^2 + y^2) / 2.
    fn keep_sums(&mut self, acc: &[f64x4]) -> f64 {
        self.acc_w[0] = acc[0].reduce_add();
        self.acc_t[0] = acc[1].reduce_add();
        self.acc_r[0] = acc[4].reduce_add() + acc[5].reduce_add();
        0.5 * (acc[2].reduce_add() + acc[3].reduce_add())
    }

    /// `pass_single` for a damped boundary.
    fn pass_single_damped(&mut self) -> f64 {
        let f0 = f64x4::splat(self.f_old[0]);
        let (q, v) = modal_lanes(&mut self.q, &mut self.v, &self.f_old, &mut self.f_splat);
        let nb = q.len();
        let acc = self
            .partials_d
            .run(q, v, &self.dblocks[..nb], |q, v, blocks| {
                pass_chunk_damped(q, v, blocks, f0)
            });
        self.acc_d = acc[6].reduce_add();
        self.acc_g = acc[7].reduce_add();
        self.keep_sums(&acc)
    }

    /// One pass for a single chain; returns the partial energy E'.
    fn pass_single(&mut self) -> f64 {
        let f0 = f64x4::splat(self.f_old[0]);
        let (q, v) = modal_lanes(&mut self.q, &mut self.v, &self.f_old, &mut self.f_splat);
        let nb = q.len();
        let acc = self.partials.run(q, v, &self.blocks[..nb], |q, v, blocks| {
            pass_chunk(q, v, blocks, f0)
        });
        self.keep_sums(&acc)
    }

    /// The same pass for several chains on one boundary, four modes at a
    /// time like the single-chain pass: the blocks hold phi = 1, so the
    /// pass forms q, v and r = M (b1 v + w^2 a1 q) once per mode and each
    /// chain adds its phi times them (one coefficient a chain).
    fn pass_multi<const DAMPED: bool>(&mut self) -> f64 {
        let nc = self.phi.len();
        let (q, v) = modal_lanes(&mut self.q, &mut self.v, &self.f_old, &mut self.f_splat);
        let nb = q.len();
        let blocks = &self.blocks[..nb];
        let cp = &self.chain_phi[..nb * nc];
        let f_old = &self.f_splat[..nc];
        let acc = &mut self.acc[..nc];
        acc.iter_mut().for_each(|a| *a = [f64x4::ZERO; 3]);
        let (mut ax, mut ay) = (f64x4::ZERO, f64x4::ZERO);
        for b in 0..nb {
            let k = &blocks[b];
            let phis = &cp[b * nc..(b + 1) * nc];
            let mut f = f64x4::ZERO;
            for (p, fj) in phis.iter().zip(f_old) {
                f = fj.mul_add(*p, f);
            }
            let (xo, yo) = (f64x4::from(q[b]), f64x4::from(v[b]));
            // a damped mode's velocity decays by its own factor
            let cv = if DAMPED { self.damp[b].cv } else { k.c };
            let xn = k.c.mul_add(xo, k.s.mul_add(yo, k.a * f));
            let yn = cv.mul_add(yo, k.s.mul_neg_add(xo, k.b * f));
            q[b] = xn.to_array();
            v[b] = yn.to_array();
            let (qn, vn) = (k.gx * xn, k.gy * yn);
            let r = k.rx.mul_add(xn, k.ry * yn);
            for (p, a) in phis.iter().zip(acc.iter_mut()) {
                a[0] = p.mul_add(qn, a[0]);
                a[1] = p.mul_add(vn, a[1]);
                a[2] = p.mul_add(r, a[2]);
            }
            ax = xn.mul_add(xn, ax);
            ay = yn.mul_add(yn, ay);
        }
        for (j, a) in acc.iter().enumerate() {
            self.acc_w[j] = a[0].reduce_add();
            self.acc_t[j] = a[1].reduce_add();
            self.acc_r[j] = a[2].reduce_add();
        }
        0.5 * (ax.reduce_add() + ay.reduce_add())
    }

    /// End-of-step boundary forces (`contact::solve_contacts`), with D the
    /// precomputed modal compliance.
    fn solve_contacts(
        &mut self,
        model: &Model,
        s: &mut State,
        damping: Option<&Damping>,
    ) -> Result<(), RunError> {
        self.f_new.copy_from_slice(&self.f_old);
        // the contact point's end velocity is acc_t + B F (see `advance_modes`)
        let acc_t = &self.acc_t;
        let closing = damping.map(|d| self.closing.closing(model, s, d, |j| acc_t[j], &self.b));
        solve_boundary(
            model,
            s,
            &self.d,
            &self.x,
            &self.kb,
            &mut self.f_new,
            &mut self.overlap,
            closing,
            (self.tol, self.max_it),
            &mut self.stats,
        )
    }
}
