//! Column buffers of the result tables (docs/model.md, What is measured), filled as
//! the run goes and converted to the scene's units when handed out - at the
//! end of an in-memory run, or chunk by chunk when the run streams.

use crate::boundary::field::FieldEval;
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
    fn new(name: &'static str, cols: &[(&str, Kind, f64)], rows: usize) -> Table {
        Table {
            name,
            columns: cols
                .iter()
                .map(|(n, kind, unit)| Column {
                    name: (*n).to_string(),
                    data: match kind {
                        Kind::F => ColumnData::F64(Vec::with_capacity(rows)),
                        Kind::I => ColumnData::I32(Vec::with_capacity(rows)),
                    },
                    unit: *unit,
                })
                .collect(),
        }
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
    fn empty_like(&self, rows: usize) -> Table {
        Table {
            name: self.name,
            columns: self
                .columns
                .iter()
                .map(|c| Column {
                    name: c.name.clone(),
                    data: match c.data {
                        ColumnData::F64(_) => ColumnData::F64(Vec::with_capacity(rows)),
                        ColumnData::I32(_) => ColumnData::I32(Vec::with_capacity(rows)),
                    },
                    unit: c.unit,
                })
                .collect(),
        }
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
    /// Streaming: hand the rows out once a table holds this many.
    chunk: Option<usize>,
    /// Rows handed out so far, per table (energy, interface, granules, field).
    handed: [u64; 4],
}

/// Records a fixed-step run keeps (the adaptive method: at its largest step).
pub fn records(model: &Model, solver: &Solver) -> u64 {
    solver.steps / model.output.every + 2
}

/// Rows reserved up front: the whole run when it is small, else a chunk -
/// a long run grows its buffers instead of reserving them all at once.
const RESERVE_ROWS: usize = 1 << 16;

impl Recorder {
    pub fn new(model: &Model, solver: &Solver, chunk: Option<usize>) -> Recorder {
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
        let n = (records(model, solver) as usize)
            .min(chunk.unwrap_or(RESERVE_ROWS))
            .min(RESERVE_ROWS);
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
            Table::new("energy", &refs, n)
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
                (n * nc).min(RESERVE_ROWS),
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
                (n * model.granules()).min(RESERVE_ROWS),
            )
        });
        let field = match (&o.field, model.boundary.field_modes()) {
            (Some((grid, every)), Some(set)) => {
                let eval = FieldEval::new(set, grid);
                let pts = eval.xs.len() * eval.ys.len();
                let snaps = (solver.steps / every) as usize + 2;
                let table = Table::new(
                    "field",
                    &[
                        ("t", Kind::F, t),
                        ("x", Kind::F, l),
                        ("y", Kind::F, l),
                        ("w", Kind::F, l),
                    ],
                    (snaps * pts).min(RESERVE_ROWS.max(pts)),
                );
                Some((table, eval, vec![0.0; set.len()]))
            }
            _ => None,
        };
        Recorder {
            energy,
            interface,
            granules,
            field,
            breather_granules: o.breather_granules,
            chunk,
            handed: [0; 4],
        }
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
    pub fn take_chunk(&mut self) -> Vec<Table> {
        let reserve = self.chunk.unwrap_or(RESERVE_ROWS);
        let mut out = Vec::new();
        let slots: [Option<&mut Table>; 4] = [
            self.energy.as_mut(),
            self.interface.as_mut(),
            self.granules.as_mut(),
            self.field.as_mut().map(|f| &mut f.0),
        ];
        for (i, slot) in slots.into_iter().enumerate() {
            if let Some(t) = slot {
                let fresh = t.empty_like(reserve.min(t.num_rows().max(1)));
                let mut full = std::mem::replace(t, fresh);
                self.handed[i] += full.num_rows() as u64;
                full.convert_to_scene_units();
                out.push(full);
            }
        }
        out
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
