//! The errors of the engine, one enum for the crate: a scene refused before
//! any work starts, and a run that had to stop. The Python layer maps each
//! variant to its exception class (`SceneError` with `.key`, `.value`,
//! `.allowed`; `RunError` with `.t` and `.reason`; `KeyboardInterrupt`).

use thiserror::Error as ThisError;

/// A scene that cannot be run. `key` is the dotted path of the offending entry
/// (`chains.0.mass_ratio`), so a user can find it in their file; `value` is
/// what the scene holds there and `allowed` what it may hold, when known.
#[derive(Debug, Clone, PartialEq, ThisError)]
#[error("{}", self.render())]
pub struct SceneError {
    pub key: String,
    pub message: String,
    pub value: Option<String>,
    pub allowed: Option<String>,
}

impl SceneError {
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            message: message.into(),
            value: None,
            allowed: None,
        }
    }
    pub fn with_value(mut self, v: impl Into<String>) -> Self {
        self.value = Some(v.into());
        self
    }
    pub fn with_allowed(mut self, a: impl Into<String>) -> Self {
        self.allowed = Some(a.into());
        self
    }
    fn render(&self) -> String {
        if self.key.is_empty() {
            self.message.clone()
        } else {
            format!("{}: {}", self.key, self.message)
        }
    }
}

/// A run that started and had to stop.
#[derive(Debug, Clone, PartialEq, ThisError)]
#[non_exhaustive]
pub enum RunError {
    #[error("non-finite value at t = {t:.6e}: {what}")]
    NonFinite { t: f64, what: String },
    #[error("relative energy error {error:.3e} exceeded solver.max_energy_error = {bound:.3e} at t = {t:.6e}; use a smaller solver.dt")]
    EnergyBound { t: f64, error: f64, bound: f64 },
    #[error("interrupted at t = {t:.6e}")]
    Interrupted { t: f64 },
    #[error("boundary contact of chain {chain} did not converge at t = {t:.6e} (residual {residual:.3e})")]
    Contact { t: f64, chain: usize, residual: f64 },
    #[error("the adaptive step fell below {h_min:.3e} at t = {t:.6e}: solver.tolerance cannot be met; raise it")]
    StepTooSmall { t: f64, h_min: f64 },
    /// A bug: a panic caught at the boundary of the engine.
    #[error("internal error ({message}) - please report this scene")]
    Internal { message: String },
    #[error("cannot write results: {message}")]
    Output { message: String },
    #[error("could not allocate {gb:.3} GB for {what}: the machine has less memory free than output.max_memory lets the plan take; lower output.max_memory, record less (output.every, output.granules, output.field_every), or write the run to a folder", gb = .bytes / 1e9)]
    Memory { what: String, bytes: f64 },
}

impl RunError {
    /// Scene time at which the run stopped, when it had started.
    pub fn time(&self) -> Option<f64> {
        match self {
            RunError::NonFinite { t, .. }
            | RunError::EnergyBound { t, .. }
            | RunError::Interrupted { t }
            | RunError::Contact { t, .. }
            | RunError::StepTooSmall { t, .. } => Some(*t),
            RunError::Internal { .. } | RunError::Output { .. } | RunError::Memory { .. } => None,
        }
    }
    /// A short machine-readable name of the variant.
    pub fn reason(&self) -> &'static str {
        match self {
            RunError::NonFinite { .. } => "non_finite",
            RunError::EnergyBound { .. } => "energy_bound",
            RunError::Interrupted { .. } => "interrupted",
            RunError::Contact { .. } => "contact",
            RunError::StepTooSmall { .. } => "step_too_small",
            RunError::Internal { .. } => "internal",
            RunError::Output { .. } => "output",
            RunError::Memory { .. } => "memory",
        }
    }
}

#[derive(Debug, Clone, PartialEq, ThisError)]
#[non_exhaustive]
pub enum Error {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Run(#[from] RunError),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
