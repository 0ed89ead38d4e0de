//! The dashboard below the vehicle's 1 kHz services: when it runs on the vehicle computer
//! (a page opened there, or a dashboard beside the stack), its threads must never take a
//! core from a service that is due. At `nice` 10 the scheduler gives them about a tenth of
//! the weight of a nice-0 thread. Applied to every thread there is (on Linux, nice is per
//! thread), before the Zenoh session and tokio start theirs, which inherit it.

use anyhow::{Context, Result};

/// The default of `--nice` (0: leave the priority as it is).
pub const DEFAULT_NICE: i32 = 10;

/// Every thread of this process at `nice` (0 to 19) or below its priority if it already
/// is lower.
pub fn lower(nice: i32) -> Result<()> {
    anyhow::ensure!((0..=19).contains(&nice), "--nice {nice}: 0 to 19");
    if nice == 0 {
        return Ok(());
    }
    let tasks = std::fs::read_dir("/proc/self/task").context("/proc/self/task")?;
    for t in tasks.flatten() {
        let Ok(tid) = t.file_name().to_string_lossy().parse::<libc::id_t>() else {
            continue;
        };
        // SAFETY: getpriority/setpriority read and set a number of the kernel's.
        unsafe {
            let now = libc::getpriority(libc::PRIO_PROCESS, tid);
            let target = now.max(nice);
            if libc::setpriority(libc::PRIO_PROCESS, tid, target) != 0 {
                anyhow::bail!("--nice {nice}: {}", std::io::Error::last_os_error());
            }
        }
    }
    Ok(())
}
