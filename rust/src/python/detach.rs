//! The GIL released around long calls, Ctrl-C polled meanwhile, and
//! progress reported.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

/// Calls that touch at least this many array elements run so that Ctrl-C
/// can stop them (see [`detach_polling`]); smaller ones take well under a
/// millisecond and just run.
pub(super) const POLL_MIN_ELEMENTS: usize = 1 << 20;

/// How often a long call looks for a signal.
const POLL_INTERVAL: std::time::Duration = std::time::Duration::from_millis(20);

/// The claim on a one-thread pool's only worker, given back when dropped
/// (also when the job panics).
struct SoleWorker;

static SOLE_WORKER_BUSY: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

impl SoleWorker {
    fn claim() -> Option<SoleWorker> {
        (!SOLE_WORKER_BUSY.swap(true, std::sync::atomic::Ordering::Acquire)).then_some(SoleWorker)
    }
}

impl Drop for SoleWorker {
    fn drop(&mut self) {
        SOLE_WORKER_BUSY.store(false, std::sync::atomic::Ordering::Release);
    }
}

/// Runs `work` with the GIL released and returns its result.
///
/// With `heavy` set, `work` runs on a worker of the pool (a thread of its
/// own if the pool could not be started, or if it has one thread and that
/// one is busy with another call) under a cancel flag
/// ([`crate::parallel::with_cancel`]), while this thread wakes every
/// [`POLL_INTERVAL`] to let Python run its signal handlers, as a long
/// numpy or Python loop would. When a handler raises (Ctrl-C gives
/// `KeyboardInterrupt`), the flag stops the work at its next task or block
/// and that exception is returned; outputs are then partly written.
/// Signal handlers only run on Python's main thread, so a call from another
/// thread is not interrupted (the exception goes to the main thread).
pub(super) fn detach_polling<T: Send>(py: Python<'_>, heavy: bool, work: impl FnOnce() -> T + Send) -> PyResult<T> {
    detach_reporting(py, heavy, None, work)
}

/// [`detach_polling`], and at each poll `progress(fraction)` called with the
/// share of the work's counted tasks done
/// ([`crate::parallel::map_tasks_counted`]), when it has grown. An exception
/// from `progress` stops the work as Ctrl-C does, and is returned.
pub(super) fn detach_reporting<T: Send>(
    py: Python<'_>,
    heavy: bool,
    progress: Option<Py<PyAny>>,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::mpsc::{channel, RecvTimeoutError};
    use std::sync::{Arc, Mutex};
    if !heavy {
        return Ok(py.detach(work));
    }
    let flag = Arc::new(AtomicBool::new(false));
    let counter = Arc::new(crate::parallel::Progress::default());
    let result: Mutex<Option<T>> = Mutex::new(None);
    let interrupt = py.detach(|| {
        let (done_tx, done_rx) = channel::<()>();
        let job = || {
            // Dropped when the job ends, also by a panic: that wakes the
            // poller too.
            let _done = done_tx;
            let r =
                crate::parallel::with_progress(counter.clone(), || crate::parallel::with_cancel(flag.clone(), work));
            *result.lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
        };
        let poll = || {
            let mut interrupt = None;
            let mut shown = 0.0;
            loop {
                match done_rx.recv_timeout(POLL_INTERVAL) {
                    Err(RecvTimeoutError::Timeout) if interrupt.is_none() => {
                        let done = counter.fraction();
                        let checked = Python::attach(|py| {
                            py.check_signals()?;
                            match &progress {
                                Some(report) if done > shown => report.call1(py, (done,)).map(|_| ()),
                                _ => Ok(()),
                            }
                        });
                        shown = done;
                        if let Err(e) = checked {
                            flag.store(true, Ordering::Relaxed);
                            interrupt = Some(e);
                        }
                    }
                    Err(RecvTimeoutError::Timeout) => {}
                    _ => return interrupt,
                }
            }
        };
        // A pool of one thread has one worker: a second Python thread's call
        // would queue behind the first, so it gets a thread of its own
        // instead (measured: two Python threads ran at 1.07 cores without this).
        let pool = crate::parallel::worker_pool();
        let sole = pool.is_some() && crate::parallel::num_threads() <= 1;
        let claimed = sole.then(SoleWorker::claim).flatten();
        match pool {
            Some(pool) if !sole || claimed.is_some() => pool.in_place_scope(|s| {
                s.spawn(|_| job());
                poll()
            }),
            _ => std::thread::scope(|s| {
                let worker = s.spawn(job);
                let interrupt = poll();
                if let Err(panic) = worker.join() {
                    std::panic::resume_unwind(panic);
                }
                interrupt
            }),
        }
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    let r = result.into_inner().unwrap_or_else(|e| e.into_inner());
    r.ok_or_else(|| PyRuntimeError::new_err("the call ended without a result"))
}
