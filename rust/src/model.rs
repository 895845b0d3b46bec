//! The compiled model: immutable, scaled, and holding only what the scene
//! needs - no modes a contact cannot excite, no boundary at all for a free end.
//! These are its types; `compile` builds them from a scene.

use crate::boundary::ModalSet;
use crate::excitation::Drive;
use crate::medium::{Geometry, Medium};
use crate::precompression::StaticDeflection;
use crate::scene::{Load, Units};
use crate::units::UnitScale;

/// One chain's place in the flattened granule arrays.
#[derive(Debug, Clone)]
pub struct ChainModel {
    pub offset: usize,
    pub len: usize,
    pub velocity: f64,
    /// Initial velocity of every granule, when the scene gives more than an
    /// impact velocity of granule 0 (`velocities`, `striker`).
    pub velocities: Option<Vec<f64>>,
}

impl ChainModel {
    pub fn range(&self) -> std::ops::Range<usize> {
        self.offset..self.offset + self.len
    }
    /// Flat index of the last granule (the one on the boundary).
    pub fn last(&self) -> usize {
        self.offset + self.len - 1
    }
}

#[derive(Debug, Clone)]
pub enum BoundaryModel {
    Free,
    Wall,
    Modal(ModalSet),
    /// Contact responses (docs/numerics.md): the medium and the contacts,
    /// and the mode set when the kernel is summed from modes.
    Response(ResponseBoundary),
}

#[derive(Debug, Clone)]
pub struct ResponseBoundary {
    pub medium: Medium,
    pub geometry: Geometry,
    pub modes: Option<ModalSet>,
    /// The modes a field snapshot is built from (only when the scene
    /// records the field).
    pub field_modes: Option<Box<ModalSet>>,
    /// The exact kernel's uniform damping rate beta (w'' + 2 beta w' +
    /// ...; 0 undamped): half the viscous foundation's c_f / rho plus
    /// Rayleigh's alpha (`response::kernel::ExactOptions`).
    pub damping: f64,
}

impl BoundaryModel {
    /// The summary's name of the boundary's kind.
    pub fn kind_name(&self) -> &'static str {
        match self {
            BoundaryModel::Free => "free",
            BoundaryModel::Wall => "wall",
            BoundaryModel::Modal(_) => "modal",
            BoundaryModel::Response(_) => "response",
        }
    }

    /// The modes a field snapshot is evaluated from, if the scene records one.
    pub fn field_modes(&self) -> Option<&ModalSet> {
        match self {
            BoundaryModel::Modal(set) => Some(set),
            BoundaryModel::Response(b) => b.field_modes.as_deref(),
            _ => None,
        }
    }
}

#[derive(Debug, Clone)]
pub struct OutputPlan {
    pub every: u64,
    pub energy: bool,
    pub interface: bool,
    pub granules: bool,
    pub field: Option<(Vec<usize>, u64)>,
    pub breather_granules: usize,
    /// Bytes a run may plan for (`output.max_memory`).
    pub max_memory: f64,
}

#[derive(Debug, Clone)]
pub struct Model {
    pub name: Option<String>,
    pub units: Units,
    pub scale: UnitScale,
    /// Scaled duration the scene asks for (a fixed-step run ends at the
    /// first step at or after it; see `Solver::t_end`).
    pub t_end: f64,
    pub chains: Vec<ChainModel>,
    /// Granule masses, all chains end to end.
    pub mass: Vec<f64>,
    pub inv_mass: Vec<f64>,
    /// Contact constant and gap of the contact between granule g and g+1 of
    /// the same chain; at a chain's last granule, its boundary contact
    /// (k = 0 on a free end).
    pub k: Vec<f64>,
    pub gap: Vec<f64>,
    pub boundary: BoundaryModel,
    pub output: OutputPlan,
    /// Estimated duration of the fastest contact (scaled time).
    pub contact_time: f64,
    /// What a static compliance missing from a flexible boundary is an
    /// error against (`compile::boundary_contact_compliance`; infinite
    /// without a flexible boundary or a contact with it).
    pub contact_compliance: f64,
    /// Of a plate's or string's mode counts: the share of that compliance
    /// the modes they leave out hold (`boundary::residual_compliance`,
    /// an upper estimate); what the presets' rule bounds.
    pub mode_residual: Option<f64>,
    pub patch_radius: f64,
    pub load: Option<Load>,
    /// What the user should know about the compiled scene (e.g. explicit
    /// modes below the preset's rule); carried into the summary.
    pub warnings: Vec<String>,
    /// Why a flexible boundary runs as it does when its preset chose
    /// (`Scene::choose_representation`).
    pub representation_choice: Option<String>,
    /// Hunt-Crossley alpha per contact (indexed like `k`), when any chain
    /// dissipates.
    pub damping: Option<Vec<f64>>,
    /// Force on granule 0 of each chain, when any chain is driven
    /// (pulse, force table, precompression).
    pub drives: Option<Vec<Drive>>,
    /// Elastic energy of the static configuration at t = 0 (chains,
    /// interfaces and boundary; 0 without precompression).
    pub e_static: f64,
    /// A modal boundary's static deflection under the precompressions
    /// (None without precompression or on a wall).
    pub static_boundary: Option<StaticDeflection>,
}

impl Model {
    pub fn granules(&self) -> usize {
        self.mass.len()
    }
    /// Modes the run integrates (a response run integrates none: its
    /// kernel may be summed from modes, see `kernel_modes`).
    pub fn modes(&self) -> usize {
        match &self.boundary {
            BoundaryModel::Modal(m) => m.len(),
            _ => 0,
        }
    }
    /// Modes a response kernel is summed from (0 for the exact kernel).
    pub fn kernel_modes(&self) -> usize {
        match &self.boundary {
            BoundaryModel::Response(ResponseBoundary { modes: Some(m), .. }) => m.len(),
            _ => 0,
        }
    }
    pub fn modes_merged(&self) -> usize {
        match &self.boundary {
            BoundaryModel::Modal(m) => m.merged,
            _ => 0,
        }
    }
    pub fn modes_considered(&self) -> usize {
        match &self.boundary {
            BoundaryModel::Modal(m) => m.considered,
            _ => 0,
        }
    }
    pub fn e_in(&self) -> f64 {
        self.chains.iter().map(|c| self.e_in_chain(c)).sum()
    }
    /// Kinetic energy given at t = 0 (the work of a drive is added by the
    /// run: `Output`'s e_in is this plus the work of the pulse or table).
    pub fn e_in_chain(&self, c: &ChainModel) -> f64 {
        match &c.velocities {
            None => 0.5 * self.mass[c.offset] * c.velocity * c.velocity,
            Some(v) => v
                .iter()
                .zip(&self.mass[c.range()])
                .map(|(v, m)| 0.5 * m * v * v)
                .sum(),
        }
    }
    /// The scene's speed scale: the largest impact velocity; without one
    /// (a scene excited by given velocities, a drive or a precompression)
    /// the largest given velocity or drive impulse over the driven mass,
    /// else the speed of the static energy over the total mass. Never 0
    /// for an excited scene (the step controllers and the graded mesh's
    /// grazing speed divide by it or scale with it).
    pub fn speed_scale(&self) -> f64 {
        let v = self.chains.iter().map(|c| c.velocity).fold(0.0, f64::max);
        if v > 0.0 {
            return v;
        }
        let mut v: f64 = 0.0;
        for (i, ch) in self.chains.iter().enumerate() {
            if let Some(vs) = &ch.velocities {
                v = vs.iter().fold(v, |a, x| a.max(x.abs()));
            }
            if let Some(d) = self.drives.as_ref().map(|d| &d[i]) {
                v = v.max((d.impulse() / self.mass[ch.offset]).abs());
            }
        }
        if v > 0.0 {
            return v;
        }
        (2.0 * self.e_in_estimate() / self.mass.iter().sum::<f64>()).sqrt()
    }
    /// The energy scale of the step controllers: E_in, or its estimate
    /// when nothing is given at t = 0 (a drive, a precompression).
    pub fn energy_scale(&self) -> f64 {
        let e = self.e_in();
        if e > 0.0 {
            e
        } else {
            self.e_in_estimate()
        }
    }
    /// Energy scale of the run before it is known: the kinetic energy given
    /// plus, per driven chain, I^2 / (2 m_0) of its impulse I, or the
    /// static energy when nothing else excites the scene.
    pub fn e_in_estimate(&self) -> f64 {
        let mut e = self.e_in();
        if let Some(drives) = &self.drives {
            for (c, d) in self.chains.iter().zip(drives) {
                let i = d.impulse();
                e += 0.5 * i * i / self.mass[c.offset];
            }
        }
        if e > 0.0 {
            e
        } else {
            self.e_static
        }
    }
    /// Whether the boundary's modes are damped (`boundary.damping_ratio`,
    /// `rayleigh`, `foundation_damping`).
    pub fn boundary_damped(&self) -> bool {
        matches!(&self.boundary, BoundaryModel::Modal(set) if !set.gamma.is_empty())
    }
    /// Whether anything dissipates (the contacts or the boundary): the run
    /// then keeps the `dissipated` integral.
    pub fn dissipates(&self) -> bool {
        self.damping.is_some() || self.boundary_damped()
    }
    /// Drive forces on each chain's granule 0 at time t, into `out`.
    #[inline]
    pub fn drive_forces(&self, t: f64, out: &mut [f64]) {
        if let Some(d) = &self.drives {
            for (o, d) in out.iter_mut().zip(d) {
                *o = d.force(t);
            }
        }
    }
}
