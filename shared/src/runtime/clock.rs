//! CLOCK_MONOTONIC time, absolute-deadline sleeps, and the two clock modes.

/// `realtime` or `lockstep` (see the module docs of [`crate::runtime`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClockMode {
    Realtime,
    Lockstep,
}

pub const TICK_NS: u64 = 1_000_000;

fn ts_ns(ts: &libc::timespec) -> u64 {
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// CLOCK_MONOTONIC in ns.
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid pointer to a timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts_ns(&ts)
}

/// CPU time of this process in ns.
pub fn process_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: as above.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts_ns(&ts)
}

/// Sleep until the absolute CLOCK_MONOTONIC time `t_ns` (`clock_nanosleep(TIMER_ABSTIME)`:
/// no drift, no accumulation of wake-up errors). Returns early on a signal, so that the
/// caller can look at its stop flag.
pub fn sleep_until_ns(t_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (t_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (t_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
}

/// Set this thread's timer slack to 1 ns (the default 50 us is added to every sleep).
pub fn set_timer_slack_1ns() -> bool {
    // SAFETY: prctl with PR_SET_TIMERSLACK takes an unsigned long.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) == 0 }
}
