//! Contact-response kernels and their first-order-hold (FOH) coefficients.
//!
//! A linear boundary acts on the chains only through h_ij(t), the mean
//! displacement over contact patch i at time t after a unit impulse spread
//! over patch j at t = 0. With the contact forces held linear over each step
//! (F(t) = sum_l F_l hat_l(t), F_0 = 0), the engine needs per ordered pair
//!   H_m = int hat_m h          w_i(t_n)   = sum_j sum_m H_m F_{j,n-m}
//!   G_m = int hat_m h'         w'_i(t_n)  = sum_j sum_m G_m F_{j,n-m}
//!   Q_m = int_{(m-1)dt}^{m dt} (hat_0 * h)
//!                              int_{t_{k-1}}^{t_k} w_i = sum_j sum_m Q_m F_{j,k-m}
//! (H_0 uses the half hat on [0, dt]). Q gives the exact work of the
//! piecewise-linear force: W_n = W_{n-1} + F_n w_n - F_{n-1} w_{n-1}
//! - (F_n - F_{n-1})/dt * int_{t_{n-1}}^{t_n} w, summed over contacts.
//!
//! Two sources of h: closed forms for unbounded media and their odd images
//! (`exact_kernel`), and modal sums of any modal boundary (`modal_kernel`),
//! whose coefficients are the per-mode Duhamel integrals in closed form.
//!
//! Membrane and string responses are taken in space: the free-space Green's
//! function g(s, t) averaged over both patches is int rho(s) g(s, t) ds with
//! rho the patches' distance density (`density.rs`). For two disks a
//! distance d apart this form was chosen over the Hankel form
//! (1/(2 pi rho)) int J0(k d) D(k a)^2 sin(w t)/w k dk because g has a front
//! and a closed form, so every evaluation is one smooth integral over a
//! bounded range with known singular ends; the Hankel integrand decays only
//! like k^-3.5 and oscillates at k (c t - d +- 2a), which at t = 150 needs
//! ~1e8 nodes per value for 1e-14. The plate, which has no front, is in
//! `plate.rs`.
//!
//! Every coefficient is an integral of h over one to three steps; each step
//! is cut at the response's singular times (fronts, kinks: (d - 2a)/c, d/c,
//! (d + 2a)/c per source, 2a/c for a patch with itself) with pieces graded
//! geometrically towards them, so no kink sits inside a Gauss rule and dt
//! need not divide any of them.

use std::f64::consts::PI;
use std::fmt;
use std::sync::Arc;

use rayon::prelude::*;

use super::density::{disk_pair, Density};
use super::quadrature::{
    assemble, interval_moments, singular_set, sum_moments, Clustered, Ends, Gauss, Response,
    TimeRule,
};
use super::series::DistanceSeries;
use super::special::{
    one_minus_cos_over_x2, one_minus_sinc_over_x2, poly_exp_moment, sinc, KleinGordon,
};
use crate::boundary::ModalSet;

/// A linear medium in scaled units; densities are per area (membrane,
/// plate: rho h) or per length (string).
#[derive(Debug, Clone, PartialEq)]
pub enum Medium {
    Membrane {
        tension: f64,
        density: f64,
        foundation: f64,
    },
    Plate {
        bending: f64,
        density: f64,
        foundation: f64,
    },
    String {
        tension: f64,
        density: f64,
        foundation: f64,
    },
}

impl Medium {
    fn dims(&self) -> usize {
        match self {
            Medium::String { .. } => 1,
            _ => 2,
        }
    }
    fn name(&self) -> &'static str {
        match self {
            Medium::Membrane { .. } => "membrane",
            Medium::Plate { .. } => "plate",
            Medium::String { .. } => "string",
        }
    }
}

/// Where the contacts are. `size` None: unbounded; Some([Lx, Ly]) a
/// rectangle [0, Lx] x [0, Ly] (membrane, plate), Some([L]) a segment
/// [0, L] (string), edges fixed (simply supported for the plate).
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    pub size: Option<Vec<f64>>,
    pub contacts: Vec<Vec<f64>>,
    /// Disk radius (membrane, plate) or segment half-width (string); 0 is a
    /// point load, allowed on the string only.
    pub patch_radius: f64,
}

/// FOH coefficients of every ordered contact pair.
#[derive(Debug, Clone)]
pub struct FohKernel {
    pub contacts: usize,
    pub steps: usize,
    pub dt: f64,
    /// coefficient sequences, m = 0..=steps, of pair (i, j) at index i * contacts + j
    pub h: Vec<Vec<f64>>,
    pub g: Vec<Vec<f64>>,
    pub q: Vec<Vec<f64>>,
    /// Sources summed (the direct one and its images) over all unordered
    /// pairs; for a modal kernel, the modes.
    pub images: usize,
    /// the kernel's own error estimate (relative, from the quadrature and image truncation)
    pub error_estimate: f64,
}

impl FohKernel {
    fn empty(contacts: usize, steps: usize, dt: f64) -> FohKernel {
        let z = vec![vec![0.0; steps + 1]; contacts * contacts];
        FohKernel {
            contacts,
            steps,
            dt,
            h: z.clone(),
            g: z.clone(),
            q: z,
            images: 0,
            error_estimate: 0.0,
        }
    }

    fn set_pair(&mut self, i: usize, j: usize, h: Vec<f64>, g: Vec<f64>, q: Vec<f64>) {
        let n = self.contacts;
        if i != j {
            self.h[j * n + i] = h.clone();
            self.g[j * n + i] = g.clone();
            self.q[j * n + i] = q.clone();
        }
        self.h[i * n + j] = h;
        self.g[i * n + j] = g;
        self.q[i * n + j] = q;
    }
}

/// Why a kernel cannot be built; the engine turns it into a scene refusal.
#[derive(Debug, Clone, PartialEq)]
pub struct KernelError {
    pub message: String,
}

impl KernelError {
    pub(crate) fn new(message: impl Into<String>) -> Self {
        KernelError {
            message: message.into(),
        }
    }
}

impl fmt::Display for KernelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for KernelError {}

/// Bytes the three sequences of every ordered pair take (both orders are
/// stored, as the engine indexes them).
pub fn kernel_bytes(contacts: usize, steps: usize) -> usize {
    3usize
        .saturating_mul(contacts)
        .saturating_mul(contacts)
        .saturating_mul(steps + 1)
        .saturating_mul(std::mem::size_of::<f64>())
}

// ---------------------------------------------------------------- sources

/// One term of a pair's response: the patch-averaged free-space response at
/// centre distance d, with the sign of its image.
struct Source {
    sign: f64,
    density: Density,
    /// centre distance (0 for a patch with itself)
    d: f64,
}

/// Centre distances and signs of the direct source and its odd images
/// that can matter before `reach` (a distance): for a rectangle, sources at
/// (sx x0 + 2 m Lx, sy y0 + 2 n Ly) with sign sx sy (the method of images
/// for a Dirichlet rectangle: odd reflections in both edges of each
/// direction); for a segment, sx x0 + 2 m L with sign sx. Equal distances are merged (their signs add; a net zero drops
/// the term).
pub(crate) fn image_distances(
    pi: &[f64],
    pj: &[f64],
    size: Option<&[f64]>,
    reach: f64,
) -> Vec<(f64, f64)> {
    // |.| and hypot round once, so a jump at d/c sits where it should to an
    // ulp (an H next to a jump moves by jump * hat * error in d/c)
    let dist = |c: &[f64]| -> f64 {
        match c.len() {
            1 => (c[0] - pi[0]).abs(),
            _ => (c[0] - pi[0]).hypot(c[1] - pi[1]),
        }
    };
    let mut out: Vec<(f64, f64)> = Vec::new();
    match size {
        None => out.push((dist(pj), 1.0)),
        Some(l) => {
            let dims = l.len();
            // image lattice index range per dimension
            let range: Vec<i64> = l
                .iter()
                .map(|&li| (reach / (2.0 * li)).ceil() as i64 + 1)
                .collect();
            let signs: &[f64] = &[1.0, -1.0];
            let mut c = vec![0.0; dims];
            let mut visit = |idx: &[i64], s: &[f64]| {
                for d in 0..dims {
                    c[d] = s[d] * pj[d] + 2.0 * idx[d] as f64 * l[d];
                }
                let r = dist(&c);
                if r <= reach {
                    out.push((r, s.iter().product()));
                }
            };
            if dims == 1 {
                for m in -range[0]..=range[0] {
                    for &sx in signs {
                        visit(&[m], &[sx]);
                    }
                }
            } else {
                for m in -range[0]..=range[0] {
                    for n in -range[1]..=range[1] {
                        for &sx in signs {
                            for &sy in signs {
                                visit(&[m, n], &[sx, sy]);
                            }
                        }
                    }
                }
            }
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut merged: Vec<(f64, f64)> = Vec::new();
    for (d, s) in out {
        match merged.last_mut() {
            Some(last) if (d - last.0).abs() <= 1e-12 * d.max(1.0) => last.1 += s,
            _ => merged.push((d, s)),
        }
    }
    merged.retain(|&(_, s)| s != 0.0);
    merged
}

// ---------------------------------------------------------------- media

/// Spatial rules for one evaluation of h: the plain rule and the rules
/// clustered at singular ends.
struct Rules {
    none: Clustered,
    left: Clustered,
    right: Clustered,
    both: Clustered,
}

impl Rules {
    fn new(n: usize) -> Rules {
        let g = Gauss::new(n);
        Rules {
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
                let rule = self.rules.pick(first && left_singular, up == va && sa);
                acc += rule.integrate(lo_v, up, |v, _, _| f(v, v - vb));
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
            acc += self
                .rule
                .integrate(ra, rb, |x| src.density.value(x, 0.0) * self.green(x, t));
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

// ---------------------------------------------------------------- exact

/// Quadrature settings: the production rules and the finer ones used to
/// estimate their error.
#[derive(Debug, Clone, Copy)]
struct Accuracy {
    time_points: usize,
    space_points: usize,
    /// membranes: the late-time distance series where it converges
    series: bool,
}

const PRODUCTION: Accuracy = Accuracy {
    time_points: 8,
    space_points: 32,
    series: true,
};
const CHECK: Accuracy = Accuracy {
    time_points: 12,
    space_points: 64,
    series: false,
};

fn positive(x: f64, what: &str) -> Result<f64, KernelError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(KernelError::new(format!(
            "{what} must be finite and > 0 (got {x})"
        )))
    }
}

fn non_negative(x: f64, what: &str) -> Result<f64, KernelError> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(KernelError::new(format!(
            "{what} must be finite and >= 0 (got {x})"
        )))
    }
}

/// Everything about a pair except the quadrature rule.
struct PairPlan {
    i: usize,
    j: usize,
    /// (distance, sign)
    terms: Vec<(f64, f64)>,
}

/// Whether `exact_kernel` can build this kernel, cheaply and before any
/// work: the inputs, and for a plate whether its images and time pass fit
/// (a plan can refuse the scene with this message).
pub fn validate(
    medium: &Medium,
    geometry: &Geometry,
    dt: f64,
    steps: usize,
) -> Result<(), KernelError> {
    validate_with(medium, geometry, dt, steps, &ExactOptions::default())
}

fn validate_with(
    medium: &Medium,
    geometry: &Geometry,
    dt: f64,
    steps: usize,
    options: &ExactOptions,
) -> Result<(), KernelError> {
    validate_inputs(medium, geometry, dt, steps)?;
    positive(options.image_tolerance, "image_tolerance")?;
    if let Medium::Plate { .. } = medium {
        super::plate::check(medium, geometry, dt, steps, options.image_tolerance)?;
    }
    Ok(())
}

fn validate_inputs(
    medium: &Medium,
    geometry: &Geometry,
    dt: f64,
    steps: usize,
) -> Result<(), KernelError> {
    positive(dt, "dt")?;
    if steps == 0 {
        return Err(KernelError::new("steps must be >= 1"));
    }
    let a = non_negative(geometry.patch_radius, "patch_radius")?;
    let dims = medium.dims();
    if geometry.contacts.is_empty() {
        return Err(KernelError::new("no contacts"));
    }
    for (k, p) in geometry.contacts.iter().enumerate() {
        if p.len() != dims || p.iter().any(|x| !x.is_finite()) {
            return Err(KernelError::new(format!(
                "contact {k} needs {dims} finite coordinates for a {}",
                medium.name()
            )));
        }
    }
    match medium {
        Medium::Membrane {
            tension,
            density,
            foundation,
        }
        | Medium::String {
            tension,
            density,
            foundation,
        } => {
            positive(*tension, "tension")?;
            positive(*density, "density")?;
            non_negative(*foundation, "foundation")?;
        }
        Medium::Plate {
            bending,
            density,
            foundation,
        } => {
            positive(*bending, "bending stiffness")?;
            positive(*density, "density")?;
            non_negative(*foundation, "foundation")?;
        }
    }
    if a == 0.0 && dims == 2 {
        return Err(KernelError::new(format!(
            "a point load on a {} has no driving-point response in closed form here: give patch_radius > 0 (a disk load)",
            medium.name()
        )));
    }
    if let Some(l) = &geometry.size {
        if l.len() != dims || l.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
            return Err(KernelError::new(format!(
                "size needs {dims} finite lengths > 0"
            )));
        }
        for (k, p) in geometry.contacts.iter().enumerate() {
            for d in 0..dims {
                if p[d] - a <= 0.0 || p[d] + a >= l[d] {
                    return Err(KernelError::new(format!(
                        "the patch of contact {k} must lie inside the boundary (coordinate {d})"
                    )));
                }
            }
        }
    }
    if dims == 2 {
        for i in 0..geometry.contacts.len() {
            for j in 0..i {
                let d: f64 = geometry.contacts[i]
                    .iter()
                    .zip(&geometry.contacts[j])
                    .map(|(x, y)| (x - y) * (x - y))
                    .sum::<f64>()
                    .sqrt();
                if d < 2.0 * a {
                    return Err(KernelError::new(format!("the patches of contacts {j} and {i} overlap (centres {d} apart, radius {a})")));
                }
            }
        }
    }
    Ok(())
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
            let rules = Arc::new(Rules::new(acc.space_points));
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
                    }) as Box<dyn Response>
                })
                .collect()
        }
        Medium::String {
            tension,
            density,
            foundation,
        } => {
            let rule = Arc::new(Gauss::new(acc.space_points.min(24)));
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
                    }) as Box<dyn Response>
                })
                .collect()
        }
        Medium::Plate { .. } => unreachable!("plates are built in plate.rs"),
    }
}

/// Settings of `exact_kernel_with`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExactOptions {
    /// Plates only: images (and the early part of each image's response)
    /// whose estimated contribution to H_m/dt is below this fraction of the
    /// point dashpot 1/(8 sqrt(D rho h)) are left out (see `plate.rs`).
    /// Membranes and strings need no tolerance: a source farther than
    /// c t_end + 2a has not arrived, and all others are summed.
    pub image_tolerance: f64,
    /// A uniform damping rate beta (w'' + 2 beta w' + ...: a viscous
    /// foundation, Rayleigh's mass-proportional part), membranes and
    /// strings only: the response is e^(-beta t) times the undamped one at
    /// w0^2 - beta^2 (`KleinGordon`).
    pub damping: f64,
}

impl Default for ExactOptions {
    fn default() -> Self {
        ExactOptions {
            image_tolerance: 1e-14,
            damping: 0.0,
        }
    }
}

/// FOH coefficients of the closed-form responses of an unbounded medium or,
/// by odd images, of a fixed-edge rectangle or segment.
pub fn exact_kernel(
    medium: &Medium,
    geometry: &Geometry,
    dt: f64,
    steps: usize,
) -> Result<FohKernel, KernelError> {
    exact_kernel_with(medium, geometry, dt, steps, &ExactOptions::default())
}

/// `exact_kernel` with explicit settings.
pub fn exact_kernel_with(
    medium: &Medium,
    geometry: &Geometry,
    dt: f64,
    steps: usize,
    options: &ExactOptions,
) -> Result<FohKernel, KernelError> {
    validate_inputs(medium, geometry, dt, steps)?;
    positive(options.image_tolerance, "image_tolerance")?;
    let a = geometry.patch_radius;
    let nc = geometry.contacts.len();
    // moments are needed on intervals 0..=steps, so h up to (steps+1) dt
    let t_reach = (steps + 1) as f64 * dt;
    if !(options.damping >= 0.0 && options.damping.is_finite()) {
        return Err(KernelError::new(format!(
            "damping = {}: must be finite and >= 0",
            options.damping
        )));
    }
    if let Medium::Plate { .. } = medium {
        if options.damping > 0.0 {
            return Err(KernelError::new(
                "the exact plate kernel is undamped (its damped Green's function is not built)",
            ));
        }
        return super::plate::plate_kernel(medium, geometry, dt, steps, options.image_tolerance);
    }
    let c = match *medium {
        Medium::Membrane {
            tension, density, ..
        }
        | Medium::String {
            tension, density, ..
        } => (tension / density).sqrt(),
        Medium::Plate { .. } => unreachable!(),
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
    let rule = TimeRule::with_coarse(PRODUCTION.time_points);
    let check_rule = TimeRule::new(CHECK.time_points);
    let mut worst_error = 0.0f64;
    let mut scale = 0.0f64;
    for plan in &plans {
        kernel.images += plan.terms.len();
        let sources = sources_for(medium, &plan.terms, a);
        let resp = responses_for(medium, &sources, a, PRODUCTION, options.damping);
        let refs: Vec<&dyn Response> = resp.iter().map(|r| r.as_ref()).collect();
        let mom = sum_moments(&refs, dt, steps + 1, &rule);
        let (h, g, q) = assemble(&mom, dt, steps);
        scale = scale.max(mom.iter().map(|m| (m[0] + m[1]).abs()).fold(0.0, f64::max));
        // error estimate: the same moments with finer rules, on a sample of
        // steps of each source; deviations of the sources add
        let check = responses_for(medium, &sources, a, CHECK, options.damping);
        let prod_refs: Vec<&dyn Response> = resp.iter().map(|r| r.as_ref()).collect();
        worst_error = worst_error.max(
            check
                .par_iter()
                .zip(prod_refs.par_iter())
                .map(|(c, p)| sample_deviation(*p, c.as_ref(), dt, steps + 1, &rule, &check_rule))
                .sum::<f64>(),
        );
        kernel.set_pair(plan.i, plan.j, h, g, q);
    }
    kernel.error_estimate = if scale > 0.0 {
        worst_error / scale
    } else {
        0.0
    };
    Ok(kernel)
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

// ---------------------------------------------------------------- modal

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
        let d = crate::scheme::damped::damped_step(w, gamma, mass, dt);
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
fn step_integrals(
    w: f64,
    gamma: f64,
    mass: f64,
    h: f64,
    d: &crate::scheme::damped::DampedStep,
) -> (f64, f64, f64, f64) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::{build_modal_set, membrane::Membrane, ModeSelection};
    use crate::scene::Load;

    fn reference_membrane() -> Medium {
        Medium::Membrane {
            tension: 0.1,
            density: 0.1,
            foundation: 0.001,
        }
    }

    fn unbounded(contacts: Vec<Vec<f64>>, a: f64) -> Geometry {
        Geometry {
            size: None,
            contacts,
            patch_radius: a,
        }
    }

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn membrane_reference_coefficients_match_independent_quadrature() {
        // Reference scene (rho = T = 0.1, k_f = 0.001, a = 2, dt = 0.01).
        // Values: nested tanh-sinh quadrature in 30-digit arithmetic
        // (mpmath) of the spatial form in theta (s = c t sin theta) against
        // the hats, the kink at t = 2a/c = 4 a break point of the outer
        // rule - an independent evaluation of the same integrals. The numpy
        // prototype's 6-point values agree to ~1e-18 away from the kink but
        // are off by 6.5e-13 at H_400 (it keeps the kink on a step boundary,
        // where h is singular on both sides), and scipy's nested QUADPACK
        // runs, its check, are off by up to 2e-13 relative.
        let k = exact_kernel(
            &reference_membrane(),
            &unbounded(vec![vec![0.0, 0.0]], 2.0),
            0.01,
            15000,
        )
        .unwrap();
        assert_eq!(k.images, 1);
        let reference = [
            (0usize, 1.3246332627283385e-05),
            (1, 7.934535106551151e-05),
            (10, 0.0007758356822126551),
            (100, 0.005973161169584929),
            (399, 0.004565486134943364),
            (400, 0.004542475700732787),
            (401, 0.004520129763546615),
            (1000, 0.0009059486078342915),
            (5000, 8.914025420594991e-05),
            (15000, -8.052041339741585e-05),
        ];
        for (m, v) in reference {
            println!("H_{m}: relative deviation {:+.1e}", k.h[0][m] / v - 1.0);
            assert!(
                rel(k.h[0][m], v) < 5e-15,
                "H_{m} = {:.15e} vs {v:.15e}",
                k.h[0][m]
            );
        }
        assert!(k.error_estimate < 1e-13, "{}", k.error_estimate);
    }

    #[test]
    fn patch_moves_as_its_own_mass_at_first() {
        // Newton: before any wave leaves the patch, w'' = F/(rho pi a^2), so
        // h(t) = t/(rho pi a^2) - c t^2/(2 pi rho a^3) + ... (the second term
        // from P(s) = 2s/a^2 - 4s^2/(pi a^3) near s = 0). Against the hat:
        // R0 = dt^2/(6 m) (1 - c dt/(4a)) + O(dt^4).
        let (rho, tens, a): (f64, f64, f64) = (0.3, 1.2, 0.7);
        let c = (tens / rho).sqrt();
        let m = rho * PI * a * a;
        for dt in [1e-3, 1e-4] {
            let med = Medium::Membrane {
                tension: tens,
                density: rho,
                foundation: 0.05,
            };
            let k = exact_kernel(&med, &unbounded(vec![vec![0.0, 0.0]], a), dt, 2).unwrap();
            let ratio = 6.0 * m * k.h[0][0] / (dt * dt);
            let expect = 1.0 - c * dt / (4.0 * a);
            assert!(
                (ratio - expect).abs() < 2.0 * (c * dt / a).powi(2),
                "dt {dt}: {ratio} vs {expect}"
            );
        }
    }

    #[test]
    fn string_without_foundation_is_a_dashpot() {
        // d'Alembert: a point force on an unbounded string sends two waves
        // of speed c away, w' = F/(2 sqrt(T rho)); h is the step
        // 1/(2 sqrt(T rho)) for t > 0. Then H_0 = dt/2 * that, H_m = dt *
        // that, G_0 = that, G_m = 0. A segment of half-width a ramps up over
        // 2a/c and is the same dashpot after.
        let (tens, rho): (f64, f64) = (0.4, 0.25);
        let z = 2.0 * (tens * rho).sqrt();
        let med = Medium::String {
            tension: tens,
            density: rho,
            foundation: 0.0,
        };
        let dt = 0.01;
        let k = exact_kernel(&med, &unbounded(vec![vec![0.0]], 0.0), dt, 200).unwrap();
        assert!(rel(k.h[0][0], 0.5 * dt / z) < 1e-14);
        assert!(rel(k.g[0][0], 1.0 / z) < 1e-14);
        for m in 1..=200 {
            assert!(
                rel(k.h[0][m], dt / z) < 1e-14,
                "H_{m} {:e}",
                k.h[0][m] * z / dt - 1.0
            );
            assert!(k.g[0][m].abs() < 1e-13 / z, "G_{m} {:e}", k.g[0][m] * z);
        }
        let a = 0.123;
        let c = (tens / rho).sqrt();
        let k = exact_kernel(&med, &unbounded(vec![vec![0.0]], a), dt, 200).unwrap();
        for m in ((2.0 * a / c / dt).ceil() as usize + 1)..=200 {
            assert!(
                rel(k.h[0][m], dt / z) < 1e-14,
                "segment H_{m} {:e}",
                k.h[0][m] * z / dt - 1.0
            );
        }
    }

    #[test]
    fn string_echo_from_a_fixed_end() {
        // A fixed end at x = 0 is an odd image at -x0: the point response is
        // (1/(2 sqrt(T rho))) [step(t) - step(t - 2 x0/c)] until the far
        // end's echo, i.e. the reflection cancels the displacement when it
        // returns. H_m = int hat_m h is then a piecewise quadratic in the
        // echo time, computed here in closed form. With a foundation the
        // echo is -J0(w0 sqrt(t^2 - t_e^2)), checked against the plain
        // formula integrated on a fine rule.
        let (tens, rho, len): (f64, f64, f64) = (1.0, 0.25, 30.0);
        let c = (tens / rho).sqrt();
        let z = 2.0 * (tens * rho).sqrt();
        let x0 = 4.003_33;
        let te = 2.0 * x0 / c;
        let dt = 0.01;
        let steps = 1000;
        let geo = Geometry {
            size: Some(vec![len]),
            contacts: vec![vec![x0]],
            patch_radius: 0.0,
        };
        let med = Medium::String {
            tension: tens,
            density: rho,
            foundation: 0.0,
        };
        let k = exact_kernel(&med, &geo, dt, steps).unwrap();
        // int_0^te hat_m: hat_m rises on [t_{m-1}, t_m] and falls on [t_m, t_{m+1}]
        let hat_mass = |m: usize, up_to: f64| -> f64 {
            let tm = m as f64 * dt;
            let prim = |t: f64| -> f64 {
                // int_{-inf}^t hat_m
                let u = ((t - tm) / dt).clamp(-1.0, 1.0);
                dt * if u <= 0.0 {
                    0.5 * (1.0 + u).powi(2)
                } else {
                    1.0 - 0.5 * (1.0 - u).powi(2)
                }
            };
            let lo: f64 = if m == 0 { 0.0 } else { -1e300 };
            prim(up_to) - prim(lo.max(tm - dt))
        };
        for m in 0..=steps {
            let exact = hat_mass(m, te) / z;
            assert!(
                (k.h[0][m] - exact).abs() < 1e-14 * dt / z,
                "H_{m}: {} vs {exact}",
                k.h[0][m]
            );
        }
        // the echo is an impulse -1/z in w': the G_m around t_e sum to -1/z
        let m_e = (te / dt) as usize;
        let sum: f64 = k.g[0][m_e - 3..m_e + 4].iter().sum();
        assert!(rel(sum, -1.0 / z) < 1e-13, "{sum}");
        // with a foundation
        let kf = 0.3;
        let w0 = (kf / rho).sqrt();
        let med = Medium::String {
            tension: tens,
            density: rho,
            foundation: kf,
        };
        let k = exact_kernel(&med, &geo, dt, steps).unwrap();
        let h = |t: f64| -> f64 {
            let direct = libm::j0(w0 * t);
            let echo = if t > te {
                libm::j0(w0 * ((t - te) * (t + te)).sqrt())
            } else {
                0.0
            };
            (direct - echo) / z
        };
        let g = Gauss::new(20);
        for m in [1usize, 200, 399, 400, 401, 402, 700, 1000] {
            let tm = m as f64 * dt;
            let mut exact = 0.0;
            for (lo, hi) in [(tm - dt, tm), (tm, tm + dt)] {
                let mid = te.clamp(lo, hi);
                for (x, y) in [(lo, mid), (mid, hi)] {
                    if y > x {
                        exact += g.integrate(x, y, |t| (1.0 - (t - tm).abs() / dt) * h(t));
                    }
                }
            }
            assert!(
                (k.h[0][m] - exact).abs() < 1e-14 * dt / z,
                "H_{m}: {} vs {exact}",
                k.h[0][m]
            );
        }
        // around the echo, 30-digit tanh-sinh quadrature (mpmath) of the same
        // formula, split at t_e
        // (inputs taken as the exact binary numbers the kernel sees; an H
        // next to a jump J moves by J dt_m where dt_m ~ 1e-16 t_m is the
        // rounding of the grid time m dt itself, 1e-14 of H here)
        for (m, v) in [
            (400usize, -0.005671572721528694),
            (401, -0.012721752361120294),
            (402, -0.013017987637069945),
        ] {
            assert!(rel(k.h[0][m], v) < 2e-14, "H_{m}: {} vs {v}", k.h[0][m]);
        }
    }

    #[test]
    fn single_mode_coefficients_are_the_duhamel_integrals() {
        // One mode, h = sin(w t)/(M w): H, G, Q against direct Gauss
        // integration of the hat (resp. quadratic B-spline) times h or h',
        // piece by piece - the integrals the iterative scheme's closed forms
        // (the Duhamel formulas of docs/numerics.md) stand for.
        let g = Gauss::new(30);
        for (w, mass, dt) in [(3.7, 0.8, 0.3), (0.05, 2.0, 0.01), (900.0, 0.5, 0.01)] {
            let set = ModalSet {
                omega: vec![w],
                mass: vec![mass],
                phi: vec![vec![1.0]],
                index: vec![[1, 0]],
                considered: 1,
                lengths: vec![1.0],
                max_index: [1, 0],
                wave_speed: None,
                foundation_frequency: 0.0,
                merged: 0,
                gamma: Vec::new(),
            };
            let steps = 130;
            let k = modal_kernel(&set, dt, steps);
            let h = |t: f64| {
                if t > 0.0 {
                    (w * t).sin() / (mass * w)
                } else {
                    0.0
                }
            };
            let hp = |t: f64| if t > 0.0 { (w * t).cos() / mass } else { 0.0 };
            // step by step (the weights have kinks at the steps), in fine
            // pieces so that even w dt = 9 is resolved
            let on = |lo: f64, hi: f64, f: &dyn Fn(f64) -> f64| -> f64 {
                let steps = ((hi - lo) / dt).round() as usize;
                let n = 20;
                let mut s = 0.0;
                for k in 0..steps {
                    let a = lo + k as f64 * dt;
                    for i in 0..n {
                        s += g.integrate(
                            a + dt * i as f64 / n as f64,
                            a + dt * (i + 1) as f64 / n as f64,
                            f,
                        );
                    }
                }
                s
            };
            let b2 = |y: f64| -> f64 {
                let a = y.abs();
                if a <= 0.5 {
                    0.75 - a * a
                } else if a <= 1.5 {
                    0.5 * (1.5 - a).powi(2)
                } else {
                    0.0
                }
            };
            let ms = [0usize, 1, 2, 3, 17, 130];
            let mut expect = Vec::new();
            for &m in &ms {
                let tm = m as f64 * dt;
                let lo = if m == 0 { 0.0 } else { tm - dt };
                let hat = |t: f64| 1.0 - (t - tm).abs() / dt;
                let eh = on(lo, tm + dt, &|t| hat(t) * h(t));
                let eg = on(lo, tm + dt, &|t| hat(t) * hp(t));
                let eq = on(0.0f64.max(tm - 2.0 * dt), tm + dt, &|t| {
                    dt * b2(t / dt - m as f64 + 0.5) * h(t)
                });
                expect.push((eh, eg, eq));
            }
            // relative to each sequence's largest sampled value
            let top = |f: fn(&(f64, f64, f64)) -> f64| {
                expect.iter().map(|e| f(e).abs()).fold(0.0, f64::max)
            };
            let (sh, sg, sq) = (top(|e| e.0), top(|e| e.1), top(|e| e.2));
            let tm_max = 131.0 * dt;
            for (&m, &(eh, eg, eq)) in ms.iter().zip(&expect) {
                // the reference's own phases w t carry rounding 1e-16 w t
                let tol = 1e-14 * (1.0 + w * tm_max);
                assert!(
                    (k.h[0][m] - eh).abs() < tol * sh,
                    "w {w} H_{m}: {} vs {eh}",
                    k.h[0][m]
                );
                assert!(
                    (k.g[0][m] - eg).abs() < tol * sg,
                    "w {w} G_{m}: {} vs {eg}",
                    k.g[0][m]
                );
                assert!(
                    (k.q[0][m] - eq).abs() < tol * sq,
                    "w {w} Q_{m}: {} vs {eq}",
                    k.q[0][m]
                );
            }
        }
    }

    #[test]
    fn damped_mode_coefficients_are_the_duhamel_integrals() {
        // One damped mode, h = e^(-sigma t) sin(w_d t)/(M w_d) (or sinh of
        // the real root gap when overdamped): H, G, Q against Gauss
        // integration of the hat (resp. quadratic B-spline) times h or h',
        // over under-, near-critically and overdamped modes, on both sides
        // of the series/closed-form switch of `step_integrals`
        // (w dt (1 + 2 zeta) = 0.5), and far into the run, where blocks
        // start from `state_at`.
        let g = Gauss::new(30);
        let ms = [0usize, 1, 2, 3, 17, 255, 256, 257, 700];
        for (w, mass, dt, zeta) in [
            (3.7, 0.8, 0.3, 0.05),
            (3.7, 0.8, 0.3, 0.999),
            (3.7, 0.8, 0.3, 3.0),
            (0.05, 2.0, 0.01, 0.2),
            (40.0, 0.5, 0.01, 0.6),
            (40.0, 0.5, 0.0105, 0.6),
            (1.0, 1.0, 0.02, 1.0),
        ] {
            let gamma = 2.0 * zeta * w;
            let set = ModalSet {
                omega: vec![w],
                mass: vec![mass],
                phi: vec![vec![1.0]],
                index: vec![[1, 0]],
                considered: 1,
                lengths: vec![1.0],
                max_index: [1, 0],
                wave_speed: None,
                foundation_frequency: 0.0,
                merged: 0,
                gamma: vec![gamma],
            };
            let k = modal_kernel(&set, dt, 701);
            let sigma = 0.5 * gamma;
            // h and h' from the exact free flow at t (q(0) = 0, v(0) = 1/M)
            let flow = |t: f64| crate::scheme::damped::free_flow(w, gamma, t);
            let h = |t: f64| if t > 0.0 { flow(t).s / mass } else { 0.0 };
            let hp = |t: f64| if t > 0.0 { flow(t).cv / mass } else { 0.0 };
            let on = |lo: f64, hi: f64, f: &dyn Fn(f64) -> f64| -> f64 {
                let steps = ((hi - lo) / dt).round() as usize;
                let n = 12;
                let mut s = 0.0;
                for k in 0..steps {
                    let a = lo + k as f64 * dt;
                    for i in 0..n {
                        let (x0, x1) = (
                            a + dt * i as f64 / n as f64,
                            a + dt * (i + 1) as f64 / n as f64,
                        );
                        s += g.integrate(x0, x1, f);
                    }
                }
                s
            };
            let b2 = |y: f64| -> f64 {
                let a = y.abs();
                if a <= 0.5 {
                    0.75 - a * a
                } else if a <= 1.5 {
                    0.5 * (1.5 - a).powi(2)
                } else {
                    0.0
                }
            };
            let scale = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let (sh, sg, sq) = (scale(&k.h[0]), scale(&k.g[0]), scale(&k.q[0]));
            for &m in &ms {
                let tm = m as f64 * dt;
                let lo = if m == 0 { 0.0 } else { tm - dt };
                let hat = |t: f64| 1.0 - (t - tm).abs() / dt;
                let eh = on(lo, tm + dt, &|t| hat(t) * h(t));
                let eg = on(lo, tm + dt, &|t| hat(t) * hp(t));
                let eq = on(0.0f64.max(tm - 2.0 * dt), tm + dt, &|t| {
                    dt * b2(t / dt - m as f64 + 0.5) * h(t)
                });
                let tol = 1e-12 * (1.0 + sigma * tm + w * tm).min(1e3);
                for (name, got, want, top) in [
                    ("H", k.h[0][m], eh, sh),
                    ("G", k.g[0][m], eg, sg),
                    ("Q", k.q[0][m], eq, sq),
                ] {
                    assert!(
                        (got - want).abs() < tol * top,
                        "w {w} zeta {zeta} dt {dt}: {name}_{m} {got} vs {want}"
                    );
                }
            }
        }
    }

    /// Two chains on a 40 x 30 membrane (24 x 20 modes), every step
    /// recorded: the scene the modal kernels are checked on against runs;
    /// `extra` goes into the boundary table.
    fn two_chain_membrane(extra: &str) -> String {
        r#"
units = "scaled"
t_end = 20.0
[boundary]
kind = "membrane"
size = [40.0, 30.0]
density = 0.1
tension = 0.1
foundation = 0.001
modes = [24, 20]
load = "disk"
patch_radius = 2.0
[[chains]]
kind = "dimer"
granules = 6
mass_ratio = 0.5
at = [13.0, 14.0]
velocity = 1.0
[[chains]]
kind = "homogeneous"
granules = 4
at = [25.0, 17.0]
velocity = 0.7
[solver]
method = "iterative"
dt = 0.02
iteration_tolerance = 1e-14
[output]
every = 1
energy = true
interface = true
granules = false
"#
        .replace(
            "patch_radius = 2.0\n",
            &format!("patch_radius = 2.0\n{extra}"),
        )
    }

    /// Run a two-chain membrane scene with the iterative scheme and convolve
    /// its recorded forces with the modal kernel of its own modes: the
    /// contact displacement and velocity must repeat the run's to rounding
    /// (1e-13 of their peaks). Returns the model, the run, and the exact
    /// work of the forces at every step.
    fn kernel_repeats_run(toml: &str) -> (crate::Model, crate::Output, Vec<f64>) {
        let scene = crate::Scene::from_toml_str(toml).unwrap();
        let (model, solver) = crate::compile(&scene).unwrap();
        let crate::model::BoundaryModel::Modal(set) = &model.boundary else {
            panic!("modal boundary expected")
        };
        let out = crate::run(&model, &solver, &mut crate::Silent).unwrap();
        let iface = out.table("interface").unwrap();
        let (force, wc, wv) = (
            iface.f64("force").unwrap(),
            iface.f64("w_contact").unwrap(),
            iface.f64("w_velocity").unwrap(),
        );
        let nc = 2;
        let steps = solver.steps as usize;
        let pick =
            |col: &[f64], c: usize| -> Vec<f64> { (0..=steps).map(|n| col[n * nc + c]).collect() };
        let f: Vec<Vec<f64>> = (0..nc).map(|c| pick(force, c)).collect();
        assert!(
            f.iter().all(|fc| fc[0] == 0.0)
                && f[0].iter().any(|&x| x > 0.0)
                && f[1].iter().any(|&x| x > 0.0)
        );
        let k = modal_kernel(set, solver.dt, steps);
        let (w, wd, work) = convolve(&k, &f);
        let rel = |a: &[f64], b: &[f64]| {
            let top = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max)
                / top
        };
        for c in 0..nc {
            let (dw, dv) = (rel(&w[c], &pick(wc, c)), rel(&wd[c], &pick(wv, c)));
            println!("chain {c}: max |w - w_run| / max|w| = {dw:.1e}, velocity {dv:.1e}");
            assert!(dw < 1e-13 && dv < 1e-13, "chain {c}: {dw:e} {dv:e}");
        }
        (model, out, work)
    }

    #[test]
    fn damped_modal_kernel_repeats_the_damped_iterative_run() {
        // The iterative scheme steps every damped mode exactly under the
        // piecewise-linear force (`scheme::damped`); the damped kernel holds
        // the same integrals, so the contact displacement and velocity of
        // that run follow from its forces by convolution, to rounding. The
        // exact work of the force is the boundary's stored energy plus what
        // it dissipated: the run's trapezoid sum of the dissipated power
        // matches it to that sum's own O(dt^2) error. Rayleigh damping
        // makes the low modes light (zeta ~ 0.1) and the highest
        // overdamped (zeta up to ~1.5).
        let (model, out, work) =
            kernel_repeats_run(&two_chain_membrane("rayleigh = [0.02, 1.0]\n"));
        let crate::model::BoundaryModel::Modal(set) = &model.boundary else {
            unreachable!()
        };
        let zeta_max = (0..set.len())
            .map(|k| set.gamma[k] / (2.0 * set.omega[k]))
            .fold(0.0, f64::max);
        assert!(zeta_max > 1.0, "{zeta_max}");
        let energy = out.table("energy").unwrap();
        let (eb, diss) = (
            energy.f64("boundary").unwrap(),
            energy.f64("dissipated").unwrap(),
        );
        let se = work.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let de = (0..work.len())
            .map(|n| (work[n] - eb[n] - diss[n]).abs())
            .fold(0.0, f64::max)
            / se;
        println!("exact work vs stored + dissipated (trapezoid): {de:.1e}, zeta_max {zeta_max:.2}");
        assert!(de < 1e-3 && diss[work.len() - 1] > 0.05 * se, "{de:e}");
    }

    /// w_i(t_n), w'_i(t_n), the exact work, from the kernel and a force history
    /// F[j][n] (F[j][0] = 0), by direct sums.
    fn convolve(k: &FohKernel, f: &[Vec<f64>]) -> (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<f64>) {
        let nc = k.contacts;
        let n_steps = f[0].len() - 1;
        let mut w = vec![vec![0.0; n_steps + 1]; nc];
        let mut wd = vec![vec![0.0; n_steps + 1]; nc];
        let mut work = vec![0.0; n_steps + 1];
        let mut wbar = vec![0.0; nc];
        for n in 1..=n_steps {
            for i in 0..nc {
                let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
                for (j, fj) in f.iter().enumerate() {
                    let p = i * nc + j;
                    for m in 0..n {
                        a += k.h[p][m] * fj[n - m];
                        b += k.g[p][m] * fj[n - m];
                        c += k.q[p][m] * fj[n - m];
                    }
                }
                w[i][n] = a;
                wd[i][n] = b;
                wbar[i] = c;
            }
            let mut e = work[n - 1];
            for i in 0..nc {
                let (f1, f0) = (f[i][n], f[i][n - 1]);
                e += f1 * w[i][n] - f0 * w[i][n - 1] - (f1 - f0) / k.dt * wbar[i];
            }
            work[n] = e;
        }
        (w, wd, work)
    }

    #[test]
    fn modal_kernel_repeats_the_iterative_run() {
        // The iterative scheme advances every mode exactly under the
        // piecewise-linear contact force (docs/numerics.md); the kernel
        // holds the same Duhamel integrals, so the contact displacement and
        // velocity of that run, and its boundary energy (= the work of the
        // force), follow from its recorded forces by convolution, to rounding.
        // Two chains, so that the cross terms h_01 count too.
        let (_, out, work) = kernel_repeats_run(&two_chain_membrane(""));
        let eb = out.table("energy").unwrap().f64("boundary").unwrap();
        let se = eb.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let de = (0..work.len())
            .map(|n| (work[n] - eb[n]).abs())
            .fold(0.0, f64::max)
            / se;
        println!("exact work vs modal energy: {de:.1e}");
        assert!(de < 1e-13, "{de:e}");
    }

    #[test]
    fn image_kernel_of_a_finite_membrane_matches_its_modes() {
        // Fixed edges by odd images against the sine modes of the same
        // rectangle with the disk-averaged participations (docs/model.md section
        // 1): the modal sums converge to the image kernel as the counts grow
        // (their truncation error falls off like the tail of
        // sum D(kappa a)^2/omega^2). Two contacts: the driving points and the
        // transfer, after several reflections off all four edges.
        let (rho, tens, kf, a) = (0.1, 0.1, 0.001, 1.0);
        let (lx, ly) = (10.0, 8.0);
        let contacts = vec![vec![3.0, 4.0], vec![7.5, 2.5]];
        let dt = 0.05;
        let steps = 400;
        let med = Medium::Membrane {
            tension: tens,
            density: rho,
            foundation: kf,
        };
        let geo = Geometry {
            size: Some(vec![lx, ly]),
            contacts: contacts.clone(),
            patch_radius: a,
        };
        let exact = exact_kernel(&med, &geo, dt, steps).unwrap();
        println!(
            "images {} error estimate {:.1e}",
            exact.images, exact.error_estimate
        );
        assert!(exact.error_estimate < 1e-12);
        let membrane = Membrane::new([lx, ly], rho, tens, kf);
        let mut last = f64::INFINITY;
        // compare from t = 2 on: the first steps need the modes the
        // truncation leaves out most
        let from = 40;
        for counts in [40usize, 80, 160, 320] {
            let set = build_modal_set(
                &membrane,
                &ModeSelection::Counts(vec![counts, counts]),
                &contacts,
                Load::Disk,
                a,
                true,
            );
            let modal = modal_kernel(&set, dt, steps);
            let mut dev = 0.0f64;
            for p in 0..4 {
                let top = exact.h[p].iter().fold(0.0f64, |s, x| s.max(x.abs()));
                let d = (from..=steps)
                    .map(|m| (modal.h[p][m] - exact.h[p][m]).abs())
                    .fold(0.0, f64::max)
                    / top;
                dev = dev.max(d);
            }
            println!("{counts} x {counts}: max relative deviation {dev:.2e}");
            assert!(dev < 0.3 * last, "{counts}: {dev:e} after {last:e}");
            last = dev;
        }
        assert!(last < 1e-6, "{last:e}");
    }

    #[test]
    fn damped_image_kernel_of_a_finite_membrane_matches_its_damped_modes() {
        // A uniform damping rate beta (viscous foundation c_f = 2 beta rho)
        // turns the exact response into e^(-beta t) times the undamped one
        // at w0^2 - beta^2; the damped sine modes (each 2 zeta w = 2 beta)
        // converge to it as the counts grow, as in the undamped test above.
        // Below and above the foundation's w0 = 0.1: at beta = 0.25 the
        // factor is cosh (w0^2 - beta^2 < 0) and the series and quadrature
        // take their hyperbolic forms.
        let (rho, tens, kf, a) = (0.1, 0.1, 0.001, 1.0);
        let (lx, ly) = (10.0, 8.0);
        let contacts = vec![vec![3.0, 4.0], vec![7.5, 2.5]];
        let (dt, steps, from) = (0.05, 400, 40);
        let med = Medium::Membrane {
            tension: tens,
            density: rho,
            foundation: kf,
        };
        let geo = Geometry {
            size: Some(vec![lx, ly]),
            contacts: contacts.clone(),
            patch_radius: a,
        };
        let membrane = Membrane::new([lx, ly], rho, tens, kf);
        for beta in [0.03, 0.25] {
            let options = ExactOptions {
                damping: beta,
                ..ExactOptions::default()
            };
            let exact = exact_kernel_with(&med, &geo, dt, steps, &options).unwrap();
            assert!(exact.error_estimate < 1e-12, "{}", exact.error_estimate);
            let undamped = exact_kernel(&med, &geo, dt, steps).unwrap();
            let mut last = f64::INFINITY;
            for counts in [40usize, 80, 160, 320] {
                let mut set = build_modal_set(
                    &membrane,
                    &ModeSelection::Counts(vec![counts, counts]),
                    &contacts,
                    Load::Disk,
                    a,
                    true,
                );
                set.gamma = vec![2.0 * beta; set.len()];
                let modal = modal_kernel(&set, dt, steps);
                let mut dev = 0.0f64;
                for p in 0..4 {
                    let top = exact.h[p].iter().fold(0.0f64, |s, x| s.max(x.abs()));
                    let d = (from..=steps)
                        .map(|m| (modal.h[p][m] - exact.h[p][m]).abs())
                        .fold(0.0, f64::max)
                        / top;
                    dev = dev.max(d);
                }
                println!(
                    "beta {beta}, {counts} x {counts}: max relative deviation {dev:.2e} (error estimate {:.1e})",
                    exact.error_estimate
                );
                assert!(dev < 0.5 * last, "{counts}: {dev:e} after {last:e}");
                last = dev;
            }
            assert!(last < 1e-5, "{last:e}");
            // and the damping is there: the kernel moved from the undamped
            // one by far more than the modal agreement above
            let top = undamped.h[1].iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let moved = (from..=steps)
                .map(|m| (exact.h[1][m] - undamped.h[1][m]).abs())
                .fold(0.0, f64::max)
                / top;
            println!("beta {beta}: the transfer moved by {moved:.2e} of its peak");
            assert!(moved > 1e3 * last, "{moved:e}");
        }
    }

    #[test]
    fn damped_string_is_the_telegraph_equation() {
        // The unbounded string without a foundation, damped at rate beta:
        // rho w'' + 2 beta rho w' = T w'' + f is the telegraph equation,
        // whose Green's function is e^(-beta t) I0(beta sqrt(t^2 - x^2/c^2))
        // / (2 sqrt(T rho)) inside the front (Morse & Feshbach, Methods of
        // Theoretical Physics, 1953, sec. 7.4). H_m of a point load against
        // Gauss integration of the hat times that form, I0 from its
        // integral representation.
        let (tens, rho, beta): (f64, f64, f64) = (2.0, 0.5, 0.7);
        let imp = (tens * rho).sqrt();
        let g = |t: f64| -> f64 {
            if t <= 0.0 {
                return 0.0;
            }
            let x = beta * t;
            let n = 2000;
            let i0: f64 = (0..n)
                .map(|k| {
                    let th = PI * (k as f64 + 0.5) / n as f64;
                    (x * th.cos() - beta * t).exp()
                })
                .sum::<f64>()
                / n as f64;
            i0 / (2.0 * imp)
        };
        let med = Medium::String {
            tension: tens,
            density: rho,
            foundation: 0.0,
        };
        let (dt, steps) = (0.1, 300);
        let options = ExactOptions {
            damping: beta,
            ..ExactOptions::default()
        };
        let k =
            exact_kernel_with(&med, &unbounded(vec![vec![0.0]], 0.0), dt, steps, &options).unwrap();
        let rule = Gauss::new(20);
        for m in [1usize, 2, 10, 100, 299] {
            let tm = m as f64 * dt;
            let hat = |t: f64| 1.0 - (t - tm).abs() / dt;
            let want = rule.integrate(tm - dt, tm, |t| hat(t) * g(t))
                + rule.integrate(tm, tm + dt, |t| hat(t) * g(t));
            let got = k.h[0][m];
            assert!(
                (got - want).abs() < 1e-13 * want.abs().max(1e-3 * dt / imp),
                "H_{m}: {got} vs {want}"
            );
        }
    }

    struct OneMode {
        w: f64,
        mass: f64,
    }
    impl Response for OneMode {
        fn value(&self, t: f64) -> f64 {
            (self.w * t).sin() / (self.mass * self.w)
        }
        fn singular_times(&self) -> Vec<f64> {
            Vec::new()
        }
    }

    #[test]
    fn moment_route_matches_the_closed_forms() {
        // The exact kernels' path (moments by quadrature, then `assemble`)
        // against the modal closed forms on h = sin(w t)/(M w): checks the
        // assembly of H, G (first differences) and Q (spline pieces).
        let (w, mass, dt, steps) = (2.3, 0.7, 0.05, 400);
        let mom = crate::response::quadrature::all_moments(
            &OneMode { w, mass },
            dt,
            steps + 1,
            &TimeRule::new(8),
        );
        let (h, g, q) = assemble(&mom, dt, steps);
        let set = ModalSet {
            omega: vec![w],
            mass: vec![mass],
            phi: vec![vec![1.0]],
            index: vec![[1, 0]],
            considered: 1,
            lengths: vec![1.0],
            max_index: [1, 0],
            wave_speed: None,
            foundation_frequency: 0.0,
            merged: 0,
            gamma: Vec::new(),
        };
        let k = modal_kernel(&set, dt, steps);
        let top = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        for (name, a, b) in [("H", &h, &k.h[0]), ("G", &g, &k.g[0]), ("Q", &q, &k.q[0])] {
            let d = a
                .iter()
                .zip(b.iter())
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max)
                / top(b);
            assert!(d < 1e-13, "{name}: {d:e}");
        }
    }

    #[test]
    fn refusals_and_memory() {
        // kernel_bytes: three f64 sequences of steps + 1 per ordered pair
        assert_eq!(kernel_bytes(2, 99), 3 * 4 * 100 * 8);
        let med = reference_membrane();
        let point = exact_kernel(&med, &unbounded(vec![vec![0.0, 0.0]], 0.0), 0.01, 10);
        assert!(point.unwrap_err().message.contains("point load"));
        let overlap = exact_kernel(
            &med,
            &unbounded(vec![vec![0.0, 0.0], vec![3.0, 0.0]], 2.0),
            0.01,
            10,
        );
        assert!(overlap.unwrap_err().message.contains("overlap"));
        let outside = Geometry {
            size: Some(vec![10.0, 10.0]),
            contacts: vec![vec![1.0, 5.0]],
            patch_radius: 2.0,
        };
        assert!(exact_kernel(&med, &outside, 0.01, 10)
            .unwrap_err()
            .message
            .contains("inside"));
        // a pair's kernel is symmetric, stored in both orders
        let two = exact_kernel(
            &med,
            &unbounded(vec![vec![0.0, 0.0], vec![9.0, 1.0]], 2.0),
            0.05,
            300,
        )
        .unwrap();
        assert_eq!(two.h[1], two.h[2]);
        assert!(two.h[1].iter().any(|&x| x != 0.0));
        // causal: nothing before the front (d - 2a)/c = (sqrt(82) - 4)/1 ~ 5.06
        assert!(two.h[1][..100].iter().all(|&x| x == 0.0));
        assert!(two.h[1][102..].iter().any(|&x| x != 0.0));
    }
}
