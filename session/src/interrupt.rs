//! Ctrl-C (SIGINT) and SIGTERM during training: the first one asks the loop to stop after
//! the current step, write a checkpoint and exit with code 130; a second one exits at once
//! (still 130: every file the run writes is written atomically, so the previous checkpoint is
//! intact).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Once;

/// Set by the signal handler.
static REQUESTED: AtomicBool = AtomicBool::new(false);
static INSTALL: Once = Once::new();

/// The exit code of an interrupted run (128 + SIGINT, what shells report for Ctrl-C).
pub const EXIT_CODE: u8 = 130;

#[cfg(unix)]
extern "C" fn on_signal(_: libc::c_int) {
    // Only async-signal-safe calls here: an atomic swap, and _exit on the second signal.
    if REQUESTED.swap(true, Ordering::SeqCst) {
        unsafe { libc::_exit(EXIT_CODE as libc::c_int) };
    }
}

/// Installs the handler for SIGINT and SIGTERM (once a process; later calls do nothing).
pub fn install() {
    INSTALL.call_once(|| {
        #[cfg(unix)]
        unsafe {
            // SAFETY: a zeroed sigaction with a handler that only touches an atomic and calls
            // _exit; sigemptyset initialises the mask before use.
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as *const () as libc::sighandler_t;
            libc::sigemptyset(&mut action.sa_mask);
            action.sa_flags = libc::SA_RESTART;
            for sig in [libc::SIGINT, libc::SIGTERM] {
                libc::sigaction(sig, &action, std::ptr::null_mut());
            }
        }
    });
}

/// Whether a stop was asked for.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// The error a command returns when it stopped on a signal: `main` prints its message (one
/// line, no `error:` prefix) and exits with [`EXIT_CODE`].
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Interrupted {}
