//! The stop flag: SIGTERM and SIGINT set it; the tick loop reads it (an atomic load).
//!
//! Which signal it was matters to a supervised plant: `auv run` ends a run with SIGINT
//! (the plant's last state, flagged FINAL, ends it for everyone), while a SIGTERM under
//! `auv run` is a `term` fault: the plant leaves without ending the run, and is restarted.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[derive(Clone)]
pub struct StopFlag {
    any: Arc<AtomicBool>,
    term: Arc<AtomicBool>,
}

/// Set by `auv run` in the environment of the services it starts.
pub const SUPERVISED_ENV: &str = "AUV_SUPERVISED";

/// Whether this process was started by `auv run` (which restarts it, and ends the run
/// with SIGINT).
pub fn supervised() -> bool {
    std::env::var_os(SUPERVISED_ENV).is_some_and(|v| v == "1")
}

impl StopFlag {
    /// Install handlers for SIGTERM and SIGINT that only set the flag.
    pub fn install() -> std::io::Result<Self> {
        let any = Arc::new(AtomicBool::new(false));
        let term = Arc::new(AtomicBool::new(false));
        signal_hook::flag::register(signal_hook::consts::SIGTERM, any.clone())?;
        signal_hook::flag::register(signal_hook::consts::SIGTERM, term.clone())?;
        signal_hook::flag::register(signal_hook::consts::SIGINT, any.clone())?;
        Ok(Self { any, term })
    }

    pub fn new_unregistered() -> Self {
        Self {
            any: Arc::new(AtomicBool::new(false)),
            term: Arc::new(AtomicBool::new(false)),
        }
    }

    #[inline]
    pub fn is_set(&self) -> bool {
        self.any.load(Ordering::Relaxed)
    }

    /// The stop came from SIGTERM.
    pub fn by_sigterm(&self) -> bool {
        self.term.load(Ordering::Relaxed)
    }

    /// A `term` fault under `auv run` (SIGTERM to a supervised process): leave at once,
    /// without ending the run or waiting for the recorder; a successor takes over.
    pub fn is_term_fault(&self) -> bool {
        self.by_sigterm() && supervised()
    }

    pub fn set(&self) {
        self.any.store(true, Ordering::Relaxed)
    }
}
