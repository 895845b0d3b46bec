//! Streamed tables and checkpoints: a streamed run hands out exactly the rows
//! an in-memory run keeps, and a run resumed from a checkpoint gives the
//! same tables as the uninterrupted run (bitwise: the checkpoint holds each
//! scheme's own stored pair).

use super::common::*;
use granrs::checkpoint::Checkpoint;
use granrs::record::{ColumnData, Table};
use granrs::{Observer, Output};

#[derive(Default)]
struct Collect {
    chunk: usize,
    every: Option<u64>,
    /// stop after this many checkpoints (a "kill")
    stop_after: Option<usize>,
    chunks: Vec<Vec<Table>>,
    checkpoints: Vec<Vec<u8>>,
}

impl Observer for Collect {
    fn tick(&mut self, _t: f64, _t_end: f64) -> bool {
        true
    }
    fn stream_rows(&self) -> Option<usize> {
        Some(self.chunk)
    }
    fn rows(&mut self, tables: Vec<Table>) -> bool {
        self.chunks.push(tables);
        true
    }
    fn checkpoint_every(&self) -> Option<u64> {
        self.every
    }
    fn checkpoint(&mut self, cp: &Checkpoint) -> bool {
        self.checkpoints.push(cp.to_bytes());
        self.stop_after.is_none_or(|n| self.checkpoints.len() < n)
    }
}

/// Column `name` of table `table`, concatenated over chunks.
fn joined(chunks: &[Vec<Table>], table: &str, name: &str) -> Vec<f64> {
    let mut out = Vec::new();
    for c in chunks {
        for t in c.iter().filter(|t| t.name == table) {
            if let Some(ColumnData::F64(v)) = t.column(name) {
                out.extend_from_slice(v);
            }
        }
    }
    out
}

fn scenes() -> Vec<String> {
    let small = edit(
        &reference_toml(),
        &[
            ("", "t_end", "20.0"),
            ("chains", "granules", "6"),
            ("boundary", "modes", "[32, 32]"),
        ],
    );
    vec![
        small.clone(),
        edit(&small, &[("solver", "method", "\"splitting4\"")]),
        // a tight tolerance: steps enough for the checkpoints (and a row
        // every nominal step, Tc / 10, for chunks: variable steps record on
        // the nominal step's time grid)
        edit(
            &small,
            &[
                ("solver", "method", "\"adaptive\""),
                ("output", "every", "1"),
            ],
        )
        .replace("dt = 0.01\n", "tolerance = 1e-12\n"),
        edit(&on_wall(&small), &[]),
        // the graded mesh's per-contact state goes into the checkpoint too
        edit(&small, &[("solver", "method", "\"graded4\"")]),
        edit(&on_wall(&small), &[("solver", "method", "\"graded6\"")]),
        // the energy balance's sums (dissipated, drive work) and a damped
        // boundary's pair go into the checkpoint too
        edit(
            &small,
            &[
                ("chains", "restitution", "0.9\nrestitution_speed = 1.0"),
                ("boundary", "damping_ratio", "0.02"),
            ],
        ),
        edit(
            &small,
            &[
                ("chains", "restitution", "0.9\nrestitution_speed = 1.0"),
                ("boundary", "rayleigh", "[0.01, 0.001]"),
                ("solver", "method", "\"splitting\""),
            ],
        ),
        // a dissipating membrane contact on graded4: the closing kick's
        // impulse is folded into the stored pair at each step's end
        edit(
            &small,
            &[
                ("chains", "restitution", "0.9\nrestitution_speed = 1.0"),
                ("solver", "method", "\"graded4\""),
            ],
        ),
        // the balanced preset's extrapolated response run: its three runs
        // (states, force histories, clocks) go into the checkpoint
        small
            .replace("method = \"iterative\"\n", "")
            .replace("dt = 0.01\n", "")
            .replace("modes = [32, 32]\n", ""),
        // a precompressed membrane, driven by a pulse
        edit(
            &small,
            &[
                (
                    "chains",
                    "velocity",
                    "0.0\nprecompression = 0.05\npulse = { amplitude = 0.5, duration = 2.0 }",
                ),
                ("solver", "method", "\"splitting\""),
            ],
        ),
    ]
}

#[test]
fn streamed_rows_equal_the_in_memory_tables() {
    for toml in scenes() {
        let (model, solver) = granrs::compile(&scene(&toml)).unwrap();
        let whole: Output = granrs::run(&model, &solver, &mut granrs::Silent).unwrap();
        let mut obs = Collect {
            chunk: 37,
            ..Default::default()
        };
        let streamed = granrs::run(&model, &solver, &mut obs).unwrap();
        assert!(obs.chunks.len() > 2, "several chunks");
        for (table, col) in [
            ("energy", "total"),
            ("interface", "force"),
            ("granules", "v"),
        ] {
            let a = whole.table(table).unwrap().f64(col).unwrap();
            assert_eq!(
                a,
                joined(&obs.chunks, table, col).as_slice(),
                "{table}.{col}"
            );
        }
        assert_eq!(
            whole.stats["transmitted_fraction"],
            streamed.stats["transmitted_fraction"]
        );
    }
}

#[test]
fn a_resumed_run_equals_the_uninterrupted_one() {
    for toml in scenes() {
        let (model, solver) = granrs::compile(&scene(&toml)).unwrap();
        let mut full = Collect {
            chunk: 50,
            ..Default::default()
        };
        let whole = granrs::run(&model, &solver, &mut full).unwrap();
        // "killed" right after its second checkpoint
        let mut first = Collect {
            chunk: 50,
            every: Some(300),
            stop_after: Some(2),
            ..Default::default()
        };
        assert!(
            granrs::run(&model, &solver, &mut first).is_err(),
            "stopped at the checkpoint"
        );
        let cp = Checkpoint::from_bytes(first.checkpoints.last().unwrap()).unwrap();
        let kept: u64 = cp.rows.iter().find(|(n, _)| n == "energy").unwrap().1;
        let mut second = Collect {
            chunk: 50,
            every: Some(300),
            ..Default::default()
        };
        let resumed = granrs::resume(&model, &solver, &cp, &mut second).unwrap();
        for (table, col) in [
            ("energy", "total"),
            ("energy", "boundary"),
            ("energy", "dissipated"),
            ("energy", "dissipated_boundary"),
            ("energy", "work"),
            ("granules", "u"),
        ] {
            let mut before = joined(&first.chunks, table, col);
            if before.is_empty() && joined(&full.chunks, table, col).is_empty() {
                continue; // a column only balanced runs keep
            }
            let rows = cp.rows.iter().find(|(n, _)| n == table).unwrap().1 as usize;
            assert!(before.len() >= rows);
            before.truncate(rows);
            before.extend(joined(&second.chunks, table, col));
            assert_eq!(
                joined(&full.chunks, table, col),
                before,
                "{table}.{col} after resuming at row {kept}"
            );
        }
        for k in [
            "transmitted_fraction",
            "energy_error",
            "flux_error",
            "steps",
            "e_dissipated_end",
        ] {
            assert_eq!(whole.stats[k], resumed.stats[k], "{k}");
        }
    }
}

#[test]
fn a_checkpoint_of_another_scene_is_refused() {
    let toml = &scenes()[0];
    let (model, solver) = granrs::compile(&scene(toml)).unwrap();
    let mut obs = Collect {
        chunk: 50,
        every: Some(300),
        stop_after: Some(1),
        ..Default::default()
    };
    let _ = granrs::run(&model, &solver, &mut obs);
    let cp = Checkpoint::from_bytes(&obs.checkpoints[0]).unwrap();
    let (other, osolver) =
        granrs::compile(&scene(&edit(toml, &[("chains", "granules", "8")]))).unwrap();
    assert!(granrs::resume(&other, &osolver, &cp, &mut granrs::Silent).is_err());
    assert!(
        Checkpoint::from_bytes(&obs.checkpoints[0][..100]).is_err(),
        "a truncated checkpoint is refused"
    );
}
