//! Where armlab's work runs when Python calls it: a thread of its own for each call, while
//! Python's main thread watches for Ctrl-C ([`interruptible`]), and one rayon pool for the
//! parallel part ([`pool`]), rebuilt in a process forked after it started. Three rules hold for
//! every call:
//! - a panic on any of these threads becomes an `ArmlabError` for the caller, who is never
//!   left waiting;
//! - a call made from inside a run (a controller's `control()` calling `armlab.compare`) is
//!   refused at once ([`not_reentrant`]): armlab's threads are all busy with the run that made it,
//!   so it would wait for ever;
//! - the pool's workers keep their Python thread states for their whole life.

use crate::errors::{armlab_error, panicked};
use pyo3::prelude::*;
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

thread_local! {
    /// True on a thread that does armlab's work for a Python call (the pool's workers, a
    /// call's own thread).
    static IN_WORK: Cell<bool> = const { Cell::new(false) };
}

/// Refuse `what` (an armlab call) when it comes from one of armlab's own threads, i.e. from
/// inside a run: a Python controller's `control()`, `reset()` or copy.
pub fn not_reentrant(py: Python<'_>, what: &str) -> PyResult<()> {
    if IN_WORK.with(Cell::get) {
        return Err(armlab_error(
            py,
            format!(
                "{what} was called from inside a run (a controller's control(), reset() or copy): \
                 armlab's threads are busy with the call that runs it, so it would wait for ever. \
                 Make the call outside the run"
            ),
        ));
    }
    Ok(())
}

/// The pool and the process it was built in.
static POOL: Mutex<Option<(u32, Arc<rayon::ThreadPool>)>> = Mutex::new(None);

/// armlab's thread pool for this process: built on first use, with workers that hold a Python
/// thread state for their whole life (attached once, then detached). A Python controller takes
/// the GIL at every control instant; on a thread without a state of its own each take would
/// make one and delete it again, about 12 µs an instant (measured, a compare of two replaying
/// Python controllers), against 0.4–0.8 µs with one that lasts.
///
/// After `os.fork()` the child has none of the parent's threads: a pool built before the fork
/// would take work and never do it. The pool therefore remembers the process id it was built
/// in, and a child builds its own (the parent's is forgotten, never dropped: its threads do not
/// exist there). Call with the GIL released, since a new pool's workers attach as they start.
pub fn pool() -> Arc<rayon::ThreadPool> {
    let pid = std::process::id();
    let mut slot = POOL.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((built_in, p)) = slot.as_ref()
        && *built_in == pid
    {
        return p.clone();
    }
    if let Some(old) = slot.take() {
        // Built in the parent: its threads are not in this process.
        std::mem::forget(old);
    }
    let p = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .spawn_handler(|thread| {
                armlab::experiment::spawn_worker(thread, |t| {
                    IN_WORK.with(|w| w.set(true));
                    Python::attach(|py| py.detach(|| t.run()))
                })
            })
            .build()
            .expect("armlab's thread pool starts (each worker checks its headroom first)"),
    );
    *slot = Some((pid, p.clone()));
    p
}

/// How often Python's thread looks for a signal while armlab works.
const SIGNAL_CHECK: std::time::Duration = std::time::Duration::from_millis(50);

/// Run `work` on armlab's pool, with the GIL released, on a thread of its own, while Python's
/// thread checks for signals every [`SIGNAL_CHECK`]. A signal whose handler raises (Ctrl-C:
/// `KeyboardInterrupt`) sets `stop`, so that the work ends at its next control instant with its
/// logs finalised, and is then raised. (Python runs signal handlers only on its main thread and
/// only between bytecodes, so work that held that thread in Rust could not be stopped before it
/// ended.) A panic of the work, on its thread or on the pool's, is an `ArmlabError`.
pub fn interruptible<T: Send>(
    py: Python<'_>,
    what: &str,
    stop: &AtomicBool,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    not_reentrant(py, what)?;
    let done = AtomicBool::new(false);
    let mut raised: Option<PyErr> = None;
    let caller = std::thread::current();
    let out = std::thread::scope(|s| {
        let worker = s.spawn(|| {
            IN_WORK.with(|w| w.set(true));
            // Attached once and then detached, the thread keeps its Python thread state, so that
            // a Python controller's attach at every control instant reuses it (see `pool`).
            let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                Python::attach(|py| py.detach(|| pool().install(work)))
            }));
            // Whatever happened, the caller stops waiting.
            done.store(true, Ordering::SeqCst);
            caller.unpark();
            out
        });
        while !done.load(Ordering::SeqCst) {
            py.detach(|| std::thread::park_timeout(SIGNAL_CHECK));
            if raised.is_none()
                && let Err(e) = py.check_signals()
            {
                stop.store(true, Ordering::SeqCst);
                raised = Some(e);
            }
        }
        // The worker caught its panic, so joining it cannot fail.
        worker.join().unwrap_or_else(Err)
    });
    match (raised, out) {
        (Some(e), _) => Err(e),
        (None, Ok(v)) => Ok(v),
        (None, Err(payload)) => Err(panicked(
            py,
            &armlab::experiment::panic_message(payload.as_ref()),
        )),
    }
}

/// Run `work` on armlab's pool from Python's thread with the GIL released (a step of a vector
/// environment: short, so not watched for signals); a panic is an `ArmlabError`.
pub fn on_pool<T: Send>(
    py: Python<'_>,
    what: &str,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    not_reentrant(py, what)?;
    py.detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| pool().install(work))))
        .map_err(|payload| panicked(py, &armlab::experiment::panic_message(payload.as_ref())))
}

/// A panic where the tests ask for one, to check that it reaches Python as an `ArmlabError`
/// and leaves nothing waiting: `"call"` on the call's own thread, `"pool"` on a worker of the
/// pool, `"step"` inside [`on_pool`]. Not part of the API.
#[pyfunction]
pub fn _panic_for_tests(py: Python<'_>, r#where: &str) -> PyResult<()> {
    use rayon::prelude::*;
    let stop = AtomicBool::new(false);
    match r#where {
        "call" => interruptible(py, "_panic_for_tests", &stop, || {
            panic!("asked to panic on the call's thread")
        }),
        "pool" => interruptible(py, "_panic_for_tests", &stop, || {
            (0..64).into_par_iter().for_each(|i| {
                if i == 37 {
                    panic!("asked to panic on a worker of the pool")
                }
            })
        }),
        "step" => on_pool(py, "_panic_for_tests", || {
            (0..64).into_par_iter().for_each(|i| {
                if i == 37 {
                    panic!("asked to panic in a step")
                }
            })
        }),
        _ => Err(pyo3::exceptions::PyValueError::new_err(
            "where: expected call, pool or step",
        )),
    }
}
