//! Static precompression (docs/model.md, Precompression): a static force F0
//! pushes granule 0 towards the boundary for all t, and the run starts from
//! the equilibrium under it. Every contact of the chain then carries F0, so
//! its static overlap is d0 = (F0/k)^(2/3); granule displacements are
//! measured from that configuration (the model's gaps are shifted by -d0).
//!
//! On a modal boundary the forces F0_c at the contact points also deflect
//! the boundary: each mode stands at q_n = sum_c phi_nc F0_c / (m_n w_n^2)
//! (the static limit of its equation), and every chain starts translated
//! by the static deflection under it, so that its contacts carry F0 and
//! nothing moves until the impulse.

use crate::boundary::{ModalSet, ModalState};

/// d0 = (F0/k)^(2/3), the overlap at which a Hertz contact carries F0.
pub fn static_overlap(f0: f64, k: f64) -> f64 {
    if f0 > 0.0 && k > 0.0 {
        (f0 / k).powf(2.0 / 3.0)
    } else {
        0.0
    }
}

/// The Hertz energy (2/5) F0 d0 a contact of constant `k` holds at its
/// static overlap under F0.
pub fn static_energy(f0: f64, k: f64) -> f64 {
    0.4 * f0 * static_overlap(f0, k)
}

/// The boundary's static deflection under the chains' precompressions.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticDeflection {
    /// Modal displacements (velocities zero).
    pub modes: ModalState,
    /// Displacement under each chain's contact.
    pub w: Vec<f64>,
    /// Strain energy stored in the boundary, (1/2) sum_c F0_c w_c.
    pub energy: f64,
}

/// The static solution of a modal set under forces `f0` (one per chain,
/// scaled units); None when no chain is precompressed.
pub fn modal_static(set: &ModalSet, f0: &[f64]) -> Option<StaticDeflection> {
    if !f0.iter().any(|&f| f > 0.0) {
        return None;
    }
    let n = set.len();
    let mut modes = ModalState::zeros(n);
    for (k, q) in modes.q.iter_mut().enumerate() {
        let f: f64 = f0.iter().zip(&set.phi).map(|(f, p)| f * p[k]).sum();
        *q = f / (set.mass[k] * set.omega[k] * set.omega[k]);
    }
    let w: Vec<f64> = set
        .phi
        .iter()
        .map(|p| p.iter().zip(&modes.q).map(|(p, q)| p * q).sum())
        .collect();
    // the work of the static forces equals the modes' strain energy
    let energy = 0.5 * f0.iter().zip(&w).map(|(f, w)| f * w).sum::<f64>();
    Some(StaticDeflection { modes, w, energy })
}
