//! Membrane and string responses, taken in space (docs/numerics.md): the
//! free-space Green's function g(s, t) averaged over both patches is
//! int rho(s) g(s, t) ds with rho the patches' distance density
//! (`density.rs`), summed over the odd images that return before t_end.
//! For two disks a distance d apart this form was chosen over the Hankel
//! form (1/(2 pi rho)) int J0(k d) D(k a)^2 sin(w t)/w k dk because g has a
//! front and a closed form, so every evaluation is one smooth integral over
//! a bounded range with known singular ends; the Hankel integrand decays
//! only like k^-3.5 and oscillates at k (c t - d +- 2a), which at t = 150
//! needs ~1e8 nodes per value for 1e-14. (The plate, which has no front, is
//! in `plate.rs`.)
//!
//! Every coefficient is an integral of h over one to three steps; each step
//! is cut at the response's singular times (fronts, kinks: (d - 2a)/c, d/c,
//! (d + 2a)/c per source, 2a/c for a patch with itself) with pieces graded
//! geometrically towards them, so no kink sits inside a Gauss rule and dt
//! need not divide any of them.

use std::f64::consts::PI;
use std::sync::Arc;

use rayon::prelude::*;

use super::density::{disk_pair, Density};
use super::hold::{image_distances, FohKernel};
use super::quadrature::{
    assemble, interval_moments, singular_set, sum_moments, Clustered, Ends, Gauss, Response,
    TimeRule,
};
use super::series::DistanceSeries;
use crate::medium::{Geometry, Medium};
use crate::special::KleinGordon;

/// One term of a pair's response: the patch-averaged free-space response at
/// centre distance d, with the sign of its image.
struct Source {
    sign: f64,
    density: Density,
    /// centre distance (0 for a patch with itself)
    d: f64,
}

/// Spatial rules for one evaluation of h: the plain rule and the rules
/// clustered at singular ends.
struct Rules {
    /// pieces at least their own length from every singularity
    separated: Clustered,
    none: Clustered,
    left: Clustered,
    right: Clustered,
    both: Clustered,
}

impl Rules {
    fn new(n: usize, separated: usize) -> Rules {
        let g = Gauss::new(n);
        Rules {
            separated: Clustered::new(&Gauss::new(separated), Ends::None),
            none: Clustered::new(&g, Ends::None),
            left: Clustered::new(&g, Ends::Left),
            right: Clustered::new(&g, Ends::Right),
            both: Clustered::new(&g, Ends::Both),
        }
    }
    fn pick(&self, left: bool, right: bool) -> &Clustered {
        match (left, right) {
            (false, false) => &self.none,
            (true, false) => &self.left,
            (false, true) => &self.right,
            (true, true) => &self.both,
        }
    }
}

/// Membrane (2-D Klein-Gordon): g(s, t) = cos(w0 tau)/(2 pi T tau),
/// tau = sqrt(t^2 - s^2/c^2) inside the front s < c t (the 2-D wave
/// equation's Green's function, e.g. Morse & Feshbach, Methods of
/// Theoretical Physics, 1953, ch. 7, with the foundation's Klein-Gordon
/// factor). Averaged over the patches with s = c t - v^2, which
/// removes the front's inverse square root,
///   h(t) = c/(pi T) int rho(c t - v^2) cos(w0 tau) / sqrt(c t + s) dv,
///   tau = v sqrt(c t + s)/c,
/// and keeps every break point of rho a simple (non-degenerate) end of its
/// piece even when the front is about to pass it (s = c t sin(phi), the
/// other common choice, folds there: ds/d phi -> 0).
struct MembraneResponse {
    c: f64,
    tension: f64,
    /// cos(w0 tau), with a uniform damping's e^(-beta t) (`KleinGordon`)
    kg: KleinGordon,
    src: Arc<Source>,
    rules: Arc<Rules>,
    /// the same integral as a series once the front has passed the whole
    /// source (none for the finer rules that estimate the error, so the
    /// estimate checks the series too)
    series: Option<DistanceSeries>,
    /// w0 of cos(w0 tau) (0 when the damping leaves no oscillation)
    oscillation: f64,
}

impl MembraneResponse {
    /// tau at the substitution variable v: r = c t - v^2, tau = v sqrt(c t
    /// + r) / c.
    #[inline]
    fn tau_at(&self, v: f64, ct: f64) -> f64 {
        v * (2.0 * ct - v * v).max(0.0).sqrt() / self.c
    }
}

impl Response for MembraneResponse {
    fn value(&self, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        if let Some(v) = self.series.as_ref().and_then(|s| s.value(t)) {
            return self.src.sign * v / (2.0 * PI * self.tension);
        }
        let ct = self.c * t;
        let src = &self.src;
        let breaks = src.density.breaks();
        let (lo, hi) = (breaks[0].0, breaks[breaks.len() - 1].0);
        if ct <= lo {
            return 0.0;
        }
        let mut acc = 0.0;
        for w in breaks.windows(2) {
            let (ra, sa) = w[0];
            let (rb0, sb) = w[1];
            if ra >= ct {
                break;
            }
            let front = rb0 >= ct;
            // v runs from v_b (r = rb) up to v_a (r = ra)
            let va = (ct - ra).sqrt();
            let vb = if front { 0.0 } else { (ct - rb0).sqrt() };
            let to_hi = rb0 == hi && !front;
            let f = |v: f64, dv: f64| {
                let r = ct - v * v;
                // hi - r = v^2 - vb^2 = (v - vb)(v + vb)
                let gap = if to_hi { dv * (v + vb) } else { hi - r };
                let tau = v * (ct + r).sqrt() / self.c;
                src.density.value(r, gap) * self.kg.cos(tau, t) / (ct + r).sqrt()
            };
            let left_singular = !front && sb;
            // The piece's v = vb end can sit close to a singularity off the
            // piece: a singular break just behind the front (small vb) has a
            // mirror at v = -vb, since r - rb = (vb - v)(vb + v); one just
            // ahead of it (front piece, rb0 - ct small) sits at
            // v = i sqrt(rb0 - ct). The piece is then cut into lengths
            // sigma, sigma, 2 sigma, 4 sigma, ... from that end, sigma that
            // distance, so each part is at least its own length away.
            let sigma = if left_singular {
                2.0 * vb
            } else if front && sb {
                (rb0 - ct).sqrt()
            } else {
                f64::INFINITY
            }
            .max(1e-6 * (va - vb));
            let mut lo_v = vb;
            let mut len = sigma;
            let mut first = true;
            while lo_v < va {
                let up = if lo_v + len >= 0.75 * va + 0.25 * lo_v {
                    va
                } else {
                    lo_v + len
                };
                // the inner parts lie at least their own length from the
                // singularity, where Gauss converges like (3 + sqrt 8)^-2n:
                // a shorter rule is as exact there (deviations 5e-16 of h
                // on the reference membrane, dt 0.1 ... 5e-4)
                let separated = sigma.is_finite() && !first && up != va;
                let nodes = if separated {
                    self.rules.separated.nodes.len()
                } else {
                    self.rules.none.nodes.len()
                };
                // cos(w0 tau) turns through w0 |tau(up) - tau(lo_v)| on the
                // piece; a rule resolves about n/2 radians to round-off, so
                // a stiff foundation's oscillation is cut into parts that
                // each turn less (one part whenever w0 a / c is small)
                let turn = self.oscillation * (self.tau_at(up, ct) - self.tau_at(lo_v, ct)).abs();
                let parts = (turn / (0.5 * nodes as f64)).ceil().clamp(1.0, 1e6) as usize;
                let step = (up - lo_v) / parts as f64;
                for p in 0..parts {
                    let a = lo_v + p as f64 * step;
                    let b = if p + 1 == parts { up } else { a + step };
                    let rule = if separated {
                        &self.rules.separated
                    } else {
                        self.rules.pick(
                            p == 0 && first && left_singular,
                            p + 1 == parts && up == va && sa,
                        )
                    };
                    acc += rule.integrate(a, b, |v, _, _| f(v, v - vb));
                }
                if !first {
                    len *= 2.0;
                }
                lo_v = up;
                first = false;
            }
        }
        src.sign * acc * self.c / (PI * self.tension)
    }

    fn singular_times(&self) -> Vec<f64> {
        self.src
            .density
            .breaks()
            .iter()
            .filter(|(r, _)| *r > 0.0)
            .map(|(r, _)| r / self.c)
            .collect()
    }

    fn start(&self) -> f64 {
        self.src.density.support().0 / self.c
    }

    fn bandwidth(&self) -> f64 {
        // cos(w0 tau) with tau ~ t far from the cut (and e^(-beta t))
        self.kg.bandwidth()
    }
}

/// String: g(x, t) = J0(w0 sqrt(t^2 - x^2/c^2)) / (2 sqrt(T rho)) for
/// |x| < c t (the Riemann function of the 1-D Klein-Gordon equation; e.g.
/// Courant & Hilbert, Methods of Mathematical Physics, vol. II).
/// J0 of that argument is entire in x, so Gauss on the density's linear
/// pieces is exact up to the rule's order.
struct StringResponse {
    c: f64,
    impedance: f64,
    /// J0(w0 tau), with a uniform damping's e^(-beta t) (`KleinGordon`)
    kg: KleinGordon,
    src: Arc<Source>,
    /// point loads: no averaging
    point: bool,
    rule: Arc<Gauss>,
    /// w0 of J0(w0 tau) (0 when the damping leaves no oscillation)
    oscillation: f64,
}

impl StringResponse {
    fn green(&self, x: f64, t: f64) -> f64 {
        let ct = self.c * t;
        if x >= ct {
            return 0.0;
        }
        // (ct - x)(ct + x) keeps the product accurate near the front
        let tau = ((ct - x) * (ct + x)).sqrt() / self.c;
        self.kg.j0(tau, t)
    }
}

impl Response for StringResponse {
    fn value(&self, t: f64) -> f64 {
        if t <= 0.0 {
            return 0.0;
        }
        let src = &self.src;
        if self.point {
            return src.sign * self.green(src.d, t) / (2.0 * self.impedance);
        }
        let ct = self.c * t;
        let breaks = src.density.breaks();
        let mut acc = 0.0;
        for w in breaks.windows(2) {
            let (ra, rb) = (w[0].0, w[1].0.min(ct));
            if ra >= rb {
                break;
            }
            // J0(w0 tau) turns through w0 |tau(ra) - tau(rb)| on the piece,
            // fastest at the front (tau ~ sqrt(c t - x)): cut it at equal
            // steps of tau, each turning less than the rule resolves
            let tau = |x: f64| ((ct - x) * (ct + x)).max(0.0).sqrt() / self.c;
            let (ta, tb) = (tau(ra), tau(rb));
            let turn = self.oscillation * (ta - tb).abs();
            let parts = (turn / (0.5 * self.rule.len() as f64))
                .ceil()
                .clamp(1.0, 1e6) as usize;
            let at = |p: usize| {
                if p == 0 {
                    ra
                } else if p == parts {
                    rb
                } else {
                    let tp = ta + (tb - ta) * p as f64 / parts as f64;
                    self.c * ((t - tp) * (t + tp)).max(0.0).sqrt()
                }
            };
            for p in 0..parts {
                let (a, b) = (at(p), at(p + 1));
                acc += self
                    .rule
                    .integrate(a, b, |x| src.density.value(x, 0.0) * self.green(x, t));
            }
        }
        src.sign * acc / (2.0 * self.impedance)
    }

    fn singular_times(&self) -> Vec<f64> {
        if self.point {
            vec![self.src.d / self.c]
        } else {
            self.src
                .density
                .breaks()
                .iter()
                .map(|(r, _)| r / self.c)
                .collect()
        }
    }

    fn start(&self) -> f64 {
        if self.point {
            self.src.d / self.c
        } else {
            self.src.density.support().0 / self.c
        }
    }

    fn bandwidth(&self) -> f64 {
        // J0(w0 tau), tau ~ t far from the front (and e^(-beta t))
        self.kg.bandwidth()
    }
}

/// Quadrature settings: the production rules and the finer ones used to
/// estimate their error.
#[derive(Debug, Clone, Copy)]
struct Accuracy {
    time_points: usize,
    space_points: usize,
    /// membranes: pieces at least their own length from every singular
    /// point of the integrand
    separated_points: usize,
    /// strings: the rule on each linear piece of the segment's density
    string_points: usize,
    /// membranes: the late-time distance series where it converges
    series: bool,
}

const PRODUCTION: Accuracy = Accuracy {
    time_points: 8,
    space_points: 32,
    separated_points: 16,
    string_points: 24,
    series: true,
};
const CHECK: Accuracy = Accuracy {
    time_points: 12,
    space_points: 64,
    separated_points: 24,
    // finer than production, so that the estimate sees its error
    string_points: 48,
    series: false,
};

/// Everything about a pair except the quadrature rule.
struct PairPlan {
    i: usize,
    j: usize,
    /// (distance, sign)
    terms: Vec<(f64, f64)>,
}

fn sources_for(medium: &Medium, terms: &[(f64, f64)], a: f64) -> Vec<Arc<Source>> {
    terms
        .par_iter()
        .map(|&(d, sign)| {
            let density = match medium {
                Medium::String { .. } => Density::Segment { d, a },
                _ if d == 0.0 => Density::Disk { a },
                _ => disk_pair(d, a),
            };
            Arc::new(Source { sign, density, d })
        })
        .collect()
}

/// One response per source, all sharing the spatial rules.
fn responses_for(
    medium: &Medium,
    sources: &[Arc<Source>],
    a: f64,
    acc: Accuracy,
    beta: f64,
) -> Vec<Box<dyn Response>> {
    match *medium {
        Medium::Membrane {
            tension,
            density,
            foundation,
        } => {
            let rules = Arc::new(Rules::new(acc.space_points, acc.separated_points));
            let (c, kg) = (
                (tension / density).sqrt(),
                KleinGordon::new(foundation / density, beta),
            );
            let series: Vec<Option<DistanceSeries>> = sources
                .par_iter()
                .map(|src| {
                    acc.series
                        .then(|| DistanceSeries::damped(&src.density, c, kg))
                })
                .collect();
            sources
                .iter()
                .zip(series)
                .map(|(src, series)| {
                    Box::new(MembraneResponse {
                        c,
                        tension,
                        kg,
                        src: src.clone(),
                        rules: rules.clone(),
                        series,
                        oscillation: if kg.w2 > 0.0 { kg.w } else { 0.0 },
                    }) as Box<dyn Response>
                })
                .collect()
        }
        Medium::String {
            tension,
            density,
            foundation,
        } => {
            let rule = Arc::new(Gauss::new(acc.string_points));
            let (c, kg, impedance) = (
                (tension / density).sqrt(),
                KleinGordon::new(foundation / density, beta),
                (tension * density).sqrt(),
            );
            sources
                .iter()
                .map(|src| {
                    Box::new(StringResponse {
                        c,
                        impedance,
                        kg,
                        src: src.clone(),
                        point: a == 0.0,
                        rule: rule.clone(),
                        oscillation: if kg.w2 > 0.0 { kg.w } else { 0.0 },
                    }) as Box<dyn Response>
                })
                .collect()
        }
        Medium::Plate { .. } => unreachable!("plates are built in plate.rs"),
    }
}

/// FOH coefficients of a membrane's or a string's closed-form responses
/// (unbounded, or by odd images a fixed-edge rectangle or segment) with a
/// uniform damping rate `damping` (`kernel::ExactOptions::damping`); the
/// inputs were checked (`hold::check_inputs`).
pub(crate) fn wave_kernel(
    medium: &Medium,
    geometry: &Geometry,
    dt: f64,
    steps: usize,
    damping: f64,
) -> FohKernel {
    let a = geometry.patch_radius;
    let nc = geometry.contacts.len();
    // moments are needed on intervals 0..=steps, so h up to (steps+1) dt
    let t_reach = (steps + 1) as f64 * dt;
    let c = match *medium {
        Medium::Membrane {
            tension, density, ..
        }
        | Medium::String {
            tension, density, ..
        } => (tension / density).sqrt(),
        Medium::Plate { .. } => unreachable!("plates are built in plate.rs"),
    };
    // a source at centre distance d is felt from (d - 2a)/c on
    let reach = c * t_reach + 2.0 * a;
    let size = geometry.size.as_deref();
    let mut plans = Vec::new();
    for i in 0..nc {
        for j in i..nc {
            let terms = image_distances(&geometry.contacts[i], &geometry.contacts[j], size, reach);
            plans.push(PairPlan { i, j, terms });
        }
    }
    let mut kernel = FohKernel::empty(nc, steps, dt);
    let rule = TimeRule::with_coarse(PRODUCTION.time_points).clustered_below(1.0 / 32.0);
    // finer than production in the clustering too, so it sees that error
    let check_rule = TimeRule::new(CHECK.time_points).clustered_below(1.0 / 1024.0);
    let mut worst_error = 0.0f64;
    let mut scale = 0.0f64;
    for plan in &plans {
        kernel.images += plan.terms.len();
        let sources = sources_for(medium, &plan.terms, a);
        let resp = responses_for(medium, &sources, a, PRODUCTION, damping);
        let refs: Vec<&dyn Response> = resp.iter().map(|r| r.as_ref()).collect();
        // error estimate: the same moments with finer rules, on a sample of
        // steps of each source; deviations of the sources add. It runs
        // beside the moments: on few sources each side is one long task
        // (the step holding a patch's far-edge front).
        let check = responses_for(medium, &sources, a, CHECK, damping);
        let (mom, deviation) = rayon::join(
            || sum_moments(&refs, dt, steps + 1, &rule),
            || {
                check
                    .par_iter()
                    .zip(refs.par_iter())
                    .map(|(c, p)| {
                        sample_deviation(*p, c.as_ref(), dt, steps + 1, &rule, &check_rule)
                    })
                    .sum::<f64>()
            },
        );
        let (h, g, q) = assemble(&mom, dt, steps);
        scale = scale.max(mom.iter().map(|m| (m[0] + m[1]).abs()).fold(0.0, f64::max));
        worst_error = worst_error.max(deviation);
        kernel.set_pair(plan.i, plan.j, h, g, q);
    }
    kernel.error_estimate = if scale > 0.0 {
        worst_error / scale
    } else {
        0.0
    };
    kernel
}

/// Largest deviation of a response's moments from those of a finer rule on
/// sample steps: the first four from its start and then at doubling
/// distances (where the response changes fastest), 16 spread evenly over
/// the run, and the steps holding its singular times (up to 8 of them).
pub(crate) fn sample_deviation(
    resp: &dyn Response,
    check: &dyn Response,
    dt: f64,
    n: usize,
    rule: &TimeRule,
    check_rule: &TimeRule,
) -> f64 {
    let sing = singular_set(check);
    let first = ((resp.start() / dt).floor().max(0.0) as usize).min(n);
    let mut ks: Vec<usize> = (0..4)
        .chain((2..usize::BITS).map(|b| 1usize << b))
        .map(|o| first.saturating_add(o))
        .chain((0..16).map(|i| first + (n - first) * i / 16))
        .filter(|&k| k < n)
        .collect();
    let every = sing.len().div_ceil(8).max(1);
    for &s in sing.iter().step_by(every) {
        let k = (s / dt).floor() as usize;
        if k < n {
            ks.push(k);
        }
    }
    ks.sort_unstable();
    ks.dedup();
    let sp = singular_set(resp);
    ks.par_iter()
        .map(|&k| {
            let a = interval_moments(resp, &sp, k, dt, rule);
            let b = interval_moments(check, &sing, k, dt, check_rule);
            (0..5).map(|j| (a[j] - b[j]).abs()).fold(0.0, f64::max)
        })
        .reduce(|| 0.0, f64::max)
}
