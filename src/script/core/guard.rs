//! `guard`: a panic inside a native function becomes a script error that says
//! it is a modpol bug and where it happened, instead of crossing into the engine.

use super::{err, RResult};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, Once};

static ACTIVE_GUARDS: AtomicUsize = AtomicUsize::new(0);
static LAST_PANIC: Mutex<Option<String>> = Mutex::new(None);
static HOOK: Once = Once::new();

/// Install (once per process) a panic hook that stays silent while a [`guard`]
/// is active and remembers the panic's message and Rust location for it; outside
/// a guard it defers to the previous hook.
pub fn install_panic_hook() {
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if ACTIVE_GUARDS.load(Ordering::SeqCst) > 0 {
                let msg = if let Some(s) = info.payload().downcast_ref::<&str>() {
                    (*s).to_string()
                } else if let Some(s) = info.payload().downcast_ref::<String>() {
                    s.clone()
                } else {
                    "unknown panic".to_string()
                };
                let place = info
                    .location()
                    .map(|l| format!(" at {}:{}", l.file(), l.line()))
                    .unwrap_or_default();
                if let Ok(mut last) = LAST_PANIC.lock() {
                    *last = Some(format!("{msg}{place}"));
                }
            } else {
                previous(info);
            }
        }));
    });
}

/// Run `f`, turning a panic into a script error that says it is a modpol bug and
/// where it happened. Every native function body goes through this.
pub fn guard<T>(f: impl FnOnce() -> RResult<T>) -> RResult<T> {
    install_panic_hook();
    ACTIVE_GUARDS.fetch_add(1, Ordering::SeqCst);
    let out = catch_unwind(AssertUnwindSafe(f));
    ACTIVE_GUARDS.fetch_sub(1, Ordering::SeqCst);
    match out {
        Ok(r) => r,
        Err(_) => {
            let what = LAST_PANIC
                .lock()
                .ok()
                .and_then(|mut l| l.take())
                .unwrap_or_else(|| "unknown panic".into());
            Err(err(format!(
                "internal error in modpol (this is a bug, please report it): {what}"
            )))
        }
    }
}
