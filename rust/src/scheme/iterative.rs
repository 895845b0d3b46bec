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

use super::parallel::{parallel, Partials};
use super::{solve_boundary, SolveStats};
use crate::boundary::ModalSet;
use crate::error::RunError;
use crate::model::Model;
use crate::simd::{lanes, modal_lanes, pad, padded, LANES};
use crate::solver::Solver;
use crate::state::{ModalState, State};

/// Per-mode coefficients, LANES modes at a time: one stream through memory
/// instead of ten. (Ten separate arrays of a power-of-two length start at the
/// same offset within a page and evict each other from L1; interleaving them
/// made the pass ~6x faster.)
#[derive(Clone, Copy, Default)]
#[repr(C, align(32))]
struct Block {
    c: f64x4,
    sw: f64x4,
    /// -w sin(wh)
    nws: f64x4,
    alpha: f64x4,
    beta: f64x4,
    half_m: f64x4,
    half_mw2: f64x4,
    /// chain 0: phi, M b1 phi, M w^2 a1 phi
    phi: f64x4,
    rb: f64x4,
    ra: f64x4,
}

/// The damped modes' extra coefficients (only when the boundary
/// dissipates): the velocity's own decay, gamma M for the dissipated power
/// gamma M v^2, and gamma M b1 phi (chain 0) for its cross term with the
/// pending correction v = v~ + b1 f.
#[derive(Clone, Copy, Default)]
#[repr(C, align(32))]
struct DampBlock {
    cv: f64x4,
    gm: f64x4,
    gb: f64x4,
}

/// Per-chain coefficients of four modes, for several chains: chain j of
/// block b at `chain_blocks[b * chains + j]`.
#[derive(Clone, Copy, Default)]
#[repr(C, align(32))]
struct ChainBlock {
    phi: f64x4,
    rb: f64x4,
    ra: f64x4,
}

pub struct Iterative {
    /// The stored pair (q~, v~), padded to whole lanes.
    q: Vec<f64>,
    v: Vec<f64>,
    tol: f64,
    max_it: u32,
    pub stats: SolveStats,
    blocks: Vec<Block>,
    chain_blocks: Vec<ChainBlock>,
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
    overlap: Vec<f64>,
    f_old: Vec<f64>,
    f_new: Vec<f64>,
    x: Vec<f64>,
    acc_w: Vec<f64>,
    acc_t: Vec<f64>,
    acc_r: Vec<f64>,
    /// chunked sums of a single-chain pass (`scheme::parallel`)
    partials: Partials<4>,
    /// Boundary dissipation (empty when the boundary is undamped): per
    /// block, and per mode gamma M and b1 for the multi-chain power.
    damp: Vec<DampBlock>,
    dblocks: Vec<(Block, DampBlock)>,
    gm: Vec<f64>,
    acc_d: f64,
    acc_g: f64,
    partials_d: Partials<6>,
    /// sum gamma M b1^2 phi^2 (chain 0), and the dissipated power at the
    /// end of the last step.
    p_const: f64,
    pub p_boundary: f64,
}

/// The single-chain pass over some modes: the new pair, and the partial
/// sums of phi q, phi v, the energy E' and r (see `advance_modes`).
#[inline(always)]
fn pass_chunk(
    q: &mut [[f64; LANES]],
    v: &mut [[f64; LANES]],
    blocks: &[Block],
    f0: f64x4,
) -> [f64x4; 4] {
    let (mut aw, mut at, mut ae, mut ar) = (f64x4::ZERO, f64x4::ZERO, f64x4::ZERO, f64x4::ZERO);
    for b in 0..q.len() {
        let k = &blocks[b];
        let (qo, vo) = (f64x4::from(q[b]), f64x4::from(v[b]));
        // fused multiply-adds: fewer roundings and half the operations
        let f = f0 * k.phi;
        let qn = k.c.mul_add(qo, k.sw.mul_add(vo, k.alpha * f));
        let vn = k.c.mul_add(vo, k.nws.mul_add(qo, k.beta * f));
        q[b] = qn.to_array();
        v[b] = vn.to_array();
        aw = k.phi.mul_add(qn, aw);
        at = k.phi.mul_add(vn, at);
        ae = k.half_m.mul_add(vn * vn, k.half_mw2.mul_add(qn * qn, ae));
        ar = k.rb.mul_add(vn, k.ra.mul_add(qn, ar));
    }
    [aw, at, ae, ar]
}

/// The damped single-chain pass: as `pass_chunk` with the velocity's own
/// decay cv, and the sums of gamma M v~^2 and gamma M b1 phi v~ for the
/// dissipated power.
#[inline(always)]
fn pass_chunk_damped(
    q: &mut [[f64; LANES]],
    v: &mut [[f64; LANES]],
    blocks: &[(Block, DampBlock)],
    f0: f64x4,
) -> [f64x4; 6] {
    let (mut aw, mut at, mut ae, mut ar) = (f64x4::ZERO, f64x4::ZERO, f64x4::ZERO, f64x4::ZERO);
    let (mut ad, mut ag) = (f64x4::ZERO, f64x4::ZERO);
    for b in 0..q.len() {
        let (k, d) = &blocks[b];
        let (qo, vo) = (f64x4::from(q[b]), f64x4::from(v[b]));
        let f = f0 * k.phi;
        let qn = k.c.mul_add(qo, k.sw.mul_add(vo, k.alpha * f));
        let vn = d.cv.mul_add(vo, k.nws.mul_add(qo, k.beta * f));
        q[b] = qn.to_array();
        v[b] = vn.to_array();
        aw = k.phi.mul_add(qn, aw);
        at = k.phi.mul_add(vn, at);
        ae = k.half_m.mul_add(vn * vn, k.half_mw2.mul_add(qn * qn, ae));
        ar = k.rb.mul_add(vn, k.ra.mul_add(qn, ar));
        ad = d.gm.mul_add(vn * vn, ad);
        ag = d.gb.mul_add(vn, ag);
    }
    [aw, at, ae, ar, ad, ag]
}

/// (1 - cos x)/x^2, free of cancellation.
fn g0(x: f64) -> f64 {
    if x < 1e-8 {
        0.5
    } else {
        let s = (0.5 * x).sin();
        2.0 * s * s / (x * x)
    }
}

/// (1 - sin x / x)/x^2; its direct form loses all digits as x -> 0.
fn g1(x: f64) -> f64 {
    if x < 0.1 {
        let x2 = x * x;
        1.0 / 6.0 - x2 / 120.0 + x2 * x2 / 5040.0 - x2 * x2 * x2 / 362_880.0
    } else {
        (1.0 - x.sin() / x) / (x * x)
    }
}

fn sinc(x: f64) -> f64 {
    if x < 1e-8 {
        1.0
    } else {
        x.sin() / x
    }
}

impl Iterative {
    pub fn new(model: &Model, solver: &Solver, set: &ModalSet, h: f64) -> Self {
        let n = set.len();
        let nc = model.chains.len();
        // Per-mode coefficients, built here and kept only as blocks.
        let mut c = Vec::with_capacity(n);
        let mut sw = Vec::with_capacity(n);
        let mut ws = Vec::with_capacity(n);
        let mut alpha = Vec::with_capacity(n);
        let mut beta = Vec::with_capacity(n);
        let mut half_m = Vec::with_capacity(n);
        let mut half_mw2 = Vec::with_capacity(n);
        // per chain: M b1 phi_j and M w^2 a1 phi_j (closed-form energy)
        let mut rb = vec![Vec::with_capacity(n); nc];
        let mut ra = vec![Vec::with_capacity(n); nc];
        let mut me = Iterative {
            q: vec![0.0; padded(n)],
            v: vec![0.0; padded(n)],
            tol: solver.iteration_tolerance,
            max_it: solver.max_iterations,
            stats: SolveStats::default(),
            blocks: Vec::new(),
            chain_blocks: Vec::new(),
            acc: vec![[f64x4::ZERO; 3]; nc],
            f_splat: vec![f64x4::ZERO; nc],
            a1: Vec::with_capacity(n),
            b1: Vec::with_capacity(n),
            phi: set.phi.clone(),
            d: DMatrix::zeros(nc, nc),
            b: DMatrix::zeros(nc, nc),
            qq: DMatrix::zeros(nc, nc),
            kb: model.chains.iter().map(|c| model.k[c.last()]).collect(),
            overlap: vec![0.0; nc],
            f_old: vec![0.0; nc],
            f_new: vec![0.0; nc],
            x: vec![0.0; nc],
            acc_w: vec![0.0; nc],
            acc_t: vec![0.0; nc],
            acc_r: vec![0.0; nc],
            partials: Partials::new(padded(n) / LANES, parallel(n, solver.threads)),
            damp: Vec::new(),
            dblocks: Vec::new(),
            gm: Vec::new(),
            acc_d: 0.0,
            acc_g: 0.0,
            partials_d: Partials::new(padded(n) / LANES, parallel(n, solver.threads)),
            p_const: 0.0,
            p_boundary: 0.0,
        };
        let damped = !set.gamma.is_empty();
        let mut cv = Vec::with_capacity(if damped { n } else { 0 });
        let mut gb = Vec::with_capacity(if damped { n } else { 0 });
        for k in 0..n {
            let (w, m) = (set.omega[k], set.mass[k]);
            let (a1, b1) = if damped {
                // the exact damped step (`damped`): q and v decay apart
                let g = set.gamma[k];
                let st = super::damped::damped_step(w, g, m, h);
                let f = st.free;
                c.push(f.cq);
                cv.push(f.cv);
                sw.push(f.s);
                ws.push(f.ws);
                alpha.push(f.cq * st.a1 + f.s * st.b1 + st.a0);
                beta.push(-f.ws * st.a1 + f.cv * st.b1 + st.b0);
                me.gm.push(g * m);
                gb.push(g * m * st.b1 * set.phi[0][k]);
                me.p_const += g * m * st.b1 * st.b1 * set.phi[0][k] * set.phi[0][k];
                (st.a1, st.b1)
            } else {
                let x = w * h;
                let ck = x.cos();
                let sc = sinc(x);
                let (gg0, gg1) = (g0(x), g1(x));
                let a1 = h * h / m * gg1;
                let a0 = h * h / m * (gg0 - gg1);
                let b1 = h / m * gg0;
                let b0 = h / m * (sc - gg0);
                let swk = h * sc;
                let wsk = w * w * h * sc;
                c.push(ck);
                sw.push(swk);
                ws.push(wsk);
                alpha.push(ck * a1 + swk * b1 + a0);
                beta.push(-wsk * a1 + ck * b1 + b0);
                (a1, b1)
            };
            me.a1.push(a1);
            me.b1.push(b1);
            half_m.push(0.5 * m);
            half_mw2.push(0.5 * m * w * w);
            for j in 0..nc {
                let p = set.phi[j][k];
                rb[j].push(m * b1 * p);
                ra[j].push(m * w * w * a1 * p);
                for i in 0..nc {
                    let pp = p * set.phi[i][k];
                    me.d[(j, i)] += pp * a1;
                    me.b[(j, i)] += pp * b1;
                    me.qq[(j, i)] += pp * m * (b1 * b1 + w * w * a1 * a1);
                }
            }
        }
        pad(&mut c, 1.0);
        for v in [
            &mut sw,
            &mut ws,
            &mut alpha,
            &mut beta,
            &mut me.a1,
            &mut me.b1,
            &mut half_m,
            &mut half_mw2,
        ] {
            pad(v, 0.0);
        }
        for v in me.phi.iter_mut().chain(rb.iter_mut()).chain(ra.iter_mut()) {
            pad(v, 0.0);
        }
        me.blocks = (0..c.len() / LANES)
            .map(|b| {
                let lane = |v: &[f64]| lanes(v, b);
                Block {
                    c: lane(&c),
                    sw: lane(&sw),
                    nws: -lane(&ws),
                    alpha: lane(&alpha),
                    beta: lane(&beta),
                    half_m: lane(&half_m),
                    half_mw2: lane(&half_mw2),
                    phi: lane(&me.phi[0]),
                    rb: lane(&rb[0]),
                    ra: lane(&ra[0]),
                }
            })
            .collect();
        if damped {
            pad(&mut cv, 1.0);
            pad(&mut gb, 0.0);
            pad(&mut me.gm, 0.0);
            me.damp = (0..cv.len() / LANES)
                .map(|b| DampBlock {
                    cv: lanes(&cv, b),
                    gm: lanes(&me.gm, b),
                    gb: lanes(&gb, b),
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
            me.chain_blocks = (0..me.blocks.len() * nc)
                .map(|i| {
                    let (b, j) = (i / nc, i % nc);
                    let lane = |v: &[f64]| lanes(v, b);
                    ChainBlock {
                        phi: lane(&me.phi[j]),
                        rb: lane(&rb[j]),
                        ra: lane(&ra[j]),
                    }
                })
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
            self.q[k] = from.q[k] - self.a1[k] * f;
            self.v[k] = from.v[k] - self.b1[k] * f;
        }
    }

    pub fn export(&self, _s: &State, out: &mut ModalState) {
        let n = out.q.len();
        for k in 0..n {
            // f_old is the force at the state's time: the last one solved
            let f = self.modal_force(k);
            out.q[k] = self.q[k] + self.a1[k] * f;
            out.v[k] = self.v[k] + self.b1[k] * f;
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
            *o = self.q[k] + self.a1[k] * self.modal_force(k);
        }
    }

    pub fn advance_modes(&mut self, model: &Model, s: &mut State) -> Result<(), RunError> {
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
        self.solve_contacts(model, s)?;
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
            let v = self.v[k] + self.b1[k] * f;
            p += self.gm[k] * v * v;
        }
        p
    }

    /// `pass_single` for a damped boundary.
    fn pass_single_damped(&mut self) -> f64 {
        let f0 = f64x4::splat(self.f_old[0]);
        let (q, v) = modal_lanes(&mut self.q, &mut self.v, &self.f_old, &mut self.f_splat);
        let nb = q.len();
        let [aw, at, ae, ar, ad, ag] =
            self.partials_d
                .run(q, v, &self.dblocks[..nb], |q, v, blocks| {
                    pass_chunk_damped(q, v, blocks, f0)
                });
        self.acc_w[0] = aw.reduce_add();
        self.acc_t[0] = at.reduce_add();
        self.acc_r[0] = ar.reduce_add();
        self.acc_d = ad.reduce_add();
        self.acc_g = ag.reduce_add();
        ae.reduce_add()
    }

    /// One pass for a single chain; returns the partial energy E'.
    fn pass_single(&mut self) -> f64 {
        let f0 = f64x4::splat(self.f_old[0]);
        let (q, v) = modal_lanes(&mut self.q, &mut self.v, &self.f_old, &mut self.f_splat);
        let nb = q.len();
        let [aw, at, ae, ar] = self.partials.run(q, v, &self.blocks[..nb], |q, v, blocks| {
            pass_chunk(q, v, blocks, f0)
        });
        self.acc_w[0] = aw.reduce_add();
        self.acc_t[0] = at.reduce_add();
        self.acc_r[0] = ar.reduce_add();
        ae.reduce_add()
    }

    /// The same pass for several chains on one boundary, four modes at a
    /// time like the single-chain pass.
    fn pass_multi<const DAMPED: bool>(&mut self) -> f64 {
        let nc = self.phi.len();
        let (q, v) = modal_lanes(&mut self.q, &mut self.v, &self.f_old, &mut self.f_splat);
        let nb = q.len();
        let blocks = &self.blocks[..nb];
        let cb = &self.chain_blocks[..nb * nc];
        let f_old = &self.f_splat[..nc];
        let acc = &mut self.acc[..nc];
        acc.iter_mut().for_each(|a| *a = [f64x4::ZERO; 3]);
        let mut ae = f64x4::ZERO;
        for b in 0..nb {
            let k = &blocks[b];
            let chains = &cb[b * nc..(b + 1) * nc];
            let mut f = f64x4::ZERO;
            for (c, fj) in chains.iter().zip(f_old) {
                f += *fj * c.phi;
            }
            let (qo, vo) = (f64x4::from(q[b]), f64x4::from(v[b]));
            // a damped mode's velocity decays by its own factor
            let cv = if DAMPED { self.damp[b].cv } else { k.c };
            let qn = k.c.mul_add(qo, k.sw.mul_add(vo, k.alpha * f));
            let vn = cv.mul_add(vo, k.nws.mul_add(qo, k.beta * f));
            q[b] = qn.to_array();
            v[b] = vn.to_array();
            for (c, a) in chains.iter().zip(acc.iter_mut()) {
                a[0] += c.phi * qn;
                a[1] += c.phi * vn;
                a[2] += c.rb * vn + c.ra * qn;
            }
            ae += k.half_m * vn * vn + k.half_mw2 * qn * qn;
        }
        for (j, a) in acc.iter().enumerate() {
            self.acc_w[j] = a[0].reduce_add();
            self.acc_t[j] = a[1].reduce_add();
            self.acc_r[j] = a[2].reduce_add();
        }
        ae.reduce_add()
    }

    /// End-of-step boundary forces (`contact::solve_contacts`), with D the
    /// precomputed modal compliance.
    fn solve_contacts(&mut self, model: &Model, s: &mut State) -> Result<(), RunError> {
        self.f_new.copy_from_slice(&self.f_old);
        solve_boundary(
            model,
            s,
            &self.d,
            &self.x,
            &self.kb,
            &mut self.f_new,
            &mut self.overlap,
            (self.tol, self.max_it),
            &mut self.stats,
        )
    }
}
