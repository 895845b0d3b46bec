//! The mutable physical state of a scene at one time: preallocated once,
//! never resized. Only physical quantities live here - whatever a scheme
//! keeps pending between its steps (the modal pair in its own form) is the
//! scheme's, so any scheme can read, and be started from, any state.

use crate::model::Model;
use crate::simd::padded;

/// Moved beside the modal set it indexes; kept here for the old path.
pub use crate::boundary::ModalState;

#[derive(Debug, Clone)]
pub struct State {
    pub t: f64,
    /// Granule displacement, velocity and acceleration (all chains end to
    /// end, then padding to whole vector lanes).
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
    /// Force and overlap of the contact between granule g and g+1; at a
    /// chain's last granule, its boundary contact.
    pub f: Vec<f64>,
    pub d: Vec<f64>,
    /// Per chain, at time t: contact displacement and velocity of the boundary.
    pub w_c: Vec<f64>,
    pub wdot_c: Vec<f64>,
    /// Per chain, at time t: kinetic, inter-granule potential and interface
    /// potential energy.
    pub kinetic: Vec<f64>,
    pub potential: Vec<f64>,
    pub interface: Vec<f64>,
    /// Energy of the boundary at time t.
    pub e_boundary: f64,
    /// Power dissipated by the damped contacts at time t (set by the
    /// scheme; 0 without damping), and the run's integrals: energy
    /// dissipated, work of the drive forces (all of it, and of its
    /// time-dependent part alone). Kept by the run (`solve`).
    pub p_diss: f64,
    pub dissipated: f64,
    /// The damped boundary's share of `p_diss` and `dissipated` (0 for an
    /// undamped or a response boundary).
    pub p_diss_boundary: f64,
    pub dissipated_boundary: f64,
    pub work: f64,
    pub work_dynamic: f64,
}

impl State {
    /// At t = 0: at rest but for each chain's impact velocity (on a
    /// precompressed boundary, at rest in its static configuration).
    pub fn new(model: &Model) -> State {
        // whole lanes for the granule passes; the padding stays at rest
        let g = padded(model.granules());
        let c = model.chains.len();
        let mut v = vec![0.0; g];
        for ch in &model.chains {
            match &ch.velocities {
                None => v[ch.offset] = ch.velocity,
                Some(vs) => v[ch.range()].copy_from_slice(vs),
            }
        }
        // a precompressed boundary stands deflected: every chain starts
        // translated by the static deflection under it (`precompression`)
        let mut u = vec![0.0; g];
        let mut w_c = vec![0.0; c];
        if let Some(st) = &model.static_boundary {
            for (ch, &w) in model.chains.iter().zip(&st.w) {
                u[ch.range()].fill(w);
            }
            w_c.copy_from_slice(&st.w);
        }
        State {
            t: 0.0,
            u,
            v,
            a: vec![0.0; g],
            f: vec![0.0; g],
            d: vec![0.0; g],
            w_c,
            wdot_c: vec![0.0; c],
            kinetic: vec![0.0; c],
            potential: vec![0.0; c],
            interface: vec![0.0; c],
            e_boundary: 0.0,
            p_diss: 0.0,
            dissipated: 0.0,
            p_diss_boundary: 0.0,
            dissipated_boundary: 0.0,
            work: 0.0,
            work_dynamic: 0.0,
        }
    }

    /// Become a copy of `o` (same scene) without allocating: the derived
    /// `clone_from` clones whole (a fresh allocation per array), and the
    /// graded schemes copy a state on every step.
    pub fn copy_from(&mut self, o: &State) {
        self.t = o.t;
        for (a, b) in self.arrays_mut().into_iter().zip(o.arrays()) {
            a.copy_from_slice(b);
        }
        self.e_boundary = o.e_boundary;
    }

    /// The per-granule and per-chain arrays, in the order checkpoints
    /// store them.
    pub fn arrays(&self) -> [&Vec<f64>; 10] {
        [
            &self.u,
            &self.v,
            &self.a,
            &self.f,
            &self.d,
            &self.w_c,
            &self.wdot_c,
            &self.kinetic,
            &self.potential,
            &self.interface,
        ]
    }

    pub fn arrays_mut(&mut self) -> [&mut Vec<f64>; 10] {
        [
            &mut self.u,
            &mut self.v,
            &mut self.a,
            &mut self.f,
            &mut self.d,
            &mut self.w_c,
            &mut self.wdot_c,
            &mut self.kinetic,
            &mut self.potential,
            &mut self.interface,
        ]
    }

    pub fn total_energy(&self) -> f64 {
        self.kinetic.iter().sum::<f64>()
            + self.potential.iter().sum::<f64>()
            + self.interface.iter().sum::<f64>()
            + self.e_boundary
    }

    /// Boundary force of chain `c`.
    pub fn boundary_force(&self, model: &Model, c: usize) -> f64 {
        self.f[model.chains[c].last()]
    }
}
