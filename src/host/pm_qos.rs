//! PM QoS through `/dev/cpu_dma_latency`: while the file is held open with a value
//! written, no CPU enters an idle state whose exit latency is above it (0: the idle CPUs
//! poll instead of halting). Closing the file withdraws the request.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};

pub const PATH: &str = "/dev/cpu_dma_latency";

/// A held PM QoS request; dropped, it is withdrawn.
pub struct PmQos {
    _file: File,
}

impl PmQos {
    /// Ask for at most `us` microseconds of wake-up latency; the error says why not
    /// (the file is usually root's alone, mode 0600).
    pub fn hold(us: i32) -> std::io::Result<PmQos> {
        let mut file = OpenOptions::new().write(true).open(PATH)?;
        file.write_all(&us.to_ne_bytes())?;
        Ok(PmQos { _file: file })
    }
}

/// The latency target now in force (us), when the file is readable. With no request
/// the kernel reports 2000000000 (none).
pub fn current_us() -> Option<i32> {
    let mut b = [0u8; 4];
    File::open(PATH).ok()?.read_exact(&mut b).ok()?;
    Some(i32::from_ne_bytes(b))
}
