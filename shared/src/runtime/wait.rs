//! Waiting for iceoryx2 events with an absolute deadline, without a WaitSet (which
//! allocates per call): `ppoll` on the listeners' file descriptors.

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;

use super::bus::Svc;
use super::clock::now_ns;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Woke {
    /// At least one listener had an event (all are drained).
    Event,
    /// The deadline passed.
    Timeout,
    /// A signal arrived: look at the stop flag.
    Interrupted,
}

/// Wait until any of `listeners` has an event or CLOCK_MONOTONIC reaches `deadline_ns`.
/// At most 4 listeners. Drains every listener before returning.
pub fn wait_any(listeners: &[&Listener<Svc>], deadline_ns: u64) -> Woke {
    let mut fds = [libc::pollfd {
        fd: -1,
        events: libc::POLLIN,
        revents: 0,
    }; 4];
    let n = listeners.len().min(4);
    for (i, l) in listeners.iter().take(n).enumerate() {
        // SAFETY: the descriptor belongs to the listener, which outlives this call; it is
        // only polled, never closed.
        fds[i].fd = unsafe { l.file_descriptor().native_handle() };
    }
    let now = now_ns();
    let rem = deadline_ns.saturating_sub(now);
    let ts = libc::timespec {
        tv_sec: (rem / 1_000_000_000) as libc::time_t,
        tv_nsec: (rem % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: fds points to n valid pollfd entries; ts is a valid timespec.
    let r = unsafe { libc::ppoll(fds.as_mut_ptr(), n as libc::nfds_t, &ts, std::ptr::null()) };
    let woke = if r > 0 {
        Woke::Event
    } else if r == 0 {
        Woke::Timeout
    } else {
        Woke::Interrupted
    };
    if woke == Woke::Event {
        for l in listeners.iter().take(n) {
            let _ = l.try_wait(|_| {});
        }
    }
    woke
}
