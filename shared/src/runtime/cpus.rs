//! Which CPU numbers exist on this machine: what `[runtime] cpu` may name.
//!
//! A `cpu_set_t` holds `CPU_SETSIZE` (1024) CPUs; `CPU_SET` beyond that indexes out of
//! the set and panics, so a number is checked here before it ever reaches `libc`.

/// The number of CPUs the kernel has configured (online or not): the valid CPU numbers
/// are `0..configured()`. Falls back to the CPUs this process may run on when `sysconf`
/// cannot say. Never more than `CPU_SETSIZE`.
pub fn configured() -> usize {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_CONF) };
    let n = if n > 0 {
        n as usize
    } else {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    };
    n.min(libc::CPU_SETSIZE as usize)
}

/// Whether `cpu` is a CPU number of this machine (and fits a `cpu_set_t`).
pub fn exists(cpu: usize) -> bool {
    cpu < configured()
}
