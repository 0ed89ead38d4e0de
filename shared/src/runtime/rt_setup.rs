//! Real-time setup of a service process: timer slack always; SCHED_FIFO, mlockall, CPU
//! affinity and PM QoS (`cpu_dma_latency_us`) when the scenario asks and the OS permits. A refusal is a warning, not an
//! error: the service runs on, and says so in its heartbeat. Under `--rt strict`
//! ([`RtPolicy`]) SCHED_FIFO and mlockall are asked whatever the scenario says, and a
//! refusal of those or of the affinity ([`refusals`]) keeps the service from starting.

use crate::runtime::clock::set_timer_slack_1ns;
use crate::runtime::cpus;
use crate::scenario::RuntimeSection;

/// Try SCHED_FIFO at `priority` on a short-lived thread (so the caller's is never
/// changed): what `auv doctor` and the BlueOS extension's entry report.
pub fn try_fifo(priority: i32) -> std::io::Result<()> {
    std::thread::spawn(move || {
        let p = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: valid sched_param; pid 0 is this (short-lived) thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) } != 0 {
            return Err(std::io::Error::last_os_error());
        }
        let back = libc::sched_param { sched_priority: 0 };
        // SAFETY: as above; going back to SCHED_OTHER is always permitted.
        unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &back) };
        Ok(())
    })
    .join()
    .unwrap_or_else(|_| Err(std::io::Error::other("the trial thread panicked")))
}

/// Try mlockall of this process (current and future pages), undone at once.
pub fn try_mlockall() -> std::io::Result<()> {
    // SAFETY: plain syscalls; munlockall undoes mlockall.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: as above.
    unsafe { libc::munlockall() };
    Ok(())
}

/// How much real time a run insists on (`--rt`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RtPolicy {
    /// SCHED_FIFO at the scenario's priority, mlockall and the scenario's affinity are
    /// required: a 1 kHz service not granted them does not start, and nothing is armed.
    Strict,
    /// What the scenario asks, a refusal a warning and `RT_DEGRADED` (the default but
    /// for an armed vehicle).
    Warn,
    /// No real-time setup at all (normal scheduling, nothing locked or pinned).
    Off,
}

impl RtPolicy {
    pub fn name(self) -> &'static str {
        match self {
            RtPolicy::Strict => "strict",
            RtPolicy::Warn => "warn",
            RtPolicy::Off => "off",
        }
    }

    /// `rt` as this policy runs it.
    pub fn applied_to(self, rt: &mut RuntimeSection) {
        match self {
            RtPolicy::Strict => {
                rt.sched_fifo = true;
                rt.lock_memory = true;
                rt.rt_strict = true;
            }
            RtPolicy::Warn => rt.rt_strict = false,
            RtPolicy::Off => {
                rt.sched_fifo = false;
                rt.lock_memory = false;
                rt.cpu = None;
                rt.cpu_dma_latency_us = None;
                rt.rt_strict = false;
            }
        }
    }
}

/// What part of the setup a warning is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Item {
    TimerSlack,
    Affinity,
    LockMemory,
    PmQos,
    Fifo,
}

/// The warnings of [`apply_items`] that `--rt strict` does not accept: SCHED_FIFO,
/// mlockall, the affinity.
pub fn refusals(items: &[(Item, String)]) -> Vec<&str> {
    items
        .iter()
        .filter(|(i, _)| matches!(i, Item::Fifo | Item::LockMemory | Item::Affinity))
        .map(|(_, w)| w.as_str())
        .collect()
}

/// Apply the setup; returns the warnings (empty when everything asked for was granted).
/// Never panics, whatever `rt` holds: what cannot be done is a warning.
pub fn apply(rt: &RuntimeSection) -> Vec<String> {
    apply_items(rt).into_iter().map(|(_, w)| w).collect()
}

/// [`apply`], each warning with what it is about.
pub fn apply_items(rt: &RuntimeSection) -> Vec<(Item, String)> {
    let mut warnings = Vec::new();
    if !set_timer_slack_1ns() {
        warnings.push((
            Item::TimerSlack,
            "cannot set the timer slack to 1 ns: sleeps wake up to 50 us late".to_string(),
        ));
    }
    if let Some(cpu) = rt.cpu.filter(|c| !cpus::exists(*c)) {
        // The scenario loader refuses such a number; this is for any other caller, since
        // `CPU_SET` past the end of the set would panic.
        warnings.push((
            Item::Affinity,
            format!(
                "cannot pin to CPU {cpu}: this machine has CPUs 0 to {}",
                cpus::configured() - 1
            ),
        ));
    } else if let Some(cpu) = rt.cpu {
        // SAFETY: a zeroed cpu_set_t is valid; `cpu` is below CPU_SETSIZE (checked just
        // above), so CPU_SET writes inside it.
        let r = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if r != 0 {
            warnings.push((
                Item::Affinity,
                format!(
                    "cannot pin to CPU {cpu}: {}",
                    std::io::Error::last_os_error()
                ),
            ));
        }
    }
    if rt.lock_memory {
        // SAFETY: plain syscall.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            warnings.push((
                Item::LockMemory,
                format!(
                    "mlockall refused ({}): pages may fault on the tick",
                    std::io::Error::last_os_error()
                ),
            ));
        }
    }
    if let Some(us) = rt.cpu_dma_latency_us {
        if let Err(e) = crate::runtime::pm_qos::PmQos::hold_for_life(us) {
            warnings.push((
                Item::PmQos,
                format!(
                    "PM QoS {us} us refused ({e}): the CPUs may sleep deep between ticks (write access to {} is needed)",
                    crate::runtime::pm_qos::DEVICE
                ),
            ));
        }
    }
    if rt.sched_fifo {
        let param = libc::sched_param {
            sched_priority: rt.fifo_priority,
        };
        // SAFETY: a valid sched_param for this thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
            warnings.push((
                Item::Fifo,
                format!(
                    "SCHED_FIFO priority {} refused ({}): running at normal priority (grant CAP_SYS_NICE or run as root)",
                    rt.fifo_priority,
                    std::io::Error::last_os_error()
                ),
            ));
        }
    }
    warnings
}
