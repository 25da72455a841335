//! Process-wide settings a host program chooses once at start-up; the
//! `modpol` binary applies them, programs that embed [`crate::Runtime`] may.

/// Keep freed heap memory in the process instead of handing it back to the
/// kernel at once.
///
/// glibc returns the top of the heap to the kernel as soon as more than
/// 128 KiB of it are free, and serves blocks of 128 KiB and more straight from
/// `mmap`. A script that makes and drops the same values over and over (100
/// sampled trajectories are 640 KB) then takes a page fault, and the kernel
/// clears a page, for every 4 KiB it touches: 30 % of the time of `sample`
/// in the benchmarks went there. With this, up to 256 MiB of freed heap
/// stay mapped for reuse and blocks below 32 MiB come from the heap. Only
/// the allocator's bookkeeping changes, never a result. A no-op on other C
/// libraries.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only sets allocator parameters; it is safe to call
        // at any time, and a refused value leaves the default in place.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 256 << 20);
            libc::mallopt(libc::M_TOP_PAD, 16 << 20);
        }
    }
}

static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Ask whatever runs to stop at its next safe point: a script between two
/// operations, `learn` between two iterations (after its checkpoint of the
/// last one is written). The `modpol` binary calls this on Ctrl-C.
pub fn request_interrupt() {
    INTERRUPTED.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Whether a stop was asked for (see [`request_interrupt`]).
pub fn interrupted() -> bool {
    INTERRUPTED.load(std::sync::atomic::Ordering::Relaxed)
}

thread_local! {
    /// The wall-clock deadline of the script this thread runs (set around an
    /// evaluation by the `Runtime` with a deadline).
    static DEADLINE: std::cell::Cell<Option<std::time::Instant>> = const { std::cell::Cell::new(None) };
}

/// Run `f` with `deadline` as this thread's script deadline (restored after):
/// long native loops (`learn` between iterations, `simulate` between
/// rollouts, `animate` between frames) stop at it as they do at Ctrl-C.
pub fn with_deadline<T>(deadline: Option<std::time::Instant>, f: impl FnOnce() -> T) -> T {
    struct Restore(Option<std::time::Instant>);
    impl Drop for Restore {
        fn drop(&mut self) {
            DEADLINE.with(|d| d.set(self.0));
        }
    }
    let _restore = Restore(DEADLINE.with(|d| d.replace(deadline)));
    f()
}

/// Why a long native loop should stop now, if it should: a stop request
/// (Ctrl-C), or the deadline of the script this thread runs has passed.
pub fn stop_reason() -> Option<&'static str> {
    if interrupted() {
        return Some("interrupted (Ctrl-C)");
    }
    let past = DEADLINE.with(|d| d.get().is_some_and(|t| std::time::Instant::now() > t));
    past.then_some("stopped at the script's wall-clock deadline")
}

static INTERRUPTIBLE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether stop requests are delivered (after [`stop_on_ctrl_c`], or
/// [`set_interruptible`]): a `Runtime` made then polls for them between
/// script operations. Polling costs a callback per operation, so a host that
/// never interrupts does not pay it.
pub fn interruptible() -> bool {
    INTERRUPTIBLE.load(std::sync::atomic::Ordering::Relaxed)
}

/// Let runtimes made from now on stop at [`request_interrupt`] (a host that
/// interrupts from its own signal handler or thread calls this once).
pub fn set_interruptible() {
    INTERRUPTIBLE.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Forget an earlier stop request (the REPL goes on after an interrupted entry).
pub fn clear_interrupt() {
    INTERRUPTED.store(false, std::sync::atomic::Ordering::SeqCst);
}

/// Make Ctrl-C (and SIGTERM) stop a run cleanly: the first one asks the run
/// to stop at its next safe point (see [`request_interrupt`]); a second one
/// ends the process at once with status 130. Call once, at start-up.
pub fn stop_on_ctrl_c() {
    INTERRUPTIBLE.store(true, std::sync::atomic::Ordering::SeqCst);
    let _ = ctrlc::set_handler(|| {
        if interrupted() {
            std::process::exit(130);
        }
        request_interrupt();
    });
}
