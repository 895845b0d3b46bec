//! Flexible boundaries as sets of linear modes (docs/model.md).
//!
//! Each boundary is one file with its frequencies and modal mass; this module
//! turns one into the kept mode set of a scene: the modes the contacts can
//! excite, their participation at each contact (load-averaged), and what is
//! needed to evaluate the field.

pub mod field;
pub mod membrane;
pub mod mollifier;
pub mod plate;
pub mod string;

use crate::medium::Medium;
use crate::scene::Load;

/// The modal description of a boundary with sine modes on a line or a
/// rectangle with fixed (or simply supported) edges, in scaled units.
pub trait Modal {
    /// [L] or [Lx, Ly].
    fn lengths(&self) -> &[f64];
    /// Areal (or line) density: rho, or rho*h for a plate.
    fn density(&self) -> f64;
    /// omega^2 of the mode with squared wavenumber kappa^2.
    fn omega2(&self, kappa2: f64) -> f64;
    /// Transverse wave speed where one exists (membrane, string).
    fn wave_speed(&self) -> Option<f64>;

    /// M_k = rho * prod(L) / 2^d for every sine mode.
    fn modal_mass(&self) -> f64 {
        let l = self.lengths();
        self.density() * l.iter().product::<f64>() / f64::from(1u32 << l.len())
    }
}

/// How the modes are chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum ModeSelection {
    Counts(Vec<usize>),
    OmegaMax(f64),
}

/// The modes a scene keeps, structure-of-arrays.
#[derive(Debug, Clone)]
pub struct ModalSet {
    pub omega: Vec<f64>,
    pub mass: Vec<f64>,
    /// phi[chain][mode]: shape at the contact point, times the load-averaging
    /// factor - the force weight and the displacement the granule feels.
    pub phi: Vec<Vec<f64>>,
    /// Mode numbers (m, n); n = 0 on a string.
    pub index: Vec<[u32; 2]>,
    /// Modes enumerated before dropping those no contact excites.
    pub considered: usize,
    pub lengths: Vec<f64>,
    /// Largest mode number kept in each direction.
    pub max_index: [u32; 2],
    pub wave_speed: Option<f64>,
    pub foundation_frequency: f64,
    /// Modes folded into others by `merge_degenerate` (0 when not merged).
    pub merged: usize,
    /// 2 zeta_n w_n of each mode when the boundary dissipates (empty: an
    /// undamped set, whose schemes stay exactly those without damping).
    pub gamma: Vec<f64>,
}

impl ModalSet {
    pub fn len(&self) -> usize {
        self.omega.len()
    }
    pub fn is_empty(&self) -> bool {
        self.omega.is_empty()
    }
}

/// The physical modal state of a boundary: displacement and velocity of
/// every kept mode (the order of `ModalSet`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModalState {
    pub q: Vec<f64>,
    pub v: Vec<f64>,
}

impl ModalState {
    pub fn zeros(n: usize) -> ModalState {
        ModalState {
            q: vec![0.0; n],
            v: vec![0.0; n],
        }
    }
}

/// The modal boundary of a medium over `size` ([L] or [Lx, Ly], scaled).
pub fn of_medium(medium: &Medium, size: &[f64]) -> Box<dyn Modal> {
    match *medium {
        Medium::Membrane {
            tension,
            density,
            foundation,
        } => Box::new(membrane::Membrane::new(
            [size[0], size[1]],
            density,
            tension,
            foundation,
        )),
        Medium::Plate {
            bending,
            density,
            foundation,
        } => Box::new(plate::Plate::new(
            [size[0], size[1]],
            density,
            bending,
            foundation,
        )),
        Medium::String {
            tension,
            density,
            foundation,
        } => Box::new(string::StringBoundary::new(
            size[0], density, tension, foundation,
        )),
    }
}

/// Below this |phi| at every contact a mode is never excited and is dropped.
pub const PHI_DROP: f64 = 1e-12;

/// sin(pi t), exactly 0 at integer t: the argument is reduced by the
/// nearest integer before it is multiplied by pi (whose rounding would
/// otherwise leave ~t eps).
pub(crate) fn sin_pi(t: f64) -> f64 {
    let k = t.round();
    let s = (std::f64::consts::PI * (t - k)).sin();
    if k.rem_euclid(2.0) == 1.0 {
        -s
    } else {
        s
    }
}

/// 2 J1(z)/z, the average of a plane sine wave's amplitude over a disk.
pub(crate) fn disk_factor(z: f64) -> f64 {
    if z < 1e-4 {
        1.0 - z * z / 8.0
    } else {
        2.0 * libm::j1(z) / z
    }
}

/// sin(z)/z, the average of sin over a segment of half-width a (z = kappa a).
fn segment_factor(z: f64) -> f64 {
    if z < 1e-4 {
        1.0 - z * z / 6.0
    } else {
        z.sin() / z
    }
}

/// What the load makes of a sine mode's amplitude at z = kappa a: a point
/// takes it whole, a disk (on a line: a segment) averages it.
fn load_factor(load: Load, dims: usize, z: f64) -> f64 {
    match (load, dims) {
        (Load::Point, _) => 1.0,
        (Load::Disk, 2) => disk_factor(z),
        (Load::Disk, _) => segment_factor(z),
    }
}

/// Beyond this z = kappa a the square of a disk or segment factor is taken
/// at its mean over an oscillation, which a quadrature would otherwise have
/// to follow with points every fraction of a half-period.
const MEAN_FACTOR_FROM: f64 = 30.0;

/// The square of `load_factor`, at its mean over an oscillation beyond
/// `MEAN_FACTOR_FROM`: J1(z) ~ sqrt(2/(pi z)) cos(z - 3 pi/4) makes
/// (2 J1(z)/z)^2 ~ 4/(pi z^3), and (sin z/z)^2 ~ 1/(2 z^2).
fn load_factor2(load: Load, dims: usize, z: f64) -> f64 {
    match (load, dims) {
        (Load::Disk, 2) if z > MEAN_FACTOR_FROM => 4.0 / (std::f64::consts::PI * z.powi(3)),
        (Load::Disk, _) if z > MEAN_FACTOR_FROM => 0.5 / (z * z),
        _ => load_factor(load, dims, z).powi(2),
    }
}

/// Static compliance, at a contact, of every mode with |kappa| > `kappa`:
/// the continuum form of sum phibar^2 / (M w^2) over them. Modes fill
/// wavenumber space at prod(L)/pi^d per unit volume and sin^2 averages to
/// 1/2 in each direction, so the sum is int S_d k^(d-1) f(k a)^2 /
/// (pi^d rho w(k)^2) dk above `kappa` (S_d = 1, pi/2; f the load factor).
/// The rectangle of counts ceil(kappa L / pi) leaves out only modes above
/// `kappa`, so this bounds what it leaves out (within 2x, test
/// `disk_residual_bounds_the_left_out_modes`). Finite for a plate and a
/// string under any load; a point force on a membrane diverges like log k
/// (not asked here).
pub fn residual_compliance(b: &dyn Modal, load: Load, patch: f64, kappa: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    // 4-point Gauss-Legendre on panels in u = ln k
    let gauss = crate::response::quadrature::Gauss::new(4);
    // the slowest tail (a point force on a string, ~1/k) is 1e-7 of the
    // whole at k = e^16 kappa
    const SPAN: f64 = 16.0;
    let d = b.lengths().len();
    let shell = if d == 2 { FRAC_PI_2 } else { 1.0 };
    let norm = shell / (PI.powi(d as i32) * b.density());
    // the integrand in u: g(k) k
    let g = |u: f64| {
        let k = u.exp();
        norm * k.powi(d as i32) * load_factor2(load, d, k * patch) / b.omega2(k * k)
    };
    let (mut u, end) = (kappa.ln(), kappa.ln() + SPAN);
    let mut sum = 0.0;
    while u < end {
        // a quarter radian of z a panel while the factor oscillates
        let z = u.exp() * patch;
        let h = if z < MEAN_FACTOR_FROM {
            0.05f64.min(0.25 / z)
        } else {
            0.05
        }
        .min(end - u);
        sum += gauss.integrate(u, u + h, g);
        u += h;
    }
    sum
}

/// Largest mode number along one direction whose frequency (the other
/// directions at mode 1) stays within omega_max.
fn max_index_for(b: &dyn Modal, dim: usize, omega_max: f64) -> usize {
    let l = b.lengths();
    let base: f64 = l
        .iter()
        .enumerate()
        .filter(|&(d, _)| d != dim)
        .map(|(_, &ld)| (std::f64::consts::PI / ld).powi(2))
        .sum();
    let w2max = omega_max * omega_max;
    let mut m = 0usize;
    loop {
        let k = (m + 1) as f64 * std::f64::consts::PI / l[dim];
        if b.omega2(base + k * k) > w2max || m >= 10_000_000 {
            return m;
        }
        m += 1;
    }
}

/// Per direction, the largest mode number omega_max reaches (as a float: a
/// cutoff far above the boundary's frequencies reaches more than an index
/// can count; `compile` refuses such a plan).
pub fn omega_max_counts(b: &dyn Modal, omega_max: f64) -> Vec<f64> {
    (0..b.lengths().len())
        .map(|d| max_index_for(b, d, omega_max) as f64)
        .collect()
}

pub fn build_modal_set(
    b: &dyn Modal,
    selection: &ModeSelection,
    contacts: &[Vec<f64>],
    load: Load,
    patch_radius: f64,
    drop_unexcited: bool,
) -> ModalSet {
    use std::f64::consts::PI;
    let l = b.lengths().to_vec();
    let dims = l.len();
    let (maxes, w2max) = match selection {
        ModeSelection::Counts(c) => (c.clone(), f64::INFINITY),
        ModeSelection::OmegaMax(w) => (
            (0..dims)
                .map(|d| max_index_for(b, d, *w))
                .collect::<Vec<_>>(),
            w * w,
        ),
    };
    // sines[chain][dim][m-1] = sin(m pi p_d / L_d), by sin_pi: a contact
    // on a nodal line of mode m (p/L = 1/2 at the centre) gives exactly 0,
    // where sin(m pi p/L) rounds to ~m pi/2 eps - above PHI_DROP from
    // m ~ 6000 on, so a centred string of 2e6 modes kept its 1e6 even,
    // unexcitable ones
    let sines: Vec<Vec<Vec<f64>>> = contacts
        .iter()
        .map(|p| {
            (0..dims)
                .map(|d| {
                    let x = p[d] / l[d];
                    (1..=maxes[d]).map(|m| sin_pi(m as f64 * x)).collect()
                })
                .collect()
        })
        .collect();
    let mass = b.modal_mass();
    let n_second = if dims == 2 { maxes[1] } else { 1 };
    let mut set = ModalSet {
        omega: Vec::new(),
        mass: Vec::new(),
        phi: vec![Vec::new(); contacts.len()],
        index: Vec::new(),
        considered: 0,
        lengths: l.clone(),
        max_index: [0, 0],
        wave_speed: b.wave_speed(),
        foundation_frequency: b.omega2(0.0).sqrt(),
        merged: 0,
        gamma: Vec::new(),
    };
    let mut phis = vec![0.0; contacts.len()];
    for m in 1..=maxes[0] {
        let kx = m as f64 * PI / l[0];
        for n in 1..=n_second {
            let ky = if dims == 2 { n as f64 * PI / l[1] } else { 0.0 };
            let kappa2 = kx * kx + ky * ky;
            let w2 = b.omega2(kappa2);
            if w2 > w2max {
                continue;
            }
            set.considered += 1;
            let factor = load_factor(load, dims, kappa2.sqrt() * patch_radius);
            let mut excited = false;
            for (j, s) in sines.iter().enumerate() {
                let shape = if dims == 2 {
                    s[0][m - 1] * s[1][n - 1]
                } else {
                    s[0][m - 1]
                };
                phis[j] = shape * factor;
                excited |= phis[j].abs() >= PHI_DROP;
            }
            if drop_unexcited && !excited {
                continue;
            }
            set.omega.push(w2.sqrt());
            set.mass.push(mass);
            for (j, &p) in phis.iter().enumerate() {
                set.phi[j].push(p);
            }
            let nn = if dims == 2 { n as u32 } else { 0 };
            set.index.push([m as u32, nn]);
            set.max_index[0] = set.max_index[0].max(m as u32);
            set.max_index[1] = set.max_index[1].max(nn);
        }
    }
    set
}

/// Fold modes of equal frequency whose contact participations are parallel
/// (over the chains) into one: the boundary starts at rest and every member
/// is driven by the same force, so only the combination
/// Q = sum a_m q_m / A with A = sqrt(sum a_m^2) ever moves, and it is a mode
/// of the same frequency with participation A u. Exact for every
/// contact-point quantity and the boundary energy; not for the field (the
/// members' shapes differ), so it is only done when no field is recorded.
/// A centred contact on a square membrane has every (m, n) and (n, m) - and
/// every pair with equal m^2 + n^2 - at one frequency.
pub fn merge_degenerate(set: &mut ModalSet) {
    let n = set.len();
    let nc = set.phi.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| set.omega[a].total_cmp(&set.omega[b]));
    let mut keep: Vec<(usize, Vec<f64>)> = Vec::new();
    let mut i = 0;
    while i < n {
        let w0 = set.omega[order[i]];
        // the first member always belongs: a group never comes out empty
        let mut j = i + 1;
        while j < n
            && set.omega[order[j]] - w0 <= 1e-12 * w0
            && set.mass[order[j]] == set.mass[order[i]]
        {
            j += 1;
        }
        // within the group: sub-groups of parallel participation vectors
        let mut subs: Vec<(usize, Vec<f64>, f64)> = Vec::new(); // (first mode, unit vector, sum a^2)
        for &k in &order[i..j] {
            let p: Vec<f64> = (0..nc).map(|c| set.phi[c][k]).collect();
            let norm = p.iter().map(|x| x * x).sum::<f64>().sqrt();
            let mut placed = false;
            for (_, u, a2) in subs.iter_mut() {
                let a: f64 = p.iter().zip(u.iter()).map(|(x, y)| x * y).sum();
                let off = p
                    .iter()
                    .zip(u.iter())
                    .map(|(x, y)| (x - a * y).abs())
                    .fold(0.0, f64::max);
                if off <= 1e-12 * norm {
                    *a2 += a * a;
                    placed = true;
                    break;
                }
            }
            if !placed {
                subs.push((k, p.iter().map(|x| x / norm).collect(), norm * norm));
            }
        }
        for (k, u, a2) in subs {
            let amp = a2.sqrt();
            keep.push((k, u.iter().map(|x| x * amp).collect()));
        }
        i = j;
    }
    keep.sort_by_key(|(k, _)| *k);
    let merged = n - keep.len();
    set.omega = keep.iter().map(|(k, _)| set.omega[*k]).collect();
    set.mass = keep.iter().map(|(k, _)| set.mass[*k]).collect();
    set.index = keep.iter().map(|(k, _)| set.index[*k]).collect();
    set.phi = (0..nc)
        .map(|c| keep.iter().map(|(_, p)| p[c]).collect())
        .collect();
    set.merged += merged;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_centred_string_keeps_only_its_odd_modes() {
        // phi_m = sin(m pi / 2) at the centre: zero for every even m
        // (docs/model.md, the modes table: sin(n pi x/L)), however many
        // modes are asked
        for t in [0.25, 0.3, 1.75, 12.5, 1e6 + 0.5] {
            let direct = (std::f64::consts::PI * t).sin();
            assert!((sin_pi(t) - direct).abs() < 1e-15 * (1.0 + t), "{t}");
        }
        let b = string::StringBoundary::new(2.0, 1.0, 1.0, 0.0);
        let set = build_modal_set(
            &b,
            &ModeSelection::Counts(vec![200_000]),
            &[vec![1.0]],
            Load::Point,
            0.0,
            true,
        );
        assert_eq!(set.omega.len(), 100_000);
        assert!(set.index.iter().all(|i| i[0] % 2 == 1));
    }

    #[test]
    fn disk_factor_matches_series() {
        // 2 J1(z)/z = 1 - z^2/8 + z^4/192 - ...
        for &z in &[1e-3f64, 1e-2, 0.1] {
            let series = 1.0 - z * z / 8.0 + z.powi(4) / 192.0;
            assert!((disk_factor(z) - series).abs() < 1e-9);
        }
        // first zero of J1 at 3.8317
        assert!(disk_factor(3.831_705_970_207_512).abs() < 1e-12);
    }

    /// Under a point force the residual has closed forms with a foundation:
    /// a plate's int k dk / (2 pi (D k^4 + k_f)) = (pi/2 - atan(K^2
    /// sqrt(D/k_f))) / (4 pi sqrt(D k_f)), a string's int dk / (pi (T k^2
    /// + k_f)) = (pi/2 - atan(K sqrt(T/k_f))) / (pi sqrt(T k_f)).
    #[test]
    fn point_residual_matches_closed_forms() {
        use std::f64::consts::{FRAC_PI_2, PI};
        let (d, kf) = (52.4, 1e6);
        let p = plate::Plate::new([0.3, 0.3], 5.4, d, kf);
        for k in [100.0, 1e3, 1e4] {
            let exact =
                (FRAC_PI_2 - (k * k * (d / kf).sqrt()).atan()) / (4.0 * PI * (d * kf).sqrt());
            let r = residual_compliance(&p, Load::Point, 0.0, k);
            assert!(
                (r / exact - 1.0).abs() < 1e-6,
                "plate k {k}: {r:e} vs {exact:e}"
            );
        }
        let (t, kf) = (0.1, 0.001);
        let s = string::StringBoundary::new(400.0, 0.1, t, kf);
        for k in [1.0, 10.0, 1e3] {
            let exact = (FRAC_PI_2 - (k * (t / kf).sqrt()).atan()) / (PI * (t * kf).sqrt());
            let r = residual_compliance(&s, Load::Point, 0.0, k);
            // the 1/k tail beyond e^16 K is 1e-7 of the whole
            assert!(
                (r / exact - 1.0).abs() < 1e-6,
                "string k {k}: {r:e} vs {exact:e}"
            );
        }
    }

    /// What the counts ceil(K L / pi) leave out of a centred disk's
    /// compliance on a plate, summed mode by mode (odd-odd modes to 4096,
    /// where z = 64), lies under the continuum residual, and within 2x of
    /// it: the rule's bound is neither broken nor loose. Measured on both
    /// sides of z = K a = 1, where the disk factor takes over.
    #[test]
    fn disk_residual_bounds_the_left_out_modes() {
        use std::f64::consts::PI;
        let (l, d, a) = (1.0, 1.0, 0.005);
        let p = plate::Plate::new([l, l], 1.0, d, 0.0);
        let m_max = 4096;
        for m in [32usize, 128, 512] {
            let kc = m as f64 * PI / l;
            let mut left = 0.0;
            for i in (1..=m_max).step_by(2) {
                for j in (1..=m_max).step_by(2) {
                    if i <= m && j <= m {
                        continue;
                    }
                    let (kx, ky) = (i as f64 * PI / l, j as f64 * PI / l);
                    let k2 = kx * kx + ky * ky;
                    left += 4.0 * disk_factor(k2.sqrt() * a).powi(2) / (l * l * d * k2 * k2);
                }
            }
            let r = residual_compliance(&p, Load::Disk, a, kc);
            assert!(
                r >= left && r < 2.0 * left,
                "m {m}: residual {r:e}, left out {left:e}"
            );
        }
    }

    #[test]
    fn centred_contact_keeps_odd_odd_modes() {
        let m = membrane::Membrane::new([2.0, 2.0], 1.0, 1.0, 0.0);
        let set = build_modal_set(
            &m,
            &ModeSelection::Counts(vec![8, 8]),
            &[vec![1.0, 1.0]],
            Load::Point,
            0.0,
            true,
        );
        assert_eq!(set.considered, 64);
        assert_eq!(set.len(), 16);
        assert!(set.index.iter().all(|&[a, b]| a % 2 == 1 && b % 2 == 1));
    }
}
