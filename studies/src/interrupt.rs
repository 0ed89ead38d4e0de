//! SIGINT (and SIGTERM) during a study: the workers finish the run they are in, start no
//! other, and the command writes what is done, marked partial, and exits 130. A second
//! SIGINT ends the process at once (exit 130), for a user who will not wait for one run.
//!
//! Not `auv_shared::runtime::stop::StopFlag`: a study needs the second signal to end it,
//! which the services' flag (the tick loop's, read once a tick) must never do.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use signal_hook::consts::{SIGINT, SIGTERM};

/// The exit status of an interrupted study (128 + SIGINT, as a shell reports it).
pub const EXIT_INTERRUPTED: u8 = 130;

#[derive(Clone, Default)]
pub struct Interrupt(Arc<AtomicBool>);

impl Interrupt {
    /// Install the handlers: the first signal sets the flag, the second exits.
    pub fn install() -> std::io::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [SIGINT, SIGTERM] {
            // Registered first: it sees the flag before this signal's own handler sets it.
            signal_hook::flag::register_conditional_shutdown(
                sig,
                i32::from(EXIT_INTERRUPTED),
                Arc::clone(&flag),
            )?;
            signal_hook::flag::register(sig, Arc::clone(&flag))?;
        }
        Ok(Self(flag))
    }

    /// A flag no signal sets (tests, library use).
    pub fn never() -> Self {
        Self::default()
    }

    #[inline]
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    pub fn set(&self) {
        self.0.store(true, Ordering::Relaxed)
    }
}
