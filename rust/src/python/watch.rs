//! A run watched from Python: the flag that cancels it and its progress,
//! shared between the thread that runs and the thread that holds the GIL
//! (one run or many, blocking or streamed), and the blocking wait that
//! polls Ctrl-C and reports progress to a Python callable (which draws it:
//! `granrs.progress`).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use pyo3::exceptions::{PyRuntimeError, PyTypeError};
use pyo3::prelude::*;

use crate::solve::Observer;

/// Shared between a run's thread and the watching one.
#[derive(Debug, Default)]
pub(crate) struct Watch {
    cancel: AtomicBool,
    /// Progress in parts per million (one run) or finished points (many).
    done: AtomicU64,
}

impl Watch {
    pub(crate) fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    pub(crate) fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    pub(crate) fn done(&self) -> u64 {
        self.done.load(Ordering::Relaxed)
    }

    /// One more point of many finished.
    pub(crate) fn finish_one(&self) {
        self.done.fetch_add(1, Ordering::Relaxed);
    }

    /// A run's tick: its progress (when `report`), and whether it goes on.
    pub(crate) fn tick(&self, t: f64, t_end: f64, report: bool) -> bool {
        if report {
            self.done.store((1e6 * t / t_end) as u64, Ordering::Relaxed);
        }
        !self.cancelled()
    }
}

/// The observer of a blocking run: progress (when the second field is
/// set: a single run) and cancellation through the watch.
pub(crate) struct WatchObserver<'a>(pub(crate) &'a Watch, pub(crate) bool);

impl Observer for WatchObserver<'_> {
    fn tick(&mut self, t: f64, t_end: f64) -> bool {
        self.0.tick(t, t_end, self.1)
    }
}

/// Run `work` off the GIL. Every 50 ms, in one visit to the GIL, poll
/// Ctrl-C and report `progress(done, total)` when given a callable; the
/// drawing (and its delay) is Python's, `granrs.progress`. A signal, or an
/// exception of `progress`, cancels the run and is the error returned once
/// its thread has stopped; `progress` is not called again after one.
pub(crate) fn watched<T: Send>(
    py: Python<'_>,
    progress: Option<Py<PyAny>>,
    total: u64,
    work: impl FnOnce(&Watch) -> T + Send,
) -> PyResult<T> {
    let watch = Arc::new(Watch::default());
    let mut interrupted: Option<PyErr> = None;
    let result = py.detach(|| {
        std::thread::scope(|sc| {
            let w = watch.clone();
            // The worker says when it is done, so a short run returns at once
            // instead of on the watcher's next tick.
            let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
            let handle = sc.spawn(move || {
                let out = work(&w);
                let _ = done_tx.send(());
                out
            });
            loop {
                match done_rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(()) | Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                }
                if interrupted.is_some() {
                    continue;
                }
                let visit = Python::attach(|py| {
                    py.check_signals()?;
                    if let Some(report) = &progress {
                        report.call1(py, (watch.done().min(total), total))?;
                    }
                    Ok::<(), PyErr>(())
                });
                if let Err(e) = visit {
                    watch.cancel();
                    interrupted = Some(e);
                }
            }
            handle.join()
        })
    });
    if let Some(e) = interrupted {
        return Err(e);
    }
    result.map_err(|_| PyRuntimeError::new_err("granrs: internal error (a worker thread panicked)"))
}

/// The `progress` argument of a blocking run: a callable, or None.
pub(crate) fn progress_callable(
    py: Python<'_>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Option<Py<PyAny>>> {
    match progress {
        Some(p) if !p.bind(py).is_callable() => Err(PyTypeError::new_err(format!(
            "progress must be a callable progress(done, total) or None, not {}",
            p.bind(py).get_type().name()?
        ))),
        p => Ok(p),
    }
}
