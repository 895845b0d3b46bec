//! Cancellation-free elementary pieces and special functions the schemes
//! and the response kernels share, beyond libm (which supplies j0, j1):
//! sinc and its relatives (the undamped modes' Duhamel integrals), the
//! exact step of a damped mode, and the pieces of the closed-form responses.

use std::f64::consts::FRAC_PI_2;

/// sin(x)/x.
pub fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-8 {
        1.0 - x * x / 6.0
    } else {
        x.sin() / x
    }
}

/// (1 - cos x)/x^2 = 2 sin^2(x/2)/x^2, free of cancellation.
pub fn one_minus_cos_over_x2(x: f64) -> f64 {
    if x.abs() < 1e-8 {
        0.5
    } else {
        let s = (0.5 * x).sin();
        2.0 * s * s / (x * x)
    }
}

/// (1 - sin(x)/x)/x^2: the series where the direct form would cancel (it
/// loses a factor 1/x^2 of relative accuracy), the direct form beyond x = 2
/// where 1 - sin(x)/x > 0.54.
pub fn one_minus_sinc_over_x2(x: f64) -> f64 {
    let x = x.abs();
    if x < 2.0 {
        // sum_k (-1)^k x^2k / (2k+3)!
        let x2 = x * x;
        let mut term = 1.0 / 6.0;
        let mut s = term;
        for k in 1..16 {
            let kk = 2 * k as u32;
            term *= -x2 / f64::from((kk + 2) * (kk + 3));
            s += term;
        }
        s
    } else {
        (1.0 - x.sin() / x) / (x * x)
    }
}

/// z - sin z for z >= 0, by its series where the difference cancels.
pub fn z_minus_sin(z: f64) -> f64 {
    if z < 1.0 {
        // sum_k (-1)^k z^(2k+3) / (2k+3)!
        let z2 = z * z;
        let mut term = z * z2 / 6.0;
        let mut s = term;
        for k in 1..12 {
            let kk = 2 * k as u32;
            term *= -z2 / f64::from((kk + 2) * (kk + 3));
            s += term;
        }
        s
    } else {
        z - z.sin()
    }
}

/// The lens function L(s) = 2 phi - sin(2 phi), cos(phi) = s/(2a), given the
/// distance to the far end 2a - s (exactly, from the caller) and 2a: the
/// intersection area of two disks of radius a whose centres are s apart is
/// a^2 L, and it vanishes like (2a - s)^(3/2), so it is formed from 2a - s
/// directly rather than from s.
pub fn lens(s: f64, two_a_minus_s: f64, two_a: f64) -> f64 {
    if two_a_minus_s <= 0.0 {
        return 0.0;
    }
    if s <= 0.0 {
        return std::f64::consts::PI;
    }
    // phi = acos(s / 2a) = 2 asin(sqrt((1 - s/2a)/2))
    let phi = if s > 0.5 * two_a {
        2.0 * (0.5 * two_a_minus_s / two_a).sqrt().asin()
    } else {
        (s / two_a).acos()
    };
    z_minus_sin(2.0 * phi)
}

/// si(x) = pi/2 - Si(x) = int_x^inf sin(y)/y dy for x >= 0.
pub fn si_complement(x: f64) -> f64 {
    if x <= 4.0 {
        // Si by its power series (terms fall fast enough below x = 4 to
        // lose at most one digit to cancellation)
        let x2 = x * x;
        let mut term = x;
        let mut s = x;
        for k in 1..40 {
            let kf = k as f64;
            term *= -x2 / ((2.0 * kf) * (2.0 * kf + 1.0));
            let add = term / (2.0 * kf + 1.0);
            s += add;
            if add.abs() < 1e-18 * s.abs() {
                break;
            }
        }
        FRAC_PI_2 - s
    } else {
        // si(x) = -Im E1(i x), E1 by its continued fraction
        // E1(z) = e^-z / (z + 1/(1 + 1/(z + 2/(1 + 2/(z + ...))))), evaluated
        // in its even form b_k = z + 2k - 1, a_k = -(k-1)^2 (the even part
        // of Abramowitz & Stegun 5.1.22), which converges quickly for |z| >= 4.
        -e1_imag_axis(x).1
    }
}

/// E1(i x) for x >= 4 as (re, im), by the modified Lentz algorithm on the
/// even contraction of the continued fraction.
fn e1_imag_axis(x: f64) -> (f64, f64) {
    type C = (f64, f64);
    fn add(a: C, b: C) -> C {
        (a.0 + b.0, a.1 + b.1)
    }
    fn mul(a: C, b: C) -> C {
        (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0)
    }
    fn inv(a: C) -> C {
        let d = a.0 * a.0 + a.1 * a.1;
        (a.0 / d, -a.1 / d)
    }
    fn scale(a: C, s: f64) -> C {
        (a.0 * s, a.1 * s)
    }
    let tiny = 1e-300;
    // f = 1/(b1 + a2/(b2 + a3/(b3 + ...))), b_k = z + 2k - 1, a_k = -(k-1)^2
    let z: C = (0.0, x);
    let mut b = add(z, (1.0, 0.0));
    let mut c: C = (1.0 / tiny, 0.0);
    let mut d = inv(b);
    let mut h = d;
    for k in 2..1000 {
        let a = -((k - 1) as f64).powi(2);
        b = add(b, (2.0, 0.0));
        d = inv(add(scale(d, a), b));
        c = add(b, scale(inv(c), a));
        let del = mul(c, d);
        h = mul(h, del);
        if (del.0 - 1.0).abs() + del.1.abs() < 1e-16 {
            break;
        }
    }
    // times e^{-z} = cos x - i sin x
    mul(h, (x.cos(), -x.sin()))
}

/// int_0^1 w(xi) e^{i x xi} d xi for the quadratic w = c0 + c1 xi + c2 xi^2,
/// as (re, im): by its power series for |x| < 2 (the closed form cancels
/// there), by parts beyond.
pub fn poly_exp_moment(c: [f64; 3], x: f64) -> (f64, f64) {
    poly_exp_moment_sc(c, x, x.sin_cos())
}

/// `poly_exp_moment` with (sin x, cos x) given (several weights at one x
/// share them).
pub fn poly_exp_moment_sc(c: [f64; 3], x: f64, (sn, cs): (f64, f64)) -> (f64, f64) {
    if x.abs() < 2.0 {
        // sum_n (i x)^n / n! * int w xi^n
        let (mut re, mut im) = (0.0, 0.0);
        let mut p = 1.0; // x^n / n!
        for n in 0..30usize {
            let nf = n as f64;
            let m = c[0] / (nf + 1.0) + c[1] / (nf + 2.0) + c[2] / (nf + 3.0);
            let t = p * m;
            match n % 4 {
                0 => re += t,
                1 => im += t,
                2 => re -= t,
                _ => im -= t,
            }
            p *= x / (nf + 1.0);
            if p.abs() < 1e-20 {
                break;
            }
        }
        (re, im)
    } else {
        // [e^{i x xi} (w/(ix) - w'/(ix)^2 + w''/(ix)^3)]_0^1
        // 1/(ix) = -i/x, 1/(ix)^2 = -1/x^2, 1/(ix)^3 = i/x^3
        let f = |w: f64, wp: f64, wpp: f64| -> (f64, f64) {
            (wp / (x * x), -w / x + wpp / (x * x * x))
        };
        let (w1, wp1, wpp) = (c[0] + c[1] + c[2], c[1] + 2.0 * c[2], 2.0 * c[2]);
        let a1 = f(w1, wp1, wpp);
        let a0 = f(c[0], c[1], wpp);
        let e1 = (a1.0 * cs - a1.1 * sn, a1.0 * sn + a1.1 * cs);
        (e1.0 - a0.0, e1.1 - a0.1)
    }
}

/// e^(-x) I0(x) for x >= 0 (I0 the modified Bessel function): the power
/// series (positive terms, no cancellation) up to x = 20, the asymptotic
/// series e^(-x) I0(x) ~ (2 pi x)^(-1/2) sum_k ((2k-1)!!)^2 / (k! (8x)^k)
/// beyond, cut at its smallest term (~e^(-2x) < 1e-17 there).
pub fn i0_scaled(x: f64) -> f64 {
    let x = x.abs();
    if x <= 20.0 {
        let q = 0.25 * x * x;
        let (mut term, mut sum) = (1.0, 1.0);
        for k in 1..200 {
            let k = k as f64;
            term *= q / (k * k);
            sum += term;
            if term < 1e-17 * sum {
                break;
            }
        }
        sum * (-x).exp()
    } else {
        let (mut term, mut sum) = (1.0, 1.0);
        for k in 1..60 {
            let k = k as f64;
            let next = term * (2.0 * k - 1.0) * (2.0 * k - 1.0) / (8.0 * k * x);
            if next.abs() >= term.abs() {
                break;
            }
            term = next;
            sum += term;
            if term < 1e-17 * sum {
                break;
            }
        }
        sum / (2.0 * std::f64::consts::PI * x).sqrt()
    }
}

/// The Klein-Gordon factor of a medium damped at a uniform rate: with
/// w'' + 2 beta w' + w0^2 w = c^2 lap w + f, w = e^(-beta t) v makes v
/// undamped at w0^2 - beta^2, which is negative when the damping is above
/// the foundation's frequency (cos and J0 become cosh and I0). Every
/// factor carries e^(-beta t) inside, so nothing overflows where the
/// growth of cosh is cancelled by the decay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KleinGordon {
    /// w0^2 - beta^2 and the square root of its size
    pub w2: f64,
    pub w: f64,
    pub beta: f64,
}

impl KleinGordon {
    pub fn new(w0_squared: f64, beta: f64) -> KleinGordon {
        let w2 = w0_squared - beta * beta;
        KleinGordon {
            w2,
            w: w2.abs().sqrt(),
            beta,
        }
    }

    /// e^(-beta t) cos(w tau), or e^(-beta t) cosh(w tau) when w2 < 0.
    #[inline]
    pub fn cos(&self, tau: f64, t: f64) -> f64 {
        if self.beta == 0.0 {
            // undamped: exactly the expression of the undamped kernels
            return (self.w * tau).cos();
        }
        let x = self.w * tau;
        if self.w2 >= 0.0 {
            (-self.beta * t).exp() * x.cos()
        } else {
            0.5 * ((x - self.beta * t).exp() + (-x - self.beta * t).exp())
        }
    }

    /// (s, c): c = `cos`, and s = -dc/dtau: w sin(w tau), or -w sinh(w
    /// tau) when w2 < 0, times e^(-beta t).
    #[inline]
    pub fn sin_cos(&self, tau: f64, t: f64) -> (f64, f64) {
        let x = self.w * tau;
        if self.beta == 0.0 {
            let (s, c) = x.sin_cos();
            return (self.w * s, c);
        }
        if self.w2 >= 0.0 {
            let (s, c) = x.sin_cos();
            let e = (-self.beta * t).exp();
            (e * self.w * s, e * c)
        } else {
            let (a, b) = ((x - self.beta * t).exp(), (-x - self.beta * t).exp());
            (-0.5 * self.w * (a - b), 0.5 * (a + b))
        }
    }

    /// e^(-beta t) J0(w tau), or e^(-beta t) I0(w tau) when w2 < 0.
    #[inline]
    pub fn j0(&self, tau: f64, t: f64) -> f64 {
        let x = self.w * tau;
        if self.beta == 0.0 {
            return libm::j0(x);
        }
        if self.w2 >= 0.0 {
            (-self.beta * t).exp() * libm::j0(x)
        } else {
            i0_scaled(x) * (x - self.beta * t).exp()
        }
    }

    /// Rate at which the factor changes along t: what a time rule must
    /// resolve besides the response's kinks.
    pub fn bandwidth(&self) -> f64 {
        self.w + self.beta
    }
}

// ---------------------------------------------------------------- damped mode

// The exact step of a damped mode, q'' + gamma q' + w^2 q = f(t)/M with
// gamma = 2 zeta w (docs/model.md, Boundary dissipation): its free flow
// and its response to a force held linear over the step (first-order
// hold), in closed form for every zeta (under-, critically and
// overdamped). The undamped schemes keep their own forms; these are used
// only when a boundary dissipates.
/// The free flow over a step h: q(h) = cq q + s v, v(h) = -ws q + cv v.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreeFlow {
    pub cq: f64,
    pub cv: f64,
    pub s: f64,
    pub ws: f64,
}

/// The free flow and the first-order-hold coefficients: with f(t) linear
/// from f0 to f1, q(h) = cq q + s v + a0 f0 + a1 f1 and v(h) = -ws q + cv v
/// + b0 f0 + b1 f1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampedStep {
    pub free: FreeFlow,
    pub a0: f64,
    pub a1: f64,
    pub b0: f64,
    pub b1: f64,
}

fn sinhc(x: f64) -> f64 {
    if x.abs() < 1e-8 {
        1.0
    } else {
        x.sinh() / x
    }
}

/// e^(A h) of the damped oscillator, A = [[0, 1], [-w^2, -gamma]]: with
/// sigma = gamma/2 it is e^(-sigma h) [[C + sigma S, S], [-w^2 S, C - sigma
/// S]], where C = cos(w_d h), S = sin(w_d h)/w_d, w_d = w sqrt(1 - zeta^2)
/// (zeta < 1), or cosh and sinh of g = w sqrt(zeta^2 - 1) (zeta >= 1).
/// h may be negative (the backward stage of a composition).
pub fn free_flow(w: f64, gamma: f64, h: f64) -> FreeFlow {
    let sigma = 0.5 * gamma;
    let zeta = sigma / w;
    // e^(-sigma h) C and e^(-sigma h) S
    let (ec, es) = if zeta < 1.0 {
        // (1 - zeta)(1 + zeta): no cancellation as zeta -> 1
        let wd = w * ((1.0 - zeta) * (1.0 + zeta)).sqrt();
        let e = (-sigma * h).exp();
        (e * (wd * h).cos(), e * h * sinc(wd * h))
    } else {
        let g = w * ((zeta - 1.0) * (zeta + 1.0)).sqrt();
        if (g * h).abs() < 20.0 {
            let e = (-sigma * h).exp();
            (e * (g * h).cosh(), e * h * sinhc(g * h))
        } else {
            // the two real roots -r1, -r2; r1 = w^2/(sigma + g) without the
            // cancellation of sigma - g at large zeta
            let r2 = sigma + g;
            let r1 = w * w / r2;
            let (e1, e2) = ((-r1 * h).exp(), (-r2 * h).exp());
            (0.5 * (e1 + e2), (e1 - e2) / (r2 - r1))
        }
    };
    FreeFlow {
        cq: ec + sigma * es,
        cv: ec - sigma * es,
        s: es,
        ws: w * w * es,
    }
}

/// The exact step of the damped mode under a first-order-hold force.
///
/// For small w h (1 + 2 zeta) the forcing integrals are the series of the
/// phi-functions, y(h) = e^(Ah) y0 + h phi1(Ah) b f0 + h phi2(Ah) b (f1 -
/// f0) with b = (0, 1/M), phi1(z) = sum z^k/(k+1)!, phi2(z) = sum
/// z^k/(k+2)!; else the closed form from the particular solution of a
/// linear force, q_p = (f0 + r t)/(M w^2) - gamma r/(M w^4), r = (f1 -
/// f0)/h, whose cancellation (~ eps/(w h)^2) is then harmless.
pub fn damped_step(w: f64, gamma: f64, m: f64, h: f64) -> DampedStep {
    let free = free_flow(w, gamma, h);
    let zeta = 0.5 * gamma / w;
    let x = w * h;
    let (a0, a1, b0, b1) = if x * (1.0 + 2.0 * zeta) < 0.5 {
        // u_k = (hA)^k b
        let (mut uq, mut uv) = (0.0, 1.0 / m);
        let (mut s1q, mut s1v, mut s2q, mut s2v) = (0.0, 0.0, 0.0, 0.0);
        // 1/(k+1)! and 1/(k+2)!
        let (mut f1, mut f2) = (1.0, 0.5);
        for k in 0..40 {
            s1q += f1 * uq;
            s1v += f1 * uv;
            s2q += f2 * uq;
            s2v += f2 * uv;
            let (nq, nv) = (h * uv, -w * w * h * uq - gamma * h * uv);
            (uq, uv) = (nq, nv);
            f1 = f2;
            f2 /= (k + 3) as f64;
        }
        (h * (s1q - s2q), h * s2q, h * (s1v - s2v), h * s2v)
    } else {
        let k = 1.0 / (m * w * w);
        let kd = gamma / (m * w * w * w * w * h);
        let kh = k / h;
        let (p11, p12, p21, p22) = (free.cq, free.s, -free.ws, free.cv);
        let a1 = k - kd + p11 * kd - p12 * kh;
        let b1 = kh + p21 * kd - p22 * kh;
        let a0 = kd - p11 * (k + kd) + p12 * kh;
        let b0 = -kh - p21 * (k + kd) + p22 * kh;
        (a0, a1, b0, b1)
    };
    DampedStep {
        free,
        a0,
        a1,
        b0,
        b1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn si_complement_matches_known_values() {
        // Si(1) = 0.946083070367183, Si(5) = 1.549931244944674,
        // Si(20) = 1.548241701043440 (Abramowitz & Stegun table 5.1)
        for (x, si) in [
            (1.0, 0.946_083_070_367_183),
            (5.0, 1.549_931_244_944_674),
            (20.0, 1.548_241_701_043_44),
        ] {
            let got = FRAC_PI_2 - si_complement(x);
            assert!((got - si).abs() < 2e-15, "Si({x}) = {got}");
        }
        // continuity across the switch at x = 4
        let (a, b) = (si_complement(4.0), -e1_imag_axis(4.0).1);
        assert!((a - b).abs() < 1e-15, "{a} {b}");
    }

    #[test]
    fn poly_exp_moment_both_branches_agree() {
        let c = [0.5, -1.0, 0.5];
        for x in [1.999_999_999, 2.000_000_001] {
            let (re, im) = poly_exp_moment(c, x);
            // brute force with a fine Gauss rule
            let g = crate::response::quadrature::Gauss::new(60);
            let w = |t: f64| c[0] + c[1] * t + c[2] * t * t;
            let bre = g.integrate(0.0, 1.0, |t| w(t) * (x * t).cos());
            let bim = g.integrate(0.0, 1.0, |t| w(t) * (x * t).sin());
            assert!(
                (re - bre).abs() < 1e-15 && (im - bim).abs() < 1e-15,
                "{x}: {re} {im} vs {bre} {bim}"
            );
        }
    }

    #[test]
    fn lens_is_the_disk_overlap() {
        // overlap of two unit disks at distance 1: 2 acos(1/2) - sqrt(3)/2
        let a = 1.0;
        let exact = 2.0 * (0.5f64).acos() - 0.75f64.sqrt();
        assert!((a * a * lens(1.0, 1.0, 2.0) - exact).abs() < 1e-15);
    }

    #[test]
    #[allow(clippy::excessive_precision)] // the reference's own digits
    fn i0_scaled_matches_reference_values() {
        // e^(-x) I0(x) from mpmath (besseli, 30 digits), on both sides of
        // the switch from the power series to the asymptotic one at x = 20
        for (x, want) in [
            (0.0, 1.0),
            (0.5, 0.645035270449150068107996629746),
            (1.0, 0.465759607593640436501901529563),
            (7.0, 0.153737744672881248152830756966),
            (19.9, 0.0900085888643895972940716588452),
            (20.1, 0.0895537636206134440353403211278),
            (35.0, 0.0676783783504136257278640433619),
            (300.0, 0.0230425584150854617939154879511),
        ] {
            let got = i0_scaled(x);
            assert!((got - want).abs() < 2e-15 * want, "x {x}: {got} vs {want}");
        }
    }

    /// RK4 on q'' + gamma q' + w^2 q = f(t)/M with f linear from f0 to f1:
    /// the exact step to ~1e-13 with enough substeps.
    fn rk4(w: f64, gamma: f64, m: f64, h: f64, y0: (f64, f64), f: (f64, f64)) -> (f64, f64) {
        let n = 20_000;
        let dt = h / n as f64;
        let rhs = |t: f64, q: f64, v: f64| {
            let ft = f.0 + (f.1 - f.0) * t / h;
            (v, ft / m - gamma * v - w * w * q)
        };
        let (mut q, mut v) = y0;
        for i in 0..n {
            let t = i as f64 * dt;
            let k1 = rhs(t, q, v);
            let k2 = rhs(t + 0.5 * dt, q + 0.5 * dt * k1.0, v + 0.5 * dt * k1.1);
            let k3 = rhs(t + 0.5 * dt, q + 0.5 * dt * k2.0, v + 0.5 * dt * k2.1);
            let k4 = rhs(t + dt, q + dt * k3.0, v + dt * k3.1);
            q += dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            v += dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        }
        (q, v)
    }

    #[test]
    fn step_is_the_exact_solution_for_every_damping_regime() {
        let m = 0.7;
        for &(w, h) in &[(3.0, 0.01), (3.0, 0.3), (50.0, 0.05), (0.2, 0.1)] {
            for &zeta in &[0.0, 1e-3, 0.3, 0.999, 1.0, 1.001, 2.0, 30.0] {
                let gamma = 2.0 * zeta * w;
                let c = damped_step(w, gamma, m, h);
                let (y0, f) = ((0.3, -1.1), (0.8, -0.5));
                let (q, v) = rk4(w, gamma, m, h, y0, f);
                let qe = c.free.cq * y0.0 + c.free.s * y0.1 + c.a0 * f.0 + c.a1 * f.1;
                let ve = -c.free.ws * y0.0 + c.free.cv * y0.1 + c.b0 * f.0 + c.b1 * f.1;
                let scale = 1.0 + q.abs() + v.abs() / w;
                assert!(
                    (qe - q).abs() < 1e-10 * scale && (ve - v).abs() < 1e-10 * scale * w,
                    "w={w} h={h} zeta={zeta}: q {qe} vs {q}, v {ve} vs {v}"
                );
            }
        }
    }

    #[test]
    fn undamped_limit_is_the_rotation() {
        let (w, h) = (2.0, 0.4);
        let f = free_flow(w, 0.0, h);
        assert!((f.cq - (w * h).cos()).abs() < 1e-15);
        assert!((f.cv - (w * h).cos()).abs() < 1e-15);
        assert!((f.s - (w * h).sin() / w).abs() < 1e-15);
        assert!((f.ws - w * (w * h).sin()).abs() < 1e-15);
    }
}
