//! The hold vocabulary every contact-response kernel shares
//! (docs/numerics.md): the first-order-hold (FOH) coefficients, their
//! refusals, the checks of their inputs and the images of a bounded medium.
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

use std::fmt;

use crate::medium::{self, Geometry, Medium, MediumError};
use crate::units::UnitScale;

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
    pub(crate) fn empty(contacts: usize, steps: usize, dt: f64) -> FohKernel {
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

    pub(crate) fn set_pair(&mut self, i: usize, j: usize, h: Vec<f64>, g: Vec<f64>, q: Vec<f64>) {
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

impl FohKernel {
    /// The same kernel at twice the step, `steps` coefficients long (this
    /// kernel must hold at least 2 steps + 3 coefficients): a hat of width
    /// 2 dt is the fine hats at -dt, 0 and dt weighted 1/2, 1, 1/2 (both
    /// sides are piecewise linear on the fine grid), so H and G coarsen by
    /// those weights, and Q, an integral over a coarse step of the hat's
    /// response, by the same weights over the step's two fine halves. Exact
    /// to rounding; the extrapolated runs (`scheme::extrapolated`) build
    /// their coarser kernels this way from the finest.
    pub fn coarsened(&self, steps: usize) -> FohKernel {
        assert!(self.steps >= 2 * steps + 3, "a kernel too short to coarsen");
        let hat = |x: &[f64]| -> Vec<f64> {
            let mut c = vec![0.0; steps + 1];
            // the half hat at 0: the fine half hat and half the next hat
            c[0] = x[0] + 0.5 * x[1];
            for m in 1..=steps {
                c[m] = 0.5 * x[2 * m - 1] + x[2 * m] + 0.5 * x[2 * m + 1];
            }
            c
        };
        let interval = |x: &[f64]| -> Vec<f64> {
            let at = |i: isize| if i < 0 { 0.0 } else { x[i as usize] };
            (0..=steps as isize)
                .map(|m| {
                    0.5 * at(2 * m - 2)
                        + 1.5 * at(2 * m - 1)
                        + 1.5 * at(2 * m)
                        + 0.5 * at(2 * m + 1)
                })
                .collect()
        };
        FohKernel {
            contacts: self.contacts,
            steps,
            dt: 2.0 * self.dt,
            h: self.h.iter().map(|x| hat(x)).collect(),
            g: self.g.iter().map(|x| hat(x)).collect(),
            q: self.q.iter().map(|x| interval(x)).collect(),
            images: self.images,
            error_estimate: self.error_estimate,
        }
    }

    /// The first `steps` coefficients of a longer kernel.
    pub fn truncated(&self, steps: usize) -> FohKernel {
        let cut = |all: &[Vec<f64>]| all.iter().map(|x| x[..=steps].to_vec()).collect();
        FohKernel {
            contacts: self.contacts,
            steps,
            dt: self.dt,
            h: cut(&self.h),
            g: cut(&self.g),
            q: cut(&self.q),
            images: self.images,
            error_estimate: self.error_estimate,
        }
    }
}

/// The dimension of a number quoted in a kernel's message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dim {
    Length,
    Time,
    Mass,
}

/// Why a kernel cannot be built; the engine turns it into a scene refusal.
///
/// The kernels work in scaled units, but a refusal must speak the scene's
/// own: a number with a dimension stands in `message` as `$0`, `$1`, ...
/// (its scaled value in `quantities`), and `render` writes it in SI for an
/// SI scene.
#[derive(Debug, Clone, PartialEq)]
pub struct KernelError {
    pub message: String,
    pub quantities: Vec<(Dim, f64)>,
}

impl KernelError {
    pub(crate) fn new(message: impl Into<String>) -> Self {
        KernelError {
            message: message.into(),
            quantities: Vec::new(),
        }
    }

    /// A message quoting `quantities` (scaled) at `$0`, `$1`, ...
    pub(crate) fn quoting(message: impl Into<String>, quantities: Vec<(Dim, f64)>) -> Self {
        KernelError {
            message: message.into(),
            quantities,
        }
    }

    /// The message with its quantities in SI (`si`, by `scale`) or scaled.
    pub fn render(&self, scale: &UnitScale, si: bool) -> String {
        let mut text = self.message.clone();
        // the highest index first, so that "$1" does not eat "$10"
        for (i, &(dim, x)) in self.quantities.iter().enumerate().rev() {
            let shown = if si {
                let (factor, unit) = match dim {
                    Dim::Length => (scale.length, " m"),
                    Dim::Time => (scale.time, " s"),
                    Dim::Mass => (scale.mass, " kg"),
                };
                format!("{}{unit}", six_digits(x * factor))
            } else {
                format!("{}", six_digits(x))
            };
            text = text.replace(&format!("${i}"), &shown);
        }
        text
    }
}

/// `x` to six significant digits, printed shortest (0.3, not
/// 0.30000000000000004 after a round trip through the scales).
fn six_digits(x: f64) -> f64 {
    format!("{x:.5e}").parse().unwrap_or(x)
}

impl fmt::Display for KernelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.render(&UnitScale::IDENTITY, false))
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

pub(crate) fn positive(x: f64, what: &str) -> Result<f64, KernelError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(KernelError::new(format!(
            "{what} must be finite and > 0 (got {x})"
        )))
    }
}

pub(crate) fn non_negative(x: f64, what: &str) -> Result<f64, KernelError> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(KernelError::new(format!(
            "{what} must be finite and >= 0 (got {x})"
        )))
    }
}

impl From<MediumError> for KernelError {
    fn from(e: MediumError) -> Self {
        KernelError::new(e.message)
    }
}

/// The inputs every exact kernel needs, checked before any work: the step,
/// the medium (`Medium::check`), and where the contacts are - inside the
/// boundary (`medium::inside`, the rule the scene takes) and, in 2-D, with
/// patches that do not overlap.
pub(crate) fn check_inputs(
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
    medium.check()?;
    if a == 0.0 && dims == 2 {
        return Err(KernelError::new(format!(
            "a point load on a {} has no driving-point response in closed form here: give patch_radius > 0 (a disk load)",
            medium.name()
        )));
    }
    if a > 0.0 && dims == 2 {
        // an impulse over the disk moves it at once by 1/(mass over the
        // disk): a disk so small that this is not finite has no kernel in
        // floating point (its response would be infinite from t = 0)
        let mass = medium.density() * std::f64::consts::PI * a * a;
        if !(mass > 0.0 && (1.0 / mass).is_finite()) {
            return Err(KernelError::quoting(
                "patch_radius = $0 is too small: the disk's mass $1 has no finite inverse",
                vec![(Dim::Length, a), (Dim::Mass, mass)],
            ));
        }
    }
    if let Some(l) = &geometry.size {
        if l.len() != dims || l.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
            return Err(KernelError::new(format!(
                "size needs {dims} finite lengths > 0"
            )));
        }
        if let Some((k, d)) = medium::first_outside(&geometry.contacts, l, a) {
            return Err(KernelError::new(format!(
                "the patch of contact {k} must lie inside the boundary (coordinate {d})"
            )));
        }
    }
    if dims == 2 {
        if let Some((j, i, d)) = medium::first_overlap(&geometry.contacts, a) {
            return Err(KernelError::quoting(
                format!(
                    "the patches of contacts {j} and {i} overlap (centres $0 apart, radius $1)"
                ),
                vec![(Dim::Length, d), (Dim::Length, a)],
            ));
        }
    }
    Ok(())
}
