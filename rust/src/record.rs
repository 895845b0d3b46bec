//! Column buffers of the result tables (docs/model.md, What is measured), filled as
//! the run goes and converted to the scene's units when handed out - at the
//! end of an in-memory run, or chunk by chunk when the run streams.

use crate::boundary::field::FieldEval;
use crate::error::RunError;
use crate::model::Model;
use crate::solver::Solver;
use crate::state::State;

#[derive(Debug, Clone, PartialEq)]
pub enum ColumnData {
    F64(Vec<f64>),
    I32(Vec<i32>),
}

#[derive(Debug, Clone)]
pub struct Column {
    pub name: String,
    pub data: ColumnData,
    /// SI value of one scaled unit of this column (1 for scaled scenes).
    unit: f64,
}

#[derive(Debug, Clone)]
pub struct Table {
    pub name: &'static str,
    pub columns: Vec<Column>,
}

impl Table {
    /// A table of these columns with room for `rows` rows, reserved up front
    /// so that recording never grows a buffer (a doubling Vec needs up to
    /// three times its rows while it moves); a reservation the machine
    /// cannot give is a clean error, not an abort.
    fn new(name: &'static str, cols: &[(&str, Kind, f64)], rows: usize) -> Result<Table, RunError> {
        let columns = cols
            .iter()
            .map(|(n, kind, unit)| {
                Ok(Column {
                    name: (*n).to_string(),
                    data: match kind {
                        Kind::F => ColumnData::F64(reserved(name, rows)?),
                        Kind::I => ColumnData::I32(reserved(name, rows)?),
                    },
                    unit: *unit,
                })
            })
            .collect::<Result<_, RunError>>()?;
        Ok(Table { name, columns })
    }

    fn capacity(&self) -> usize {
        self.columns.first().map_or(0, |c| match &c.data {
            ColumnData::F64(v) => v.capacity(),
            ColumnData::I32(v) => v.capacity(),
        })
    }

    pub fn num_rows(&self) -> usize {
        self.columns.first().map_or(0, |c| match &c.data {
            ColumnData::F64(v) => v.len(),
            ColumnData::I32(v) => v.len(),
        })
    }

    pub fn column(&self, name: &str) -> Option<&ColumnData> {
        self.columns
            .iter()
            .find(|c| c.name == name)
            .map(|c| &c.data)
    }

    pub fn f64(&self, name: &str) -> Option<&[f64]> {
        match self.column(name)? {
            ColumnData::F64(v) => Some(v),
            ColumnData::I32(_) => None,
        }
    }

    #[inline]
    fn push(&mut self, i: usize, x: f64) {
        if let ColumnData::F64(v) = &mut self.columns[i].data {
            v.push(x);
        }
    }

    #[inline]
    fn push_i(&mut self, i: usize, x: i32) {
        if let ColumnData::I32(v) = &mut self.columns[i].data {
            v.push(x);
        }
    }

    /// An empty table of the same columns, reserving `rows`.
    fn empty_like(&self, rows: usize) -> Result<Table, RunError> {
        let cols: Vec<(&str, Kind, f64)> = self
            .columns
            .iter()
            .map(|c| {
                let kind = match c.data {
                    ColumnData::F64(_) => Kind::F,
                    ColumnData::I32(_) => Kind::I,
                };
                (c.name.as_str(), kind, c.unit)
            })
            .collect();
        Table::new(self.name, &cols, rows)
    }

    fn convert_to_scene_units(&mut self) {
        for c in &mut self.columns {
            if let ColumnData::F64(v) = &mut c.data {
                if c.unit != 1.0 {
                    v.iter_mut().for_each(|x| *x *= c.unit);
                }
            }
        }
    }
}

/// An empty Vec with room for `rows`, or the error that says which table
/// the machine could not hold.
fn reserved<T>(table: &str, rows: usize) -> Result<Vec<T>, RunError> {
    let mut v = Vec::new();
    v.try_reserve_exact(rows).map_err(|_| RunError::Memory {
        what: format!("the {table} table"),
        bytes: (rows * std::mem::size_of::<T>()) as f64,
    })?;
    Ok(v)
}

#[derive(Clone, Copy)]
enum Kind {
    F,
    I,
}

pub struct Recorder {
    energy: Option<Table>,
    interface: Option<Table>,
    granules: Option<Table>,
    field: Option<(Table, FieldEval, Vec<f64>)>,
    breather_granules: usize,
    /// Per chain, what `breather_energy` subtracts to be the energy above
    /// the static state of a precompressed chain (docs/model.md,
    /// Precompression): (F0, the static energy of the window's contacts,
    /// the boundary's deflection under the chain at t = 0). Zeros without a
    /// precompression, so the column is then the energy itself.
    breather_static: Vec<(f64, f64, f64)>,
    /// Streaming: hand the rows out once a table holds this many.
    chunk: Option<usize>,
    /// Rows handed out so far, per table (energy, interface, granules, field).
    handed: [u64; 4],
}

/// Records a run keeps (adaptive and graded runs record on the time grid of
/// the nominal step, so theirs are at most these too).
pub fn records(model: &Model, solver: &Solver) -> u64 {
    records_of(solver.steps, model.output.every)
}

/// Rows of a table kept every `every`-th of `steps` steps: t = 0, each
/// multiple of `every`, and the last step when it is not one (for adaptive
/// and graded runs, the crossings of the nominal time grid: no more).
pub fn records_of(steps: u64, every: u64) -> u64 {
    1 + steps / every + u64::from(!steps.is_multiple_of(every))
}

/// Rows one record adds to `table`: one of the energy, one per chain of the
/// interface, one per granule, one per point of a field snapshot.
pub(crate) fn per_record(model: &Model, table: &str) -> usize {
    match table {
        "interface" => model.chains.len(),
        "granules" => model.granules(),
        "field" => model
            .output
            .field
            .as_ref()
            .map_or(1, |(grid, _)| grid.iter().product()),
        _ => 1,
    }
}

/// Rows a table holds at most: in memory, the whole run's (`records`
/// records of `per` rows each, which the plan accepted); streamed, the first
/// multiple of `per` at or past the chunk, when a chunk is handed out.
pub(crate) fn capacity(records: u64, per: usize, chunk: Option<usize>) -> usize {
    let total = (records as usize).saturating_mul(per);
    match chunk {
        Some(c) if per > 0 => total.min(c.div_ceil(per).saturating_mul(per)),
        _ => total,
    }
}

impl Recorder {
    /// `w0`: the boundary's deflection under each chain at t = 0 (the
    /// static one of a precompressed scene).
    pub fn new(
        model: &Model,
        solver: &Solver,
        chunk: Option<usize>,
        w0: &[f64],
    ) -> Result<Recorder, RunError> {
        let s = &model.scale;
        let (t, l, v, f, e, p) = (
            s.time,
            s.length,
            s.velocity(),
            s.force(),
            s.energy(),
            s.power(),
        );
        let o = &model.output;
        let n = records(model, solver);
        let nc = model.chains.len();
        let energy = o.energy.then(|| {
            let mut cols: Vec<(String, Kind, f64)> = [
                "t",
                "chain_kinetic",
                "chain_potential",
                "interface_potential",
                "boundary",
                "total",
            ]
            .iter()
            .enumerate()
            .map(|(i, c)| ((*c).to_string(), Kind::F, if i == 0 { t } else { e }))
            .collect();
            if nc > 1 {
                for c in 0..nc {
                    for base in ["chain_kinetic", "chain_potential", "interface_potential"] {
                        cols.push((format!("{base}_{c}"), Kind::F, e));
                    }
                }
            }
            if model.dissipates() {
                cols.push(("dissipated".to_string(), Kind::F, e));
            }
            if model.boundary_damped() {
                cols.push(("dissipated_boundary".to_string(), Kind::F, e));
            }
            if model.drives.is_some() {
                cols.push(("work".to_string(), Kind::F, e));
            }
            let refs: Vec<(&str, Kind, f64)> =
                cols.iter().map(|(a, b, c)| (a.as_str(), *b, *c)).collect();
            Table::new("energy", &refs, capacity(n, 1, chunk))
        });
        let interface = o.interface.then(|| {
            Table::new(
                "interface",
                &[
                    ("t", Kind::F, t),
                    ("chain", Kind::I, 1.0),
                    ("overlap", Kind::F, l),
                    ("force", Kind::F, f),
                    ("w_contact", Kind::F, l),
                    ("power", Kind::F, p),
                    ("w_velocity", Kind::F, v),
                    ("breather_energy", Kind::F, e),
                    ("last_velocity", Kind::F, v),
                ],
                capacity(n, per_record(model, "interface"), chunk),
            )
        });
        let granules = o.granules.then(|| {
            Table::new(
                "granules",
                &[
                    ("t", Kind::F, t),
                    ("chain", Kind::I, 1.0),
                    ("granule", Kind::I, 1.0),
                    ("u", Kind::F, l),
                    ("v", Kind::F, v),
                    ("force", Kind::F, f),
                ],
                capacity(n, per_record(model, "granules"), chunk),
            )
        });
        let field = match (&o.field, model.boundary.field_modes()) {
            (Some((grid, every)), Some(set)) => {
                let eval = FieldEval::new(set, grid);
                let pts = eval.xs.len() * eval.ys.len();
                let snaps = records_of(solver.steps, *every);
                let table = Table::new(
                    "field",
                    &[
                        ("t", Kind::F, t),
                        ("x", Kind::F, l),
                        ("y", Kind::F, l),
                        ("w", Kind::F, l),
                    ],
                    capacity(snaps, pts, chunk),
                )?;
                Some((table, eval, vec![0.0; set.len()]))
            }
            _ => None,
        };
        let (energy, interface, granules) = (
            energy.transpose()?,
            interface.transpose()?,
            granules.transpose()?,
        );
        Ok(Recorder {
            energy,
            interface,
            granules,
            field,
            breather_granules: o.breather_granules,
            breather_static: model
                .chains
                .iter()
                .enumerate()
                .map(|(c, ch)| {
                    let f0 = model.drives.as_ref().map_or(0.0, |d| d[c].f0);
                    let first = ch.last() + 1 - o.breather_granules.min(ch.len);
                    let e: f64 = (first..=ch.last())
                        .map(|i| crate::precompression::static_energy(f0, model.k[i]))
                        .sum();
                    (f0, e, w0.get(c).copied().unwrap_or(0.0))
                })
                .collect(),
            chunk,
            handed: [0; 4],
        })
    }

    fn tables(&self) -> [Option<&Table>; 4] {
        [
            self.energy.as_ref(),
            self.interface.as_ref(),
            self.granules.as_ref(),
            self.field.as_ref().map(|f| &f.0),
        ]
    }

    pub fn is_streaming(&self) -> bool {
        self.chunk.is_some()
    }

    /// A streaming recorder holds a chunk's worth of rows in some table.
    pub fn chunk_full(&self) -> bool {
        let Some(c) = self.chunk else { return false };
        self.tables().iter().flatten().any(|t| t.num_rows() >= c)
    }

    /// The rows recorded since the last chunk, in scene units; the buffers
    /// are emptied (and keep their capacity).
    pub fn take_chunk(&mut self) -> Result<Vec<Table>, RunError> {
        let mut out = Vec::new();
        let slots: [Option<&mut Table>; 4] = [
            self.energy.as_mut(),
            self.interface.as_mut(),
            self.granules.as_mut(),
            self.field.as_mut().map(|f| &mut f.0),
        ];
        for (i, slot) in slots.into_iter().enumerate() {
            if let Some(t) = slot {
                // the next chunk needs the room this one had (a chunk holds
                // the same number of records); the full one is handed on
                let fresh = t.empty_like(t.capacity())?;
                let mut full = std::mem::replace(t, fresh);
                self.handed[i] += full.num_rows() as u64;
                full.convert_to_scene_units();
                out.push(full);
            }
        }
        Ok(out)
    }

    /// A resumed run continues the row counts of its checkpoint.
    pub fn resume_counts(&mut self, rows: &[(String, u64)]) {
        let names = ["energy", "interface", "granules", "field"];
        for (name, count) in rows {
            if let Some(i) = names.iter().position(|n| n == name) {
                self.handed[i] = *count;
            }
        }
    }

    /// Rows recorded so far per table (handed out and held).
    pub fn counts(&self) -> Vec<(&'static str, u64)> {
        self.tables()
            .iter()
            .zip(self.handed)
            .filter_map(|(t, h)| t.map(|t| (t.name, h + t.num_rows() as u64)))
            .collect()
    }

    pub fn wants_field(&self) -> bool {
        self.field.is_some()
    }

    pub fn record(&mut self, model: &Model, s: &State) {
        if let Some(tab) = &mut self.energy {
            let ke: f64 = s.kinetic.iter().sum();
            let pe: f64 = s.potential.iter().sum();
            let ie: f64 = s.interface.iter().sum();
            for (i, x) in [s.t, ke, pe, ie, s.e_boundary, ke + pe + ie + s.e_boundary]
                .into_iter()
                .enumerate()
            {
                tab.push(i, x);
            }
            let nc = model.chains.len();
            if nc > 1 {
                for c in 0..nc {
                    tab.push(6 + 3 * c, s.kinetic[c]);
                    tab.push(7 + 3 * c, s.potential[c]);
                    tab.push(8 + 3 * c, s.interface[c]);
                }
            }
            let mut i = if nc > 1 { 6 + 3 * nc } else { 6 };
            if model.dissipates() {
                tab.push(i, s.dissipated);
                i += 1;
            }
            if model.boundary_damped() {
                tab.push(i, s.dissipated_boundary);
                i += 1;
            }
            if model.drives.is_some() {
                tab.push(i, s.work);
            }
        }
        if let Some(tab) = &mut self.interface {
            for (c, ch) in model.chains.iter().enumerate() {
                let last = ch.last();
                let nb = self.breather_granules.min(ch.len);
                let first = last + 1 - nb;
                let mut eb = s.interface[c];
                for g in first..=last {
                    eb += 0.5 * model.mass[g] * s.v[g] * s.v[g];
                    if g < last {
                        eb += crate::contact::hertz_potential(s.f[g], s.d[g]);
                    }
                }
                let (f0, e_static, w0) = self.breather_static[c];
                if f0 > 0.0 {
                    // the window's contacts' overlaps change by u_first - w in
                    // all (they telescope); the static force's work through
                    // them is not the breather's
                    eb -= e_static + f0 * ((s.u[first] - w0) - (s.w_c[c] - w0));
                }
                tab.push(0, s.t);
                tab.push_i(1, c as i32);
                tab.push(2, s.d[last]);
                tab.push(3, s.f[last]);
                tab.push(4, s.w_c[c]);
                tab.push(5, s.f[last] * s.wdot_c[c]);
                tab.push(6, s.wdot_c[c]);
                tab.push(7, eb);
                tab.push(8, s.v[last]);
            }
        }
        if let Some(tab) = &mut self.granules {
            for (c, ch) in model.chains.iter().enumerate() {
                for (i, g) in ch.range().enumerate() {
                    tab.push(0, s.t);
                    tab.push_i(1, c as i32);
                    tab.push_i(2, i as i32);
                    tab.push(3, s.u[g]);
                    tab.push(4, s.v[g]);
                    tab.push(5, s.f[g]);
                }
            }
        }
    }

    /// A field snapshot; `modal` fills the physical q at the state's time.
    pub fn record_field(&mut self, model: &Model, s: &State, modal: impl FnOnce(&mut [f64])) {
        let (Some((tab, eval, q)), Some(set)) = (&mut self.field, model.boundary.field_modes())
        else {
            return;
        };
        modal(q);
        eval.evaluate(set, q);
        for (i, &x) in eval.xs.iter().enumerate() {
            for (j, &y) in eval.ys.iter().enumerate() {
                tab.push(0, s.t);
                tab.push(1, x);
                tab.push(2, y);
                tab.push(3, eval.w[(i, j)]);
            }
        }
    }

    pub fn finish(self) -> Vec<Table> {
        let mut out: Vec<Table> = [
            self.energy,
            self.interface,
            self.granules,
            self.field.map(|f| f.0),
        ]
        .into_iter()
        .flatten()
        .collect();
        out.iter_mut().for_each(Table::convert_to_scene_units);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::capacity;

    #[test]
    fn a_table_reserves_what_it_will_hold() {
        // in memory: every record of the run
        assert_eq!(capacity(5, 10_000_000, None), 50_000_000);
        // streamed: whole records up to the first multiple at or past the
        // chunk - a field snapshot larger than a chunk is one chunk (a
        // buffer grown by doubling from a chunk held 2x a 4096 x 4096
        // snapshot, and 3x while it moved)
        let snapshot = 4096 * 4096;
        assert_eq!(capacity(8, snapshot, Some(65_536)), snapshot);
        assert_eq!(capacity(1000, 3, Some(10)), 12);
        assert_eq!(capacity(1000, 1, Some(65_536)), 1000);
    }

    #[test]
    fn records_count_t0_the_multiples_and_the_last() {
        use super::records_of;
        assert_eq!(records_of(30, 10), 4);
        assert_eq!(records_of(31, 10), 5);
        assert_eq!(records_of(1, 10), 2);
        assert_eq!(records_of(1, 1), 2);
    }
}
