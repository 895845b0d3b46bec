//! Contact-response kernels summed from a mode set: each mode's FOH
//! coefficients are its Duhamel integrals in closed form (undamped), or
//! come from its exact damped step (`special::damped_step`), so a
//! convolution with them repeats a modal run of the iterative scheme up to
//! rounding.

use rayon::prelude::*;

use super::hold::FohKernel;
use crate::boundary::ModalSet;
use crate::special::{
    damped_step, one_minus_cos_over_x2, one_minus_sinc_over_x2, poly_exp_moment, sinc, DampedStep,
};

/// (H_0, amplitude of sin(m x) in H_m, x = w dt) of one mode: its
/// displacement at step k is H_0 G_k + a sum_{m>=1} sin(m x) G_(k-m) for
/// the modal force history G.
pub(crate) fn mode_displacement_coefficients(w: f64, mass: f64, dt: f64) -> (f64, f64, f64) {
    let c = mode_coefficients(w, mass, dt);
    (c.h0, c.ah, c.x)
}

/// Closed-form FOH coefficients of one mode, h = sin(w t)/(M w), x = w dt:
///   H_0 = dt^2/M (1 - sin x/x)/x^2,  H_m = 2 dt (1 - cos x)/x^2 sin(m x)/(M w),
///   G_0 = dt/M (1 - cos x)/x^2,      G_m = 2 dt (1 - cos x)/x^2 cos(m x)/M,
///   Q_m = dt^2 sinc(x/2)^3 sin((m - 1/2) x)/(M w)  (m >= 2; the quadratic
///   B-spline's transform), Q_0, Q_1 from the spline's pieces on [0, dt].
/// These are the Duhamel integrals the iterative scheme advances each mode
/// with (its a1 = H_0, b1 = G_0), so a convolution with them repeats a
/// modal run up to rounding.
struct ModeCoefficients {
    h0: f64,
    g0: f64,
    q0: f64,
    q1: f64,
    /// amplitudes of sin(m x), cos(m x), sin((m - 1/2) x)
    ah: f64,
    ag: f64,
    aq: f64,
    x: f64,
}

fn mode_coefficients(w: f64, mass: f64, dt: f64) -> ModeCoefficients {
    let x = w * dt;
    let c0 = one_minus_cos_over_x2(x);
    let h0 = dt * dt / mass * one_minus_sinc_over_x2(x);
    let g0 = dt / mass * c0;
    // dt/(M w) written as dt^2/(M x) would need x > 0 anyway; w > 0 for
    // every mode of a fixed-edge boundary
    let amp = dt / (mass * w);
    let (_, qbi) = poly_exp_moment([0.5, 1.0, -1.0], x);
    let (qcr, qci) = poly_exp_moment([0.5, -1.0, 0.5], x);
    let (sx, cx) = x.sin_cos();
    let q0 = dt * amp * qci;
    let q1 = dt * amp * (qbi + sx * qcr + cx * qci);
    let s2 = sinc(0.5 * x);
    ModeCoefficients {
        h0,
        g0,
        q0,
        q1,
        ah: 2.0 * dt * c0 / (mass * w),
        ag: 2.0 * dt * c0 / mass,
        aq: dt * amp * s2 * s2 * s2,
        x,
    }
}

/// The participation products phi_i phi_j of every mode and unordered
/// contact pair, [mode][pair].
fn pair_weights(set: &ModalSet, pairs: &[(usize, usize)]) -> Vec<f64> {
    (0..set.len())
        .flat_map(|k| {
            pairs
                .iter()
                .map(move |&(i, j)| set.phi[i][k] * set.phi[j][k])
        })
        .collect()
}

/// A modal kernel from its blocks of steps, each block laid out
/// [pair][H, G, Q][step in block].
fn from_blocks(
    parts: &[Vec<f64>],
    pairs: &[(usize, usize)],
    block: usize,
    modes: usize,
    steps: usize,
    dt: f64,
) -> FohKernel {
    let nc = pairs.iter().map(|&(_, j)| j + 1).max().unwrap_or(0);
    let len = steps + 1;
    let mut kernel = FohKernel::empty(nc, steps, dt);
    for (p, &(i, j)) in pairs.iter().enumerate() {
        let mut h = Vec::with_capacity(len);
        let mut g = Vec::with_capacity(len);
        let mut q = Vec::with_capacity(len);
        for (b, part) in parts.iter().enumerate() {
            let bl = block.min(len - b * block);
            let base = p * 3 * bl;
            h.extend_from_slice(&part[base..base + bl]);
            g.extend_from_slice(&part[base + bl..base + 2 * bl]);
            q.extend_from_slice(&part[base + 2 * bl..base + 3 * bl]);
        }
        kernel.set_pair(i, j, h, g, q);
    }
    kernel.images = modes;
    kernel.error_estimate = 0.0;
    kernel
}

/// FOH coefficients of a modal boundary: h_ij = sum_k phi_k(p_i) phi_k(p_j)
/// sin(w_k t)/(M_k w_k), summed mode by mode in closed form. O(modes *
/// steps), in parallel over blocks of steps; within a block the phases
/// advance by rotation from a directly evaluated start, so rounding grows
/// with the block length (64), not with m.
pub fn modal_kernel(set: &ModalSet, dt: f64, steps: usize) -> FohKernel {
    if !set.gamma.is_empty() {
        return damped_modal_kernel(set, dt, steps);
    }
    let nc = set.phi.len();
    let n = set.len();
    let pairs: Vec<(usize, usize)> = (0..nc).flat_map(|i| (i..nc).map(move |j| (i, j))).collect();
    let np = pairs.len();
    let coeffs: Vec<ModeCoefficients> = (0..n)
        .map(|k| mode_coefficients(set.omega[k], set.mass[k], dt))
        .collect();
    // participation products phi_i phi_j per mode and pair
    let weights = pair_weights(set, &pairs);
    const BLOCK: usize = 64;
    let len = steps + 1;
    let blocks: Vec<usize> = (0..len.div_ceil(BLOCK)).collect();
    // each block: [pair][3][m in block]
    let parts: Vec<Vec<f64>> = blocks
        .par_iter()
        .map(|&b| {
            let m0 = b * BLOCK;
            let bl = BLOCK.min(len - m0);
            let mut out = vec![0.0; np * 3 * bl];
            let mut sh = vec![0.0; bl];
            let mut ch = vec![0.0; bl];
            let mut sq = vec![0.0; bl];
            for (k, mc) in coeffs.iter().enumerate() {
                let (s1, c1) = mc.x.sin_cos();
                let (sh_half, ch_half) = (0.5 * mc.x).sin_cos();
                let (mut s, mut c) = (m0 as f64 * mc.x).sin_cos();
                for l in 0..bl {
                    sh[l] = s;
                    ch[l] = c;
                    // sin((m - 1/2) x) = sin(mx) cos(x/2) - cos(mx) sin(x/2)
                    sq[l] = s * ch_half - c * sh_half;
                    let sn = s * c1 + c * s1;
                    c = c * c1 - s * s1;
                    s = sn;
                }
                for (p, &wgt) in weights[k * np..(k + 1) * np].iter().enumerate() {
                    if wgt == 0.0 {
                        continue;
                    }
                    let base = p * 3 * bl;
                    let (ah, ag, aq) = (wgt * mc.ah, wgt * mc.ag, wgt * mc.aq);
                    // the first two steps have their own forms
                    let from_h = if m0 == 0 { 1 } else { 0 };
                    let from_q = 2usize.saturating_sub(m0).min(bl);
                    if m0 == 0 {
                        out[base] += wgt * mc.h0;
                        out[base + bl] += wgt * mc.g0;
                        out[base + 2 * bl] += wgt * mc.q0;
                        if bl > 1 {
                            out[base + 2 * bl + 1] += wgt * mc.q1;
                        }
                    }
                    for l in from_h..bl {
                        out[base + l] += ah * sh[l];
                        out[base + bl + l] += ag * ch[l];
                    }
                    for l in from_q..bl {
                        out[base + 2 * bl + l] += aq * sq[l];
                    }
                }
            }
            out
        })
        .collect();
    from_blocks(&parts, &pairs, BLOCK, n, steps, dt)
}

/// One damped mode's FOH sequences, from its exact step (`damped_step`,
/// every zeta) rather than from a closed form in m: a unit hat force at
/// t = 0 is the half step from rest with f = 0 -> 1, then the half step
/// f = 1 -> 0; after it the mode rings freely, (q, v)_m = A^(m-1) (q, v)_1.
/// H_m, G_m are q, v at step m; Q_m its integral over step m
/// (`step_integrals`).
struct DampedMode {
    /// free flow [[cq, s], [-ws, cv]]
    a: [[f64; 2]; 2],
    /// the state after steps 0 and 1, and their integrals Q_0, Q_1
    y0: [f64; 2],
    y1: [f64; 2],
    q0: f64,
    q1: f64,
    /// integral over a free step: iq q + iv v of the state at its start
    iq: f64,
    iv: f64,
}

impl DampedMode {
    fn new(w: f64, gamma: f64, mass: f64, dt: f64) -> DampedMode {
        let d = damped_step(w, gamma, mass, dt);
        let f = d.free;
        let a = [[f.cq, f.s], [-f.ws, f.cv]];
        let (iq, iv, c0, c1) = step_integrals(w, gamma, mass, dt, &d);
        let y0 = [d.a1, d.b1];
        let y1 = [
            a[0][0] * y0[0] + a[0][1] * y0[1] + d.a0,
            a[1][0] * y0[0] + a[1][1] * y0[1] + d.b0,
        ];
        DampedMode {
            a,
            y0,
            y1,
            q0: c1,
            q1: iq * y0[0] + iv * y0[1] + c0,
            iq,
            iv,
        }
    }

    /// The state at step m >= 1: A^(m-1) y1 by squaring, so a block of
    /// steps can start anywhere with rounding that grows like log m.
    fn state_at(&self, m: usize) -> [f64; 2] {
        let mul = |x: [[f64; 2]; 2], y: [[f64; 2]; 2]| {
            [
                [
                    x[0][0] * y[0][0] + x[0][1] * y[1][0],
                    x[0][0] * y[0][1] + x[0][1] * y[1][1],
                ],
                [
                    x[1][0] * y[0][0] + x[1][1] * y[1][0],
                    x[1][0] * y[0][1] + x[1][1] * y[1][1],
                ],
            ]
        };
        let (mut p, mut base, mut k) = ([[1.0, 0.0], [0.0, 1.0]], self.a, m - 1);
        while k > 0 {
            if k & 1 == 1 {
                p = mul(p, base);
            }
            base = mul(base, base);
            k >>= 1;
        }
        let y = self.y1;
        [
            p[0][0] * y[0] + p[0][1] * y[1],
            p[1][0] * y[0] + p[1][1] * y[1],
        ]
    }
}

/// The integral of q over one exact damped step, linear in the state at
/// its start and the force's ends: int q = iq q0 + iv v0 + c0 f0 + c1 f1.
/// For small w h (1 + 2 zeta), as in `damped_step`, from the phi-function
/// series (int_0^h y = h phi1(hA) y0 + h^2 phi2(hA) b f0 + h^2 phi3(hA) b
/// (f1 - f0)); else from the mode's equation integrated over the step,
/// w^2 int q = int f / M - (v1 - v0) - gamma (q1 - q0), whose cancellation
/// (~ eps / (w h)^2) is then harmless.
fn step_integrals(w: f64, gamma: f64, mass: f64, h: f64, d: &DampedStep) -> (f64, f64, f64, f64) {
    let zeta = 0.5 * gamma / w;
    if w * h * (1.0 + 2.0 * zeta) < 0.5 {
        // the q rows of sum_k (hA)^k u / (k + j)! for u = e_q, e_v, b
        let series = |mut u: [f64; 2], j: u32| {
            let mut fact: f64 = (1..=j).map(f64::from).product();
            let mut sum = 0.0;
            for k in 0..40u32 {
                sum += u[0] / fact;
                u = [h * u[1], -w * w * h * u[0] - gamma * h * u[1]];
                fact *= f64::from(k + j + 1);
            }
            sum
        };
        let b = [0.0, 1.0 / mass];
        let (p2, p3) = (series(b, 2), series(b, 3));
        (
            h * series([1.0, 0.0], 1),
            h * series([0.0, 1.0], 1),
            h * h * (p2 - p3),
            h * h * p3,
        )
    } else {
        let f = &d.free;
        let w2 = w * w;
        let half = 0.5 * h / mass;
        (
            (f.ws - gamma * (f.cq - 1.0)) / w2,
            (1.0 - f.cv - gamma * f.s) / w2,
            (half - d.b0 - gamma * d.a0) / w2,
            (half - d.b1 - gamma * d.a1) / w2,
        )
    }
}

/// `modal_kernel` for a damped mode set (`ModalSet::gamma`): the same
/// sequences, each mode's from its exact damped step, so a convolution
/// with them repeats a damped modal run of the iterative scheme up to
/// rounding. In parallel over blocks of steps, each block's modes started
/// by `DampedMode::state_at`.
fn damped_modal_kernel(set: &ModalSet, dt: f64, steps: usize) -> FohKernel {
    let nc = set.phi.len();
    let n = set.len();
    let pairs: Vec<(usize, usize)> = (0..nc).flat_map(|i| (i..nc).map(move |j| (i, j))).collect();
    let np = pairs.len();
    let modes: Vec<DampedMode> = (0..n)
        .map(|k| DampedMode::new(set.omega[k], set.gamma[k], set.mass[k], dt))
        .collect();
    let weights = pair_weights(set, &pairs);
    const BLOCK: usize = 256;
    let len = steps + 1;
    let blocks: Vec<usize> = (0..len.div_ceil(BLOCK)).collect();
    let parts: Vec<Vec<f64>> = blocks
        .par_iter()
        .map(|&b| {
            let m0 = b * BLOCK;
            let bl = BLOCK.min(len - m0);
            let mut out = vec![0.0; np * 3 * bl];
            let (mut hq, mut gv, mut qi) = (vec![0.0; bl], vec![0.0; bl], vec![0.0; bl]);
            for (k, md) in modes.iter().enumerate() {
                let w = &weights[k * np..(k + 1) * np];
                if w.iter().all(|&x| x == 0.0) {
                    continue;
                }
                let start = if m0 == 0 {
                    (hq[0], gv[0], qi[0]) = (md.y0[0], md.y0[1], md.q0);
                    1
                } else {
                    0
                };
                // the state one step before the block's first free step
                // (blocks after the first start at m0 >= BLOCK > 1)
                let mut y = if m0 == 0 { md.y0 } else { md.state_at(m0 - 1) };
                for l in start..bl {
                    let m = m0 + l;
                    if m == 1 {
                        y = md.y1;
                        qi[l] = md.q1;
                    } else {
                        qi[l] = md.iq * y[0] + md.iv * y[1];
                        y = [
                            md.a[0][0] * y[0] + md.a[0][1] * y[1],
                            md.a[1][0] * y[0] + md.a[1][1] * y[1],
                        ];
                    }
                    hq[l] = y[0];
                    gv[l] = y[1];
                }
                for (p, &wgt) in w.iter().enumerate() {
                    if wgt == 0.0 {
                        continue;
                    }
                    let base = p * 3 * bl;
                    for l in 0..bl {
                        out[base + l] += wgt * hq[l];
                        out[base + bl + l] += wgt * gv[l];
                        out[base + 2 * bl + l] += wgt * qi[l];
                    }
                }
            }
            out
        })
        .collect();
    from_blocks(&parts, &pairs, BLOCK, n, steps, dt)
}
