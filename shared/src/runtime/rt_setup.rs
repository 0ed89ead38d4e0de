//! Real-time setup of a service process: timer slack always; SCHED_FIFO, mlockall, CPU
//! affinity and PM QoS (`cpu_dma_latency_us`) when the scenario asks and the OS permits. A refusal is a warning, not an
//! error: the service runs on, and says so in its heartbeat.

use crate::runtime::clock::set_timer_slack_1ns;
use crate::runtime::cpus;
use crate::scenario::RuntimeSection;

/// Apply the setup; returns the warnings (empty when everything asked for was granted).
/// Never panics, whatever `rt` holds: what cannot be done is a warning.
pub fn apply(rt: &RuntimeSection) -> Vec<String> {
    let mut warnings = Vec::new();
    if !set_timer_slack_1ns() {
        warnings
            .push("cannot set the timer slack to 1 ns: sleeps wake up to 50 us late".to_string());
    }
    if let Some(cpu) = rt.cpu.filter(|c| !cpus::exists(*c)) {
        // The scenario loader refuses such a number; this is for any other caller, since
        // `CPU_SET` past the end of the set would panic.
        warnings.push(format!(
            "cannot pin to CPU {cpu}: this machine has CPUs 0 to {}",
            cpus::configured() - 1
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
            warnings.push(format!(
                "cannot pin to CPU {cpu}: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    if rt.lock_memory {
        // SAFETY: plain syscall.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            warnings.push(format!(
                "mlockall refused ({}): pages may fault on the tick",
                std::io::Error::last_os_error()
            ));
        }
    }
    if let Some(us) = rt.cpu_dma_latency_us {
        if let Err(e) = crate::runtime::pm_qos::PmQos::hold_for_life(us) {
            warnings.push(format!(
                "PM QoS {us} us refused ({e}): the CPUs may sleep deep between ticks (write access to {} is needed)",
                crate::runtime::pm_qos::DEVICE
            ));
        }
    }
    if rt.sched_fifo {
        let param = libc::sched_param {
            sched_priority: rt.fifo_priority,
        };
        // SAFETY: a valid sched_param for this thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
            warnings.push(format!(
                "SCHED_FIFO priority {} refused ({}): running at normal priority (grant CAP_SYS_NICE or run as root)",
                rt.fifo_priority,
                std::io::Error::last_os_error()
            ));
        }
    }
    warnings
}
