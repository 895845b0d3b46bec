//! The contact laws (docs/model.md): Hertz, F = k max(d, 0)^(3/2), and
//! Hunt-Crossley's dissipative form of it (Contact dissipation), F = k
//! d^(3/2) (1 + (3/2) alpha d'), kept >= 0, with its coefficient of
//! restitution; and the implicit boundary-contact solve of the `iterative`
//! scheme. (The schemes apply Hunt-Crossley's viscous part at run time in
//! `scheme::damping`.)

/// F = k max(d, 0)^(3/2). `d * sqrt(d)` is several times cheaper than `powf`.
#[inline(always)]
pub fn hertz_force(k: f64, d: f64) -> f64 {
    if d > 0.0 {
        k * d * d.sqrt()
    } else {
        0.0
    }
}

/// (2/5) k d^(5/2) = (2/5) F d, for an already known force.
#[inline(always)]
pub fn hertz_potential(force: f64, d: f64) -> f64 {
    if d > 0.0 {
        0.4 * force * d
    } else {
        0.0
    }
}

/// Hertz constant between two spheres: k = (4/3) E* sqrt(R*).
pub fn hertz_constant(r_a: f64, e_a: f64, nu_a: f64, r_b: Option<f64>, e_b: f64, nu_b: f64) -> f64 {
    let e_star = 1.0 / ((1.0 - nu_a * nu_a) / e_a + (1.0 - nu_b * nu_b) / e_b);
    // r_b = None is a flat (sphere on a plane): R* = R_a.
    let r_star = match r_b {
        Some(r_b) => r_a * r_b / (r_a + r_b),
        None => r_a,
    };
    4.0 / 3.0 * e_star * r_star.sqrt()
}

/// Peak overlap of a sphere of (reduced) mass `mu` striking with speed `v`:
/// d_max = (5 mu v^2 / (4 k))^(2/5).
pub fn peak_overlap(mu: f64, v: f64, k: f64) -> f64 {
    (5.0 * mu * v * v / (4.0 * k)).powf(0.4)
}

/// t_c v / d_max for a Hertz impact: 2 * int_0^1 (1 - s^(5/2))^(-1/2) ds
/// = (4/5) B(2/5, 1/2) (Johnson, Contact Mechanics, section 11.4).
pub const HERTZ_DURATION: f64 = 2.943_275_184_324_705;

/// Duration of one Hertz impact of reduced mass `mu` at closing speed `v`.
pub fn contact_time(mu: f64, v: f64, k: f64) -> f64 {
    HERTZ_DURATION * peak_overlap(mu, v, k) / v
}

// ---------------------------------------------------------------- Hunt-Crossley

/// Coefficient of restitution of a Hunt-Crossley impact with alpha times
/// the impact speed = `x`. In d = D y, t = (D/v) s with D = (mu v^2/k)^(2/5)
/// an impact of any mass and Hertz constant is y'' = -max(y^(3/2) (1 + (3/2)
/// x y'), 0), y(0) = 0, y'(0) = 1: e depends on x = alpha v alone (Hunt and
/// Crossley, J. Appl. Mech. 42 (1975) 440, who give e = 1 - alpha v to first
/// order). Integrated here with RK4 to ~1e-10.
pub fn hc_restitution(x: f64) -> f64 {
    let rhs = |y: f64, p: f64| -> f64 {
        if y <= 0.0 {
            0.0
        } else {
            -(y * y.sqrt() * (1.0 + 1.5 * x * p)).max(0.0)
        }
    };
    let h = 2e-4;
    let (mut y, mut p) = (0.0f64, 1.0f64);
    // the elastic impact lasts ~2.94 (HERTZ_DURATION); a damped one is
    // shorter in compression and longer in restitution, bounded by the free
    // flight at the exit speed once the force has vanished
    for _ in 0..5_000_000 {
        let k1 = (p, rhs(y, p));
        let k2 = (
            p + 0.5 * h * k1.1,
            rhs(y + 0.5 * h * k1.0, p + 0.5 * h * k1.1),
        );
        let k3 = (
            p + 0.5 * h * k2.1,
            rhs(y + 0.5 * h * k2.0, p + 0.5 * h * k2.1),
        );
        let k4 = (p + h * k3.1, rhs(y + h * k3.0, p + h * k3.1));
        let yn = y + h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        let pn = p + h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        if yn <= 0.0 && pn < 0.0 {
            // near y = 0 the force ~ y^(3/2) is negligible: the speed at
            // the crossing is pn to O(h y^(3/2))
            return -pn;
        }
        (y, p) = (yn, pn);
    }
    -p
}

/// The Hunt-Crossley alpha that gives restitution `e` at impact speed `v`:
/// the inverse of `hc_restitution` (decreasing in x), found by a secant
/// search on log x started from Hunt and Crossley's first-order x = 1 - e.
pub fn alpha_for_restitution(e: f64, v: f64) -> f64 {
    if e >= 1.0 {
        return 0.0;
    }
    // bracket in log x, then regula falsi (Illinois) on it
    let g = |lx: f64| hc_restitution(lx.exp()) - e;
    let mut a = (1.0 - e).max(1e-14).ln() - 1.0;
    let mut b = a + 2.0;
    let (mut ga, mut gb) = (g(a), g(b));
    while ga < 0.0 {
        a -= 2.0;
        ga = g(a);
    }
    while gb > 0.0 {
        b += 2.0;
        gb = g(b);
    }
    let mut side = 0;
    for _ in 0..100 {
        let c = (a * gb - b * ga) / (gb - ga);
        let gc = g(c);
        if gc.abs() < 1e-12 || (b - a).abs() < 1e-13 {
            return c.exp() / v;
        }
        if (gc > 0.0) == (ga > 0.0) {
            a = c;
            ga = gc;
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        } else {
            b = c;
            gb = gc;
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
        }
    }
    (0.5 * (a + b)).exp() / v
}

/// Hunt-Crossley force of overlap `d`, elastic part `f_el` = k d^(3/2) and
/// closing speed `rate`.
#[inline(always)]
pub fn hc_force(f_el: f64, alpha: f64, rate: f64) -> f64 {
    (f_el * (1.0 + 1.5 * alpha * rate)).max(0.0)
}

// ---------------------------------------------------------------- implicit solve

/// Outcome of one implicit contact solve.
#[derive(Debug, Clone, Copy, Default)]
pub struct SolveInfo {
    pub iterations: u32,
    pub residual: f64,
}

/// Solve d + c d^(3/2) = x for the overlap d >= 0 (c >= 0).
///
/// The left side is increasing and convex in d, so Newton started above the
/// root decreases monotonically onto it; min(x, (x/c)^(2/3)) is such a start
/// and keeps the count low when the boundary is compliant (c sqrt(x) >> 1).
pub fn solve_overlap(x: f64, c: f64, tol: f64, max_iter: u32) -> (f64, SolveInfo) {
    if x <= 0.0 {
        return (
            0.0,
            SolveInfo {
                iterations: 0,
                residual: 0.0,
            },
        );
    }
    let mut d = if c > 0.0 {
        x.min((x / c).powf(2.0 / 3.0))
    } else {
        x
    };
    let mut it = 0;
    let mut residual = f64::INFINITY;
    while it < max_iter {
        it += 1;
        let sd = d.sqrt();
        let h = d + c * d * sd - x;
        let dh = 1.0 + 1.5 * c * sd;
        let step = h / dh;
        d -= step;
        if d <= 0.0 {
            // Rounding can overshoot at a root that is tiny compared with x.
            d = 0.0;
        }
        residual = step.abs() / x;
        if residual <= tol {
            break;
        }
    }
    (
        d,
        SolveInfo {
            iterations: it,
            residual,
        },
    )
}

/// End-of-step boundary forces of every chain: d_j + sum_i D_ji F_i = x_j
/// with F_i = k_i d_i^(3/2), D the (symmetric, positive) matrix of the
/// boundary's instantaneous contact compliances. One chain: a scalar Newton
/// solve. Several: successive iteration (nonlinear Gauss-Seidel), each sweep
/// a scalar solve per chain; it converges because the system is the
/// stationarity condition of a strictly convex function (D is a Gram
/// matrix, the inverse Hertz law is monotone). `f` holds the start (the
/// last forces) and receives the solution; `overlaps` the d_j that go with
/// it.
pub fn solve_contacts(
    d: &nalgebra::DMatrix<f64>,
    x: &[f64],
    k: &[f64],
    f: &mut [f64],
    overlaps: &mut [f64],
    tol: f64,
    max_it: u32,
) -> SolveInfo {
    let info = gauss_seidel(f, tol, max_it, |j, f| {
        let xj = minus_others(x[j], d, j, f);
        let (dj, info) = solve_overlap(xj, d[(j, j)] * k[j], tol, max_it);
        (hertz_force(k[j], dj), info)
    });
    minus_all(x, d, f, overlaps);
    info
}

/// The boundary contacts' viscous side (`solve_contacts_damped`): each
/// chain's Hunt-Crossley alpha (0: elastic) and its closing speed
/// `rate - C F`, linear in the end-of-step forces F.
pub struct Closing<'a> {
    pub alpha: &'a [f64],
    pub rate: &'a [f64],
    pub c: &'a nalgebra::DMatrix<f64>,
}

/// `solve_contacts` with Hunt-Crossley boundary contacts: F_j = k_j d_j^(3/2)
/// (1 + 3/2 alpha_j d_j')_+ with d = x - D F and d' = rate - C F. Per chain
/// the residual phi(F) = F - (that force) is increasing on [0, x_j / D_jj]
/// (both the overlap and the closing speed fall as F grows), negative or
/// zero at 0 and positive at the top, so a bracketed Newton iteration
/// finds its one root. `rates` receives the closing speeds at the solution.
#[allow(clippy::too_many_arguments)]
pub fn solve_contacts_damped(
    d: &nalgebra::DMatrix<f64>,
    x: &[f64],
    k: &[f64],
    closing: &Closing,
    f: &mut [f64],
    overlaps: &mut [f64],
    rates: &mut [f64],
    tol: f64,
    max_it: u32,
) -> SolveInfo {
    let c = closing.c;
    let info = gauss_seidel(f, tol, max_it, |j, f| {
        let xj = minus_others(x[j], d, j, f);
        let rj = minus_others(closing.rate[j], c, j, f);
        hc_root(
            xj,
            d[(j, j)],
            rj,
            c[(j, j)],
            k[j],
            closing.alpha[j],
            (tol, max_it),
        )
    });
    minus_all(x, d, f, overlaps);
    minus_all(closing.rate, c, f, rates);
    info
}

/// Nonlinear Gauss-Seidel over the chains: each sweep sets every f_j to
/// `solve(j, f)` (a scalar solve against the others' current forces) until
/// no force changes by more than `tol` of the largest; one chain is one
/// solve. The scalar solves' iterations add up, their residuals take the max.
pub(crate) fn gauss_seidel(
    f: &mut [f64],
    tol: f64,
    max_it: u32,
    mut solve: impl FnMut(usize, &[f64]) -> (f64, SolveInfo),
) -> SolveInfo {
    let nc = f.len();
    let mut total = 0u32;
    let mut residual = 0.0f64;
    for _sweep in 0..max_it {
        let mut change = 0.0f64;
        let mut scale = 0.0f64;
        for j in 0..nc {
            let (fj, info) = solve(j, f);
            total += info.iterations;
            residual = residual.max(info.residual);
            change = change.max((fj - f[j]).abs());
            scale = scale.max(fj);
            f[j] = fj;
        }
        if nc == 1 || change <= tol * scale {
            break;
        }
    }
    SolveInfo {
        iterations: total,
        residual,
    }
}

/// start - sum_{i != j} m[j, i] f_i.
#[inline]
fn minus_others(start: f64, m: &nalgebra::DMatrix<f64>, j: usize, f: &[f64]) -> f64 {
    let mut v = start;
    for (i, fi) in f.iter().enumerate() {
        if i != j {
            v -= m[(j, i)] * fi;
        }
    }
    v
}

/// out = x - m f.
fn minus_all(x: &[f64], m: &nalgebra::DMatrix<f64>, f: &[f64], out: &mut [f64]) {
    for (j, o) in out.iter_mut().enumerate() {
        let mut v = x[j];
        for (i, fi) in f.iter().enumerate() {
            v -= m[(j, i)] * fi;
        }
        *o = v;
    }
}

/// The root F >= 0 of F = hc_force(k (x - a F)^(3/2), alpha, r - c F)
/// (a > 0, c >= 0), and the relative residual it was found to. The root
/// lies below both x / a (no overlap left) and the law's force at F = 0.
fn hc_root(
    x: f64,
    a: f64,
    r: f64,
    c: f64,
    k: f64,
    alpha: f64,
    (tol, max_it): (f64, u32),
) -> (f64, SolveInfo) {
    let done = |f: f64, residual: f64, iterations: u32| {
        (
            f,
            SolveInfo {
                iterations,
                residual,
            },
        )
    };
    if x <= 0.0 || 1.0 + 1.5 * alpha * r <= 0.0 {
        // no overlap without force, or parting faster than the law holds
        return done(0.0, 0.0, 0);
    }
    let phi = |f: f64| -> (f64, f64) {
        let dd = x - a * f;
        if dd <= 0.0 {
            return (f, 1.0);
        }
        let fac = 1.0 + 1.5 * alpha * (r - c * f);
        if fac <= 0.0 {
            return (f, 1.0);
        }
        let sq = dd.sqrt();
        let fe = k * dd * sq;
        (
            f - fe * fac,
            1.0 + 1.5 * k * sq * a * fac + fe * 1.5 * alpha * c,
        )
    };
    let size = k * x * x.sqrt() * (1.0 + 1.5 * alpha * r);
    if size < f64::MIN_POSITIVE {
        // a force below the normal doubles (an overlap of ~1e-205 or less):
        // the compliance cannot move it
        return done(size, 0.0, 0);
    }
    // the law's force falls as F grows, so it is at most its value at 0
    let (mut lo, mut hi) = (0.0, (x / a).min(size));
    // the undamped force at the bracket's start: Newton from below
    let mut f = k * x * x.sqrt() * (1.0 + 1.5 * alpha * r) / (1.0 + 1.5 * k * x.sqrt() * a);
    if !(f > lo && f < hi) {
        f = 0.5 * (lo + hi);
    }
    for it in 1..=max_it.max(60) {
        let (p, dp) = phi(f);
        if p > 0.0 {
            hi = f;
        } else {
            lo = f;
        }
        let mut next = f - p / dp;
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        let step = (next - f).abs();
        f = next;
        if step <= tol * f.max(1e-300) || hi - lo <= tol * hi {
            let res = phi(f).0.abs() / size.max(f).max(1e-300);
            return done(f, res, it);
        }
    }
    let res = phi(f).0.abs() / size.max(f).max(1e-300);
    done(f, res, max_it)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn damped_contact_solve_satisfies_its_law() {
        // the solution is a fixed point of the Hunt-Crossley law at the
        // overlap and closing speed it implies; with alpha = 0 it is the
        // elastic solve's
        let d = nalgebra::DMatrix::from_row_slice(2, 2, &[0.3, 0.05, 0.05, 0.2]);
        let c = nalgebra::DMatrix::from_row_slice(2, 2, &[0.7, 0.1, 0.1, 0.4]);
        let (x, k) = ([0.8, 0.5], [2.0, 3.0]);
        for (alpha, rate) in [
            ([0.0, 0.0], [0.3, -0.2]),
            ([0.4, 1.1], [0.3, -0.2]),
            ([5.0, 0.2], [2.0, 1.0]),
        ] {
            let closing = Closing {
                alpha: &alpha,
                rate: &rate,
                c: &c,
            };
            let (mut f, mut ov, mut r) = ([0.0; 2], [0.0; 2], [0.0; 2]);
            let info =
                solve_contacts_damped(&d, &x, &k, &closing, &mut f, &mut ov, &mut r, 1e-14, 100);
            assert!(info.residual < 1e-12, "{info:?}");
            for j in 0..2 {
                let law = hc_force(hertz_force(k[j], ov[j]), alpha[j], r[j]);
                assert!(
                    (f[j] - law).abs() <= 1e-12 * law.max(1.0),
                    "{j}: {} vs {law}",
                    f[j]
                );
            }
            if alpha == [0.0, 0.0] {
                let (mut fe, mut oe) = ([0.0; 2], [0.0; 2]);
                solve_contacts(&d, &x, &k, &mut fe, &mut oe, 1e-14, 100);
                assert!((f[0] - fe[0]).abs() < 1e-12 && (f[1] - fe[1]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn overlap_solve_satisfies_equation() {
        for &(x, c) in &[(1.0, 0.0), (1.0, 1e-6), (2.0, 3.0), (1e-9, 1e6), (5.0, 1e8)] {
            let (d, info) = solve_overlap(x, c, 1e-14, 100);
            let r = d + c * d.powf(1.5) - x;
            assert!(r.abs() <= 1e-12 * x, "x={x} c={c} d={d} r={r}");
            assert!(info.iterations < 30);
        }
    }

    #[test]
    fn contact_time_matches_hertz_constant() {
        // t_c v / d_max is the same constant whatever the scales.
        let t = contact_time(0.5, 2.0, 3.0);
        assert!((t * 2.0 / peak_overlap(0.5, 2.0, 3.0) - HERTZ_DURATION).abs() < 1e-12);
    }

    #[test]
    fn restitution_is_one_without_damping_and_falls_with_speed() {
        assert!((hc_restitution(0.0) - 1.0).abs() < 1e-9);
        let mut last = 1.0;
        for x in [1e-3, 1e-2, 0.1, 0.3, 1.0] {
            let e = hc_restitution(x);
            assert!(e < last, "x={x} e={e}");
            last = e;
        }
        // Hunt and Crossley's first order: 1 - e = x + O(x^2)
        let x = 1e-3;
        assert!(((1.0 - hc_restitution(x)) / x - 1.0).abs() < 5e-3);
    }

    #[test]
    fn alpha_inverts_restitution() {
        for (e, v) in [(0.99, 1.0), (0.8, 2.0), (0.5, 0.1), (0.1, 3.0)] {
            let a = alpha_for_restitution(e, v);
            assert!((hc_restitution(a * v) - e).abs() < 1e-9, "e={e} v={v}");
        }
    }
}
