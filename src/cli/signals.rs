//! Signals: SIGINT, SIGTERM and SIGHUP all stop a run the same way — at the next control instant,
//! with every log finalised — and the process then exits 128 + the signal's number (130, 143,
//! 129), as shells, Slurm and Kubernetes expect. A second signal exits at once.

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::{Arc, OnceLock};

/// The stop flag the signals set, and the first signal caught.
struct Caught {
    stop: Arc<AtomicBool>,
    signal: AtomicI32,
}

fn caught() -> &'static Caught {
    static CAUGHT: OnceLock<Caught> = OnceLock::new();
    CAUGHT.get_or_init(|| {
        let c = Caught {
            stop: Arc::new(AtomicBool::new(false)),
            signal: AtomicI32::new(0),
        };
        let stop = c.stop.clone();
        // A thread that waits for the signals, so that the handler itself does nothing unsafe.
        // If the handlers cannot be installed, runs simply cannot be stopped cleanly.
        if let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) {
            let _ = std::thread::Builder::new()
                .name("signals".into())
                .spawn(move || {
                    for sig in signals.forever() {
                        // The signal first, then the flag: whoever sees the flag finds the signal.
                        let first = caught_signal()
                            .compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst)
                            .is_ok();
                        if !first {
                            // A second signal: the user insists.
                            std::process::exit(128 + sig);
                        }
                        stop.store(true, Ordering::SeqCst);
                    }
                });
        }
        c
    })
}

fn caught_signal() -> &'static AtomicI32 {
    &caught().signal
}

/// The stop flag, with the signal handlers installed (once per process).
pub fn stop_flag() -> Arc<AtomicBool> {
    caught().stop.clone()
}

/// The first signal caught, if any (0 for none).
pub fn signal() -> i32 {
    caught().signal.load(Ordering::SeqCst)
}

/// The conventional name of a signal number.
pub fn name(sig: i32) -> &'static str {
    match sig {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}
