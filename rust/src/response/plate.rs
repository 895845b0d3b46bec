//! The Kirchhoff plate's contact responses (disk loads), unbounded or simply
//! supported by odd images.
//!
//! Without foundation the point impulse response is closed-form,
//!   g0(r, t) = C0 si(r^2 / (4 sqrt(beta) t)),  C0 = 1/(4 pi sqrt(D rho h)),
//! si = pi/2 - Si, beta = D/(rho h) (from Weber's integral
//! int J0(k r) cos(p k^2) k dk = sin(r^2/(4p))/(2p), integrated in t; e.g.
//! Graff, Wave Motion in Elastic Solids, 1975, on flexural waves). At r = 0
//! it is the dashpot
//! 1/(8 sqrt(D rho h)). A Winkler foundation turns w^2 = beta k^4 into
//! beta k^4 + w0^2; for any w(k) of that form
//!   sin(t w)/w = int_0^t J0(w0 sqrt(t^2 - s^2)) cos(sqrt(beta) k^2 s) ds
//! (the 1-D Klein-Gordon propagator read in k), so with h0 the response
//! without foundation
//!   h(t) = h0(t) - int_0^t K(t, s) h0(s) ds,
//!   K(t, s) = d/ds J0(w0 sqrt(t^2 - s^2)) = w0 s J1(w0 q)/q, q = sqrt(t^2 - s^2).
//!
//! h0 has an essential singularity at t = 0: on top of t/(rho h pi a^2) it
//! carries an oscillation of phase a^2/(sqrt(beta) t) and size ~ 2.3 C0
//! (t/t_a)^3.5, t_a = a^2/sqrt(beta) (from h0'' = -(sqrt(beta)/(pi rho h
//! a^2 p)) J1(a^2/2p) sin(a^2/2p), p = sqrt(beta) t, from the Weber-type
//! integral int_0^inf J1(a sqrt q)^2 sin(p q) dq = J1(a^2/2p) sin(a^2/2p)/p,
//! which we checked against quadrature). Time quadrature cannot resolve it down to t = 0 when dt << t_a,
//! so there the first steps are integrated in k instead, where the moments
//! of sin(w t)/w against the step weights are closed-form:
//!   h(t) = 1/(2 pi rho h) int_0^inf J0(k d) D(k a)^2 sin(w t)/w k dk,
//!   D(x) = 2 J1(x)/x.
//! The rest is in time: h0 by the spatial form, the foundation integral as
//! a damped running integral along the nodes plus a smooth remainder on
//! Chebyshev panels (`foundation`). When dt >= t_a (small disks), step 0 is
//! done in time instead, graded towards t = 0.
//!
//! Images. A plate has no front, so every image contributes from t = 0 on;
//! how much is estimated by stationary phase (`image_estimate`), and images
//! (and the early parts of their responses) below a tolerance are left out.
//! A rigorous bound is easy to get but useless: two integrations by parts
//! of the spatial form give |h0(d, t)| <= 32 C0 beta t^2 / (a (d - 2a)^3),
//! whose lattice sum converges like 1/R, so a tolerance of 1e-14 would need
//! images out to R ~ 1e17. The estimate falls like t^8/d^9 once the hat's
//! averaging (w* dt > 1) and the disk's k^-3 spectrum act, but that still
//! means ~4e4 images for the 200 x 200 reference plate to t = 150 at 1e-14
//! (each with a strongly oscillating response): such kernels are refused
//! up front, with the modal kernel as the way for finite plates.

use std::f64::consts::{FRAC_PI_2, PI};

use rayon::prelude::*;

use super::density::{disk_pair, Density};
use super::hold::{image_distances, Dim, FohKernel, KernelError};
use super::quadrature::{assemble, Clustered, Ends, Gauss, Interpolant, Moments};
use crate::medium::{Geometry, Medium};
use crate::special::{poly_exp_moment_sc, si_complement, sinc};

/// At most this many sources per contact pair.
const MAX_IMAGES: usize = 4000;
/// At most this many time pieces per pair (each holds NT values of h0).
const MAX_PIECES: usize = 4_000_000;
/// At most this many values of the Green's function per pair (~5 minutes
/// on two cores).
const MAX_EVALUATIONS: f64 = 3e9;
/// Time nodes per piece.
const NT: usize = 8;
/// Legendre degree of the foundation remainder's product rules.
const LEG: usize = 16;
/// Steps per block of the foundation remainder's product rule (at most
/// tau / 2 long). Each remainder value costs 24 kernel values per block
/// behind it and 8 per step of the block holding it, so ~sqrt(3 N) steps
/// (N the run's) is cheapest: 160 for 1e4 steps, where 64 took 1.4x longer
/// (coefficients equal to 1.2e-14, the kernel's own estimate 9.5e-15).
const BLOCK_STEPS: usize = 160;

#[derive(Debug, Clone, Copy)]
struct Plate {
    /// sqrt(beta) = sqrt(D/(rho h))
    sb: f64,
    rho_h: f64,
    w0: f64,
    c0: f64,
    a: f64,
    /// a^2/sqrt(beta): the patch's dispersive time
    t_a: f64,
}

struct Source {
    sign: f64,
    d: f64,
    density: Density,
    /// left out before this time (its response is below the tolerance)
    start: f64,
    /// (d + 2a)^2/(4 sqrt(beta)): phase scale of its oscillation in time
    t_d: f64,
}

/// Asymptotic size of an image's contribution to H_m/dt at centre distance
/// d and time t: stationary phase at k* = d/(2 sqrt(beta) t) of the Hankel
/// form gives |h| ~ t D(k* a)^2 / (pi rho h d^2); the hat then averages
/// over dt, a factor min(1, 4/(w* dt)^2), w* = sqrt(beta) k*^2; and
/// D(x)^2 <= min(1, 8/(pi x^3)) (from |J1(x)| <= sqrt(2/(pi x))).
/// Valid for k* d >> 1; used with a safety factor 10.
fn image_estimate(p: &Plate, d: f64, t: f64, dt: f64) -> f64 {
    if d <= 0.0 {
        return f64::INFINITY;
    }
    let ks = d / (2.0 * p.sb * t);
    let x = ks * p.a;
    let d2 = (8.0 / (PI * x * x * x)).min(1.0);
    let ws = p.sb * ks * ks;
    let hat = (4.0 / (ws * dt).powi(2)).min(1.0);
    10.0 * t * d2 * hat / (PI * p.rho_h * d * d)
}

/// g0(r, t)/C0 = si(r^2/(4 sqrt(beta) t)).
#[inline]
fn green0(p: &Plate, r: f64, t: f64) -> f64 {
    si_complement(r * r / (4.0 * p.sb * t))
}

/// Spatial rules by end type (none, left, right, both singular).
struct SpaceRules {
    by_end: [Clustered; 4],
}

impl SpaceRules {
    fn new(n: usize) -> SpaceRules {
        let g = Gauss::new(n);
        SpaceRules {
            by_end: [
                Clustered::new(&g, Ends::None),
                Clustered::new(&g, Ends::Left),
                Clustered::new(&g, Ends::Right),
                Clustered::new(&g, Ends::Both),
            ],
        }
    }
    fn pick(&self, left: bool, right: bool) -> &Clustered {
        &self.by_end[usize::from(left) + 2 * usize::from(right)]
    }
}

/// h0 of one source at t > 0 (no foundation): C0 int rho(r) si(r^2/(4
/// sqrt(beta) t)) dr, the density's pieces cut further so that the phase
/// r^2/(4 sqrt(beta) t) advances at most `PHASE_STEP` per sub-piece.
fn h0_source(p: &Plate, src: &Source, t: f64, rules: &SpaceRules) -> f64 {
    const PHASE_STEP: f64 = 12.0;
    let breaks = src.density.breaks();
    let hi = breaks[breaks.len() - 1].0;
    let mut acc = 0.0;
    for w in breaks.windows(2) {
        let ((ra, sa), (rb, sb)) = (w[0], w[1]);
        let phase = (rb * rb - ra * ra) / (4.0 * p.sb * t);
        let m = (phase / PHASE_STEP).ceil().max(1.0) as usize;
        // equal steps in r^2 are equal steps in phase
        let (qa, qb) = (ra * ra, rb * rb);
        let mut lo = ra;
        for i in 0..m {
            let up = if i + 1 == m {
                rb
            } else {
                (qa + (qb - qa) * (i + 1) as f64 / m as f64).sqrt()
            };
            let rule = if m == 1 {
                rules.pick(sa, sb)
            } else if i == 0 {
                rules.pick(sa, false)
            } else if i + 1 == m {
                rules.pick(false, sb)
            } else {
                &rules.by_end[0]
            };
            let to_hi = up == hi;
            acc += rule.integrate(lo, up, |r, _, db| {
                let gap = if to_hi { db } else { hi - r };
                src.density.value(r, gap) * green0(p, r, t)
            });
            lo = up;
        }
    }
    src.sign * p.c0 * acc
}

fn h0_total(p: &Plate, sources: &[Source], t: f64, rules: &SpaceRules) -> f64 {
    sources
        .iter()
        .filter(|s| t >= s.start)
        .map(|s| h0_source(p, s, t, rules))
        .sum()
}

// ---------------------------------------------------------------- k space

/// Spherical Bessel functions j_0..=j_n at x >= 0: series near 0, upward
/// recurrence where it is stable (x > n), Miller's downward recurrence
/// normalised by j_0 or j_1 otherwise (the recurrence of Abramowitz &
/// Stegun 10.1.19).
#[cfg(test)]
fn spherical_bessel(n: usize, x: f64) -> Vec<f64> {
    let mut j = vec![0.0; n + 1];
    spherical_bessel_into(x, &mut j);
    j
}

/// `spherical_bessel` into `j` (j_0..j_n, n = j.len() - 1), allocation-free
/// for n <= 20 (the downward recurrence's start on the stack).
fn spherical_bessel_into(x: f64, j: &mut [f64]) {
    let n = j.len() - 1;
    if x < 0.5 {
        for (k, jk) in j.iter_mut().enumerate() {
            // x^k/(2k+1)!! sum_m (-x^2/2)^m / (m! (2k+3)(2k+5)...(2k+2m+1))
            let mut lead = 1.0;
            for i in 0..k {
                lead *= x / (2 * i + 3) as f64;
            }
            let mut term = 1.0;
            let mut s = 1.0;
            for m in 1..12 {
                term *= -0.5 * x * x / (m as f64 * (2 * k + 2 * m + 1) as f64);
                s += term;
            }
            *jk = lead * s;
        }
        return;
    }
    let (sx, cx) = x.sin_cos();
    let j0 = sx / x;
    let j1 = sx / (x * x) - cx / x;
    if x > n as f64 {
        j[0] = j0;
        if n >= 1 {
            j[1] = j1;
        }
        for k in 1..n {
            j[k + 1] = (2 * k + 1) as f64 / x * j[k] - j[k - 1];
        }
        return;
    }
    // here x <= n: the start sits below 2n + 22
    let top = n + 20 + x as usize;
    let mut stack = [0.0; 64];
    let mut heap = Vec::new();
    let f: &mut [f64] = if top + 2 <= stack.len() {
        &mut stack[..top + 2]
    } else {
        heap.resize(top + 2, 0.0);
        &mut heap
    };
    f[top] = 1e-300;
    for k in (1..=top).rev() {
        f[k - 1] = (2 * k + 1) as f64 / x * f[k] - f[k + 1];
        if f[k - 1].abs() > 1e250 {
            for v in f.iter_mut().skip(k - 1) {
                *v *= 1e-250;
            }
        }
    }
    let scale = if j0.abs() >= j1.abs() {
        j0 / f[0]
    } else {
        j1 / f[1]
    };
    for k in 0..=n {
        j[k] = f[k] * scale;
    }
}

/// Step weights of the five FOH moments as quadratics c0 + c1 xi + c2 xi^2.
const WEIGHTS: [[f64; 3]; 5] = [
    [1.0, -1.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 0.5],
    [0.5, 1.0, -1.0],
    [0.5, -1.0, 0.5],
];

/// What the k-space pass returns: the FOH moments of steps 0..k0 (with
/// foundation) and the Legendre moments of h0 over [0, k0 dt] (without).
struct KSpace {
    moments: Vec<Moments>,
    legendre: Vec<f64>,
    /// estimate of the truncated tail, relative to the first moment
    tail: f64,
}

/// int_0^inf J0(k d) D(k a)^2 k (time moment)/w dk / (2 pi rho h), summed
/// over the sources that start within the first k0 steps, by Gauss on
/// panels two oscillations long, up to a cut-off past which the only
/// non-oscillating part - the driving point's D^2 ~ 4/(pi x^3) against
/// w(0)/w^2 - is added in closed form.
fn kspace(p: &Plate, sources: &[&Source], dt: f64, n_foh: usize, t_leg: f64) -> KSpace {
    let t_max = n_foh as f64 * dt;
    let d_max = sources.iter().map(|s| s.d).fold(0.0, f64::max);
    let driving: f64 = sources.iter().filter(|s| s.d == 0.0).map(|s| s.sign).sum();
    // cut-off: (tail of the non-oscillating part) * (its first correction,
    // ~3/(Q a)) below 1e-16 of R0 ~ dt^2/(6 rho h pi a^2)
    let q_max = (36.0 / (5.0 * PI * p.a * p.a * p.sb * p.sb * dt * dt * 1e-16))
        .powf(1.0 / 6.0)
        .max(200.0 / p.a);
    let rate = |q: f64| d_max + 2.0 * p.a + 2.0 * p.sb * q * t_max + 1.0;
    let mut panels = Vec::new();
    let mut q = 0.0;
    while q < q_max {
        // two periods of the fastest oscillation: 16-point Gauss errs
        // ~(e kappa / 4n)^2n = 4e-19 there (kappa = 2 pi per half panel)
        let len = (4.0 * PI / rate(q)).min(q_max - q);
        panels.push((q, q + len));
        q += len;
    }
    let g = Gauss::new(16);
    let pref = 1.0 / (2.0 * PI * p.rho_h);
    let nk = n_foh;
    let res: (Vec<Moments>, Vec<f64>) = panels
        .par_chunks(256)
        .map(|chunk| {
            let mut mom = vec![[0.0; 5]; nk];
            let mut leg = vec![0.0; LEG + 1];
            for &(qa, qb) in chunk {
                let l = qb - qa;
                for (x, w) in g.x.iter().zip(&g.w) {
                    let q = qa + l * x;
                    let xa = q * p.a;
                    let dd = if xa < 1e-4 {
                        1.0 - xa * xa / 8.0
                    } else {
                        2.0 * libm::j1(xa) / xa
                    };
                    let phi: f64 = sources
                        .iter()
                        .map(|s| s.sign * if s.d == 0.0 { 1.0 } else { libm::j0(q * s.d) })
                        .sum::<f64>()
                        * dd
                        * dd;
                    let wt = pref * phi * q * w * l;
                    let om0 = p.sb * q * q;
                    let om = (om0 * om0 + p.w0 * p.w0).sqrt();
                    // FOH moments of sin(om t)/om on steps k: dt Im[e^{i om t_k} E_w(om dt)]/om
                    let xs = om * dt;
                    let (s1, c1) = xs.sin_cos();
                    let e: [(f64, f64); 5] =
                        std::array::from_fn(|j| poly_exp_moment_sc(WEIGHTS[j], xs, (s1, c1)));
                    let (mut sk, mut ck) = (0.0f64, 1.0f64);
                    for mk in mom.iter_mut() {
                        // sin(om t_k)/om from the rotation (relative error
                        // ~k ulps, none of the cancellation sin(x)/x has not)
                        let s_over = sk / om;
                        for (j, &(re, im)) in e.iter().enumerate() {
                            let im_over = if xs > 1e-300 {
                                im / xs
                            } else {
                                WEIGHTS[j][0] / 2.0 + WEIGHTS[j][1] / 3.0 + WEIGHTS[j][2] / 4.0
                            };
                            mk[j] += wt * dt * (s_over * re + ck * dt * im_over);
                        }
                        let sn = sk * c1 + ck * s1;
                        ck = ck * c1 - sk * s1;
                        sk = sn;
                    }
                    // Legendre moments over [0, T] of sin(om0 s)/om0:
                    // (T^2/2) sin(theta + j pi/2) j_j(theta)/theta, theta = om0 T/2
                    if t_leg > 0.0 {
                        let th = 0.5 * om0 * t_leg;
                        let mut jj = [0.0; LEG + 1];
                        spherical_bessel_into(th, &mut jj);
                        let (st, ct) = th.sin_cos();
                        for (j, lj) in leg.iter_mut().enumerate() {
                            let over = if j == 0 {
                                sinc(th) * jj[0]
                            } else if th < 1e-200 {
                                0.0
                            } else {
                                let trig = match j % 4 {
                                    0 => st,
                                    1 => ct,
                                    2 => -st,
                                    _ => -ct,
                                };
                                trig * jj[j] / th
                            };
                            *lj += wt * 0.5 * t_leg * t_leg * over;
                        }
                    }
                }
            }
            (mom, leg)
        })
        .reduce(
            || (vec![[0.0; 5]; nk], vec![0.0; LEG + 1]),
            |mut a, b| {
                for (x, y) in a.0.iter_mut().zip(&b.0) {
                    for j in 0..5 {
                        x[j] += y[j];
                    }
                }
                for (x, y) in a.1.iter_mut().zip(&b.1) {
                    *x += y;
                }
                a
            },
        );
    let (mut moments, mut legendre) = res;
    // closed-form tail of the non-oscillating part: pref * 4/(pi a^3)
    // int_Q^inf q^-2 / w^2 dq ~ pref 4/(pi a^3 sb^2) Q^-5/5
    let tail0 = driving * pref * 4.0 / (PI * p.a.powi(3) * p.sb * p.sb) * q_max.powi(-5) / 5.0;
    if nk > 0 {
        for j in 0..5 {
            moments[0][j] += WEIGHTS[j][0] * dt * dt * tail0 / (dt * dt);
        }
    }
    // Legendre: the s = 0 end gives P_j(-1)/om0^2 = (-1)^j/om0^2, times the
    // map's (T/2) (2/T) = 1 ... in s: int P_j sin(om s) ds / om ~ P_j(-1)/om^2
    for (j, lj) in legendre.iter_mut().enumerate() {
        *lj += if j % 2 == 0 { tail0 } else { -tail0 };
    }
    let scale = moments
        .first()
        .map(|m| m[0].abs())
        .unwrap_or(1.0)
        .max(1e-300);
    KSpace {
        moments,
        legendre,
        tail: (tail0 * 3.0 / (q_max * p.a)).abs() / scale,
    }
}

// ---------------------------------------------------------------- time

/// One piece of a step with h0 at its Gauss nodes.
#[derive(Clone)]
struct Piece {
    a: f64,
    b: f64,
    v: [f64; NT],
}

/// Pieces of step k: cut so that the fastest active oscillation advances at
/// most 1.5 rad per piece (equal steps in 1/t are equal steps in phase);
/// step 0 (only integrated in time when dt >> t_a) is graded geometrically
/// towards t = 0 down to t_min, below which the unresolved oscillation is
/// smaller than 1e-16 of the step's moments.
fn step_pieces(sources: &[Source], k: usize, dt: f64, t_min: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    step_pieces_into(sources, k, dt, t_min, Some(&mut out));
    out
}

/// How many pieces step k has (without making them).
fn step_piece_count(sources: &[Source], k: usize, dt: f64, t_min: f64) -> usize {
    step_pieces_into(sources, k, dt, t_min, None)
}

fn step_pieces_into(
    sources: &[Source],
    k: usize,
    dt: f64,
    t_min: f64,
    mut sink: Option<&mut Vec<(f64, f64)>>,
) -> usize {
    let t0 = k as f64 * dt;
    let t1 = t0 + dt;
    let mut outer = Vec::new();
    if k == 0 {
        outer.push((0.0, t_min.min(t1)));
        let mut lo = t_min.min(t1);
        while lo < t1 {
            let up = (2.0 * lo).min(t1);
            outer.push((lo, up));
            lo = up;
        }
    } else {
        outer.push((t0, t1));
    }
    let mut count = 0usize;
    for (a, b) in outer {
        if a == 0.0 {
            count += 1;
            if let Some(v) = sink.as_deref_mut() {
                v.push((a, b));
            }
            continue;
        }
        let td = sources
            .iter()
            .filter(|s| b >= s.start)
            .map(|s| s.t_d)
            .fold(0.0, f64::max);
        let phase = td * (1.0 / a - 1.0 / b);
        let m = (phase / 1.5).ceil().clamp(1.0, 1e15) as usize;
        count = count.saturating_add(m);
        if let Some(v) = sink.as_deref_mut() {
            let mut lo = a;
            for i in 0..m {
                let up = if i + 1 == m {
                    b
                } else {
                    1.0 / (1.0 / a - (1.0 / a - 1.0 / b) * (i + 1) as f64 / m as f64)
                };
                v.push((lo, up));
                lo = up;
            }
        }
    }
    count
}

/// Barycentric weights of the Gauss-Legendre nodes on [0, 1]:
/// (-1)^i sqrt(x_i (1 - x_i) w_i), the closed form (-1)^i sqrt((1 - y_i^2) w_i)
/// on [-1, 1] mapped (up to a common factor, which cancels).
fn bary_weights(g: &Gauss) -> Vec<f64> {
    g.x.iter()
        .zip(&g.w)
        .enumerate()
        .map(|(i, (x, w))| if i % 2 == 0 { 1.0 } else { -1.0 } * (x * (1.0 - x) * w).sqrt())
        .collect()
}

fn bary_eval(g: &Gauss, bw: &[f64], v: &[f64; NT], u: f64) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..NT {
        let d = u - g.x[i];
        if d == 0.0 {
            return v[i];
        }
        let c = bw[i] / d;
        num += c * v[i];
        den += c;
    }
    num / den
}

/// Matrix S with (S f)_i = int_0^{x_i} p, p the interpolant of f at the
/// nodes (on [0, 1]): integrals of the Lagrange basis by the same rule
/// scaled to [0, x_i].
fn running_integral_matrix(g: &Gauss) -> Vec<[f64; NT]> {
    let bw = bary_weights(g);
    (0..NT)
        .map(|i| {
            let xi = g.x[i];
            let mut row = [0.0; NT];
            for j in 0..NT {
                let mut e = [0.0; NT];
                e[j] = 1.0;
                row[j] =
                    g.x.iter()
                        .zip(&g.w)
                        .map(|(y, w)| w * xi * bary_eval(g, &bw, &e, xi * y))
                        .sum();
            }
            row
        })
        .collect()
}

/// G(z) = (J1(sqrt z)/sqrt z - 1/2)/z, smooth; its series near 0.
fn foundation_g(z: f64) -> f64 {
    if z < 1.0 {
        // (1/2) sum_{k>=1} (-1/4)^k z^(k-1) / (k! (k+1)!)
        let mut term = -0.125;
        let mut s = term;
        for k in 2..14 {
            term *= -0.25 * z / (k as f64 * (k + 1) as f64);
            s += term;
        }
        0.5 * s
    } else {
        let y = z.sqrt();
        (libm::j1(y) / y - 0.5) / z
    }
}

/// The foundation kernel K(t, s) = w0^2 s F(w0^2 (t^2 - s^2)),
/// F(z) = J1(sqrt z)/sqrt z, less its diagonal value K(s, s) = w0^2 s/2
/// damped by e^-(t-s)/tau:
///   M(t, s) = w0^2 s [z G(z) + (1 - e^-(t-s)/tau)/2],  F = 1/2 + z G,
/// formed without cancellation (M vanishes on the diagonal like t - s).
fn kernel_m(w0: f64, tau: f64, t: f64, s: f64) -> f64 {
    let q2 = (t - s) * (t + s);
    let z = w0 * w0 * q2;
    w0 * w0 * s * (z * foundation_g(z) - 0.5 * (-(t - s) / tau).exp_m1())
}

/// Legendre polynomials P_0..=P_n at y.
fn legendre_all(n: usize, y: f64, out: &mut [f64]) {
    out[0] = 1.0;
    if n >= 1 {
        out[1] = y;
    }
    for k in 1..n {
        out[k + 1] = ((2 * k + 1) as f64 * y * out[k] - k as f64 * out[k - 1]) / (k + 1) as f64;
    }
}

// ---------------------------------------------------------------- kernel

fn plate_params(medium: &Medium, a: f64) -> Plate {
    let Medium::Plate {
        bending,
        density,
        foundation,
    } = *medium
    else {
        unreachable!()
    };
    let sb = (bending / density).sqrt();
    Plate {
        sb,
        rho_h: density,
        w0: (foundation / density).sqrt(),
        c0: 1.0 / (4.0 * PI * (bending * density).sqrt()),
        a,
        t_a: a * a / sb,
    }
}

/// Sources of a pair: the images whose estimate reaches the tolerance
/// within the run, each from the time it does. Without `tables` their
/// densities are left unbuilt (a stand-in that must not be evaluated), for
/// the up-front cost check.
#[allow(clippy::too_many_arguments)]
fn plate_sources(
    p: &Plate,
    pi: &[f64],
    pj: &[f64],
    size: Option<&[f64]>,
    dt: f64,
    t_end: f64,
    tolerance: f64,
    tables: bool,
) -> Result<(Vec<Source>, f64), KernelError> {
    let floor = tolerance * p.c0 * FRAC_PI_2;
    // the estimate falls with d at fixed t and grows with t: the reach is
    // where it meets the floor at t_end
    let mut reach = 4.0 * p.a;
    while image_estimate(p, reach, t_end, dt) > floor && reach < 1e12 {
        reach *= 2.0;
    }
    let (mut lo, mut hi) = (0.5 * reach, reach);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if image_estimate(p, mid, t_end, dt) > floor {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let reach = hi;
    if let Some(l) = size {
        let count = PI * reach * reach / (l[0] * l[1]);
        if count > MAX_IMAGES as f64 {
            return Err(KernelError::quoting(
                format!("a $0 x $1 plate needs ~{count:.3e} images to t = $2 (more than {MAX_IMAGES}): plate waves are dispersive and a disk load's spectrum falls only like k^-3, so images far away still arrive; use the modal kernel for a finite plate"),
                vec![(Dim::Length, l[0]), (Dim::Length, l[1]), (Dim::Time, t_end)],
            ));
        }
    }
    let terms = image_distances(pi, pj, size, reach);
    // what the left-out images could add: the estimate summed over the
    // lattice beyond the reach, ~ 2 pi/(Lx Ly) int_reach r E(r) dr, with E ~ r^-9
    let dropped = match size {
        Some(l) => {
            2.0 * PI / (l[0] * l[1]) * reach * reach * image_estimate(p, reach, t_end, dt)
                / 7.0
                / (p.c0 * FRAC_PI_2)
        }
        None => 0.0,
    };
    let sources: Vec<Source> = terms
        .par_iter()
        .map(|&(d, sign)| {
            let density = if d == 0.0 || !tables {
                Density::Disk { a: p.a }
            } else {
                disk_pair(d, p.a)
            };
            let start = if d == 0.0 {
                0.0
            } else {
                // first time the estimate reaches the floor
                let (mut lo, mut hi) = (0.0, t_end);
                if image_estimate(p, d, hi, dt) <= floor {
                    lo = hi;
                } else {
                    for _ in 0..60 {
                        let mid = 0.5 * (lo + hi);
                        if image_estimate(p, d, mid, dt) > floor {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                }
                lo
            };
            Source {
                sign,
                d,
                density,
                start,
                t_d: (d + 2.0 * p.a).powi(2) / (4.0 * p.sb),
            }
        })
        .collect();
    Ok((sources, dropped))
}

/// FOH coefficients of an unbounded or simply supported plate (validated by
/// the caller).
pub fn plate_kernel(
    medium: &Medium,
    geometry: &Geometry,
    dt: f64,
    steps: usize,
    tolerance: f64,
) -> Result<FohKernel, KernelError> {
    let a = geometry.patch_radius;
    let p = plate_params(medium, a);
    let nc = geometry.contacts.len();
    let n_int = steps + 1;
    let t_end = n_int as f64 * dt;
    let size = geometry.size.as_deref();
    let mut kernel = FohKernel {
        contacts: nc,
        steps,
        dt,
        h: vec![Vec::new(); nc * nc],
        g: vec![Vec::new(); nc * nc],
        q: vec![Vec::new(); nc * nc],
        images: 0,
        error_estimate: 0.0,
    };
    let mut err = 0.0f64;
    for i in 0..nc {
        for j in i..nc {
            let (sources, dropped) = plate_sources(
                &p,
                &geometry.contacts[i],
                &geometry.contacts[j],
                size,
                dt,
                t_end,
                tolerance,
                true,
            )?;
            kernel.images += sources.len();
            let (mom, e) = pair_moments(&p, &sources, dt, n_int)?;
            err = err.max(e + dropped);
            let (h, g, q) = assemble(&mom, dt, steps);
            for (x, y) in [(i, j), (j, i)] {
                kernel.h[x * nc + y] = h.clone();
                kernel.g[x * nc + y] = g.clone();
                kernel.q[x * nc + y] = q.clone();
            }
        }
    }
    kernel.error_estimate = err;
    Ok(kernel)
}

/// Where the k-space steps end (k0) and, when step 0 is done in time, where
/// its grading towards t = 0 stops (t_min).
fn split(p: &Plate, dt: f64, n: usize) -> (usize, f64) {
    let r = dt / p.t_a;
    // k-space for the first steps when they are short against t_a; their
    // length so that the time rule meets at most ~2 rad of the driving
    // point's oscillation per step after them
    let k0 = if r <= 1.0 {
        (((p.t_a * dt / 2.0).sqrt() / dt).ceil() as usize)
            .max(4)
            .min(n)
    } else {
        0
    };
    // below t_min the unresolved oscillation, ~2.3 C0 (t/t_a)^3.5, weighs
    // less than 1e-16 of step 0's moments (only when step 0 is in time)
    let t_min = p.t_a * (1.6e-16 * r.max(1.0)).powf(1.0 / 4.5);
    (k0, t_min)
}

/// What the time pass will cost, before it allocates anything: every piece
/// holds NT nodes, each a spatial integral per active source of 32 points
/// per 12 rad of its phase r^2/(4 sqrt(beta) t). Refused past the limits.
fn time_pass_fits(p: &Plate, sources: &[Source], dt: f64, n: usize) -> Result<(), KernelError> {
    let (k0, t_min) = split(p, dt, n);
    let (mut n_pieces, mut n_evals) = (0usize, 0.0f64);
    for k in k0..n {
        let np = step_piece_count(sources, k, dt, t_min);
        let tk = (k as f64 + 0.5) * dt;
        n_pieces = n_pieces.saturating_add(np);
        let per_node: f64 = sources
            .iter()
            .filter(|s| tk >= s.start)
            .map(|s| {
                let (lo, hi) = ((s.d - 2.0 * p.a).max(0.0), s.d + 2.0 * p.a);
                32.0 * (2.0 + (hi * hi - lo * lo) / (4.0 * p.sb * tk) / 12.0)
            })
            .sum();
        n_evals += (np * NT) as f64 * per_node;
        if n_pieces > MAX_PIECES || n_evals > MAX_EVALUATIONS {
            return Err(KernelError::new(format!(
                "this plate kernel needs more than {MAX_PIECES} time pieces or {MAX_EVALUATIONS:.0e} Green's function values per contact pair ({} sources, the farthest oscillating fastest in space and time); use the modal kernel for a finite plate",
                sources.len()
            )));
        }
    }
    Ok(())
}

/// Refuses, cheaply and before any work, the plate kernels `plate_kernel`
/// would refuse (too many images, or a time pass past the limits).
pub(crate) fn check(
    medium: &Medium,
    geometry: &Geometry,
    dt: f64,
    steps: usize,
    tolerance: f64,
) -> Result<(), KernelError> {
    let p = plate_params(medium, geometry.patch_radius);
    let n = steps + 1;
    let t_end = n as f64 * dt;
    let nc = geometry.contacts.len();
    for i in 0..nc {
        for j in i..nc {
            let (sources, _) = plate_sources(
                &p,
                &geometry.contacts[i],
                &geometry.contacts[j],
                geometry.size.as_deref(),
                dt,
                t_end,
                tolerance,
                false,
            )?;
            time_pass_fits(&p, &sources, dt, n)?;
        }
    }
    Ok(())
}

/// Moments of steps 0..n of one pair and the error estimate.
fn pair_moments(
    p: &Plate,
    sources: &[Source],
    dt: f64,
    n: usize,
) -> Result<(Vec<Moments>, f64), KernelError> {
    let (k0, t_min) = split(p, dt, n);
    let t0 = k0 as f64 * dt;
    time_pass_fits(p, sources, dt, n)?;
    let early: Vec<&Source> = sources.iter().filter(|s| s.start < t0).collect();
    // one step more than needed: step k0 is also done in time, and the two
    // routes are compared for the error estimate
    let ks = if k0 > 0 {
        Some(kspace(p, &early, dt, (k0 + 1).min(n), t0))
    } else {
        None
    };
    let rules = SpaceRules::new(32);
    let g = Gauss::new(NT);
    // time pass: h0 at the nodes of every piece of steps k0..n, from one
    // interpolant per block of steps where h0 is smooth there
    let blocks: Vec<usize> = (k0..n).step_by(SMOOTH_STEPS).collect();
    let smooth: Vec<Option<Interpolant>> = blocks
        .par_iter()
        .map(|&kb| smooth_h0(p, sources, &rules, kb, (kb + SMOOTH_STEPS).min(n), dt))
        .collect();
    let steps_td: Vec<usize> = (k0..n).collect();
    let pieces: Vec<Vec<Piece>> = steps_td
        .par_iter()
        .map(|&k| {
            let block = smooth[(k - k0) / SMOOTH_STEPS].as_ref();
            step_pieces(sources, k, dt, t_min)
                .into_iter()
                .map(|(a, b)| {
                    let mut v = [0.0; NT];
                    for (vi, x) in v.iter_mut().zip(&g.x) {
                        let t = a + (b - a) * x;
                        *vi = match block {
                            Some(h0) => h0.at(t),
                            None => h0_total(p, sources, t, &rules),
                        };
                    }
                    Piece { a, b, v }
                })
                .collect()
        })
        .collect();
    // foundation: h = h0 - w0^2/2 int_0^t s h0 - w0^4 int_0^t L(t, s) h0
    let (values, err_found): (Vec<Vec<[f64; NT]>>, f64) = if p.w0 > 0.0 && !pieces.is_empty() {
        foundation(p, sources, &pieces, ks.as_ref(), dt, k0, n, &g)
    } else {
        (
            pieces
                .iter()
                .map(|ps| ps.iter().map(|pc| pc.v).collect())
                .collect(),
            0.0,
        )
    };
    let mut mom = vec![[0.0; 5]; n];
    if let Some(k) = &ks {
        mom[..k0].copy_from_slice(&k.moments[..k0]);
    }
    for (idx, k) in (k0..n).enumerate() {
        let tk = k as f64 * dt;
        let mut m = [0.0; 5];
        for (pc, v) in pieces[idx].iter().zip(&values[idx]) {
            let l = pc.b - pc.a;
            for (i, (x, w)) in g.x.iter().zip(&g.w).enumerate() {
                let xi = ((pc.a - tk) + l * x) / dt;
                let c = 1.0 - xi;
                let wt = [c, xi, 0.5 * xi * xi, 0.5 + xi * c, 0.5 * c * c];
                for j in 0..5 {
                    m[j] += wt[j] * v[i] * w * l;
                }
            }
        }
        mom[k] = m;
    }
    // error estimate, relative to the largest step integral: the k-space
    // moments of step k0 against the time route's (two independent ways
    // to the same numbers), the k-space tail, the foundation remainder's
    // interpolation, and h0 with the spatial rule doubled on sample steps
    let scale = mom
        .iter()
        .map(|m| (m[0] + m[1]).abs())
        .fold(0.0, f64::max)
        .max(1e-300);
    let mut err = err_found * dt / scale;
    if let Some(k) = &ks {
        err = err.max(k.tail * k.moments[0][0].abs() / scale);
        if k0 < n {
            let d = (0..5)
                .map(|j| (k.moments[k0][j] - mom[k0][j]).abs())
                .fold(0.0, f64::max);
            err = err.max(d / scale);
        }
    }
    let fine = SpaceRules::new(64);
    for k in (k0..n)
        .step_by(997)
        .chain(std::iter::once(k0))
        .filter(|&k| k < n)
    {
        for pc in &pieces[k - k0] {
            for (i, x) in g.x.iter().enumerate() {
                let v = h0_total(p, sources, pc.a + (pc.b - pc.a) * x, &fine);
                err = err.max((v - pc.v[i]).abs() * dt / scale);
            }
        }
    }
    Ok((mom, err))
}

/// Steps per block of the time pass's interpolants (`smooth_h0`).
const SMOOTH_STEPS: usize = 256;

/// h0 on steps kb..ke as one Chebyshev interpolant (`Interpolant`), where
/// it is smooth there: every source active through the block (none starts
/// within a block length of it), t = 0 (h0's essential singularity) at
/// least two block lengths away, and each source's phase r^2 / (4
/// sqrt(beta) t), r = d + 2a its farthest point, turning by at most 4 rad
/// over it. Behind its early oscillation a plate's response is a slow
/// decay, so a block of hundreds of steps takes 24 values of h0 instead
/// of 8 per step. The interpolant's tail decides (`BLOCK_TAIL`), and the
/// error estimate's spatial check samples interpolated nodes too.
fn smooth_h0(
    p: &Plate,
    sources: &[Source],
    rules: &SpaceRules,
    kb: usize,
    ke: usize,
    dt: f64,
) -> Option<Interpolant> {
    if ke < kb + 32 {
        return None;
    }
    let (lo, hi) = (kb as f64 * dt, ke as f64 * dt);
    let len = hi - lo;
    if lo < 2.0 * len {
        return None;
    }
    let clear = sources.iter().all(|src| {
        let r = src.d + 2.0 * p.a;
        src.start <= lo - len && r * r / (4.0 * p.sb) * (1.0 / lo - 1.0 / hi) <= 4.0
    });
    if !clear {
        return None;
    }
    Interpolant::fit(|t| h0_total(p, sources, t, rules), lo, hi)
}

/// h at the time nodes with the foundation, h = h0 - int_0^t K(t, s) h0(s) ds,
/// split as K = K(s, s) e^-(t-s)/tau + M(t, s):
/// - the first part's integral P(t) = int_0^t e^-(t-s)/tau (w0^2 s/2) h0 ds
///   carries all of h0's fine structure (P' = w0^2 t h0/2 - P/tau); it is
///   formed exactly on the nodes, through each piece's interpolant;
/// - the rest R(t) = int_0^t M h0 ds is two orders smoother than h0 (M
///   vanishes on the diagonal) and is interpolated on Chebyshev panels.
///
/// The damping keeps the parts near the size of h: undamped, the diagonal
/// part grows like w0^2 t^2 h/4 and nearly cancels the rest for w0 t >> 1;
/// with tau = 1/w0 it is ~ w0 t h/2 (a shorter tau would shrink it further
/// but makes R vary faster, and its panels and blocks shorter).
#[allow(clippy::too_many_arguments)]
fn foundation(
    p: &Plate,
    sources: &[Source],
    pieces: &[Vec<Piece>],
    ks: Option<&KSpace>,
    dt: f64,
    k0: usize,
    n: usize,
    g: &Gauss,
) -> (Vec<Vec<[f64; NT]>>, f64) {
    let w0 = p.w0;
    let t0 = k0 as f64 * dt;
    let t_hi = n as f64 * dt;
    let tau = 1.0 / w0;
    // block length: M varies on the scale tau in s
    let block_steps = BLOCK_STEPS.min(((0.5 * tau / dt).floor() as usize).max(1));
    let smat = running_integral_matrix(g);
    let bw = bary_weights(g);
    let prod = Gauss::new(LEG + 8);
    // int_lo^hi f(s) h0(s) ds from the Legendre moments eta (in y) of h0:
    // ((hi - lo)/2) sum_j (2j+1)/2 f_j eta_j, f_j = int_-1^1 f P_j dy
    let by_legendre = |f: &dyn Fn(f64) -> f64, lo: f64, hi: f64, eta: &[f64]| -> f64 {
        let mut pl = [0.0; LEG + 1];
        let mut fj = [0.0; LEG + 1];
        for (y, w) in prod.x.iter().zip(&prod.w) {
            let v = f(lo + (hi - lo) * y);
            legendre_all(LEG, 2.0 * y - 1.0, &mut pl);
            for j in 0..=LEG {
                fj[j] += 2.0 * w * v * pl[j];
            }
        }
        0.5 * (hi - lo)
            * (0..=LEG)
                .map(|j| (2 * j + 1) as f64 * 0.5 * fj[j] * eta[j])
                .sum::<f64>()
    };
    // Legendre moments of h0 over [0, t0] in y = 2s/t0 - 1 (k space holds
    // them in s: int_0^t0 P_j h0 ds)
    let leg_y: Vec<f64> = match ks {
        Some(k) => k.legendre.iter().map(|v| v * 2.0 / t0).collect(),
        None => Vec::new(),
    };
    // the damped diagonal part, step by step along the nodes
    let diag = |s: f64| 0.5 * w0 * w0 * s;
    let mut run = if leg_y.is_empty() {
        0.0
    } else {
        by_legendre(&|s| (-(t0 - s) / tau).exp() * diag(s), 0.0, t0, &leg_y)
    };
    let mut part_p: Vec<Vec<[f64; NT]>> = Vec::with_capacity(pieces.len());
    for ps in pieces {
        let mut out = Vec::with_capacity(ps.len());
        for pc in ps {
            let l = pc.b - pc.a;
            // P(s_i) = e^-(s_i - a)/tau [P(a) + int_a^s_i e^(s - a)/tau diag h0]
            let f: Vec<f64> = (0..NT)
                .map(|i| {
                    let s = pc.a + l * g.x[i];
                    ((s - pc.a) / tau).exp() * diag(s) * pc.v[i]
                })
                .collect();
            let mut vals = [0.0; NT];
            for i in 0..NT {
                let si: f64 = (0..NT).map(|j| smat[i][j] * f[j]).sum();
                vals[i] = (-(l * g.x[i]) / tau).exp() * (run + l * si);
            }
            run =
                (-l / tau).exp() * (run + l * g.w.iter().zip(&f).map(|(w, x)| w * x).sum::<f64>());
            out.push(vals);
        }
        part_p.push(out);
    }
    // block Legendre moments of h0 (in y on each block) for the product rule
    let nb = (n - k0).div_ceil(block_steps);
    let blocks: Vec<(f64, f64, Vec<f64>)> = (0..nb)
        .into_par_iter()
        .map(|b| {
            let (k_lo, k_hi) = (k0 + b * block_steps, (k0 + (b + 1) * block_steps).min(n));
            let (s_lo, s_hi) = (k_lo as f64 * dt, k_hi as f64 * dt);
            let mut eta = vec![0.0; LEG + 1];
            let mut pl = vec![0.0; LEG + 1];
            for k in k_lo..k_hi {
                for pc in &pieces[k - k0] {
                    let l = pc.b - pc.a;
                    for i in 0..NT {
                        let s = pc.a + l * g.x[i];
                        legendre_all(LEG, 2.0 * (s - s_lo) / (s_hi - s_lo) - 1.0, &mut pl);
                        for j in 0..=LEG {
                            eta[j] += pl[j] * pc.v[i] * g.w[i] * l * 2.0 / (s_hi - s_lo);
                        }
                    }
                }
            }
            (s_lo, s_hi, eta)
        })
        .collect();
    // R(t) = int_0^t M(t, s) h0(s) ds
    let rem = |t: f64| -> f64 {
        let m = |s: f64| kernel_m(w0, tau, t, s);
        let mut s = 0.0;
        if !leg_y.is_empty() {
            s += by_legendre(&m, 0.0, t0, &leg_y);
        }
        let kt = ((t / dt).floor() as usize).min(n - 1);
        for (s_lo, s_hi, eta) in &blocks {
            if *s_hi <= kt as f64 * dt + 1e-12 * dt {
                s += by_legendre(&m, *s_lo, *s_hi, eta);
            } else if *s_lo < t {
                // the block holding t: its whole steps by their nodes, then
                // the step holding t through its pieces' interpolants
                let k_lo = (s_lo / dt).round() as usize;
                for k in k_lo..=kt {
                    for pc in &pieces[k - k0] {
                        let l = pc.b - pc.a;
                        if pc.b <= t {
                            for i in 0..NT {
                                s += g.w[i] * l * m(pc.a + l * g.x[i]) * pc.v[i];
                            }
                        } else if pc.a < t {
                            let lt = t - pc.a;
                            for (y, w) in g.x.iter().zip(&g.w) {
                                let x = pc.a + lt * y;
                                s += w * lt * m(x) * bary_eval(g, &bw, &pc.v, (x - pc.a) / l);
                            }
                        }
                    }
                }
            }
        }
        s
    };
    // Chebyshev panels over [t0, n dt]. R is two orders smoother than h0,
    // but h0's oscillation of phase t_d/t still shows in it at the 1e-13
    // level early on, so panels are graded to a quarter of its local
    // period, 2 pi t^2/t_d, up to min(tau, 2).
    let w_max = tau.min(2.0).max(4.0 * dt);
    let mut edges = vec![t0];
    while *edges.last().unwrap() < t_hi {
        let lo = *edges.last().unwrap();
        let td = sources
            .iter()
            .filter(|s| lo + w_max >= s.start)
            .map(|s| s.t_d)
            .fold(0.0, f64::max);
        let w = if td > 0.0 {
            (0.5 * PI * lo * lo / td).min(w_max)
        } else {
            w_max
        }
        .max(dt);
        edges.push((lo + w).min(t_hi));
    }
    let np = edges.len() - 1;
    const CD: usize = 20;
    let cheb: Vec<Vec<f64>> = (0..np)
        .into_par_iter()
        .map(|i| {
            let (lo, hi) = (edges[i], edges[i + 1]);
            let vals: Vec<f64> = (0..=CD)
                .map(|j| {
                    let x = ((2 * j + 1) as f64 * PI / (2 * (CD + 1)) as f64).cos();
                    rem(0.5 * (lo + hi) + 0.5 * (hi - lo) * x)
                })
                .collect();
            (0..=CD)
                .map(|k| {
                    let s: f64 = (0..=CD)
                        .map(|j| {
                            vals[j] * ((k * (2 * j + 1)) as f64 * PI / (2 * (CD + 1)) as f64).cos()
                        })
                        .sum();
                    s * if k == 0 { 1.0 } else { 2.0 } / (CD + 1) as f64
                })
                .collect()
        })
        .collect();
    let rem_at = |t: f64| -> f64 {
        let i = edges
            .partition_point(|&e| e <= t)
            .saturating_sub(1)
            .min(np - 1);
        let (lo, hi) = (edges[i], edges[i + 1]);
        let u = (2.0 * t - lo - hi) / (hi - lo);
        let c = &cheb[i];
        let (mut b1, mut b2) = (0.0, 0.0);
        for &ck in c.iter().skip(1).rev() {
            let b0 = 2.0 * u * b1 - b2 + ck;
            b2 = b1;
            b1 = b0;
        }
        u * b1 - b2 + c[0]
    };
    // R straight from the nodes (no Legendre blocks), to check the blocks'
    // product rule
    let rem_direct = |t: f64| -> f64 {
        let m = |s: f64| kernel_m(w0, tau, t, s);
        let mut s = 0.0;
        if !leg_y.is_empty() {
            s += by_legendre(&m, 0.0, t0, &leg_y);
        }
        for ps in pieces {
            for pc in ps {
                let l = pc.b - pc.a;
                if pc.b <= t {
                    for i in 0..NT {
                        s += g.w[i] * l * m(pc.a + l * g.x[i]) * pc.v[i];
                    }
                } else if pc.a < t {
                    let lt = t - pc.a;
                    for (y, w) in g.x.iter().zip(&g.w) {
                        let x = pc.a + lt * y;
                        s += w * lt * m(x) * bary_eval(g, &bw, &pc.v, (x - pc.a) / l);
                    }
                }
            }
        }
        s
    };
    // interpolation error of the remainder between the Chebyshev nodes of a
    // spread of panels, and the product rule's against the direct sum
    let mut err = 0.0f64;
    for i in (0..np).step_by((np / 16).max(1)) {
        for f in [0.13, 0.5, 0.91] {
            let t = edges[i] + f * (edges[i + 1] - edges[i]);
            err = err.max((rem(t) - rem_at(t)).abs());
        }
    }
    for f in [0.37, 0.71, 1.0] {
        let t = t0 + f * (t_hi - t0);
        err = err.max((rem(t) - rem_direct(t)).abs());
    }
    let values = pieces
        .iter()
        .zip(&part_p)
        .map(|(ps, pp)| {
            ps.iter()
                .zip(pp)
                .map(|(pc, p1)| {
                    let l = pc.b - pc.a;
                    let mut v = [0.0; NT];
                    for i in 0..NT {
                        v[i] = pc.v[i] - p1[i] - rem_at(pc.a + l * g.x[i]);
                    }
                    v
                })
                .collect()
        })
        .collect();
    (values, err)
}

#[cfg(test)]
mod tests {
    use super::super::kernel::{exact_kernel, exact_kernel_with, modal_kernel, ExactOptions};
    use super::*;
    use crate::boundary::{build_modal_set, plate::Plate as PlateBoundary, ModeSelection};
    use crate::scene::Load;

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    fn unbounded(a: f64) -> Geometry {
        Geometry {
            size: None,
            contacts: vec![vec![0.0, 0.0]],
            patch_radius: a,
        }
    }

    #[test]
    fn finite_plates_that_would_take_hours_are_refused_up_front() {
        // The boundaries study's plate (200 x 200) to t = 150 would need
        // ~4e4 images at the default tolerance (see the module doc): the
        // plan-time check says so without building anything; unbounded
        // plates pass.
        use super::super::kernel::validate;
        let med = Medium::Plate {
            bending: 0.1,
            density: 0.1,
            foundation: 0.001,
        };
        let square = Geometry {
            size: Some(vec![200.0, 200.0]),
            contacts: vec![vec![100.0, 100.0]],
            patch_radius: 2.0,
        };
        let e = validate(&med, &square, 0.01, 15000).unwrap_err();
        assert!(e.message.contains("modal kernel"), "{}", e.message);
        let e = validate(&med, &square, 0.01, 3000).unwrap_err();
        assert!(e.message.contains("modal kernel"), "{}", e.message);
        assert!(validate(&med, &unbounded(2.0), 0.01, 15000).is_ok());
        // even a small plate for a short run: at 1e-14 its far images,
        // though tiny, oscillate too fast to be affordable
        let small = Geometry {
            size: Some(vec![10.0, 8.0]),
            contacts: vec![vec![3.0, 4.0]],
            patch_radius: 1.0,
        };
        assert!(validate(&med, &small, 0.1, 10).is_err());
        let two = Geometry {
            size: None,
            contacts: vec![vec![0.0, 0.0], vec![7.0, 3.0]],
            patch_radius: 1.0,
        };
        assert!(validate(&med, &two, 0.01, 15000).is_ok());
    }

    #[test]
    fn node_interpolant_and_running_integral_are_exact_on_polynomials() {
        // On NT Gauss nodes the interpolant reproduces any polynomial of
        // degree < NT, and so does its running integral.
        let g = Gauss::new(NT);
        let bw = bary_weights(&g);
        let sm = running_integral_matrix(&g);
        let p = |x: f64| 0.3 - 1.7 * x + 2.2 * x.powi(4) - 0.9 * x.powi(7);
        let ip = |x: f64| 0.3 * x - 0.85 * x * x + 0.44 * x.powi(5) - 0.1125 * x.powi(8);
        let mut v = [0.0; NT];
        for (vi, x) in v.iter_mut().zip(&g.x) {
            *vi = p(*x);
        }
        for u in [0.0, 0.137, 0.5, 0.99, 1.0] {
            assert!((bary_eval(&g, &bw, &v, u) - p(u)).abs() < 1e-14);
        }
        for (row, x) in sm.iter().zip(&g.x) {
            let s: f64 = row.iter().zip(&v).map(|(a, b)| a * b).sum();
            assert!((s - ip(*x)).abs() < 1e-15, "{x}: {s} vs {}", ip(*x));
        }
        // spherical Bessel functions across the three branches, against
        // j_n from sin/cos closed forms (j_2 = (3/x^3 - 1/x) sin x - 3 cos x/x^2)
        for x in [0.3f64, 0.7, 3.0, 17.0, 40.0] {
            let j = spherical_bessel(16, x);
            let j2 = (3.0 / x.powi(3) - 1.0 / x) * x.sin() - 3.0 * x.cos() / (x * x);
            assert!(
                (j[2] - j2).abs() < 1e-15 * (1.0 + 1.0 / x.powi(2)),
                "x {x}: {} vs {j2}",
                j[2]
            );
        }
    }

    #[test]
    fn plate_reference_coefficients_match_k_space_quadrature() {
        // The boundaries study's plate (D = rho h = 0.1, k_f = 0.001, a = 2,
        // dt = 0.01) against the Hankel form integrated independently: R0
        // in 20-digit arithmetic (mpmath, tanh-sinh between the zeros of the
        // disk factor up to k = 3000, plus the tail's closed form), H_1 the
        // same way, H_10.. by QUADPACK's Fourier-integral routine QAWF
        // (scipy) in w. Steps 0..15 come from the k-space route here, the
        // rest from the time route, so both are checked.
        let med = Medium::Plate {
            bending: 0.1,
            density: 0.1,
            foundation: 0.001,
        };
        let k = exact_kernel(&med, &unbounded(2.0), 0.01, 5000).unwrap();
        let reference = [
            (0usize, 1.3020980342254812e-05, 1e-14),
            (1, 7.732_360_716_220_0e-5, 1e-13),
            (10, 7.2853289177998e-4, 3e-14),
            (100, 5.824_086_086_447_113e-3, 3e-14),
            (1000, 9.11423323711213e-3, 3e-14),
            (5000, -2.261_749_204_413_401e-3, 3e-13),
        ];
        for (m, v, tol) in reference {
            println!("H_{m}: relative deviation {:+.1e}", k.h[0][m] / v - 1.0);
            assert!(
                rel(k.h[0][m], v) < tol,
                "H_{m} = {:.16e} vs {v:.16e}",
                k.h[0][m]
            );
        }
        println!("error estimate {:.1e}", k.error_estimate);
        assert!(k.error_estimate < 1e-13);
    }

    #[test]
    fn plate_patch_moves_as_its_own_mass_at_first() {
        // h = t/m - (4/3) kappa t^(3/2) + ..., m = rho h pi a^2, from the
        // mean of h'' = -(sqrt(beta)/(pi rho h a^2 p)) J1(z) sin z,
        // z = a^2/(2p), p = sqrt(beta) t (see the module doc) with
        // J1(z) ~ sqrt(2/(pi z)) cos(z - 3pi/4): kappa = beta^(1/4)/(pi rho h
        // a^3 sqrt(2 pi)). Against the half hat: 6 m R0/dt^2 = 1 -
        // (96/105) sqrt(sqrt(beta) dt)/(a sqrt(2 pi)) + O((dt/t_a)^(3/2)).
        let (d, rh, a): (f64, f64, f64) = (0.1, 0.1, 2.0);
        let sb = (d / rh).sqrt();
        let m = rh * PI * a * a;
        for dt in [1e-3, 1e-4] {
            let med = Medium::Plate {
                bending: d,
                density: rh,
                foundation: 0.001,
            };
            let k = exact_kernel(&med, &unbounded(a), dt, 4).unwrap();
            let ratio = 6.0 * m * k.h[0][0] / (dt * dt);
            let expect = 1.0 - 96.0 / 105.0 * (sb * dt).sqrt() / (a * (2.0 * PI).sqrt());
            let t_a = a * a / sb;
            assert!(
                (ratio - expect).abs() < 10.0 * (dt / t_a).powf(1.5),
                "dt {dt}: {ratio} vs {expect}"
            );
        }
    }

    #[test]
    fn small_disk_on_a_plate_is_the_point_dashpot() {
        // A point force on an unbounded Kirchhoff plate: w' = F/(8 sqrt(D
        // rho h)) (the point mobility of an infinite plate; e.g. Cremer,
        // Heckl & Petersson, Structure-Borne Sound, 2005), i.e. h = C0 pi/2 = 1/(8 sqrt(D rho h)) for t > 0.
        // A disk of radius a reaches it after t_a = a^2/sqrt(beta): with
        // si(u) = pi/2 - u + O(u^3) and E|x - y|^2 = a^2 over the disk,
        // h = C0 pi/2 (1 - b/t), b = a^2/(2 pi sqrt(beta)). A foundation
        // multiplies the point response by J0(w0 t) (the Klein-Gordon
        // factor above) and the correction becomes -b cos(w0 t)/t (from
        // int_0^pi/2 J1(x cos theta) d theta = (1 - cos x)/x). Here
        // t_a = 1e-4 << dt, so step 0 is integrated in time.
        let (d, rh, a): (f64, f64, f64) = (1.0, 1.0, 0.01);
        let dt = 0.01;
        let dash = 1.0 / (8.0 * (d * rh).sqrt());
        let b = a * a / (2.0 * PI);
        for kf in [0.0, 0.04] {
            let w0 = (kf / rh).sqrt();
            let med = Medium::Plate {
                bending: d,
                density: rh,
                foundation: kf,
            };
            let k = exact_kernel(&med, &unbounded(a), dt, 300).unwrap();
            println!("k_f {kf}: error estimate {:.1e}", k.error_estimate);
            let g = Gauss::new(24);
            let h = |t: f64| dash * (libm::j0(w0 * t) - b * (w0 * t).cos() / t);
            for m in (10..=300).step_by(29) {
                let tm = m as f64 * dt;
                let exact = g.integrate(tm - dt, tm, |t| (1.0 - (tm - t) / dt) * h(t))
                    + g.integrate(tm, tm + dt, |t| (1.0 - (t - tm) / dt) * h(t));
                assert!(
                    rel(k.h[0][m], exact) < 1e-9,
                    "k_f {kf} H_{m}: {} vs {exact}",
                    k.h[0][m]
                );
                // velocity: G_m = int hat_m h'
                let hp = |t: f64| {
                    dash * (-w0 * libm::j1(w0 * t)
                        + b * ((w0 * t).cos() / (t * t) + w0 * (w0 * t).sin() / t))
                };
                let gv = g.integrate(tm - dt, tm, |t| (1.0 - (tm - t) / dt) * hp(t))
                    + g.integrate(tm, tm + dt, |t| (1.0 - (t - tm) / dt) * hp(t));
                assert!(
                    (k.g[0][m] - gv).abs() < 1e-9 * dash,
                    "k_f {kf} G_{m}: {} vs {gv}",
                    k.g[0][m]
                );
            }
        }
    }

    #[test]
    fn image_kernel_of_a_finite_plate_matches_its_modes() {
        // Simply supported edges by odd images against the sine modes of the
        // same plate (docs/model.md), disk load: converging with the
        // mode count to within the image tolerance (1e-5 of the dashpot
        // here: plate waves are dispersive and a finite plate needs many
        // images at tight tolerances, see plate.rs).
        let (d, rh, kf, a) = (0.1, 0.1, 0.001, 1.0);
        let (lx, ly) = (10.0, 8.0);
        let contacts = vec![vec![3.0, 4.0], vec![7.5, 2.5]];
        let dt = 0.1;
        let steps = 40;
        let med = Medium::Plate {
            bending: d,
            density: rh,
            foundation: kf,
        };
        let geo = Geometry {
            size: Some(vec![lx, ly]),
            contacts: contacts.clone(),
            patch_radius: a,
        };
        let exact = exact_kernel_with(
            &med,
            &geo,
            dt,
            steps,
            &ExactOptions {
                image_tolerance: 1e-5,
                ..ExactOptions::default()
            },
        )
        .unwrap();
        println!(
            "images {} error estimate {:.1e}",
            exact.images, exact.error_estimate
        );
        let plate = PlateBoundary::new([lx, ly], rh, d, kf);
        let mut last = f64::INFINITY;
        for counts in [16usize, 32, 64] {
            let set = build_modal_set(
                &plate,
                &ModeSelection::Counts(vec![counts, counts]),
                &contacts,
                Load::Disk,
                a,
                true,
            );
            let modal = modal_kernel(&set, dt, steps);
            let mut dev = 0.0f64;
            for p in 0..4 {
                let top = exact.h[0].iter().fold(0.0f64, |s, x| s.max(x.abs()));
                let dv = (0..=steps)
                    .map(|m| (modal.h[p][m] - exact.h[p][m]).abs())
                    .fold(0.0, f64::max)
                    / top;
                dev = dev.max(dv);
            }
            println!("{counts} x {counts}: max deviation / max H_00 {dev:.2e}");
            assert!(
                dev < 0.5 * last || dev < 1e-5,
                "{counts}: {dev:e} after {last:e}"
            );
            last = dev;
        }
        assert!(last < 1e-5, "{last:e}");
    }
}
