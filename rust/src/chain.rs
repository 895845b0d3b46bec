//! Granular chains: masses, Hertz constants and gaps from a chain's scene
//! entry, in the scene's own units (SI or scaled).

use std::f64::consts::PI;

use crate::contact::{alpha_for_restitution, hertz_constant};
use crate::error::SceneError;
use crate::scene::{BoundaryKind, ChainSpec, First, Scene};

/// One chain as physics sees it, before scaling.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainParams {
    pub masses: Vec<f64>,
    /// Hertz constants of the N-1 inter-granule contacts.
    pub k: Vec<f64>,
    pub gaps: Vec<f64>,
    /// Hertz constant of the boundary contact (0 for a free end).
    pub k_b: f64,
    pub g_b: f64,
    pub velocity: f64,
    /// Contact point on the boundary (empty for wall/free).
    pub at: Vec<f64>,
    /// Radius of the last granule, when the chain is given by its material.
    pub radius_last: Option<f64>,
    /// Initial velocity of every granule (striker first, if any), when the
    /// scene gives more than an impact velocity of granule 0.
    pub velocities: Option<Vec<f64>>,
    /// Prescribed force on granule 0: half-sine (amplitude, duration) and
    /// (t, F) table.
    pub pulse: Option<(f64, f64)>,
    pub force_table: Vec<(f64, f64)>,
    /// Hunt-Crossley alpha of the chain's contacts (0: elastic).
    pub alpha: f64,
    /// The same of its boundary contact.
    pub alpha_b: f64,
    /// Static force through the chain (0: none).
    pub precompression: f64,
}

/// Granule i of a dimer is heavy when it sits at an even place counted from
/// the first granule of the chosen kind.
fn is_heavy(i: usize, first: First) -> bool {
    i.is_multiple_of(2) == (first == First::Heavy)
}

#[derive(Clone, Copy)]
struct Material {
    radius: f64,
    density: f64,
    youngs: f64,
    poisson: f64,
}

pub fn chain_params(
    spec: &ChainSpec,
    idx: usize,
    scene: &Scene,
) -> Result<ChainParams, SceneError> {
    let key = |k: &str| format!("chains.{idx}.{k}");
    let common = spec.common();
    let n = spec.granules();
    let heavy_of = |i: usize| match spec {
        ChainSpec::Dimer(d) => is_heavy(i, d.first),
        _ => true,
    };
    let (masses, k, radius_last, last_material) = if let Some(m) = spec.material() {
        // validated: every field of a given material is present
        let heavy = Material {
            radius: m.radius.unwrap(),
            density: m.density.unwrap(),
            youngs: m.youngs_modulus.unwrap(),
            poisson: m.poisson_ratio.unwrap(),
        };
        let light = match spec {
            ChainSpec::Dimer(d) => Material {
                radius: d.light_radius.unwrap_or(heavy.radius),
                density: d.light_density.unwrap_or(heavy.density),
                youngs: d.light_youngs_modulus.unwrap_or(heavy.youngs),
                poisson: d.light_poisson_ratio.unwrap_or(heavy.poisson),
            },
            _ => Material { ..heavy },
        };
        let mat = |i: usize| if heavy_of(i) { &heavy } else { &light };
        let masses: Vec<f64> = (0..n)
            .map(|i| mat(i).density * 4.0 / 3.0 * PI * mat(i).radius.powi(3))
            .collect();
        let k: Vec<f64> = (0..n.saturating_sub(1))
            .map(|i| {
                let (a, b) = (mat(i), mat(i + 1));
                hertz_constant(
                    a.radius,
                    a.youngs,
                    a.poisson,
                    Some(b.radius),
                    b.youngs,
                    b.poisson,
                )
            })
            .collect();
        let last = mat(n - 1);
        (
            masses,
            k,
            Some(last.radius),
            Some((last.radius, last.youngs, last.poisson)),
        )
    } else {
        let m_h = spec.heavy_mass().unwrap_or(1.0);
        let masses: Vec<f64> = match spec {
            ChainSpec::Custom(c) => c.masses.clone(),
            ChainSpec::Homogeneous(_) => vec![m_h; n],
            ChainSpec::Dimer(d) => {
                let eps = d.mass_ratio.unwrap_or(1.0);
                (0..n)
                    .map(|i| if heavy_of(i) { m_h } else { eps * m_h })
                    .collect()
            }
        };
        (
            masses,
            vec![common.stiffness.unwrap_or(1.0); n.saturating_sub(1)],
            None,
            None,
        )
    };
    let k_b = match scene.boundary.kind() {
        BoundaryKind::Free => 0.0,
        _ => match (
            common.boundary_stiffness,
            last_material,
            scene.boundary.material(),
        ) {
            (Some(kb), _, _) => kb,
            (None, Some((r, e, nu)), (Some(eb), Some(nub))) => {
                hertz_constant(r, e, nu, None, eb, nub)
            }
            (None, Some(_), _) => return Err(SceneError::new(
                key("boundary_stiffness"),
                "is required unless boundary.youngs_modulus and boundary.poisson_ratio are given",
            )),
            _ => common.stiffness.unwrap_or(1.0),
        },
    };
    let at = match scene.boundary.flexible() {
        Some(f) => match &common.at {
            Some(a) => a.clone(),
            None => match &f.size {
                Some(size) => size.iter().map(|l| l / 2.0).collect(),
                None => vec![0.0; scene.boundary.dims()],
            },
        },
        None => Vec::new(),
    };
    let mut gaps = common
        .gaps
        .clone()
        .unwrap_or_else(|| vec![0.0; n.saturating_sub(1)]);
    let (mut masses, mut k) = (masses, k);
    let mut velocities = common.velocities.clone();
    if let Some(st) = common.striker {
        // in contact with granule 0 at the chain's first contact constant
        // (one granule: its own stiffness, or a contact of its material)
        let k0 = match (k.first(), spec.material()) {
            (Some(&k0), _) => k0,
            (None, Some(m)) => {
                let (r, e, nu) = (
                    m.radius.unwrap(),
                    m.youngs_modulus.unwrap(),
                    m.poisson_ratio.unwrap(),
                );
                hertz_constant(r, e, nu, Some(r), e, nu)
            }
            (None, None) => common.stiffness.unwrap_or(1.0),
        };
        masses.insert(0, st.mass);
        k.insert(0, k0);
        gaps.insert(0, 0.0);
        let mut v = vec![0.0; masses.len()];
        v[0] = st.velocity;
        velocities = Some(v);
    }
    let alpha = match (common.damping, common.restitution, common.restitution_speed) {
        (Some(a), _, _) => a,
        (None, Some(e), Some(v)) => alpha_for_restitution(e, v),
        _ => 0.0,
    };
    let alpha_b = match (common.boundary_restitution, common.restitution_speed) {
        (Some(e), Some(v)) => alpha_for_restitution(e, v),
        _ => alpha,
    };
    Ok(ChainParams {
        alpha_b,
        gaps,
        velocities,
        pulse: common.pulse.map(|p| (p.amplitude, p.duration)),
        force_table: common
            .force_table
            .iter()
            .flatten()
            .map(|r| (r[0], r[1]))
            .collect(),
        alpha,
        precompression: common.precompression.unwrap_or(0.0),
        masses,
        k,
        k_b,
        g_b: common.boundary_gap.unwrap_or(0.0),
        velocity: common.velocity,
        at,
        radius_last,
    })
}
