//! The scene schema: every key a scene may hold, which boundary or chain
//! kind takes it, its type, range, unit and default - one table that the
//! validator, the key reference (docs/scene.md, generated from it) and the
//! fuzz tests all read, so none of them can drift from the others.
//!
//! Validation walks the scene as a JSON value before any typed
//! deserialisation: every refusal then carries its dotted key (`chains.0.at.1`),
//! the value and what is allowed, and a key that the scene's kind does not
//! take is refused with the keys that kind does take.

use serde_json::{Map, Value};

use crate::error::SceneError;

/// Where a key lives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Section {
    Top,
    Boundary,
    Chain,
    Solver,
    Output,
}

impl Section {
    pub fn name(self) -> &'static str {
        match self {
            Section::Top => "",
            Section::Boundary => "boundary",
            Section::Chain => "chains.N",
            Section::Solver => "solver",
            Section::Output => "output",
        }
    }
}

/// The value a key holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ty {
    /// A finite number in a range; integers are accepted.
    Float(Range),
    /// An integer from `lo` to `hi` (an integral float such as 20.0 is accepted).
    Int(i64, i64),
    Bool,
    Str(&'static [&'static str]),
    /// A string without a fixed set of values.
    Text,
    /// A list of numbers, each in the range; its length is checked by the
    /// cross-key rules (it depends on the boundary or the chain).
    Floats(Range),
    Ints(i64, i64),
    /// An inline table of named numbers, every field required, each in its
    /// range (`pulse = { amplitude, duration }`).
    Record(&'static [(&'static str, Range)]),
    /// A list of [x, y] pairs, x in the first range and increasing, y in the
    /// second (`force_table = [[t, F], ...]`).
    Pairs(Range, Range),
    /// A sub-table (`boundary`, `solver`, `output`) or the chain list.
    Table,
    Tables,
}

/// A range of finite numbers: lower bound (inclusive or not), upper bound
/// (inclusive).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub lo_open: bool,
    pub hi: f64,
}

/// Numbers larger than this overflow the energies (squares of 1e154 and
/// more are infinite), so no physical input may exceed it.
pub const HUGE: f64 = 1e100;

pub const POSITIVE: Range = Range {
    lo: 0.0,
    lo_open: true,
    hi: HUGE,
};
pub const NONNEGATIVE: Range = Range {
    lo: 0.0,
    lo_open: false,
    hi: HUGE,
};
pub const POISSON: Range = Range {
    lo: -1.0,
    lo_open: true,
    hi: 0.4999999,
};
pub const MASS_RATIO: Range = Range {
    lo: 0.0,
    lo_open: true,
    hi: 1.0,
};
/// Local tolerances below ~1e-13 cannot be met in double precision: the
/// adaptive step would shrink without end.
pub const TOLERANCE: Range = Range {
    lo: 1e-13,
    lo_open: false,
    hi: 1e-1,
};
pub const ITERATION_TOLERANCE: Range = Range {
    lo: 1e-15,
    lo_open: false,
    hi: 1e-2,
};
pub const ANY_COORDINATE: Range = Range {
    lo: -HUGE,
    lo_open: false,
    hi: HUGE,
};
/// Hunt-Crossley is a law for moderate dissipation; below e ~ 0.1 an
/// impact barely ends (the conversion's impact takes ever longer).
pub const RESTITUTION: Range = Range {
    lo: 0.1,
    lo_open: false,
    hi: 1.0,
};
const STRIKER: &[(&str, Range)] = &[("mass", POSITIVE), ("velocity", NONNEGATIVE)];
const PULSE: &[(&str, Range)] = &[("amplitude", ANY_COORDINATE), ("duration", POSITIVE)];

impl Range {
    pub fn contains(&self, x: f64) -> bool {
        x.is_finite()
            && (if self.lo_open {
                x > self.lo
            } else {
                x >= self.lo
            })
            && x <= self.hi
    }
    pub fn describe(&self) -> String {
        match (self.lo, self.lo_open, self.hi) {
            (lo, true, hi) if lo == 0.0 && hi == HUGE => {
                "a finite number > 0 (at most 1e100)".into()
            }
            (lo, false, hi) if lo == 0.0 && hi == HUGE => {
                "a finite number >= 0 (at most 1e100)".into()
            }
            (lo, true, hi) => format!("a number in ({lo}, {hi}]"),
            (lo, false, hi) => format!("a number in [{lo:e}, {hi:e}]"),
        }
    }
}

/// Which scenes a key applies to besides its kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Units {
    Any,
    /// Material keys: only in `units = "si"` scenes.
    Si,
}

#[derive(Debug, Clone, Copy)]
pub struct Key {
    pub section: Section,
    pub name: &'static str,
    pub ty: Ty,
    /// The boundary kinds (Boundary, and chain keys that depend on the
    /// boundary) or chain kinds (Chain) that take the key; empty = all.
    pub kinds: &'static [&'static str],
    /// For chain keys: the boundary kinds whose chains take it; empty = all.
    pub boundaries: &'static [&'static str],
    pub units: Units,
    /// Unit in SI scenes ("" for dimensionless or not a quantity); scaled
    /// scenes take every quantity in scaled units.
    pub si_unit: &'static str,
    pub default: &'static str,
    pub doc: &'static str,
}

const FLEXIBLE: &[&str] = &["membrane", "plate", "string"];
const TOUCHED: &[&str] = &["membrane", "plate", "string", "wall"];
const BY_NUMBERS_OR_MATERIAL: &[&str] = &["dimer", "homogeneous"];

const fn key(section: Section, name: &'static str, ty: Ty, doc: &'static str) -> Key {
    Key {
        section,
        name,
        ty,
        kinds: &[],
        boundaries: &[],
        units: Units::Any,
        si_unit: "",
        default: "",
        doc,
    }
}

impl Key {
    const fn kinds(mut self, k: &'static [&'static str]) -> Key {
        self.kinds = k;
        self
    }
    const fn on(mut self, b: &'static [&'static str]) -> Key {
        self.boundaries = b;
        self
    }
    const fn si(mut self) -> Key {
        self.units = Units::Si;
        self
    }
    const fn unit(mut self, u: &'static str) -> Key {
        self.si_unit = u;
        self
    }
    const fn default(mut self, d: &'static str) -> Key {
        self.default = d;
        self
    }
}

use Section::{Boundary as B, Chain as C, Output as O, Solver as S, Top as T};

pub const BOUNDARY_KINDS: &[&str] = &["membrane", "plate", "string", "wall", "free"];
pub const CHAIN_KINDS: &[&str] = &["dimer", "homogeneous", "custom"];
pub const METHODS: &[&str] = &[
    "iterative",
    "splitting",
    "splitting4",
    "adaptive",
    "graded4",
    "graded6",
];

/// Every key of a scene.
pub const KEYS: &[Key] = &[
    key(
        T,
        "units",
        Ty::Str(&["scaled", "si"]),
        "unit system of every number in the scene: scaled (see docs/model.md, Units) or SI",
    )
    .default("\"scaled\""),
    key(T, "t_end", Ty::Float(POSITIVE), "duration of the run").unit("s"),
    key(T, "name", Ty::Text, "a label carried into the summary"),
    key(T, "boundary", Ty::Table, "what the last granule of every chain presses on").default("a free end"),
    key(T, "chains", Ty::Tables, "the granular chains, one [[chains]] table each (at least one)"),
    key(T, "solver", Ty::Table, "how the scene is integrated"),
    key(T, "output", Ty::Table, "what is recorded"),
    // boundary
    key(B, "kind", Ty::Str(BOUNDARY_KINDS), "the boundary: a membrane, a plate, a string, a rigid wall or nothing (free end)").default("\"free\""),
    key(
        B,
        "size",
        Ty::Floats(POSITIVE),
        "[Lx, Ly] of the rectangle (membrane, plate) or [L] (string); edges fixed (membrane, string) or simply supported (plate)",
    )
    .kinds(FLEXIBLE)
    .unit("m"),
    key(B, "density", Ty::Float(POSITIVE), "areal density rho (membrane), rho h (plate) or line density (string)")
        .kinds(FLEXIBLE)
        .unit("kg/m^2 (string: kg/m)"),
    key(B, "tension", Ty::Float(POSITIVE), "tension T per unit length (membrane) or total (string)")
        .kinds(&["membrane", "string"])
        .unit("N/m (string: N)"),
    key(B, "bending_stiffness", Ty::Float(POSITIVE), "bending stiffness D of the plate").kinds(&["plate"]).unit("N m"),
    key(B, "foundation", Ty::Float(NONNEGATIVE), "Winkler foundation stiffness k_f")
        .kinds(FLEXIBLE)
        .unit("N/m^3 (string: N/m^2)")
        .default("0"),
    key(
        B,
        "modes",
        Ty::Ints(1, 1_000_000),
        "mode counts [m_max, n_max] ([n_max] on a string), at most 4e6 in all; or give omega_max, or leave both to the accuracy preset (any load on a plate or string, a disk load on a membrane)",
    )
    .kinds(FLEXIBLE),
    key(B, "omega_max", Ty::Float(POSITIVE), "keep the modes with omega <= omega_max (instead of modes)")
        .kinds(FLEXIBLE)
        .unit("rad/s"),
    key(
        B,
        "load",
        Ty::Str(&["disk", "point"]),
        "contact load model: averaged over a disk (segment on a string) of radius patch_radius, or a point force",
    )
    .kinds(FLEXIBLE)
    .default("\"disk\" (string: \"point\")"),
    key(
        B,
        "patch_radius",
        Ty::Float(POSITIVE),
        "radius a of the contact disk (half-width on a string); required for a disk load in scaled scenes, else the Hertz contact radius",
    )
    .kinds(FLEXIBLE)
    .unit("m"),
    key(
        B,
        "youngs_modulus",
        Ty::Float(POSITIVE),
        "Young's modulus of the boundary material, for the sphere-on-flat Hertz constant of the last granule",
    )
    .kinds(TOUCHED)
    .si()
    .unit("Pa"),
    key(B, "poisson_ratio", Ty::Float(POISSON), "Poisson's ratio of the boundary material (with youngs_modulus)")
        .kinds(TOUCHED)
        .si(),
    key(
        B,
        "representation",
        Ty::Str(&["modes", "response"]),
        "how the boundary is integrated: a truncated sum of modes, or its contact responses (an exact convolution, no mode truncation; docs/numerics.md, Accuracy presets)",
    )
    .kinds(FLEXIBLE)
    .default("the preset's choice: \"response\" when neither solver.method nor a mode key (modes, omega_max, drop_unexcited, merge_degenerate) is given and the response path takes the scene, else \"modes\" (the summary's representation_choice says which and why)"),
    key(
        B,
        "kernel",
        Ty::Str(&["exact", "modes"]),
        "contact responses in closed form (infinite medium plus the edge images that return before t_end), or summed from the mode set a modal run would keep; representation = \"response\" only",
    )
    .kinds(FLEXIBLE)
    .default("\"exact\", or \"modes\" when the boundary is damped per frequency (damping_ratio, rayleigh beta > 0) or is a damped plate (the summary's representation_choice says so)"),
    key(
        B,
        "unbounded",
        Ty::Bool,
        "an infinite membrane, plate or string: no size, no edges, contact points relative to any origin; runs on the response path with the exact kernel (implied when representation is not given)",
    )
    .kinds(FLEXIBLE)
    .default("false"),
    key(
        B,
        "drop_unexcited",
        Ty::Bool,
        "leave out modes that no contact excites (false keeps the full rectangle of counts, for checks)",
    )
    .kinds(FLEXIBLE)
    .default("true"),
    key(
        B,
        "merge_degenerate",
        Ty::Bool,
        "fold modes of equal frequency and parallel contact participation into one when no field is recorded (exact for contact quantities)",
    )
    .kinds(FLEXIBLE)
    .default("true"),
    key(
        B,
        "damping_ratio",
        Ty::Float(NONNEGATIVE),
        "modal damping ratio zeta of every mode, q'' + 2 zeta w q' + w^2 q = f/M; added to rayleigh and foundation_damping (docs/model.md, Boundary dissipation); on a response boundary its kernel, left open, is summed from modes (the exact kernel takes a uniform rate only)",
    )
    .kinds(FLEXIBLE)
    .default("0 (undamped)"),
    key(
        B,
        "rayleigh",
        Ty::Floats(NONNEGATIVE),
        "[alpha, beta]: Rayleigh damping, zeta_n = alpha/(2 w_n) + beta w_n/2 (mass- and stiffness-proportional); beta > 0 on a response boundary sums its kernel, left open, from modes (alpha is a uniform rate, which the exact kernel takes)",
    )
    .kinds(FLEXIBLE)
    .unit("1/s, s")
    .default("none"),
    key(
        B,
        "foundation_damping",
        Ty::Float(NONNEGATIVE),
        "viscous Winkler foundation c_f (pressure per unit velocity): modal damping 2 zeta_n w_n = c_f / density, a uniform rate (every representation and kernel but the exact plate kernel)",
    )
    .kinds(FLEXIBLE)
    .unit("N s/m^3 (string: N s/m^2)")
    .default("0"),
    // chains
    key(C, "kind", Ty::Str(CHAIN_KINDS), "a dimer (alternating heavy and light), homogeneous, or custom (masses listed) chain").default("\"dimer\""),
    key(C, "granules", Ty::Int(1, 10_000_000), "number of granules N (custom chains: optional, must equal the number of masses)").kinds(&["dimer", "homogeneous", "custom"]),
    key(C, "mass_ratio", Ty::Float(MASS_RATIO), "eps = m_light / m_heavy").kinds(&["dimer"]),
    key(C, "first", Ty::Str(&["heavy", "light"]), "which kind of granule is struck (granule 0)")
        .kinds(&["dimer"])
        .default("\"heavy\""),
    key(C, "heavy_mass", Ty::Float(POSITIVE), "mass of a heavy (dimer) or of every (homogeneous) granule")
        .kinds(BY_NUMBERS_OR_MATERIAL)
        .unit("kg")
        .default("1 (scaled)"),
    key(C, "masses", Ty::Floats(POSITIVE), "one mass per granule, struck granule first").kinds(&["custom"]).unit("kg"),
    key(C, "stiffness", Ty::Float(POSITIVE), "Hertz constant k of the inter-granule contacts, F = k d^(3/2)")
        .unit("N/m^1.5")
        .default("1 (scaled)"),
    key(C, "boundary_stiffness", Ty::Float(POSITIVE), "Hertz constant of the contact between the last granule and the boundary")
        .on(TOUCHED)
        .unit("N/m^1.5")
        .default("stiffness"),
    key(
        C,
        "at",
        Ty::Floats(ANY_COORDINATE),
        "contact point on the boundary, [x, y] ([x] on a string), from the corner (an end) of a finite boundary, from any origin of an unbounded one",
    )
    .on(FLEXIBLE)
    .unit("m")
    .default("the centre (unbounded: the origin)"),
    key(C, "velocity", Ty::Float(NONNEGATIVE), "impact velocity of granule 0, towards the boundary (0: an unexcited chain)")
        .unit("m/s")
        .default("0"),
    key(C, "gaps", Ty::Floats(NONNEGATIVE), "initial gaps of the N-1 inter-granule contacts").unit("m").default("none"),
    key(C, "boundary_gap", Ty::Float(NONNEGATIVE), "initial gap between the last granule and the boundary")
        .on(TOUCHED)
        .unit("m")
        .default("0"),
    key(
        C,
        "velocities",
        Ty::Floats(ANY_COORDINATE),
        "initial velocity of every granule, granule 0 first, positive towards the boundary (instead of velocity)",
    )
    .unit("m/s")
    .default("none"),
    key(
        C,
        "striker",
        Ty::Record(STRIKER),
        "{ mass, velocity }: an extra granule in front of granule 0 (it becomes granule 0 of the tables), in Hertz contact with it at the chain's first contact constant, struck at velocity (instead of velocity)",
    )
    .unit("kg, m/s")
    .default("none"),
    key(
        C,
        "pulse",
        Ty::Record(PULSE),
        "{ amplitude, duration }: a half-sine force F = amplitude sin(pi t / duration), 0 <= t <= duration, on granule 0 towards the boundary",
    )
    .unit("N, s")
    .default("none"),
    key(
        C,
        "force_table",
        Ty::Pairs(NONNEGATIVE, ANY_COORDINATE),
        "[[t, F], ...]: a force on granule 0 towards the boundary, linear between the points (times increasing), 0 before the first and after the last",
    )
    .unit("s, N")
    .default("none"),
    key(
        C,
        "damping",
        Ty::Float(NONNEGATIVE),
        "Hunt-Crossley constant alpha of every contact of the chain, F = k d^(3/2) (1 + (3/2) alpha d'), F >= 0 (or give restitution)",
    )
    .unit("s/m")
    .default("0 (elastic)"),
    key(
        C,
        "restitution",
        Ty::Float(RESTITUTION),
        "coefficient of restitution e of the chain's contacts at restitution_speed, converted to the Hunt-Crossley alpha (docs/model.md)",
    )
    .default("1 (elastic)"),
    key(
        C,
        "boundary_restitution",
        Ty::Float(RESTITUTION),
        "coefficient of restitution of the chain's contact with the boundary (wall, membrane, plate, string) at restitution_speed; 1 keeps that contact elastic",
    )
    .default("the chain's law (restitution or damping)"),
    key(C, "restitution_speed", Ty::Float(POSITIVE), "the impact speed that restitution and boundary_restitution are quoted at (required with either)")
        .unit("m/s"),
    key(
        C,
        "precompression",
        Ty::Float(NONNEGATIVE),
        "static force F0 pushing granule 0 towards the boundary: the run starts from the static equilibrium under it (overlaps (F0/k)^(2/3), a flexible boundary at its static deflection: its modes', or a response boundary's static compliance), u measured from it; an unbounded response boundary needs a foundation (else it has no static deflection)",
    )
    .on(TOUCHED)
    .unit("N")
    .default("0"),
    key(
        C,
        "radius",
        Ty::Float(POSITIVE),
        "radius of a heavy (or every) granule, for masses and Hertz constants from the material",
    )
    .kinds(BY_NUMBERS_OR_MATERIAL)
    .si()
    .unit("m"),
    key(C, "density", Ty::Float(POSITIVE), "density of the heavy (or every) granule material")
        .kinds(BY_NUMBERS_OR_MATERIAL)
        .si()
        .unit("kg/m^3"),
    key(C, "youngs_modulus", Ty::Float(POSITIVE), "Young's modulus of the heavy (or every) granule material")
        .kinds(BY_NUMBERS_OR_MATERIAL)
        .si()
        .unit("Pa"),
    key(C, "poisson_ratio", Ty::Float(POISSON), "Poisson's ratio of the heavy (or every) granule material")
        .kinds(BY_NUMBERS_OR_MATERIAL)
        .si(),
    key(C, "light_radius", Ty::Float(POSITIVE), "radius of a light granule")
        .kinds(&["dimer"])
        .si()
        .unit("m")
        .default("radius"),
    key(C, "light_density", Ty::Float(POSITIVE), "density of the light granule material")
        .kinds(&["dimer"])
        .si()
        .unit("kg/m^3")
        .default("density"),
    key(C, "light_youngs_modulus", Ty::Float(POSITIVE), "Young's modulus of the light granule material")
        .kinds(&["dimer"])
        .si()
        .unit("Pa")
        .default("youngs_modulus"),
    key(C, "light_poisson_ratio", Ty::Float(POISSON), "Poisson's ratio of the light granule material")
        .kinds(&["dimer"])
        .si()
        .default("poisson_ratio"),
    // solver
    key(
        S,
        "accuracy",
        Ty::Str(&["fast", "balanced", "reference"]),
        "a measured preset of representation, method, step and modes (docs/numerics.md, Accuracy presets); on a response boundary, and on modes it steps with iterative, balanced and reference extrapolate from two steps and report their error estimates; keys given explicitly override it",
    )
    .default("\"balanced\""),
    key(S, "method", Ty::Str(METHODS), "the integration scheme (docs/numerics.md)").default("the preset's"),
    key(S, "dt", Ty::Float(POSITIVE), "time step (adaptive: the largest step; graded4/graded6: the nominal step, shortened near contact events)").unit("s").default("the preset's"),
    key(S, "tolerance", Ty::Float(TOLERANCE), "local error tolerance of the adaptive method, per fastest contact time (the global error follows it with slope ~1; scenes with contact damping or a drive: per step of splitting4)").default("1e-8 (reference preset: 1e-10)"),
    key(
        S,
        "iteration_tolerance",
        Ty::Float(ITERATION_TOLERANCE),
        "relative residual of the implicit contact solve (iterative method)",
    )
    .default("1e-12"),
    key(S, "max_iterations", Ty::Int(1, 10_000), "iteration limit of the implicit contact solve (iterative method)").default("50"),
    key(
        S,
        "mollify",
        Ty::Bool,
        "filter modes with omega dt ~ pi out of the contact coupling (splitting and graded methods, dt the nominal step: no impulse-method resonance)",
    )
    .default("true"),
    key(S, "threads", Ty::Int(1, 4096), "threads inside one run: the modal pass is split over them when the boundary keeps at least 65,536 modes (results do not depend on the count); a sweep runs its points on one thread each unless this is given").default("all cores"),
    key(S, "max_energy_error", Ty::Float(POSITIVE), "a run whose relative energy error exceeds this stops with an error").default("0.1"),
    // output
    key(O, "every", Ty::Int(1, 1_000_000_000_000), "keep every n-th step in the time series (adaptive and graded methods: the first step past each n nominal steps dt, an even grid in time)").default("10"),
    key(O, "energy", Ty::Bool, "the energy table").default("true"),
    key(O, "interface", Ty::Bool, "the per-chain interface table (not on a free end)").default("true (false on a free end)"),
    key(O, "granules", Ty::Bool, "the per-granule table (u, v, force)").default("false"),
    key(O, "field", Ty::Bool, "boundary field snapshots w(x, y, t) (flexible boundaries)").default("false"),
    key(O, "field_grid", Ty::Ints(2, 4096), "grid of the field snapshots, [nx, ny] ([nx] on a string); with field = true").default("[64, 64]"),
    key(O, "field_every", Ty::Int(1, 1_000_000_000_000), "steps between field snapshots (adaptive and graded methods: nominal steps dt, as for every); with field = true").default("100"),
    key(O, "breather_granules", Ty::Int(1, 10_000_000), "n_b of the breather metrics: the last n_b granules of each chain").default("4"),
    key(
        O,
        "checkpoint_every",
        Ty::Int(1, 1_000_000_000_000),
        "steps between checkpoints of a run written to a folder (granrs run --out, granrs.simulate(..., out=)); granrs run --resume DIR continues from the last one",
    )
    .default("none"),
    key(
        O,
        "max_memory",
        Ty::Float(POSITIVE),
        "largest memory a run may plan for its modes, kernels and in-memory tables; a plan above it is refused before the run",
    )
    .unit("bytes")
    .default("4e9"),
];

pub const DEFAULT_MAX_MEMORY: f64 = 4e9;

/// Keys a kind cannot do without (the rules between keys in `scene.rs`
/// require the rest, such as a membrane's tension).
const REQUIRED: &[(Section, &str, &str)] = &[
    (Section::Boundary, "membrane", "density"),
    (Section::Boundary, "plate", "density"),
    (Section::Boundary, "string", "density"),
    (Section::Chain, "dimer", "granules"),
    (Section::Chain, "homogeneous", "granules"),
    (Section::Chain, "custom", "masses"),
];

fn require_keys(
    path: &str,
    section: Section,
    kind: &str,
    table: &Map<String, Value>,
) -> Result<(), SceneError> {
    for (_, _, name) in REQUIRED
        .iter()
        .filter(|(s, k, _)| *s == section && *k == kind)
    {
        if !table.contains_key(*name) {
            return Err(SceneError::new(
                dotted(path, name),
                format!("is required for a {kind}"),
            ));
        }
    }
    Ok(())
}

pub fn lookup(section: Section, name: &str) -> Option<&'static Key> {
    KEYS.iter().find(|k| k.section == section && k.name == name)
}

/// The keys a kind takes in a section, for messages ("a wall takes: ...").
fn taken(section: Section, kind: Option<&str>, boundary: &str, si: bool) -> Vec<&'static str> {
    KEYS.iter()
        .filter(|k| {
            k.section == section && applies(k, kind, boundary) && (si || k.units == Units::Any)
        })
        .map(|k| k.name)
        .collect()
}

fn applies(k: &Key, kind: Option<&str>, boundary: &str) -> bool {
    let kind_ok = match (k.section, kind) {
        (Section::Boundary, _) => k.kinds.is_empty() || k.kinds.contains(&boundary),
        (Section::Chain, Some(kind)) => k.kinds.is_empty() || k.kinds.contains(&kind),
        _ => true,
    };
    let boundary_ok = k.boundaries.is_empty() || k.boundaries.contains(&boundary);
    kind_ok && boundary_ok
}

/// Remove the keys that the scene's boundary kind does not take - boundary
/// keys of another kind, chain and output keys of other boundaries - and
/// return them as dotted keys, in scene order: what a sweep over
/// `boundary.kind` drops at a point whose kind does not take them. Keys a
/// chain kind does not take stay (they are not the boundary's to drop).
pub fn drop_inapplicable(scene: &mut Value) -> Vec<String> {
    let mut dropped = Vec::new();
    let Some(top) = scene.as_object_mut() else {
        return dropped;
    };
    let boundary = match top
        .get("boundary")
        .and_then(|b| b.get("kind"))
        .and_then(Value::as_str)
    {
        Some(k) if BOUNDARY_KINDS.contains(&k) => k.to_string(),
        Some(_) => return dropped,
        None => "free".to_string(),
    };
    let mut sweep = |path: String, section: Section, table: &mut Value| {
        let Some(table) = table.as_object_mut() else {
            return;
        };
        table.retain(|name, _| {
            let keep = lookup(section, name).is_none_or(|k| {
                let kind_ok = section != Section::Boundary
                    || k.kinds.is_empty()
                    || k.kinds.contains(&boundary.as_str());
                kind_ok && (k.boundaries.is_empty() || k.boundaries.contains(&boundary.as_str()))
            });
            if !keep {
                dropped.push(dotted(&path, name));
            }
            keep
        });
    };
    if let Some(b) = top.get_mut("boundary") {
        sweep("boundary".into(), Section::Boundary, b);
    }
    if let Some(Value::Array(chains)) = top.get_mut("chains") {
        for (i, c) in chains.iter_mut().enumerate() {
            sweep(format!("chains.{i}"), Section::Chain, c);
        }
    }
    for (name, section) in [("solver", Section::Solver), ("output", Section::Output)] {
        if let Some(t) = top.get_mut(name) {
            sweep(name.into(), section, t);
        }
    }
    // a free end has no interface table (scene.rs refuses asking for one)
    if boundary == "free" {
        if let Some(Value::Object(o)) = top.get_mut("output") {
            if o.remove("interface").is_some() {
                dropped.push("output.interface".into());
            }
        }
    }
    dropped
}

fn join(keys: &[&str]) -> String {
    keys.iter()
        .map(|k| format!("`{k}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn dotted(path: &str, name: &str) -> String {
    if path.is_empty() {
        name.to_string()
    } else {
        format!("{path}.{name}")
    }
}

/// The value as the user would write it, for messages.
pub fn show(v: &Value) -> String {
    match v {
        Value::String(s) => format!("\"{s}\""),
        other => {
            let s = other.to_string();
            if s.len() > 60 {
                format!("{}...", &s[..57])
            } else {
                s
            }
        }
    }
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "nothing",
        Value::Bool(_) => "a boolean",
        Value::Number(n) if n.is_f64() => "a float",
        Value::Number(_) => "an integer",
        Value::String(_) => "a string",
        Value::Array(_) => "a list",
        Value::Object(_) => "a table",
    }
}

fn wrong_type(key: String, v: &Value, expected: &str) -> SceneError {
    SceneError::new(
        key,
        format!(
            "invalid type: {} {}, expected {expected}",
            type_name(v),
            show(v)
        ),
    )
    .with_value(show(v))
    .with_allowed(expected)
}

fn as_int(v: &Value) -> Option<i64> {
    match v {
        Value::Number(n) => n.as_i64().or_else(|| {
            n.as_f64()
                .filter(|x| x.fract() == 0.0 && x.abs() < 9e15)
                .map(|x| x as i64)
        }),
        _ => None,
    }
}

fn check_float(key: &str, v: &Value, r: &Range) -> Result<(), SceneError> {
    let Some(x) = v.as_f64() else {
        return Err(wrong_type(key.into(), v, "a number"));
    };
    if !r.contains(x) {
        return Err(
            SceneError::new(key, format!("= {}: must be {}", show(v), r.describe()))
                .with_value(show(v))
                .with_allowed(r.describe()),
        );
    }
    Ok(())
}

fn check_int(key: &str, v: &Value, lo: i64, hi: i64) -> Result<(), SceneError> {
    let Some(n) = as_int(v) else {
        return Err(wrong_type(key.into(), v, "an integer"));
    };
    if !(lo..=hi).contains(&n) {
        let allowed = format!("an integer from {lo} to {hi}");
        return Err(SceneError::new(key, format!("= {n}: must be {allowed}"))
            .with_value(n.to_string())
            .with_allowed(allowed));
    }
    Ok(())
}

/// Check one value against its key's type.
pub fn check_value(key: &str, k: &Key, v: &Value) -> Result<(), SceneError> {
    match k.ty {
        Ty::Float(r) => check_float(key, v, &r),
        Ty::Int(lo, hi) => check_int(key, v, lo, hi),
        Ty::Bool => v
            .as_bool()
            .map(|_| ())
            .ok_or_else(|| wrong_type(key.into(), v, "true or false")),
        Ty::Text => v
            .as_str()
            .map(|_| ())
            .ok_or_else(|| wrong_type(key.into(), v, "a string")),
        Ty::Str(names) => {
            let Some(s) = v.as_str() else {
                return Err(wrong_type(
                    key.into(),
                    v,
                    &format!("one of {}", join(names)),
                ));
            };
            if names.contains(&s) {
                Ok(())
            } else {
                Err(SceneError::new(
                    key,
                    format!("unknown variant `{s}`, expected one of {}", join(names)),
                )
                .with_value(show(v))
                .with_allowed(names.join(", ")))
            }
        }
        Ty::Floats(_) | Ty::Ints(_, _) if !v.is_array() => Err(wrong_type(key.into(), v, "a list")),
        Ty::Floats(r) => {
            for (i, x) in v.as_array().into_iter().flatten().enumerate() {
                check_float(&format!("{key}.{i}"), x, &r)?;
            }
            Ok(())
        }
        Ty::Ints(lo, hi) => {
            for (i, x) in v.as_array().into_iter().flatten().enumerate() {
                check_int(&format!("{key}.{i}"), x, lo, hi)?;
            }
            Ok(())
        }
        Ty::Record(fields) => {
            let Some(t) = v.as_object() else {
                return Err(wrong_type(key.into(), v, "a table of numbers"));
            };
            for name in t.keys() {
                if !fields.iter().any(|(f, _)| f == name) {
                    let names: Vec<&str> = fields.iter().map(|(f, _)| *f).collect();
                    return Err(SceneError::new(
                        format!("{key}.{name}"),
                        format!("unknown field `{name}`, expected {}", join(&names)),
                    )
                    .with_allowed(names.join(", ")));
                }
            }
            for (name, r) in fields {
                match t.get(*name) {
                    Some(x) => check_float(&format!("{key}.{name}"), x, r)?,
                    None => {
                        return Err(SceneError::new(
                            format!("{key}.{name}"),
                            format!("is required in {key}"),
                        ))
                    }
                }
            }
            Ok(())
        }
        Ty::Pairs(rx, ry) => {
            let Some(rows) = v.as_array() else {
                return Err(wrong_type(key.into(), v, "a list of [x, y] pairs"));
            };
            if rows.is_empty() {
                return Err(SceneError::new(key, "must list at least one [t, F] pair"));
            }
            let mut prev = f64::NEG_INFINITY;
            for (i, row) in rows.iter().enumerate() {
                let k = format!("{key}.{i}");
                match row.as_array().map(|r| r.as_slice()) {
                    Some([x, y]) => {
                        check_float(&format!("{k}.0"), x, &rx)?;
                        check_float(&format!("{k}.1"), y, &ry)?;
                        let x = x.as_f64().expect("checked");
                        if x <= prev {
                            return Err(SceneError::new(
                                format!("{k}.0"),
                                "times must increase from one pair to the next",
                            ));
                        }
                        prev = x;
                    }
                    _ => return Err(wrong_type(k, row, "a pair [x, y]")),
                }
            }
            Ok(())
        }
        Ty::Table => v
            .as_object()
            .map(|_| ())
            .ok_or_else(|| wrong_type(key.into(), v, "a table")),
        Ty::Tables => match v.as_array() {
            Some(a) if a.iter().all(Value::is_object) => Ok(()),
            _ => Err(wrong_type(key.into(), v, "a list of tables ([[chains]])")),
        },
    }
}

/// Check every key of one table: known, applicable to the kind and the
/// units, and of the right type and range.
fn check_table(
    path: &str,
    section: Section,
    table: &Map<String, Value>,
    kind: Option<&str>,
    boundary: &str,
    si: bool,
) -> Result<(), SceneError> {
    for (name, v) in table {
        let key = dotted(path, name);
        let Some(k) = lookup(section, name) else {
            let expected = taken(section, kind, boundary, si);
            return Err(SceneError::new(
                key,
                format!(
                    "unknown field `{name}`, expected one of {}",
                    join(&expected)
                ),
            )
            .with_allowed(expected.join(", ")));
        };
        if !applies(k, kind, boundary) {
            let (what, expected) = match section {
                Section::Chain if !k.kinds.is_empty() && !k.kinds.contains(&kind.unwrap_or("")) => {
                    (
                        format!("a {} chain", kind.unwrap_or("")),
                        taken(section, kind, boundary, si),
                    )
                }
                Section::Chain => (
                    format!("a chain on a {boundary} boundary"),
                    taken(section, kind, boundary, si),
                ),
                _ => (
                    format!("a {boundary} boundary"),
                    taken(section, kind, boundary, si),
                ),
            };
            return Err(SceneError::new(
                key,
                format!("does not apply to {what}, which takes {}", join(&expected)),
            )
            .with_value(show(v))
            .with_allowed(expected.join(", ")));
        }
        if k.units == Units::Si && !si {
            return Err(SceneError::new(
                key,
                "is a material property, for SI scenes only (units = \"si\")",
            )
            .with_value(show(v)));
        }
        check_value(&key, k, v)?;
    }
    Ok(())
}

fn kind_of<'a>(
    table: &'a Map<String, Value>,
    path: &str,
    section: Section,
    default: &'static str,
) -> Result<&'a str, SceneError> {
    match table.get("kind") {
        None => Ok(default),
        Some(v) => {
            check_value(
                &dotted(path, "kind"),
                lookup(section, "kind").expect("kind is a key"),
                v,
            )?;
            Ok(v.as_str().expect("checked"))
        }
    }
}

/// Validate a scene value key by key; the typed scene is deserialised from
/// it afterwards, so every type error is caught here with its key. Fills in
/// the default kinds, so that the tagged enums always see a tag.
pub fn check(scene: &mut Value) -> Result<(), SceneError> {
    let Some(top) = scene.as_object_mut() else {
        return Err(SceneError::new(
            "",
            format!("a scene is a table of keys, not {}", type_name(scene)),
        ));
    };
    let si = match top.get("units") {
        Some(v) => {
            check_value("units", lookup(Section::Top, "units").expect("key"), v)?;
            v.as_str() == Some("si")
        }
        None => false,
    };
    // the boundary kind first: chain keys depend on it
    let empty = Map::new();
    let boundary_kind = match top.get("boundary") {
        Some(Value::Object(b)) => kind_of(b, "boundary", Section::Boundary, "free")?.to_string(),
        Some(v) => return Err(wrong_type("boundary".into(), v, "a table")),
        None => "free".to_string(),
    };
    check_table("", Section::Top, top, None, &boundary_kind, si)?;
    if !top.contains_key("t_end") {
        return Err(SceneError::new(
            "t_end",
            "missing field `t_end`: the duration of the run is required",
        ));
    }
    let b = top
        .get("boundary")
        .and_then(Value::as_object)
        .unwrap_or(&empty);
    check_table("boundary", Section::Boundary, b, None, &boundary_kind, si)?;
    require_keys("boundary", Section::Boundary, &boundary_kind, b)?;
    let Some(chains) = top.get("chains").and_then(Value::as_array) else {
        return Err(SceneError::new(
            "chains",
            "missing field `chains`: at least one [[chains]] entry is required",
        ));
    };
    if chains.is_empty() {
        return Err(SceneError::new(
            "chains",
            "at least one [[chains]] entry is required",
        ));
    }
    let mut chain_kinds = Vec::new();
    for (i, c) in chains.iter().enumerate() {
        let c = c.as_object().expect("checked as tables");
        let path = format!("chains.{i}");
        let kind = kind_of(c, &path, Section::Chain, "dimer")?;
        check_table(&path, Section::Chain, c, Some(kind), &boundary_kind, si)?;
        require_keys(&path, Section::Chain, kind, c)?;
        chain_kinds.push(kind.to_string());
    }
    for (section, name) in [(Section::Solver, "solver"), (Section::Output, "output")] {
        if let Some(t) = top.get(name).and_then(Value::as_object) {
            check_table(name, section, t, None, &boundary_kind, si)?;
        }
    }
    // tags for the typed scene
    let b = top
        .entry("boundary")
        .or_insert_with(|| Value::Object(Map::new()));
    b.as_object_mut()
        .expect("checked")
        .entry("kind")
        .or_insert_with(|| Value::String(boundary_kind.clone()));
    for (c, kind) in top
        .get_mut("chains")
        .and_then(Value::as_array_mut)
        .expect("checked")
        .iter_mut()
        .zip(chain_kinds)
    {
        c.as_object_mut()
            .expect("checked")
            .entry("kind")
            .or_insert(Value::String(kind));
    }
    Ok(())
}

/// docs/scene.md's key tables, generated from `KEYS` (a test keeps the
/// committed page equal to this).
pub fn reference_markdown() -> String {
    let mut out = String::new();
    for (section, title) in [
        (Section::Top, "Top level"),
        (Section::Boundary, "`[boundary]`"),
        (Section::Chain, "`[[chains]]`"),
        (Section::Solver, "`[solver]`"),
        (Section::Output, "`[output]`"),
    ] {
        out.push_str(&format!(
            "### {title}\n\n| key | type and range | SI unit | default | taken by | meaning |\n|---|---|---|---|---|---|\n"
        ));
        for k in KEYS.iter().filter(|k| k.section == section) {
            let ty = match k.ty {
                Ty::Float(r) => r.describe(),
                Ty::Int(lo, hi) => format!("integer {lo}..{hi}"),
                Ty::Bool => "true / false".into(),
                Ty::Str(names) => names
                    .iter()
                    .map(|n| format!("\"{n}\""))
                    .collect::<Vec<_>>()
                    .join(" / "),
                Ty::Text => "string".into(),
                Ty::Floats(r) => format!("list, each {}", r.describe()),
                Ty::Ints(lo, hi) => format!("list of integers {lo}..{hi}"),
                Ty::Record(fields) => format!(
                    "{{ {} }}",
                    fields
                        .iter()
                        .map(|(f, r)| format!("{f}: {}", r.describe()))
                        .collect::<Vec<_>>()
                        .join("; ")
                ),
                Ty::Pairs(rx, ry) => format!(
                    "list of pairs [x, y], x {} (increasing), y {}",
                    rx.describe(),
                    ry.describe()
                ),
                Ty::Table => "table".into(),
                Ty::Tables => "list of tables".into(),
            };
            let mut by = Vec::new();
            if !k.kinds.is_empty() {
                by.push(k.kinds.join(", "));
            }
            if !k.boundaries.is_empty() {
                by.push(format!("on {}", k.boundaries.join(", ")));
            }
            if k.units == Units::Si {
                by.push("SI scenes".into());
            }
            let by = if by.is_empty() {
                "all".to_string()
            } else {
                by.join("; ")
            };
            let unit = if k.si_unit.is_empty() { "-" } else { k.si_unit };
            let default = if k.default.is_empty() { "-" } else { k.default };
            out.push_str(&format!(
                "| `{}` | {ty} | {unit} | {default} | {by} | {} |\n",
                k.name, k.doc
            ));
        }
        out.push('\n');
    }
    out
}
