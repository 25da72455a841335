//! Progress bars for long operations (indicatif). Hidden when stderr is not a
//! terminal or when the user asked for quiet output (`--quiet`).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};

static QUIET: AtomicBool = AtomicBool::new(false);

/// Hide (or show again) every progress bar of this process.
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, Ordering::SeqCst);
}

/// True when progress output is suppressed by `--quiet`.
pub fn is_quiet() -> bool {
    QUIET.load(Ordering::SeqCst)
}

/// A progress bar over `len` steps with a message; hidden when quiet or when
/// stderr is not a terminal.
pub fn bar(len: u64, message: &str) -> Progress {
    let visible = !is_quiet() && std::io::stderr().is_terminal();
    let pb = if visible {
        let pb = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
        let style = ProgressStyle::with_template(
            "{spinner} {msg} [{bar:30}] {pos}/{len} ({elapsed}, eta {eta}) {prefix}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
        pb.set_style(style);
        pb
    } else {
        ProgressBar::hidden()
    };
    pb.set_message(message.to_string());
    Progress { pb }
}

/// A handle to one progress bar.
pub struct Progress {
    pb: ProgressBar,
}

impl Progress {
    /// Advance by `n` steps.
    pub fn inc(&self, n: u64) {
        self.pb.inc(n);
    }

    /// Set the position.
    pub fn set(&self, pos: u64) {
        self.pb.set_position(pos);
    }

    /// Show a short status after the bar (e.g. the current return).
    pub fn status(&self, s: impl Into<String>) {
        self.pb.set_prefix(s.into());
    }

    /// True when the bar is drawn.
    pub fn is_visible(&self) -> bool {
        !self.pb.is_hidden()
    }

    /// Remove the bar.
    pub fn finish(&self) {
        self.pb.finish_and_clear();
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.pb.finish_and_clear();
    }
}
