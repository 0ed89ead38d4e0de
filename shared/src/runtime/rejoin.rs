//! A service restarted by `auv run` rejoins the running epoch (issue 8): the run control
//! is in the topic's history, and where the run was comes from the supervisor as a
//! [`Resume`] addressed to this process.

use std::time::{Duration, Instant};

use anyhow::{bail, Result};

use crate::messages::{Resume, ServiceKind};
use crate::runtime::bus::Bus;
use crate::runtime::names;
use crate::runtime::stop::StopFlag;

/// How a service starts: as the run starts, or into a run that is going on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Join {
    #[default]
    Start,
    /// Restarted by the supervisor (`--rejoin`).
    Rejoin,
}

/// The supervisor's resume for this process (`kind`, this pid), waiting up to `timeout`.
pub fn await_resume(
    bus: &Bus,
    kind: ServiceKind,
    stop: &StopFlag,
    timeout: Duration,
) -> Result<Resume> {
    let sub = bus.subscriber::<Resume>(names::RESUME, 8)?;
    let me = std::process::id();
    let t0 = Instant::now();
    loop {
        while let Ok(Some(s)) = sub.receive() {
            let r = *s.payload();
            if r.service == kind as u32 && r.pid == me {
                return Ok(r);
            }
        }
        if stop.is_set() {
            bail!("stopped while waiting to rejoin");
        }
        if t0.elapsed() > timeout {
            bail!(
                "no resume from the supervisor within {timeout:?} (--rejoin is for services that auv run restarts)"
            );
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}
