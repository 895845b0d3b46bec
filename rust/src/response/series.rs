//! The membrane response once the front has passed a whole source, as a
//! series in the squared distance.
//!
//! A patch-averaged membrane response is
//!   h(t) = (1/(2 pi T)) int rho(s) f(t^2 - s^2/c^2) ds,
//!   f(u) = cos(w0 sqrt u)/sqrt u,
//! and once c t exceeds the largest distance of the source, f is analytic
//! over the whole support. Expanding it about u0 = t^2 - s0^2/c^2 in
//! delta = (s0^2 - s^2)/c^2 gives
//!   h(t) = (1/(2 pi T)) sum_k a_k(u0) mu_k,  mu_k = int rho delta^k ds,
//! with the distance moments mu_k computed once per source. f solves
//! 4 u f'' + 6 f' + w0^2 f = 0, so its Taylor coefficients follow from a
//! three-term recurrence; the series converges like (max|delta|/u0)^k
//! (f's only singularity is the branch point u = 0) and costs one sin/cos
//! and a few dozen flops where the quadrature over the distance takes ~100
//! cosines. Where it would converge slowly (just behind the front), or
//! would cancel (a foundation frequency that rings across the patch), it
//! declines and the caller integrates instead.

use super::density::Density;
use super::quadrature::Gauss;
use crate::special::KleinGordon;

/// The series is used only where max|delta|/u0 is at most this.
const RATIO: f64 = 0.8;
/// Terms at most (0.5^80 ~ 1e-24 at the ratio bound).
const TERMS: usize = 200;

#[derive(Debug, Clone)]
pub struct DistanceSeries {
    /// the expansion distance: s0^2 the middle of [lo^2, hi^2]
    s0: f64,
    /// max |delta| over the support
    dmax: f64,
    /// mu_k, k = 0..TERMS
    mu: Vec<f64>,
    /// int |rho|: the scale of h against which terms are judged
    mass: f64,
    c: f64,
    kg: KleinGordon,
}

impl DistanceSeries {
    pub fn new(density: &Density, c: f64, w0: f64) -> DistanceSeries {
        Self::damped(density, c, KleinGordon::new(w0 * w0, 0.0))
    }

    /// The same for a uniformly damped medium (`KleinGordon`): every
    /// value carries its e^(-beta t).
    pub fn damped(density: &Density, c: f64, kg: KleinGordon) -> DistanceSeries {
        let (lo, hi) = density.support();
        let s0sq = 0.5 * (lo * lo + hi * hi);
        let dmax = 0.5 * (hi - lo) * (hi + lo) / (c * c);
        let rule = Gauss::new(64);
        let mut mu = vec![0.0; TERMS + 1];
        let mut mass = 0.0;
        for (a, b) in density.smooth_panels() {
            let l = b - a;
            for (x, w) in rule.x.iter().zip(&rule.w) {
                let s = a + l * x;
                let rho = density.value(s, hi - s) * w * l;
                mass += rho.abs();
                // s0^2 - s^2 with s0^2 = (lo^2 + hi^2)/2, formed from the
                // distances to both ends so that a far source (lo ~ hi)
                // keeps its digits
                let delta = 0.5 * ((hi - s) * (hi + s) - (s - lo) * (s + lo)) / (c * c);
                let mut p = rho;
                for m in mu.iter_mut() {
                    *m += p;
                    p *= delta;
                }
            }
        }
        DistanceSeries {
            s0: s0sq.sqrt(),
            dmax,
            mu,
            mass,
            c,
            kg,
        }
    }

    /// int rho f(t^2 - s^2/c^2) ds, or None where the series should not be
    /// used (the caller integrates over the distance instead).
    pub fn value(&self, t: f64) -> Option<f64> {
        let behind = t - self.s0 / self.c;
        if behind <= 0.0 {
            return None;
        }
        let u = behind * (t + self.s0 / self.c);
        if self.dmax > RATIO * u {
            return None;
        }
        let sq = u.sqrt();
        let kg = &self.kg;
        let (wsn, cs) = kg.sin_cos(sq, t);
        // undamped: w0^2 as the undamped series always squared it
        let w2 = if kg.beta == 0.0 { kg.w * kg.w } else { kg.w2 };
        // f and f' at u0; f' = -w0 sin(z)/(2u) - cos(z)/(2 u^(3/2))
        let mut a0 = cs / sq;
        let mut a1 = -0.5 * (wsn + cs / sq) / u;
        let mut sum = a0 * self.mu[0] + a1 * self.mu[1];
        let mut size = (a0 * self.mu[0]).abs() + (a1 * self.mu[1]).abs();
        // |f| <= 1/sqrt(u0) up to the series' own variation: the scale
        // that rounding and truncation are judged against
        let scale = self.mass / sq * kg_size(kg, cs, t);
        let mut dk = self.dmax;
        let mut small = 0;
        for k in 0..TERMS - 1 {
            let kf = k as f64;
            let a2 = -((4.0 * kf + 6.0) * a1 / (kf + 2.0) + w2 * a0 / ((kf + 2.0) * (kf + 1.0)))
                / (4.0 * u);
            let term = a2 * self.mu[k + 2];
            sum += term;
            size += term.abs();
            dk *= self.dmax;
            // the tail after this term is bounded by the next bounds
            if (a2.abs() * dk * self.mass) < 1e-17 * scale {
                small += 1;
                if small == 2 {
                    // a sum far below its terms has lost their digits
                    return (size <= 8.0 * scale).then_some(sum);
                }
            } else {
                small = 0;
            }
            a0 = a1;
            a1 = a2;
        }
        None
    }
}

/// The size of the damped factor at t (1 undamped): what the series'
/// rounding and truncation are judged against.
fn kg_size(kg: &KleinGordon, cs: f64, t: f64) -> f64 {
    if kg.beta == 0.0 {
        1.0
    } else {
        cs.abs().max((-kg.beta * t).exp())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::response::density::disk_pair;
    use crate::response::quadrature::{Clustered, Ends};

    /// int rho f by plain graded quadrature over the distance.
    fn direct(density: &Density, c: f64, w0: f64, t: f64) -> f64 {
        let g = Clustered::new(&Gauss::new(64), Ends::None);
        let (_, hi) = density.support();
        density
            .smooth_panels()
            .into_iter()
            .map(|(a, b)| {
                g.integrate(a, b, |s, _, _| {
                    let u = (t - s / c) * (t + s / c);
                    density.value(s, hi - s) * (w0 * u.sqrt()).cos() / u.sqrt()
                })
            })
            .sum()
    }

    #[test]
    fn series_matches_quadrature_behind_the_front() {
        // the same integral two ways: the series is an identity (Taylor's
        // theorem inside the radius of convergence), so they agree to rounding
        for (density, c, w0) in [
            (Density::Disk { a: 1.0 }, 1.0, 0.0),
            (Density::Disk { a: 0.3 }, 2.0, 0.7),
            (disk_pair(5.0, 1.0), 1.0, 0.3),
            (disk_pair(60.0, 0.5), 1.5, 2.0),
            (disk_pair(60.0, 0.5), 1.5, 0.0),
        ] {
            let (_, hi) = density.support();
            let series = DistanceSeries::new(&density, c, w0);
            let mut used = 0;
            for k in 0..200 {
                let t = hi / c * (1.0 + 0.02 * k as f64 + 1e-3);
                if let Some(v) = series.value(t) {
                    used += 1;
                    let d = direct(&density, c, w0, t);
                    let u = (t - hi / c) * (t + hi / c);
                    // t^2 - s^2/c^2 carries the rounding of t (relatively
                    // t/(t - s/c) ulps), which the phase w0 sqrt(u) amplifies
                    // in both evaluations alike
                    let cond = 1.0 + w0 * u.sqrt() * t / (t - hi / c);
                    let scale = cond / u.sqrt();
                    assert!((v - d).abs() <= 2e-15 * scale, "t={t}: {v} vs {d}");
                }
            }
            assert!(used > 100, "series used at only {used} of 200 times");
        }
    }

    #[test]
    fn series_declines_at_the_front() {
        let density = Density::Disk { a: 1.0 };
        let series = DistanceSeries::new(&density, 1.0, 0.0);
        assert!(series.value(2.0).is_none());
        assert!(series.value(2.1).is_none());
        assert!(series.value(10.0).is_some());
    }
}
