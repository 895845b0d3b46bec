//! Checkpoints: everything a run needs to continue exactly where it was -
//! the physical state, the stepper's own part (its scheme's stored pair, so
//! the continued run is bitwise the uninterrupted one: `Stepper::save` and
//! `Stepper::restore`), the run's energy and flux bookkeeping and the rows
//! recorded so far. This module only encodes them: a small JSON header
//! followed by the raw little-endian f64 arrays; a fingerprint of the model
//! and solver refuses a resume against a different scene.

use serde::{Deserialize, Serialize};

use crate::error::RunError;
use crate::model::Model;
use crate::solver::Solver;
use crate::state::State;
use crate::stepper::{Stepper, StepperHeader};

const MAGIC: &[u8; 8] = b"GRANRSCK";
// 2: the modal schemes store their pair energy-normalised (sqrt(M) w q,
// sqrt(M) v); a version-1 pair would be read as the wrong quantity
const VERSION: u32 = 2;

/// The run's own sums, carried across a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bookkeeping {
    pub steps: u64,
    pub e0: f64,
    pub eb0: f64,
    /// Largest |E - E0| so far.
    pub dev_max: f64,
    pub work: f64,
    pub power: Vec<f64>,
    pub wall_seconds: f64,
    /// Drive power (all of it, its time-dependent part) and dissipated
    /// power at the last step, for the trapezoid sums of the energy balance.
    #[serde(default)]
    pub p_balance: [f64; 3],
    /// Each chain's boundary displacement at t = 0 (non-zero only on a
    /// precompressed flexible boundary), for the energies above the static
    /// state (`solve::dynamic_partition`).
    #[serde(default)]
    pub w0: Vec<f64>,
    /// The damped boundary's dissipated power at the last step.
    #[serde(default)]
    pub p_boundary: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Header {
    version: u32,
    fingerprint: String,
    t: f64,
    e_boundary: f64,
    /// The state's balance integrals: dissipated, work, work_dynamic, p_diss.
    #[serde(default)]
    balance: [f64; 4],
    /// The boundary's share: dissipated, p_diss (a damped modal boundary).
    #[serde(default)]
    boundary_balance: [f64; 2],
    book: Bookkeeping,
    rows: Vec<(String, u64)>,
    stepper: StepperHeader,
    arrays: Vec<(String, usize)>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    pub book: Bookkeeping,
    /// Rows recorded up to the checkpoint, per table.
    pub rows: Vec<(String, u64)>,
    header: Header,
    arrays: Vec<Vec<f64>>,
}

/// What must match for a checkpoint to continue a run.
fn fingerprint(model: &Model, solver: &Solver) -> String {
    format!(
        "granules={} chains={} modes={} method={} dt={:e} steps={} tol={:e} t_end={:e}",
        model.granules(),
        model.chains.len(),
        model.modes(),
        solver.method.name(),
        solver.dt,
        solver.steps,
        solver.tolerance,
        model.t_end
    )
}

const STATE_ARRAYS: [&str; 10] = [
    "u",
    "v",
    "a",
    "f",
    "d",
    "w_c",
    "wdot_c",
    "kinetic",
    "potential",
    "interface",
];

fn corrupt(why: impl Into<String>) -> RunError {
    RunError::Output {
        message: format!("checkpoint unreadable: {}", why.into()),
    }
}

impl Checkpoint {
    pub(crate) fn take(
        model: &Model,
        solver: &Solver,
        s: &State,
        stepper: &Stepper,
        book: &Bookkeeping,
        rows: Vec<(&'static str, u64)>,
    ) -> Checkpoint {
        let mut names: Vec<String> = STATE_ARRAYS.iter().map(|n| n.to_string()).collect();
        let mut arrays: Vec<Vec<f64>> = s.arrays().iter().map(|a| a.to_vec()).collect();
        let (stepper_header, stepper_arrays) = stepper.save();
        for (name, a) in stepper_arrays {
            names.push(name.to_string());
            arrays.push(a);
        }
        let rows: Vec<(String, u64)> = rows.into_iter().map(|(n, c)| (n.to_string(), c)).collect();
        let header = Header {
            version: VERSION,
            fingerprint: fingerprint(model, solver),
            t: s.t,
            e_boundary: s.e_boundary,
            balance: [s.dissipated, s.work, s.work_dynamic, s.p_diss],
            boundary_balance: [s.dissipated_boundary, s.p_diss_boundary],
            book: book.clone(),
            rows: rows.clone(),
            stepper: stepper_header,
            arrays: names.into_iter().zip(arrays.iter().map(Vec::len)).collect(),
        };
        Checkpoint {
            book: book.clone(),
            rows,
            header,
            arrays,
        }
    }

    /// Scene time of the checkpoint (scaled).
    pub fn t(&self) -> f64 {
        self.header.t
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let json = serde_json::to_vec(&self.header).expect("a header serialises");
        let n: usize = self.arrays.iter().map(Vec::len).sum();
        let mut out = Vec::with_capacity(20 + json.len() + 8 * n);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(json.len() as u64).to_le_bytes());
        out.extend_from_slice(&json);
        for a in &self.arrays {
            for x in a {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
        out
    }

    /// Read a checkpoint back. (The header's numbers go through JSON:
    /// serde_json's `float_roundtrip` parsing returns exactly the f64 that
    /// was written, so the bookkeeping resumes bit for bit.)
    pub fn from_bytes(bytes: &[u8]) -> Result<Checkpoint, RunError> {
        if bytes.len() < 20 || &bytes[..8] != MAGIC {
            return Err(corrupt("not a granrs checkpoint"));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if version != VERSION {
            return Err(corrupt(format!(
                "version {version}, this granrs reads {VERSION}"
            )));
        }
        let len = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes")) as usize;
        let body = bytes
            .get(20..20 + len)
            .ok_or_else(|| corrupt("truncated header"))?;
        let header: Header = serde_json::from_slice(body).map_err(|e| corrupt(e.to_string()))?;
        let mut pos = 20 + len;
        let mut arrays = Vec::new();
        for (_, n) in &header.arrays {
            let raw = bytes
                .get(pos..pos + 8 * n)
                .ok_or_else(|| corrupt("truncated data"))?;
            arrays.push(
                raw.chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                    .collect(),
            );
            pos += 8 * n;
        }
        Ok(Checkpoint {
            book: header.book.clone(),
            rows: header.rows.clone(),
            header,
            arrays,
        })
    }

    /// Put the checkpoint's state into a freshly initialised run.
    pub(crate) fn restore(
        &self,
        model: &Model,
        solver: &Solver,
        s: &mut State,
        stepper: &mut Stepper,
    ) -> Result<(), RunError> {
        if fingerprint(model, solver) != self.header.fingerprint {
            return Err(corrupt(format!(
                "it belongs to another scene ({})",
                self.header.fingerprint
            )));
        }
        for (dst, src) in s.arrays_mut().into_iter().zip(&self.arrays) {
            if dst.len() != src.len() {
                return Err(corrupt("array lengths differ from the scene's"));
            }
            dst.copy_from_slice(src);
        }
        s.t = self.header.t;
        s.e_boundary = self.header.e_boundary;
        [s.dissipated, s.work, s.work_dynamic, s.p_diss] = self.header.balance;
        [s.dissipated_boundary, s.p_diss_boundary] = self.header.boundary_balance;
        let saved = self.arrays.get(STATE_ARRAYS.len()..).unwrap_or_default();
        stepper
            .restore(model, s, &self.header.stepper, saved)
            .map_err(corrupt)
    }
}
