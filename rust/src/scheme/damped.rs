//! The exact step of a damped mode, q'' + gamma q' + w^2 q = f(t)/M with
//! gamma = 2 zeta w (docs/model.md, Boundary dissipation): its free flow
//! and its response to a force held linear over the step (first-order
//! hold), in closed form for every zeta (under-, critically and
//! overdamped). The undamped schemes keep their own forms; these are used
//! only when a boundary dissipates.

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

fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-8 {
        1.0
    } else {
        x.sin() / x
    }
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
