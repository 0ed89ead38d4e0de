//! PM QoS (`/dev/cpu_dma_latency`): while a process holds the device open with a value,
//! no CPU enters an idle state whose exit latency exceeds it. At 0 the idle CPUs poll
//! instead of halting: a wake-up (the next hop of the lockstep chain, the plant's tick)
//! no longer pays the idle-exit latency of a VM's vCPU. The request ends when the handle
//! is dropped, or when the process dies (the kernel closes the file).

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};

pub const DEVICE: &str = "/dev/cpu_dma_latency";

/// A held PM QoS request.
#[derive(Debug)]
pub struct PmQos {
    _file: File,
    pub latency_us: u32,
}

impl PmQos {
    /// Ask that no CPU sleeps deeper than `latency_us` while this handle lives.
    pub fn hold(latency_us: u32) -> std::io::Result<Self> {
        let mut f = OpenOptions::new().write(true).open(DEVICE)?;
        f.write_all(&(latency_us.min(i32::MAX as u32) as i32).to_ne_bytes())?;
        Ok(Self {
            _file: f,
            latency_us,
        })
    }

    /// Hold it for the rest of the process (a service: its whole life).
    pub fn hold_for_life(latency_us: u32) -> std::io::Result<()> {
        std::mem::forget(Self::hold(latency_us)?);
        Ok(())
    }
}

/// The value in force now (the smallest request of any process), if readable.
pub fn current_us() -> Option<i32> {
    let mut b = [0u8; 4];
    File::open(DEVICE).ok()?.read_exact(&mut b).ok()?;
    Some(i32::from_ne_bytes(b))
}
