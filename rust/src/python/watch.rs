//! A run watched from Python: the flag that cancels it and its progress,
//! shared between the thread that runs and the thread that holds the GIL
//! (one run or many, blocking or streamed), and the blocking wait that
//! polls Ctrl-C and draws the progress bar.

use std::io::Write;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use pyo3::exceptions::PyRuntimeError;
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

/// Run `work` off the GIL; poll Ctrl-C and draw progress (done/total) after
/// two seconds when asked.
pub(crate) fn watched<T: Send>(
    py: Python<'_>,
    progress: bool,
    total: u64,
    unit: &str,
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
            let start = Instant::now();
            let mut drawn = false;
            loop {
                match done_rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(()) | Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                }
                if interrupted.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        watch.cancel();
                        interrupted = Some(e);
                    }
                }
                let el = start.elapsed().as_secs_f64();
                if progress && el > 2.0 {
                    let done = watch.done().min(total);
                    let frac = done as f64 / total as f64;
                    let eta = if frac > 0.0 {
                        el * (1.0 - frac) / frac
                    } else {
                        f64::NAN
                    };
                    let bar: String = (0..30)
                        .map(|i| if (i as f64) < 30.0 * frac { '#' } else { '.' })
                        .collect();
                    let count = if unit.is_empty() {
                        format!("{:5.1}%", 100.0 * frac)
                    } else {
                        format!("{done}/{total} {unit}")
                    };
                    eprint!("\r[{bar}] {count}  {el:6.1}s elapsed, ETA {eta:6.1}s ");
                    let _ = std::io::stderr().flush();
                    drawn = true;
                }
            }
            if drawn {
                eprintln!();
            }
            handle.join()
        })
    });
    if let Some(e) = interrupted {
        return Err(e);
    }
    result.map_err(|_| PyRuntimeError::new_err("granrs: internal error (a worker thread panicked)"))
}
