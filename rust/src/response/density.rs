//! Distance densities of contact patches: the probability density of |x - y|
//! for x uniform over one patch and y uniform over the other (or its image).
//! A radial Green's function g(r, t) averaged over both patches is
//! int rho(r) g(r, t) dr, so these carry all the patch geometry a response
//! needs.

use std::f64::consts::PI;

use super::quadrature::{Clustered, Ends, Gauss};
use crate::special::lens;

/// rho(r) on [lo, hi] with the points where it is not analytic.
#[derive(Debug, Clone)]
pub enum Density {
    /// Two uniform points of one disk of radius a:
    /// P(s) = 2 pi s A(s)/(pi a^2)^2, A(s) = a^2 L(s) the overlap area of the
    /// disk and its copy shifted by s (the covariogram relation; e.g. Santalo,
    /// Integral Geometry and Geometric Probability, 1976). P vanishes like (2a - s)^(3/2).
    Disk { a: f64 },
    /// Two disks of radius a with centres d >= 2a apart, tabulated.
    DiskPair { d: f64, a: f64, table: Table },
    /// Two segments of half-width a with centres d apart: y - x is
    /// triangular on [d - 2a, d + 2a]; rho(r) folds it onto r >= 0.
    Segment { d: f64, a: f64 },
}

impl Density {
    pub fn support(&self) -> (f64, f64) {
        match self {
            Density::Disk { a } => (0.0, 2.0 * a),
            Density::DiskPair { d, a, .. } => (d - 2.0 * a, d + 2.0 * a),
            Density::Segment { d, a } => ((d - 2.0 * a).max(0.0), d + 2.0 * a),
        }
    }

    /// Ascending break points, lo and hi included, and whether rho is
    /// singular (not analytic) at each.
    pub fn breaks(&self) -> Vec<(f64, bool)> {
        match self {
            Density::Disk { a } => vec![(0.0, false), (2.0 * a, true)],
            Density::DiskPair { d, a, .. } => {
                vec![(d - 2.0 * a, true), (*d, true), (d + 2.0 * a, true)]
            }
            Density::Segment { d, a } => {
                let mut b: Vec<f64> = vec![(d - 2.0 * a).abs(), *d, d + 2.0 * a];
                if *d < 2.0 * a {
                    b.push(0.0);
                }
                b.sort_by(f64::total_cmp);
                b.dedup();
                // piecewise linear: every break is a kink, and Gauss on the
                // linear pieces between them is exact for rho itself
                b.into_iter().map(|x| (x, false)).collect()
            }
        }
    }

    /// Pieces of the support on which rho is smooth, each at least its own
    /// length from every point where rho is not analytic (the last ones
    /// below 1e-13 of the support, whose weight is below rounding), so a
    /// Gauss rule on each converges geometrically. A tabulated density
    /// gives its own panels, on which it is a polynomial.
    pub fn smooth_panels(&self) -> Vec<(f64, f64)> {
        match self {
            Density::DiskPair { table, .. } => table.intervals(),
            _ => {
                let (lo, hi) = self.support();
                graded_panels(&self.breaks(), 1e-13 * (hi - lo))
            }
        }
    }

    /// rho(r); `hi_minus_r` is hi - r, passed separately so the vanishing
    /// edge of a disk density is formed without cancellation.
    pub fn value(&self, r: f64, hi_minus_r: f64) -> f64 {
        match self {
            Density::Disk { a } => {
                if r <= 0.0 || hi_minus_r <= 0.0 {
                    return 0.0;
                }
                2.0 * r * lens(r, hi_minus_r, 2.0 * a) / (PI * a * a)
            }
            Density::DiskPair { table, .. } => table.eval(r),
            Density::Segment { d, a } => {
                let f = |z: f64| ((2.0 * a - (z - d).abs()) / (4.0 * a * a)).max(0.0);
                if r < 0.0 {
                    0.0
                } else {
                    f(r) + f(-r)
                }
            }
        }
    }
}

/// rho of two disks, radius a, centres d >= 2a apart, evaluated directly:
/// rho(r) = (r/(pi a^2)^2) int_{-pi}^{pi} A(|r e^{i theta} - d|) d theta.
/// The overlap A(s) of s = |r e^{i theta} - d| has a cone at s = 0 (A = pi
/// a^2 - 2 a s + ...), reached at r = d, theta = 0; with
/// sin(theta/2) = eps sinh v, eps = |r - d|/(2 sqrt(r d)), s = |r - d| cosh v
/// the integrand is analytic in v up to the edge s = 2a, where A vanishes
/// like (2a - s)^(3/2) and the rule is clustered.
pub fn disk_pair_direct(r: f64, d: f64, a: f64, rule: &Clustered) -> f64 {
    let two_a = 2.0 * a;
    let e = (r - d).abs();
    if r <= 0.0 || e >= two_a {
        return 0.0;
    }
    let area2 = (PI * a * a).powi(2);
    if e == 0.0 {
        // s = 2 r sin(theta/2), up to s = 2a
        let te = 2.0 * (a / r).min(1.0).asin();
        let v = rule.integrate(0.0, te, |th, _, _| {
            let s = 2.0 * r * (0.5 * th).sin();
            a * a * lens(s, two_a - s, two_a)
        });
        return 2.0 * r * v / area2;
    }
    let eps = e / (2.0 * (r * d).sqrt());
    let ve = (two_a / e).acosh();
    let v = rule.integrate(0.0, ve, |v, _, dv| {
        let s = e * v.cosh();
        // 2a - s = e (cosh ve - cosh v) = 2 e sinh((ve+v)/2) sinh((ve-v)/2)
        let gap = 2.0 * e * (0.5 * (ve + v)).sinh() * (0.5 * dv).sinh();
        let sh = eps * v.sinh();
        let jac = 2.0 * eps * v.cosh() / (1.0 - sh * sh).sqrt();
        a * a * lens(s, gap, two_a) * jac
    });
    2.0 * r * v / area2
}

/// A function on [lo, hi] as Chebyshev series on panels graded
/// geometrically towards given singular points, so that each panel is at
/// least its own length away from every singularity and the series
/// converge like (3 + sqrt 8)^-n (Trefethen, Approximation Theory and
/// Approximation Practice, ch. 8).
#[derive(Debug, Clone)]
pub struct Table {
    starts: Vec<f64>,
    ends: Vec<f64>,
    coef: Vec<Vec<f64>>,
}

/// Degree of each panel's series.
const DEGREE: usize = 24;

impl Table {
    pub fn build(
        lo: f64,
        hi: f64,
        singular: &[f64],
        smallest: f64,
        f: impl Fn(f64) -> f64 + Sync,
    ) -> Table {
        use rayon::prelude::*;
        let mut cuts: Vec<f64> = singular
            .iter()
            .copied()
            .filter(|&s| s > lo && s < hi)
            .collect();
        cuts.push(lo);
        cuts.push(hi);
        cuts.sort_by(f64::total_cmp);
        cuts.dedup();
        let cuts: Vec<(f64, bool)> = cuts.iter().map(|&x| (x, singular.contains(&x))).collect();
        let panels = graded_panels(&cuts, smallest);
        let n = DEGREE + 1;
        let coef: Vec<Vec<f64>> = panels
            .par_iter()
            .map(|&(a, b)| {
                // values at first-kind Chebyshev points (interior: the
                // singular panel ends are never evaluated)
                let vals: Vec<f64> = (0..n)
                    .map(|j| {
                        let x = ((2 * j + 1) as f64 * PI / (2 * n) as f64).cos();
                        f(0.5 * (a + b) + 0.5 * (b - a) * x)
                    })
                    .collect();
                (0..n)
                    .map(|k| {
                        let s: f64 = (0..n)
                            .map(|j| {
                                vals[j] * ((k * (2 * j + 1)) as f64 * PI / (2 * n) as f64).cos()
                            })
                            .sum();
                        s * if k == 0 { 1.0 } else { 2.0 } / n as f64
                    })
                    .collect()
            })
            .collect();
        Table {
            starts: panels.iter().map(|p| p.0).collect(),
            ends: panels.iter().map(|p| p.1).collect(),
            coef,
        }
    }

    pub fn eval(&self, x: f64) -> f64 {
        if self.starts.is_empty() || x < self.starts[0] || x > *self.ends.last().unwrap() {
            return 0.0;
        }
        let i = self.starts.partition_point(|&s| s <= x).saturating_sub(1);
        let (a, b) = (self.starts[i], self.ends[i]);
        let u = (2.0 * x - a - b) / (b - a);
        // Clenshaw
        let c = &self.coef[i];
        let (mut b1, mut b2) = (0.0, 0.0);
        for &ck in c.iter().skip(1).rev() {
            let b0 = 2.0 * u * b1 - b2 + ck;
            b2 = b1;
            b1 = b0;
        }
        u * b1 - b2 + c[0]
    }

    /// The panels, ascending.
    pub fn intervals(&self) -> Vec<(f64, f64)> {
        self.starts
            .iter()
            .copied()
            .zip(self.ends.iter().copied())
            .collect()
    }

    pub fn panels(&self) -> usize {
        self.starts.len()
    }
}

/// Panels between ascending cut points, halving towards every cut marked
/// singular (both ways from one inside), the last no shorter than
/// `smallest`: each panel is then at least its own length from every
/// singularity.
fn graded_panels(cuts: &[(f64, bool)], smallest: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for w in cuts.windows(2) {
        let ((a, sa), (b, sb)) = (w[0], w[1]);
        let mid = 0.5 * (a + b);
        match (sa, sb) {
            (false, false) => out.push((a, b)),
            (true, false) => grade(a, b, smallest, &mut out),
            (false, true) => grade_right(a, b, smallest, &mut out),
            (true, true) => {
                grade(a, mid, smallest, &mut out);
                grade_right(mid, b, smallest, &mut out);
            }
        }
    }
    out.sort_by(|x, y| x.0.total_cmp(&y.0));
    out
}

/// Panels on [a, b] halving towards a, the last no shorter than `smallest`.
/// (Far from the origin the halving stops at a few ulps of the position,
/// whatever `smallest` says.)
fn grade(a: f64, b: f64, smallest: f64, out: &mut Vec<(f64, f64)>) {
    let floor = smallest.max(64.0 * f64::EPSILON * a.abs());
    let mut hi = b;
    while hi - a > 2.0 * floor {
        let m = a + 0.5 * (hi - a);
        out.push((m, hi));
        hi = m;
    }
    out.push((a, hi));
}

fn grade_right(a: f64, b: f64, smallest: f64, out: &mut Vec<(f64, f64)>) {
    let floor = smallest.max(64.0 * f64::EPSILON * b.abs());
    let mut lo = a;
    while b - lo > 2.0 * floor {
        let m = b - 0.5 * (b - lo);
        out.push((lo, m));
        lo = m;
    }
    out.push((lo, b));
}

/// The tabulated density of two disks.
pub fn disk_pair(d: f64, a: f64) -> Density {
    let rule = Clustered::new(&Gauss::new(48), Ends::Right);
    let (lo, hi) = (d - 2.0 * a, d + 2.0 * a);
    let table = Table::build(lo, hi, &[lo, d, hi], 1e-13 * a, |r| {
        disk_pair_direct(r, d, a, &rule)
    });
    Density::DiskPair { d, a, table }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disk_densities_are_normalised() {
        // a density integrates to 1; the mean squared distance between two
        // uniform points of disks whose centres are d apart is d^2 + a^2
        // (each point's offset has E|.|^2 = a^2/2)
        let a = 1.5;
        let g = Clustered::new(&Gauss::new(40), Ends::Both);
        let disk = Density::Disk { a };
        let m0 = g.integrate(0.0, 2.0 * a, |r, _, b| disk.value(r, b));
        let m2 = g.integrate(0.0, 2.0 * a, |r, _, b| r * r * disk.value(r, b));
        assert!((m0 - 1.0).abs() < 1e-14, "{m0}");
        assert!((m2 - a * a).abs() < 1e-13, "{m2}");
        let d = 4.0;
        let pair = disk_pair(d, a);
        let (lo, hi) = pair.support();
        let mut m0 = 0.0;
        let mut m2 = 0.0;
        for (x, y) in [(lo, d), (d, hi)] {
            m0 += g.integrate(x, y, |r, _, _| pair.value(r, hi - r));
            m2 += g.integrate(x, y, |r, _, _| r * r * pair.value(r, hi - r));
        }
        assert!((m0 - 1.0).abs() < 1e-14, "{m0}");
        assert!((m2 - (d * d + a * a)).abs() < 1e-12, "{m2}");
    }

    #[test]
    fn disk_pair_table_matches_direct_evaluation() {
        let (d, a) = (7.0, 2.0);
        let rule = Clustered::new(&Gauss::new(96), Ends::Right);
        let pair = disk_pair(d, a);
        let mut worst = 0.0f64;
        for k in 1..400 {
            let r = d - 2.0 * a + 4.0 * a * (k as f64 / 400.0);
            let r = r + 1e-4 * (k as f64).sin();
            worst = worst.max((pair.value(r, 0.0) - disk_pair_direct(r, d, a, &rule)).abs());
        }
        // peak of rho is about 1/(2a)
        assert!(worst < 1e-15, "{worst}");
    }
}
