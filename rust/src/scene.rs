//! The scene as the user wrote it (docs/scene.md), typed, and the rules that
//! tie its keys together.
//!
//! A scene is checked key by key against the schema (`schema.rs`) before it
//! is deserialised into these types, so a key that its kind does not take
//! never gets here; what is left for `validate` are the rules between keys.
//! Everything a run could trip over later is refused here or in `compile`,
//! before any work starts, with the dotted key, the value and what is allowed.

use serde::{Deserialize, Serialize};

use crate::error::SceneError;
use crate::schema;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    #[default]
    Scaled,
    Si,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum BoundaryKind {
    Membrane,
    Plate,
    String,
    Wall,
    #[default]
    Free,
}

impl BoundaryKind {
    pub fn is_modal(self) -> bool {
        matches!(
            self,
            BoundaryKind::Membrane | BoundaryKind::Plate | BoundaryKind::String
        )
    }
    pub fn name(self) -> &'static str {
        match self {
            BoundaryKind::Membrane => "membrane",
            BoundaryKind::Plate => "plate",
            BoundaryKind::String => "string",
            BoundaryKind::Wall => "wall",
            BoundaryKind::Free => "free",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Load {
    Disk,
    Point,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ChainKind {
    #[default]
    Dimer,
    Homogeneous,
    Custom,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum First {
    #[default]
    Heavy,
    Light,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    Iterative,
    Splitting,
    Splitting4,
    Adaptive,
    /// Suzuki's 5-stage 4th-order composition on the graded event mesh
    /// (`scheme::graded`).
    Graded4,
    /// Kahan and Li's 9-stage 6th-order composition on the graded event
    /// mesh.
    Graded6,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Iterative => "iterative",
            Method::Splitting => "splitting",
            Method::Splitting4 => "splitting4",
            Method::Adaptive => "adaptive",
            Method::Graded4 => "graded4",
            Method::Graded6 => "graded6",
        }
    }

    /// Steps of varying length on the graded event mesh (`scheme::graded`).
    pub fn is_graded(self) -> bool {
        matches!(self, Method::Graded4 | Method::Graded6)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Accuracy {
    Fast,
    #[default]
    Balanced,
    Reference,
}

impl Accuracy {
    pub fn name(self) -> &'static str {
        match self {
            Accuracy::Fast => "fast",
            Accuracy::Balanced => "balanced",
            Accuracy::Reference => "reference",
        }
    }
}

/// A flexible boundary (membrane, plate, string). Which of `tension` and
/// `bending_stiffness` it holds is fixed by its kind (the schema refuses the
/// other one), and `validate` requires it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Flexible {
    /// Absent only for an unbounded boundary (`validate` requires it else).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<Vec<f64>>,
    pub density: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tension: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bending_stiffness: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub foundation: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub modes: Option<Vec<i64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub omega_max: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub load: Option<Load>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub patch_radius: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub youngs_modulus: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub poisson_ratio: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub representation: Option<Representation>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernel: Option<KernelSource>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unbounded: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drop_unexcited: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub merge_degenerate: Option<bool>,
    /// Boundary dissipation (docs/model.md, Boundary dissipation): a modal
    /// damping ratio, Rayleigh [alpha, beta], a viscous foundation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping_ratio: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rayleigh: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub foundation_damping: Option<f64>,
    /// The representation the accuracy preset chose when the scene left it
    /// open (`Scene::choose_representation`), and why; not a key.
    #[serde(skip)]
    pub chosen: Option<(Representation, String)>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Representation {
    #[default]
    Modes,
    Response,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum KernelSource {
    #[default]
    Exact,
    Modes,
}

impl Flexible {
    /// The representation that runs: the scene's, or its preset's choice.
    pub fn representation(&self) -> Representation {
        self.representation
            .or(self.chosen.as_ref().map(|c| c.0))
            .unwrap_or_default()
    }
    /// The kernel of a response boundary (None: a modal one): the scene's,
    /// else the exact one unless the boundary's damping needs the modal
    /// kernel (`modal_kernel_needed`).
    pub fn kernel(&self) -> Option<KernelSource> {
        (self.representation() == Representation::Response).then(|| {
            self.kernel
                .unwrap_or_else(|| match self.modal_kernel_needed() {
                    Some(_) => KernelSource::Modes,
                    None => KernelSource::Exact,
                })
        })
    }
    /// The damping key the exact kernel cannot take on this boundary, when
    /// a mode set could (a bounded one): a rate per frequency (a damping
    /// ratio, Rayleigh's beta), or any damping of a plate, whose exact
    /// kernel is undamped. Such a response boundary, its kernel left open,
    /// sums its kernel from modes, which take any.
    pub fn modal_kernel_needed(&self) -> Option<&'static str> {
        if self.is_unbounded() {
            return None;
        }
        let key = self.damping_key()?;
        // a plate is the flexible boundary with a bending stiffness
        if self.bending_stiffness.is_some() {
            return Some(key);
        }
        self.per_frequency_damping_key()
    }
    /// The key of a damping whose rate depends on the mode's frequency (a
    /// damping ratio, Rayleigh's beta), which the exact kernels cannot
    /// take: they take a uniform rate (e^(-beta t) times the undamped
    /// response at w0^2 - beta^2).
    pub fn per_frequency_damping_key(&self) -> Option<&'static str> {
        if self.damping_ratio.is_some_and(|z| z > 0.0) {
            Some("boundary.damping_ratio")
        } else if self
            .rayleigh
            .as_deref()
            .is_some_and(|r| r.get(1).is_some_and(|&x| x > 0.0))
        {
            Some("boundary.rayleigh")
        } else {
            None
        }
    }
    pub fn is_unbounded(&self) -> bool {
        self.unbounded == Some(true)
    }
    /// Whether the boundary is described by a mode set (a modal boundary,
    /// or the response kernel summed from modes).
    pub fn uses_modes(&self) -> bool {
        self.kernel() != Some(KernelSource::Exact)
    }
    /// The boundary key that makes it dissipate, if any (a zero value
    /// counts as given: it is accepted and changes nothing).
    pub fn damping_key(&self) -> Option<&'static str> {
        if self.damping_ratio.is_some() {
            Some("boundary.damping_ratio")
        } else if self.rayleigh.is_some() {
            Some("boundary.rayleigh")
        } else if self.foundation_damping.is_some() {
            Some("boundary.foundation_damping")
        } else {
            None
        }
    }
}

/// The material of a rigid wall (SI scenes: the sphere-on-flat Hertz
/// constant of the last granule).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Rigid {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub youngs_modulus: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub poisson_ratio: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum BoundarySpec {
    Membrane(Flexible),
    Plate(Flexible),
    String(Flexible),
    Wall(Rigid),
    #[default]
    Free,
}

impl BoundarySpec {
    pub fn kind(&self) -> BoundaryKind {
        match self {
            BoundarySpec::Membrane(_) => BoundaryKind::Membrane,
            BoundarySpec::Plate(_) => BoundaryKind::Plate,
            BoundarySpec::String(_) => BoundaryKind::String,
            BoundarySpec::Wall(_) => BoundaryKind::Wall,
            BoundarySpec::Free => BoundaryKind::Free,
        }
    }
    pub fn flexible(&self) -> Option<&Flexible> {
        match self {
            BoundarySpec::Membrane(f) | BoundarySpec::Plate(f) | BoundarySpec::String(f) => Some(f),
            _ => None,
        }
    }
    pub fn flexible_mut(&mut self) -> Option<&mut Flexible> {
        match self {
            BoundarySpec::Membrane(f) | BoundarySpec::Plate(f) | BoundarySpec::String(f) => Some(f),
            _ => None,
        }
    }
    /// Contact modulus and Poisson ratio of the boundary material, if given.
    pub fn material(&self) -> (Option<f64>, Option<f64>) {
        match self {
            BoundarySpec::Membrane(f) | BoundarySpec::Plate(f) | BoundarySpec::String(f) => {
                (f.youngs_modulus, f.poisson_ratio)
            }
            BoundarySpec::Wall(r) => (r.youngs_modulus, r.poisson_ratio),
            BoundarySpec::Free => (None, None),
        }
    }
    /// The load model of a flexible boundary.
    pub fn load(&self) -> Option<Load> {
        self.flexible()
            .map(|f| f.load.unwrap_or(default_load(self.kind())))
    }
    /// Number of coordinates of a point on the boundary (and of `size`).
    pub fn dims(&self) -> usize {
        if self.kind() == BoundaryKind::String {
            1
        } else {
            2
        }
    }
}

/// The keys every chain kind takes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct ChainCommon {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boundary_stiffness: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at: Option<Vec<f64>>,
    #[serde(default)]
    pub velocity: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gaps: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boundary_gap: Option<f64>,
    /// Excitation beyond an impact velocity (docs/model.md, Excitation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocities: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub striker: Option<Striker>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pulse: Option<Pulse>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub force_table: Option<Vec<Vec<f64>>>,
    /// Contact dissipation (docs/model.md, Contact dissipation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restitution: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub restitution_speed: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping: Option<f64>,
    /// The boundary contact's own restitution at restitution_speed (the
    /// chain's law when not given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boundary_restitution: Option<f64>,
    /// Static force through the chain onto the boundary.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub precompression: Option<f64>,
}

/// An extra granule in front of granule 0, of its own mass and velocity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Striker {
    pub mass: f64,
    pub velocity: f64,
}

/// A half-sine force F(t) = amplitude sin(pi t / duration), 0 <= t <= duration,
/// on granule 0 towards the boundary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pulse {
    pub amplitude: f64,
    pub duration: f64,
}

impl ChainCommon {
    /// Whether anything sets this chain in motion.
    pub fn is_excited(&self) -> bool {
        self.velocity != 0.0
            || self
                .velocities
                .as_ref()
                .is_some_and(|v| v.iter().any(|&x| x != 0.0))
            || self.striker.is_some_and(|s| s.velocity != 0.0)
            || self.pulse.is_some_and(|p| p.amplitude != 0.0)
            || self
                .force_table
                .as_ref()
                .is_some_and(|t| t.iter().any(|r| r.get(1).is_some_and(|&f| f != 0.0)))
    }
    /// Whether the chain's contacts dissipate.
    pub fn is_damped(&self) -> bool {
        self.damping.is_some_and(|g| g > 0.0)
            || self.restitution.is_some_and(|e| e < 1.0)
            || self.boundary_restitution.is_some_and(|e| e < 1.0)
    }
    /// Whether the chain's contact with the boundary dissipates.
    pub fn boundary_damped(&self) -> bool {
        match self.boundary_restitution {
            Some(e) => e < 1.0,
            None => self.is_damped(),
        }
    }
}

/// SI material of a chain's granules (heavy or every granule; the light
/// ones of a dimer default to it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct GranuleMaterial {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub youngs_modulus: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub poisson_ratio: Option<f64>,
}

impl GranuleMaterial {
    pub fn is_given(&self) -> bool {
        self.radius.is_some()
            || self.density.is_some()
            || self.youngs_modulus.is_some()
            || self.poisson_ratio.is_some()
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dimer {
    pub granules: i64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_ratio: Option<f64>,
    #[serde(default)]
    pub first: First,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heavy_mass: Option<f64>,
    #[serde(flatten)]
    pub material: GranuleMaterial,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub light_radius: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub light_density: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub light_youngs_modulus: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub light_poisson_ratio: Option<f64>,
    #[serde(flatten)]
    pub common: ChainCommon,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Homogeneous {
    pub granules: i64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heavy_mass: Option<f64>,
    #[serde(flatten)]
    pub material: GranuleMaterial,
    #[serde(flatten)]
    pub common: ChainCommon,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Custom {
    pub masses: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub granules: Option<i64>,
    #[serde(flatten)]
    pub common: ChainCommon,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum ChainSpec {
    Dimer(Dimer),
    Homogeneous(Homogeneous),
    Custom(Custom),
}

impl ChainSpec {
    pub fn kind(&self) -> ChainKind {
        match self {
            ChainSpec::Dimer(_) => ChainKind::Dimer,
            ChainSpec::Homogeneous(_) => ChainKind::Homogeneous,
            ChainSpec::Custom(_) => ChainKind::Custom,
        }
    }
    pub fn common(&self) -> &ChainCommon {
        match self {
            ChainSpec::Dimer(c) => &c.common,
            ChainSpec::Homogeneous(c) => &c.common,
            ChainSpec::Custom(c) => &c.common,
        }
    }
    pub fn velocity(&self) -> f64 {
        self.common().velocity
    }
    pub fn granules(&self) -> usize {
        match self {
            ChainSpec::Dimer(c) => c.granules as usize,
            ChainSpec::Homogeneous(c) => c.granules as usize,
            ChainSpec::Custom(c) => c.masses.len(),
        }
    }
    /// The granule material, when the chain is described by it.
    pub fn material(&self) -> Option<&GranuleMaterial> {
        match self {
            ChainSpec::Dimer(Dimer { material, .. })
            | ChainSpec::Homogeneous(Homogeneous { material, .. })
                if material.is_given() =>
            {
                Some(material)
            }
            _ => None,
        }
    }
    pub fn heavy_mass(&self) -> Option<f64> {
        match self {
            ChainSpec::Dimer(c) => c.heavy_mass,
            ChainSpec::Homogeneous(c) => c.heavy_mass,
            ChainSpec::Custom(_) => None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct SolverSpec {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accuracy: Option<Accuracy>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<Method>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iteration_tolerance: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_iterations: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mollify: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_energy_error: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threads: Option<i64>,
}

pub const DEFAULT_ITERATION_TOLERANCE: f64 = 1e-12;
pub const DEFAULT_MAX_ITERATIONS: u32 = 50;
pub const DEFAULT_MAX_ENERGY_ERROR: f64 = 0.1;

impl SolverSpec {
    pub fn accuracy(&self) -> Accuracy {
        self.accuracy.unwrap_or_default()
    }
    /// The method that runs: the scene's, or its preset's.
    pub fn resolved_method(&self) -> Method {
        self.method.unwrap_or(match self.accuracy() {
            Accuracy::Fast | Accuracy::Balanced => Method::Splitting4,
            Accuracy::Reference => Method::Adaptive,
        })
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputSpec {
    #[serde(default = "default_every")]
    pub every: i64,
    #[serde(default = "yes")]
    pub energy: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interface: Option<bool>,
    #[serde(default)]
    pub granules: bool,
    #[serde(default)]
    pub field: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field_grid: Option<Vec<i64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field_every: Option<i64>,
    /// None: the default n_b (`DEFAULT_BREATHER_GRANULES`, cut to a shorter
    /// chain); a value given must fit every chain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub breather_granules: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_memory: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint_every: Option<i64>,
}

fn yes() -> bool {
    true
}
fn default_every() -> i64 {
    10
}
pub const DEFAULT_FIELD_GRID: [i64; 2] = [64, 64];
pub const DEFAULT_FIELD_EVERY: i64 = 100;
pub const DEFAULT_BREATHER_GRANULES: i64 = 4;

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            every: default_every(),
            energy: true,
            interface: None,
            granules: false,
            field: false,
            field_grid: None,
            field_every: None,
            breather_granules: None,
            max_memory: None,
            checkpoint_every: None,
        }
    }
}

impl OutputSpec {
    pub fn field_grid(&self, dims: usize) -> Vec<usize> {
        match &self.field_grid {
            Some(g) => g.iter().map(|&x| x as usize).collect(),
            None => DEFAULT_FIELD_GRID[..dims]
                .iter()
                .map(|&x| x as usize)
                .collect(),
        }
    }
    pub fn field_every(&self) -> u64 {
        self.field_every.unwrap_or(DEFAULT_FIELD_EVERY) as u64
    }
    pub fn max_memory(&self) -> f64 {
        self.max_memory.unwrap_or(schema::DEFAULT_MAX_MEMORY)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    #[serde(default)]
    pub units: Units,
    pub t_end: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(default)]
    pub boundary: BoundarySpec,
    pub chains: Vec<ChainSpec>,
    #[serde(default)]
    pub solver: SolverSpec,
    #[serde(default)]
    pub output: OutputSpec,
}

impl Scene {
    /// Check a scene value against the schema, type it and check the rules
    /// between its keys.
    pub fn from_value(mut value: serde_json::Value) -> Result<Scene, SceneError> {
        schema::check(&mut value)?;
        // Every key and type was checked above; a failure here is a schema
        // table out of step with these types.
        let scene: Scene = serde_path_to_error::deserialize(value).map_err(|e| {
            let path = e.path().to_string();
            let key = if path == "." {
                String::new()
            } else {
                path.replace('[', ".").replace(']', "")
            };
            SceneError::new(key, e.inner().to_string())
        })?;
        let mut scene = scene;
        scene.choose_representation();
        scene.validate()?;
        Ok(scene)
    }

    /// A flexible boundary whose representation the scene leaves to its
    /// preset (no representation, no method, no mode keys) runs on its
    /// contact responses - the exact boundary, with no mode truncation -
    /// if the response path takes the rest of the scene, else on modes;
    /// `unbounded = true` alone implies the response path. The compiler
    /// falls back to modes too if the response path refuses the compiled
    /// scene (`compile::compile`).
    pub fn choose_representation(&mut self) {
        let method_given = self.solver.method.is_some();
        let Some(f) = self.boundary.flexible_mut() else {
            return;
        };
        if f.representation.is_some() {
            return;
        }
        if f.is_unbounded() {
            f.chosen = Some((
                Representation::Response,
                "an unbounded boundary has no modes".into(),
            ));
            return;
        }
        let mode_keys = f.modes.is_some()
            || f.omega_max.is_some()
            || f.drop_unexcited.is_some()
            || f.merge_degenerate.is_some();
        if method_given || mode_keys {
            return;
        }
        if let (None, Some(key)) = (f.kernel, f.modal_kernel_needed()) {
            // a kernel summed from modes truncates as the modes do, and the
            // modal path has the high-order methods
            f.chosen = Some((
                Representation::Modes,
                format!("modes: the exact response kernel does not take {key} (a kernel summed from modes would truncate as the modes do)"),
            ));
            return;
        }
        f.chosen = Some((
            Representation::Response,
            "the exact boundary: its contact responses, no mode truncation".into(),
        ));
        if let Err(e) = self.validate() {
            self.refuse_response(&e);
        }
    }

    /// Fall back from the preset's response path to modes, saying why.
    pub fn refuse_response(&mut self, why: &SceneError) {
        if let Some(f) = self.boundary.flexible_mut() {
            f.chosen = Some((
                Representation::Modes,
                format!(
                    "modes: the response path does not take this scene ({}: {})",
                    why.key, why.message
                ),
            ));
        }
    }

    /// Whether the preset chose the response path (`choose_representation`).
    pub fn response_chosen(&self) -> bool {
        self.boundary.flexible().is_some_and(|f| {
            f.representation.is_none() && matches!(f.chosen, Some((Representation::Response, _)))
        })
    }

    pub fn from_json_str(text: &str) -> Result<Scene, SceneError> {
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| SceneError::new("", format!("not valid JSON: {e}")))?;
        Scene::from_value(value)
    }

    pub fn from_toml_str(text: &str) -> Result<Scene, SceneError> {
        let value: toml::Value = toml::from_str(text).map_err(|e| {
            let msg = e.message().to_string();
            SceneError::new("", format!("not valid TOML: {msg}"))
        })?;
        let value = serde_json::to_value(value)
            .map_err(|e| SceneError::new("", format!("not a scene: {e}")))?;
        Scene::from_value(value)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a scene always serialises")
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene always serialises")
    }

    /// Whether the boundary is a response (stepped by the response scheme).
    pub fn is_response(&self) -> bool {
        self.boundary
            .flexible()
            .is_some_and(|f| f.kernel().is_some())
    }

    /// The method that runs: the scene's, or its preset's; a response
    /// boundary is always stepped like `iterative` (velocity Verlet and an
    /// implicit contact solve against its kernel).
    pub fn method(&self) -> Method {
        if self.is_response() {
            Method::Iterative
        } else if self.solver.method.is_none() && self.boundary_damped() {
            // a preset never refuses what some method runs: the forward
            // splitting takes each damped mode's exact step
            Method::Splitting
        } else {
            self.solver.resolved_method()
        }
    }

    /// Whether a flexible boundary dissipates (a damping key above zero).
    pub fn boundary_damped(&self) -> bool {
        self.boundary.flexible().is_some_and(|f| {
            f.damping_ratio.is_some_and(|z| z > 0.0)
                || f.rayleigh
                    .as_ref()
                    .is_some_and(|r| r.iter().any(|&x| x > 0.0))
                || f.foundation_damping.is_some_and(|c| c > 0.0)
        })
    }

    /// The largest impact velocity of the scene (the SI velocity scale).
    pub fn max_velocity(&self) -> f64 {
        self.chains.iter().map(|c| c.velocity()).fold(0.0, f64::max)
    }

    /// The rules between keys (the schema has checked each key alone).
    pub fn validate(&self) -> Result<(), SceneError> {
        if let Some(f) = self.boundary.flexible() {
            validate_flexible(f, &self.boundary, self.units)?;
        }
        for (i, c) in self.chains.iter().enumerate() {
            validate_chain(c, i, self)?;
        }
        let excited = self.chains.iter().any(|c| c.common().is_excited());
        let precompressed = self
            .chains
            .iter()
            .any(|c| c.common().precompression.is_some_and(|f| f > 0.0));
        if !(excited || precompressed) {
            return Err(SceneError::new(
                "chains.0.velocity",
                "no chain is excited: give at least one chain a nonzero impact velocity (or velocities, a striker, a pulse or a force_table)",
            ));
        }
        validate_solver(self)?;
        validate_output(&self.output, &self.boundary)?;
        Ok(())
    }
}

fn require<T: Copy>(key: &str, v: Option<T>, why: &str) -> Result<T, SceneError> {
    v.ok_or_else(|| SceneError::new(key, format!("is required {why}")))
}

fn validate_flexible(b: &Flexible, spec: &BoundarySpec, units: Units) -> Result<(), SceneError> {
    let kind = spec.kind();
    let name = kind.name();
    let dims = spec.dims();
    let response = b.representation() == Representation::Response;
    if b.kernel.is_some() && !response {
        return Err(SceneError::new(
            "boundary.kernel",
            "applies only with boundary.representation = \"response\"",
        ));
    }
    if let Some(key) = b.damping_key() {
        if b.kernel() == Some(KernelSource::Exact) {
            // a bounded boundary reaches here only with kernel = "exact"
            // given: left open, its kernel is summed from modes
            let instead = if b.is_unbounded() {
                "an unbounded boundary has no mode set to take it: bound it (boundary.size) or leave the damping out"
            } else {
                "leave boundary.kernel out or set it to \"modes\" (a kernel summed from modes takes any damping), or use boundary.representation = \"modes\""
            };
            if kind == BoundaryKind::Plate {
                return Err(SceneError::new(
                    key,
                    format!("the exact plate kernel is undamped: {instead} (docs/model.md, Boundary dissipation)"),
                ));
            }
            if let Some(key) = b.per_frequency_damping_key() {
                return Err(SceneError::new(
                    key,
                    format!("damps each mode at a rate of its own frequency, which the exact kernel cannot (it takes a uniform rate: foundation_damping, rayleigh = [alpha, 0]): {instead} (docs/model.md, Boundary dissipation)"),
                ));
            }
        }
    }
    if b.is_unbounded() && !(response && b.kernel() == Some(KernelSource::Exact)) {
        return Err(SceneError::new(
            "boundary.unbounded",
            "needs boundary.representation = \"response\" with the exact kernel (a mode set needs edges)",
        ));
    }
    if !b.uses_modes() {
        // nothing to choose for a closed-form kernel
        for (k, given) in [
            ("modes", b.modes.is_some()),
            ("omega_max", b.omega_max.is_some()),
            ("drop_unexcited", b.drop_unexcited.is_some()),
            ("merge_degenerate", b.merge_degenerate.is_some()),
        ] {
            if given {
                return Err(SceneError::new(
                    format!("boundary.{k}"),
                    "applies to a mode set, and the exact response kernel has none",
                ));
            }
        }
    }
    match (&b.size, b.is_unbounded()) {
        (Some(_), true) => return Err(SceneError::new(
            "boundary.size",
            "an unbounded boundary has no size: leave it out (or set boundary.unbounded = false)",
        )),
        (None, false) => {
            return Err(SceneError::new(
                "boundary.size",
                format!("is required for a {name}"),
            ))
        }
        (Some(size), false) if size.len() != dims => {
            return Err(SceneError::new(
                "boundary.size",
                format!(
                    "has {} entries: a {name} takes {dims} ({})",
                    size.len(),
                    if dims == 1 { "[L]" } else { "[Lx, Ly]" }
                ),
            ))
        }
        _ => {}
    }
    match kind {
        BoundaryKind::Plate => {
            require(
                "boundary.bending_stiffness",
                b.bending_stiffness,
                "for a plate",
            )?;
        }
        _ => {
            require("boundary.tension", b.tension, &format!("for a {name}"))?;
        }
    }
    let load = spec.load().expect("flexible");
    match (&b.modes, b.omega_max) {
        (Some(_), Some(_)) => {
            return Err(SceneError::new(
                "boundary.omega_max",
                "give either boundary.modes (counts) or boundary.omega_max, not both",
            ))
        }
        (None, None) if load == Load::Point && kind == BoundaryKind::Membrane && b.uses_modes() => {
            // a membrane's point compliance diverges with the modes, so no
            // count meets a preset's error; a disk's, a plate's and a
            // string's converge, and the accuracy preset picks them
            return Err(SceneError::new(
                "boundary.modes",
                "is required for a point load on a membrane (mode counts, e.g. [128, 128]), or give boundary.omega_max: its displacement under a point force grows with every mode added",
            ));
        }
        (Some(m), None) => {
            if m.len() != dims {
                return Err(SceneError::new(
                    "boundary.modes",
                    format!("has {} entries: a {name} takes {dims}", m.len()),
                ));
            }
            let total: f64 = m.iter().map(|&x| x as f64).product();
            if total > MAX_MODES as f64 {
                return Err(SceneError::new(
                    "boundary.modes",
                    format!("= {m:?} asks for {total} modes: at most {MAX_MODES}"),
                )
                .with_allowed(format!("at most {MAX_MODES} modes in all")));
            }
        }
        _ => {}
    }
    if let Some(r) = &b.rayleigh {
        if r.len() != 2 {
            return Err(SceneError::new(
                "boundary.rayleigh",
                format!("has {} entries: it takes [alpha, beta]", r.len()),
            ));
        }
    }
    if let (Some(a), Some(size)) = (b.patch_radius, &b.size) {
        let min_half = size.iter().cloned().fold(f64::INFINITY, f64::min) / 2.0;
        if a >= min_half {
            return Err(SceneError::new(
                "boundary.patch_radius",
                format!("= {a}: must be smaller than half the smallest side ({min_half})"),
            )
            .with_allowed(format!("(0, {min_half})")));
        }
    }
    if load == Load::Point && b.patch_radius.is_some() {
        return Err(SceneError::new(
            "boundary.patch_radius",
            "does nothing with a point load (boundary.load = \"point\"): leave it out, or set load = \"disk\"",
        ));
    }
    if load == Load::Disk && b.patch_radius.is_none() && units == Units::Scaled {
        return Err(SceneError::new(
            "boundary.patch_radius",
            "is required for a disk load in a scaled scene (or set boundary.load = \"point\")",
        ));
    }
    Ok(())
}

/// Most modes a boundary may enumerate, by counts, by omega_max or by a
/// preset.
pub const MAX_MODES: usize = 4_000_000;

pub fn default_load(kind: BoundaryKind) -> Load {
    match kind {
        BoundaryKind::String => Load::Point,
        _ => Load::Disk,
    }
}

fn validate_chain(c: &ChainSpec, i: usize, scene: &Scene) -> Result<(), SceneError> {
    let key = |k: &str| format!("chains.{i}.{k}");
    let si = scene.units == Units::Si;
    let common = c.common();
    let material = c.material();
    if let Some(m) = material {
        for (k, v) in [
            ("radius", m.radius),
            ("density", m.density),
            ("youngs_modulus", m.youngs_modulus),
            ("poisson_ratio", m.poisson_ratio),
        ] {
            require(&key(k), v, "when the chain is described by its material (radius, density, youngs_modulus, poisson_ratio)")?;
        }
        let by_numbers = [
            ("heavy_mass", c.heavy_mass().is_some()),
            ("stiffness", common.stiffness.is_some()),
        ]
        .into_iter()
        .chain(match c {
            ChainSpec::Dimer(d) => Some(("mass_ratio", d.mass_ratio.is_some())),
            _ => None,
        });
        for (k, given) in by_numbers {
            if given {
                return Err(SceneError::new(
                    key(k),
                    "give either the material (radius, density, youngs_modulus, poisson_ratio) or heavy_mass/mass_ratio/stiffness, not both",
                ));
            }
        }
    } else {
        if let ChainSpec::Dimer(d) = c {
            let light = [
                d.light_radius,
                d.light_density,
                d.light_youngs_modulus,
                d.light_poisson_ratio,
            ];
            if light.iter().any(Option::is_some) {
                return Err(SceneError::new(
                    key("radius"),
                    "light-granule materials need the heavy granules' material (radius, density, youngs_modulus, poisson_ratio)",
                ));
            }
            require(
                &key("mass_ratio"),
                d.mass_ratio,
                "for a dimer (eps = m_light/m_heavy, in (0, 1])",
            )?;
        }
        if si && !matches!(c, ChainSpec::Custom(_)) && c.heavy_mass().is_none() {
            return Err(SceneError::new(
                key("heavy_mass"),
                "is required in an SI scene (kg), or give the granules' material",
            ));
        }
        if si && c.granules() > 1 && common.stiffness.is_none() {
            return Err(SceneError::new(
                key("stiffness"),
                "is required in an SI scene (N/m^1.5), or give the granules' material",
            ));
        }
    }
    let n = c.granules();
    if let ChainSpec::Custom(cu) = c {
        if cu.masses.is_empty() {
            return Err(SceneError::new(
                key("masses"),
                "must list at least one mass",
            ));
        }
        if cu.masses.len() > 10_000_000 {
            return Err(SceneError::new(
                key("masses"),
                "lists more than 10000000 granules",
            ));
        }
        if let Some(g) = cu.granules {
            if g as usize != n {
                return Err(SceneError::new(
                    key("granules"),
                    format!("= {g} but chains.{i}.masses lists {n} masses"),
                ));
            }
        }
    }
    if let Some(g) = &common.gaps {
        if g.len() + 1 != n {
            return Err(SceneError::new(
                key("gaps"),
                format!(
                    "lists {} gaps: a chain of {n} granules has {} contacts",
                    g.len(),
                    n.saturating_sub(1)
                ),
            ));
        }
    }
    let bkind = scene.boundary.kind();
    if si && bkind != BoundaryKind::Free && common.boundary_stiffness.is_none() {
        let has_bmat = scene.boundary.material().0.is_some();
        if material.is_none() || !has_bmat {
            return Err(SceneError::new(
                key("boundary_stiffness"),
                "is required in an SI scene unless both the granule material and boundary.youngs_modulus are given",
            ));
        }
        if scene.boundary.material().1.is_none() {
            return Err(SceneError::new(
                "boundary.poisson_ratio",
                "is required with boundary.youngs_modulus (sphere-on-flat Hertz constant)",
            ));
        }
    }
    if let Some(f) = scene.boundary.flexible() {
        validate_contact_point(common, i, f, &scene.boundary)?;
    }
    validate_excitation(common, i, n)?;
    Ok(())
}

/// Excitation, dissipation and precompression keys of one chain: one way
/// to give the initial velocities, one prescribed force, one way to give
/// the damping.
fn validate_excitation(common: &ChainCommon, i: usize, n: usize) -> Result<(), SceneError> {
    let key = |k: &str| format!("chains.{i}.{k}");
    if let Some(v) = &common.velocities {
        if v.len() != n {
            return Err(SceneError::new(
                key("velocities"),
                format!("lists {} velocities: the chain has {n} granules", v.len()),
            ));
        }
    }
    let ways = [
        ("velocity", common.velocity != 0.0),
        ("velocities", common.velocities.is_some()),
        ("striker", common.striker.is_some()),
    ];
    let given: Vec<&str> = ways.iter().filter(|w| w.1).map(|w| w.0).collect();
    if given.len() > 1 {
        return Err(SceneError::new(
            key(given[1]),
            format!(
                "give one of velocity, velocities and striker, not {}",
                given.join(" and ")
            ),
        ));
    }
    if common.pulse.is_some() && common.force_table.is_some() {
        return Err(SceneError::new(
            key("force_table"),
            "give either pulse or force_table, not both",
        ));
    }
    match (
        common.damping,
        common.restitution,
        common.restitution_speed,
    ) {
        (Some(_), Some(_), _) => {
            return Err(SceneError::new(
                key("restitution"),
                "give either damping (the Hunt-Crossley alpha) or restitution with restitution_speed, not both",
            ))
        }
        (_, Some(_), None) => {
            return Err(SceneError::new(
                key("restitution_speed"),
                "is required with restitution (the impact speed the coefficient is quoted at)",
            ))
        }
        (_, None, Some(_)) if common.boundary_restitution.is_none() => {
            return Err(SceneError::new(
                key("restitution_speed"),
                "applies only with restitution or boundary_restitution",
            ))
        }
        _ => {}
    }
    if common.boundary_restitution.is_some() && common.restitution_speed.is_none() {
        return Err(SceneError::new(
            key("restitution_speed"),
            "is required with boundary_restitution (the impact speed the coefficient is quoted at)",
        ));
    }
    Ok(())
}

fn validate_contact_point(
    c: &ChainCommon,
    i: usize,
    f: &Flexible,
    b: &BoundarySpec,
) -> Result<(), SceneError> {
    let key = format!("chains.{i}.at");
    let Some(at) = &c.at else { return Ok(()) };
    let dims = b.dims();
    if at.len() != dims {
        return Err(SceneError::new(
            key,
            format!(
                "has {} coordinates: a {} takes {dims}",
                at.len(),
                b.kind().name()
            ),
        ));
    }
    let Some(size) = &f.size else { return Ok(()) };
    let a = match b.load() {
        Some(Load::Disk) => f.patch_radius.unwrap_or(0.0),
        _ => 0.0,
    };
    for (d, (&x, &l)) in at.iter().zip(size).enumerate() {
        // a disk may touch an edge, a point lies strictly inside: the rule
        // the compiler and the kernels take too
        if !crate::medium::inside(x, l, a) {
            let (what, allowed) = if a > 0.0 {
                (
                    format!("the load patch (radius {a}) must lie inside the boundary: allowed [{a}, {}]", l - a),
                    format!("[{a}, {}]", l - a),
                )
            } else {
                (
                    format!("must lie strictly inside the boundary: allowed (0, {l})"),
                    format!("(0, {l})"),
                )
            };
            return Err(
                SceneError::new(format!("chains.{i}.at.{d}"), format!("= {x}: {what}"))
                    .with_value(x.to_string())
                    .with_allowed(allowed),
            );
        }
    }
    Ok(())
}

/// Keys that only one method reads are refused under any other, so that a
/// scene never holds a setting that does nothing.
fn validate_solver(scene: &Scene) -> Result<(), SceneError> {
    let s = &scene.solver;
    let method = scene.method();
    if let Some(m) = s.method {
        if scene.is_response() && m.is_graded() {
            return Err(SceneError::new(
                "solver.method",
                format!("= \"{}\": the graded event mesh takes steps of every length, and a response boundary's kernel exists only at one uniform step; use boundary.representation = \"modes\" with this method, or leave solver.method out (a response boundary is stepped by the iterative scheme)", m.name()),
            )
            .with_allowed("\"iterative\""));
        }
        if scene.is_response() && m != Method::Iterative {
            return Err(SceneError::new(
                "solver.method",
                format!("= \"{}\": a response boundary is stepped by the iterative scheme (velocity Verlet and an implicit contact solve against its kernel); leave solver.method out or set it to \"iterative\"", m.name()),
            )
            .with_allowed("\"iterative\""));
        }
    }
    // boundary damping runs with every modal method; a composition's
    // backward stages are bounded against the damping in
    // `compile::check_backward_growth` (it needs the modes and the step)
    let how = if s.method.is_some() {
        format!("method = \"{}\"", method.name())
    } else {
        format!("the {} preset runs {}", s.accuracy().name(), method.name())
    };
    let only =
        |key: &str, given: bool, methods: &[Method], which: &str| -> Result<(), SceneError> {
            if given && !methods.contains(&method) {
                return Err(SceneError::new(
                    format!("solver.{key}"),
                    format!("applies to {which} only, and {how}"),
                )
                .with_allowed(which.to_string()));
            }
            Ok(())
        };
    only(
        "tolerance",
        s.tolerance.is_some(),
        &[Method::Adaptive],
        "the adaptive method",
    )?;
    only(
        "iteration_tolerance",
        s.iteration_tolerance.is_some(),
        &[Method::Iterative],
        "the iterative method",
    )?;
    only(
        "max_iterations",
        s.max_iterations.is_some(),
        &[Method::Iterative],
        "the iterative method",
    )?;
    only(
        "mollify",
        s.mollify.is_some(),
        &[
            Method::Splitting,
            Method::Splitting4,
            Method::Graded4,
            Method::Graded6,
        ],
        "the splitting and graded methods",
    )?;
    if s.accuracy.is_some() && s.method.is_some() {
        // what a preset chooses: the step (the tolerance for adaptive) and,
        // for a disk load without counts, the modes
        let step_given = if method == Method::Adaptive {
            s.tolerance.is_some()
        } else {
            s.dt.is_some()
        };
        let modes_given = scene
            .boundary
            .flexible()
            .is_none_or(|f| f.modes.is_some() || f.omega_max.is_some());
        if step_given && modes_given {
            return Err(SceneError::new(
                "solver.accuracy",
                "has nothing left to choose: method, step and modes are all given; remove solver.accuracy (or the keys it should choose)",
            ));
        }
    }
    Ok(())
}

fn validate_output(o: &OutputSpec, b: &BoundarySpec) -> Result<(), SceneError> {
    let name = b.kind().name();
    if o.interface == Some(true) && b.kind() == BoundaryKind::Free {
        return Err(SceneError::new(
            "output.interface",
            "a free end has no interface: leave output.interface out",
        ));
    }
    if o.field && b.flexible().is_some_and(|f| f.is_unbounded()) {
        return Err(SceneError::new(
            "output.field",
            "an unbounded boundary has no modes to build field snapshots from: give boundary.size instead of unbounded = true, or set output.field = false",
        ));
    }
    if o.field
        && b.flexible().is_some_and(|f| {
            f.damping_key().is_some() && f.representation() == Representation::Response
        })
    {
        return Err(SceneError::new(
            "output.field",
            "a damped response boundary records no field (its snapshot modes are undamped): use boundary.representation = \"modes\" for field snapshots, or set output.field = false",
        ));
    }
    if o.field && b.flexible().is_none() {
        return Err(SceneError::new(
            "output.field",
            format!("a {name} boundary has no field to record: set output.field = false"),
        ));
    }
    if !o.field {
        for (k, given) in [
            ("field_grid", o.field_grid.is_some()),
            ("field_every", o.field_every.is_some()),
        ] {
            if given {
                return Err(SceneError::new(
                    format!("output.{k}"),
                    "applies only with output.field = true",
                ));
            }
        }
    }
    if let Some(g) = &o.field_grid {
        let dims = b.dims();
        if g.len() != dims {
            return Err(SceneError::new(
                "output.field_grid",
                format!("has {} entries: a {name} takes {dims}", g.len()),
            ));
        }
    }
    Ok(())
}
