//! The static limit of a response boundary (docs/numerics.md, Boundaries
//! as contact responses, Precompression): the static compliance C_ij, the
//! mean deflection over patch i under a unit force held forever over patch
//! j - the integral of h_ij(t) to infinity, or the static Green's function
//! averaged over both patches - of the actual medium (bounded or not, not
//! the exact kernel's images up to t_end alone).
//!
//! - String: the Green's function of the fixed segment (or the unbounded
//!   line with a foundation) in closed form, averaged over the segments by
//!   Gauss rules split where it has a kink.
//! - Bounded membrane and plate: the mode sum sum phi_i phi_j / (M w^2)
//!   over every mode with kappa <= K (K a <= `Z_MAX`, at most `MAX_TERMS`
//!   modes), and beyond K the unbounded medium's Hankel integral (modes
//!   that fast do not see the edges); the same split at K/2 against it is
//!   the error estimate.
//! - Unbounded membrane and plate on a foundation: the Hankel integral
//!   (1/2 pi) int (2 J1(k a)/(k a))^2 J0(k r) k dk / (S k^2 or S k^4 + k_f).
//!
//! Unbounded media without a foundation have no static limit (the
//! deflection under a held force grows without bound): refused.

use super::quadrature::Gauss;
use crate::boundary::{disk_factor, of_medium};
use crate::medium::{Geometry, Medium};

/// Largest kappa a of the bounded 2-D mode sum, and most modes it takes.
const Z_MAX: f64 = 60.0;
const MAX_TERMS: f64 = 1e6;

/// The static compliance, row-major (C[i * n + j]), and its estimated
/// relative error; Err with the reason when the medium has none.
pub fn static_compliance(medium: &Medium, geometry: &Geometry) -> Result<(Vec<f64>, f64), String> {
    let (s, _, kf) = medium.parts();
    let a = geometry.patch_radius;
    let pts = &geometry.contacts;
    let n = pts.len();
    let mut c = vec![0.0; n * n];
    let mut err: f64 = 0.0;
    match (medium, &geometry.size) {
        (Medium::String { .. }, size) => {
            let kappa = (kf / s).sqrt();
            let l = size.as_ref().map(|l| l[0]);
            if l.is_none() && kf == 0.0 {
                return Err(no_static_limit(medium));
            }
            let g = |x: f64, y: f64| string_green(x, y, s, kappa, l);
            for i in 0..n {
                for j in 0..n {
                    c[i * n + j] = segment_mean(&g, pts[i][0], pts[j][0], a);
                }
            }
        }
        (_, Some(size)) => {
            let modal = of_medium(medium, size);
            let (lx, ly) = (size[0], size[1]);
            let pi = std::f64::consts::PI;
            let plate = matches!(medium, Medium::Plate { .. });
            // the lattice up to K, at most Z_MAX / a and MAX_TERMS modes
            // (a quarter disk of K^2 Lx Ly / (4 pi) of them)
            let kmax = (Z_MAX / a).min((4.0 * pi * MAX_TERMS / (lx * ly)).sqrt());
            let (mx, my) = ((kmax * lx / pi) as usize, (kmax * ly / pi) as usize);
            let mass = modal.modal_mass();
            let sines = |m: usize, p: f64, l: f64| -> Vec<f64> {
                (1..=m).map(|k| (k as f64 * pi * p / l).sin()).collect()
            };
            let sx: Vec<Vec<f64>> = pts.iter().map(|p| sines(mx, p[0], lx)).collect();
            let sy: Vec<Vec<f64>> = pts.iter().map(|p| sines(my, p[1], ly)).collect();
            let mut half = vec![0.0; n * n];
            let mut phi = vec![0.0; n];
            for m in 1..=mx {
                let kx = m as f64 * pi / lx;
                for k in 1..=my {
                    let ky = k as f64 * pi / ly;
                    let kappa2 = kx * kx + ky * ky;
                    let kappa = kappa2.sqrt();
                    if kappa > kmax {
                        break;
                    }
                    let f = disk_factor(kappa * a);
                    for (p, (x, y)) in phi.iter_mut().zip(sx.iter().zip(&sy)) {
                        *p = x[m - 1] * y[k - 1] * f;
                    }
                    let inv = 1.0 / (mass * modal.omega2(kappa2));
                    let inner = kappa <= 0.5 * kmax;
                    for i in 0..n {
                        for j in 0..n {
                            let t = phi[i] * phi[j] * inv;
                            c[i * n + j] += t;
                            if inner {
                                half[i * n + j] += t;
                            }
                        }
                    }
                }
            }
            // beyond K the modes no longer see the edges (Poisson
            // summation: the lattice sum is the direct Green's function
            // plus its odd images, and the images' share above K is
            // negligible): the tail is the unbounded medium's Hankel
            // integral from K on. The same from K/2 on the half sum is the
            // error estimate.
            for i in 0..n {
                for j in 0..n {
                    let r = dist(&pts[i], &pts[j]);
                    let (tail, _) = hankel_static(s, kf, a, r, plate, kmax);
                    let (tail_half, _) = hankel_static(s, kf, a, r, plate, 0.5 * kmax);
                    c[i * n + j] += tail;
                    half[i * n + j] += tail_half;
                }
            }
            let scale = (0..n).map(|i| c[i * n + i]).fold(0.0, f64::max);
            for (cv, hv) in c.iter().zip(&half) {
                err = err.max((cv - hv).abs() / scale);
            }
        }
        (_, None) => {
            if kf == 0.0 {
                return Err(no_static_limit(medium));
            }
            let plate = matches!(medium, Medium::Plate { .. });
            for i in 0..n {
                for j in 0..n {
                    let r = dist(&pts[i], &pts[j]);
                    let (v, e) = hankel_static(s, kf, a, r, plate, 0.0);
                    c[i * n + j] = v;
                    err = err.max(e);
                }
            }
        }
    }
    Ok((c, err))
}

fn no_static_limit(medium: &Medium) -> String {
    format!(
        "an unbounded {} without a foundation has no static deflection (it grows without bound under a held force): give boundary.size, or boundary.foundation > 0",
        medium.name()
    )
}

fn dist(p: &[f64], q: &[f64]) -> f64 {
    p.iter()
        .zip(q)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt()
}

/// The static Green's function of a string of tension `t` on a foundation
/// k_f = t kappa^2: fixed ends at 0 and `l`, or unbounded (l None, kappa >
/// 0), in forms that do not overflow for kappa l >> 1.
fn string_green(x: f64, y: f64, t: f64, kappa: f64, l: Option<f64>) -> f64 {
    let (lo, hi) = if x < y { (x, y) } else { (y, x) };
    match l {
        None => (-kappa * (hi - lo)).exp() / (2.0 * t * kappa),
        Some(l) if kappa * l < 1e-8 => lo * (l - hi) / (t * l),
        Some(l) => {
            // sinh(k lo) sinh(k (l - hi)) / (t k sinh(k l))
            let e = |u: f64| -(-2.0 * kappa * u).exp_m1();
            (-kappa * (hi - lo)).exp() * e(lo) * e(l - hi) / (2.0 * t * kappa * e(l))
        }
    }
}

/// The mean of g(x, y) over x in [xi - a, xi + a] and y in [xj - a, xj +
/// a] (a = 0: the point value), each Gauss rule split where the integrand
/// has a kink (g at x = y; its inner integral at the other segment's ends).
fn segment_mean(g: &impl Fn(f64, f64) -> f64, xi: f64, xj: f64, a: f64) -> f64 {
    if a == 0.0 {
        return g(xi, xj);
    }
    let rule = Gauss::new(24);
    let pieces = |lo: f64, hi: f64, cuts: &[f64]| -> Vec<(f64, f64)> {
        let mut b = vec![lo];
        b.extend(cuts.iter().copied().filter(|&c| c > lo && c < hi));
        b.push(hi);
        b.sort_by(f64::total_cmp);
        b.windows(2).map(|w| (w[0], w[1])).collect()
    };
    let inner = |x: f64| -> f64 {
        pieces(xj - a, xj + a, &[x])
            .iter()
            .map(|&(lo, hi)| rule.integrate(lo, hi, |y| g(x, y)))
            .sum()
    };
    let total: f64 = pieces(xi - a, xi + a, &[xj - a, xj + a])
        .iter()
        .map(|&(lo, hi)| rule.integrate(lo, hi, inner))
        .sum();
    total / (4.0 * a * a)
}

/// (1/2 pi) int_k0^inf F(k a)^2 J0(k r) k dk / (s k^2 + kf) (plate: s k^4),
/// F the disk factor, by Gauss panels of about one oscillation each up to
/// k a = 4000; returns the value and the tail's relative bound.
fn hankel_static(s: f64, kf: f64, a: f64, r: f64, plate: bool, k_from: f64) -> (f64, f64) {
    let rule = Gauss::new(16);
    let za = 4000.0;
    let kmax = za / a;
    // a panel per half oscillation of J0(k r) or of the disk factor, and
    // fine panels where the foundation sets the scale (k ~ sqrt(kf/s))
    let dk = std::f64::consts::PI / (r + 2.0 * a);
    let k0 = if plate {
        (kf / s).powf(0.25)
    } else {
        (kf / s).sqrt()
    };
    let mut edges = vec![k_from];
    let mut k = k_from;
    let fine = (0.25 * k0).min(dk);
    while k < kmax {
        k += if k < 8.0 * k0 { fine } else { dk };
        edges.push(k.min(kmax));
    }
    let integrand = |k: f64| {
        let f = disk_factor(k * a);
        let den = if plate {
            s * k * k * k * k + kf
        } else {
            s * k * k + kf
        };
        f * f * libm::j0(k * r) * k / den
    };
    let mut v = 0.0;
    for w in edges.windows(2) {
        v += rule.integrate(w[0], w[1], integrand);
    }
    v /= 2.0 * std::f64::consts::PI;
    // |F|^2 <= 8 / (pi z^3) for large z: the tail beyond kmax is below
    // (1/2 pi) int 8 k / (pi (k a)^3 s k^2) dk
    let tail = 8.0
        / (std::f64::consts::PI * a.powi(3) * s * 3.0 * kmax.powi(3))
        / (2.0 * std::f64::consts::PI);
    (v, (tail / v.abs().max(1e-300)).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::{build_modal_set, ModeSelection};
    use crate::scene::Load;

    /// Point load on a fixed string: w = F x (L - x) / (T L) (the static
    /// string); a segment load, against the mode sum with many modes.
    #[test]
    fn the_string_static_deflection_is_the_analytic_one() {
        let m = Medium::String {
            tension: 2.0,
            density: 1.0,
            foundation: 0.0,
        };
        let g = Geometry {
            size: Some(vec![10.0]),
            contacts: vec![vec![3.0], vec![7.5]],
            patch_radius: 0.0,
        };
        let (c, _) = static_compliance(&m, &g).unwrap();
        let exact = 3.0 * 7.0 / (2.0 * 10.0);
        assert!((c[0] - exact).abs() < 1e-14 * exact, "{} {exact}", c[0]);
        let cross = 3.0 * 2.5 / (2.0 * 10.0);
        assert!((c[1] - cross).abs() < 1e-14, "{}", c[1]);
        // a segment load on a string with a foundation, against its modes
        let m = Medium::String {
            tension: 2.0,
            density: 1.0,
            foundation: 0.3,
        };
        let g = Geometry {
            patch_radius: 0.4,
            ..g
        };
        let (c, _) = static_compliance(&m, &g).unwrap();
        let set = build_modal_set(
            of_medium(&m, &[10.0]).as_ref(),
            &ModeSelection::Counts(vec![200_000]),
            &g.contacts,
            Load::Disk,
            0.4,
            false,
        );
        for (i, j) in [(0, 0), (0, 1), (1, 1)] {
            let sum: f64 = (0..set.len())
                .map(|k| set.phi[i][k] * set.phi[j][k] / (set.mass[k] * set.omega[k].powi(2)))
                .sum();
            let rel = (c[i * 2 + j] - sum).abs() / c[0];
            assert!(rel < 1e-12, "({i},{j}) {} {sum} {rel:e}", c[i * 2 + j]);
        }
    }

    /// A large membrane on a foundation: the bounded mode sum approaches the
    /// unbounded Hankel integral (the edges' images are e^(-kappa_f L)
    /// away), and both give the disk's mean over itself.
    #[test]
    fn bounded_and_unbounded_membrane_statics_agree_far_from_edges() {
        let m = Medium::Membrane {
            tension: 1.0,
            density: 1.0,
            foundation: 1.0,
        };
        let contacts = vec![vec![10.0, 10.0], vec![11.5, 10.0]];
        let bounded = Geometry {
            size: Some(vec![20.0, 20.0]),
            contacts: contacts.clone(),
            patch_radius: 0.5,
        };
        let unbounded = Geometry {
            size: None,
            contacts,
            patch_radius: 0.5,
        };
        let (cb, eb) = static_compliance(&m, &bounded).unwrap();
        let (cu, eu) = static_compliance(&m, &unbounded).unwrap();
        println!("bounded {cb:?} (est {eb:.1e}), unbounded {cu:?} (est {eu:.1e})");
        for (b, u) in cb.iter().zip(&cu) {
            assert!((b - u).abs() < 1e-7 * cu[0], "{b} {u}");
        }
        let free = Medium::Membrane {
            tension: 1.0,
            density: 1.0,
            foundation: 0.0,
        };
        assert!(static_compliance(&free, &unbounded).is_err());
    }
}
