//! A streamed run for Python: the run steps on its own thread and hands
//! chunks of rows, checkpoints and its end through a bounded channel; the
//! Python side polls `Run.next`, writing each chunk as it comes (so a run
//! of any length holds at most a few chunks in memory) and seeing Ctrl-C
//! between polls.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use super::convert::{guard, json_to_py, parse, tables_to_py, to_py_err};
use super::watch::Watch;
use crate::checkpoint::Checkpoint;
use crate::compile::compile;
use crate::error::{Error, RunError};
use crate::record::Table;
use crate::solve::{resume, run, Observer};

enum Event {
    Rows(Vec<Table>),
    Checkpoint(Vec<u8>, f64, Vec<(String, u64)>),
    Done(serde_json::Map<String, serde_json::Value>),
    Failed(Error),
}

struct StreamObserver {
    tx: SyncSender<Event>,
    watch: Arc<Watch>,
    rows: usize,
    checkpoint_every: Option<u64>,
    time_unit: f64,
}

impl StreamObserver {
    fn send(&self, e: Event) -> bool {
        // a dropped receiver (the Python side gave up) stops the run
        self.tx.send(e).is_ok() && !self.watch.cancelled()
    }
}

impl Observer for StreamObserver {
    fn tick(&mut self, t: f64, t_end: f64) -> bool {
        self.watch.tick(t, t_end, true)
    }
    fn stream_rows(&self) -> Option<usize> {
        Some(self.rows)
    }
    fn rows(&mut self, tables: Vec<Table>) -> bool {
        self.send(Event::Rows(tables))
    }
    fn checkpoint_every(&self) -> Option<u64> {
        self.checkpoint_every
    }
    fn checkpoint(&mut self, cp: &Checkpoint) -> bool {
        self.send(Event::Checkpoint(
            cp.to_bytes(),
            cp.t() * self.time_unit,
            cp.rows.clone(),
        ))
    }
}

/// A run in progress (see the module doc).
#[pyclass(module = "granrs._core")]
pub struct Run {
    rx: Mutex<Receiver<Event>>,
    watch: Arc<Watch>,
    finished: AtomicBool,
}

/// Start a streamed run of a scene; `checkpoint` (bytes) resumes one.
#[pyfunction]
#[pyo3(signature = (scene_json, stream_rows = 65536, checkpoint_every = None, checkpoint = None))]
pub(super) fn start_run(
    py: Python<'_>,
    scene_json: &str,
    stream_rows: usize,
    checkpoint_every: Option<u64>,
    checkpoint: Option<Vec<u8>>,
) -> PyResult<Run> {
    let scene = parse(py, scene_json)?;
    let (model, solver) = guard(|| Ok(compile(&scene)?)).map_err(|e| to_py_err(py, e))?;
    let cp = match checkpoint {
        Some(bytes) => Some(Checkpoint::from_bytes(&bytes).map_err(|e| to_py_err(py, e.into()))?),
        None => None,
    };
    // a rendezvous: the run fills the next chunk while Python writes this
    // one, and hands it over only when Python takes it - one chunk in
    // writing and one in filling at most (a bound of 2 held four: 8.5x the
    // in-memory peak with 4096 x 4096 field snapshots)
    let (tx, rx) = sync_channel(0);
    let watch = Arc::new(Watch::default());
    let mut obs = StreamObserver {
        tx: tx.clone(),
        watch: watch.clone(),
        rows: stream_rows.max(1),
        checkpoint_every,
        time_unit: model.scale.time,
    };
    std::thread::spawn(move || {
        let out = guard(|| {
            let r = match &cp {
                Some(cp) => resume(&model, &solver, cp, &mut obs),
                None => run(&model, &solver, &mut obs),
            };
            Ok(r?)
        });
        let _ = tx.send(match out {
            Ok(o) => Event::Done(o.stats),
            Err(e) => Event::Failed(e),
        });
    });
    Ok(Run {
        rx: Mutex::new(rx),
        watch,
        finished: AtomicBool::new(false),
    })
}

#[pymethods]
impl Run {
    /// The next event, or None after `timeout` seconds: ("rows", {table:
    /// arrow table}), ("checkpoint", bytes, t, {table: rows}), ("done",
    /// summary); a failed run raises its error.
    #[pyo3(signature = (timeout = 0.05))]
    fn next<'py>(&self, py: Python<'py>, timeout: f64) -> PyResult<Option<Bound<'py, PyAny>>> {
        if self.finished.load(Ordering::Relaxed) {
            return Ok(None);
        }
        let event = py.detach(|| {
            let rx = self.rx.lock().expect("one reader");
            rx.recv_timeout(Duration::from_secs_f64(timeout.max(0.0)))
        });
        let event = match event {
            Ok(e) => e,
            Err(RecvTimeoutError::Timeout) => return Ok(None),
            Err(RecvTimeoutError::Disconnected) => {
                self.finished.store(true, Ordering::Relaxed);
                return Err(to_py_err(
                    py,
                    Error::Run(RunError::Internal {
                        message: "the run thread ended without a result".into(),
                    }),
                ));
            }
        };
        Ok(Some(match event {
            Event::Rows(tables) => ("rows", tables_to_py(py, tables)?)
                .into_pyobject(py)?
                .into_any(),
            Event::Checkpoint(bytes, t, rows) => {
                let d = PyDict::new(py);
                for (name, n) in rows {
                    d.set_item(name, n)?;
                }
                ("checkpoint", PyBytes::new(py, &bytes), t, d)
                    .into_pyobject(py)?
                    .into_any()
            }
            Event::Done(stats) => {
                self.finished.store(true, Ordering::Relaxed);
                ("done", json_to_py(py, &serde_json::Value::Object(stats))?)
                    .into_pyobject(py)?
                    .into_any()
            }
            Event::Failed(e) => {
                self.finished.store(true, Ordering::Relaxed);
                return Err(to_py_err(py, e));
            }
        }))
    }

    /// Ask the run to stop; the next events end with KeyboardInterrupt.
    fn cancel(&self) {
        self.watch.cancel();
    }

    /// Fraction of the run done.
    fn progress(&self) -> f64 {
        self.watch.done() as f64 / 1e6
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        // the thread stops at its next tick or send
        self.watch.cancel();
    }
}
