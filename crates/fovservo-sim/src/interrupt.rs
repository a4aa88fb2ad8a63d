//! A process-wide request to stop: set from a signal handler (the command
//! line's Ctrl-C and SIGTERM), read by the closed loops once per step and by
//! the sweep drivers between chunks, so that a long run stops within a step
//! and what is done so far can still be written whole.
//!
//! One flag for the process is enough: a process runs one command, and a
//! signal is for the whole process. Library users who never set it pay one
//! relaxed load per integration step.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// The flag itself, for a signal handler to set (it is a plain atomic store,
/// which is async-signal-safe).
pub fn flag() -> &'static AtomicBool {
    &REQUESTED
}

/// Asks every running closed loop and sweep to stop.
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}

/// Whether a stop was requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}
