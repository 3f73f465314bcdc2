//! What armlab needs of the platform beneath it: starting worker threads only while the address
//! space has room for them, so that a pool too large for a memory limit fails with an error in
//! the spawning thread instead of aborting the process (glibc malloc arenas, thread stacks).
//! The experiment layer's pools and the Python bindings' pool start their threads here.

/// Address space that must be free before a worker thread is started: its stack (2 MB by
/// default) with room to spare for the threads already started to finish starting. Above glibc
/// malloc's largest mmap threshold (32 MB), so that the probe is always a mapping of its own,
/// returned to the system when it is freed, and never a part of the heap kept for later.
const THREAD_HEADROOM_BYTES: usize = 64 << 20;

/// Start one worker of a pool, or refuse to when the address space is nearly used up.
///
/// A thread that starts with no address space left panics inside the standard library (its
/// signal stack cannot be mapped) and the process aborts on the allocation of that panic's
/// message, so a pool of too many threads under a memory limit aborted (exit 134) in 23 of 400
/// tries (`ulimit -v 400000`, `--threads 1000`, a loaded machine) instead of failing with a
/// clear error. [`spawn_worker`] reserves the headroom first (and frees it at once), so that the
/// pool's build fails cleanly in the spawning thread before that point, and starts the workers
/// one at a time, since a starting thread's malloc arena takes address space from under the
/// next one: headroom alone still aborted 2 in 400 tries, headroom and one at a time 0 in 900.
pub(crate) fn spawn_with_headroom(thread: rayon::ThreadBuilder) -> std::io::Result<()> {
    spawn_worker(thread, rayon::ThreadBuilder::run)
}

/// Start one worker of a rayon pool (a `spawn_handler`), as rayon would but only while
/// [`THREAD_HEADROOM_BYTES`] of address space are free and one at a time (it returns once the
/// thread has started), running `run(thread)` on it: rayon's own loop, or that loop inside
/// whatever the thread must hold for its life (the Python bindings keep a Python thread state
/// there).
pub fn spawn_worker(
    thread: rayon::ThreadBuilder,
    run: impl FnOnce(rayon::ThreadBuilder) + Send + 'static,
) -> std::io::Result<()> {
    let mut room: Vec<u8> = Vec::new();
    room.try_reserve_exact(THREAD_HEADROOM_BYTES).map_err(|_| {
        std::io::Error::new(
            std::io::ErrorKind::OutOfMemory,
            "no address space left for another thread's stack",
        )
    })?;
    drop(room);
    let mut b = std::thread::Builder::new();
    if let Some(name) = thread.name() {
        b = b.name(name.to_owned());
    }
    if let Some(size) = thread.stack_size() {
        b = b.stack_size(size);
    }
    let (started, wait) = std::sync::mpsc::channel::<()>();
    b.spawn(move || {
        // The thread's first allocation gets it a malloc arena, a reservation of up to 128 MB of
        // address space. Made here, before the next worker starts, so that no thread starts (and
        // maps its signal stack) while another is taking address space.
        drop(std::hint::black_box(Box::new(0u8)));
        let _ = started.send(());
        run(thread)
    })?;
    // Whether it started or died starting (the sender then dropped), the next one may go.
    let _ = wait.recv();
    Ok(())
}
