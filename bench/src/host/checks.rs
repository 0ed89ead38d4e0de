//! The host's real-time readiness, one [`Check`] per setting that decides how late a
//! 1 kHz thread wakes. What can be tried is tried (SCHED_FIFO, mlockall, PM QoS), not
//! guessed from permissions; a missing file or a refused call is a value, never a panic.

use serde::Serialize;

use super::parse::{self, Preemption};
use super::pm_qos;

/// One line of `auv doctor`.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    /// A stable key (scripts read `--json`).
    pub name: &'static str,
    /// What the host has.
    pub value: String,
    /// What it means for a 1 kHz service.
    pub meaning: String,
    /// What changes it: a scenario `[runtime]` key, a systemd unit line, a kernel
    /// parameter.
    pub setting: &'static str,
}

/// Every check's name, in the order [`all`] gives them.
pub const NAMES: [&str; 15] = [
    "preemption",
    "cpuidle_driver",
    "cpuidle_states",
    "pm_qos",
    "sched_fifo",
    "mlockall",
    "rlimit_rtprio",
    "rlimit_memlock",
    "cpufreq_governor",
    "isolcpus",
    "nohz_full",
    "cores",
    "timer_slack",
    "rt_throttling",
    "rt_tasks",
];

/// The scheduling priority the scenarios ask for by default (`[runtime] fifo_priority`).
const DEFAULT_FIFO_PRIORITY: i32 = 80;

/// All checks, in the order of [`NAMES`].
pub fn all() -> Vec<Check> {
    let cmdline = read("/proc/cmdline").unwrap_or_default();
    vec![
        preemption(),
        cpuidle_driver(),
        cpuidle_states(),
        pm_qos_check(),
        sched_fifo(),
        mlockall(),
        rlimit_rtprio(),
        rlimit_memlock(),
        governor(),
        isolcpus(&cmdline),
        nohz_full(&cmdline),
        cores(),
        timer_slack(),
        rt_throttling(),
        rt_tasks(),
    ]
}

/// Other tasks at a real-time priority at or above the services' (SCHED_FIFO or RR):
/// whenever they run, a 1 kHz loop waits. The kernel's own per-CPU threads (migration,
/// watchdog, at 99) are expected; anything else is worth knowing before a dive.
fn rt_tasks() -> Check {
    let me = std::process::id();
    let mut found: Vec<(String, u32, u32, u32)> = Vec::new();
    let procs = std::fs::read_dir("/proc").into_iter().flatten().flatten();
    for p in procs {
        let Some(pid) = p.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        if pid == me {
            continue;
        }
        let tasks = std::fs::read_dir(format!("/proc/{pid}/task"))
            .into_iter()
            .flatten()
            .flatten();
        for t in tasks {
            let path = t.path().join("stat");
            let Some(line) = path.to_str().and_then(read) else {
                continue;
            };
            if let Some((name, prio, policy)) = parse::rt_of_stat(&line) {
                if matches!(policy, 1 | 2) && prio >= DEFAULT_FIFO_PRIORITY as u32 {
                    found.push((name, prio, policy, pid));
                }
            }
        }
    }
    found.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let kernel = |n: &str| {
        ["migration/", "watchdog/", "idle_inject/", "rcu_"]
            .iter()
            .any(|k| n.starts_with(k))
    };
    let others: Vec<String> = found
        .iter()
        .filter(|f| !kernel(&f.0))
        .map(|(n, prio, policy, pid)| {
            format!(
                "{n} (pid {pid}, {} {prio})",
                if *policy == 1 { "FIFO" } else { "RR" }
            )
        })
        .collect();
    let n_kernel = found.len() - others.len();
    let (value, meaning) = if others.is_empty() {
        (
            format!("none but the kernel's ({n_kernel} per-CPU threads)"),
            format!("nothing else at priority {DEFAULT_FIFO_PRIORITY} or above takes the CPU from the 1 kHz loops"),
        )
    } else {
        let shown = others
            .iter()
            .take(6)
            .cloned()
            .collect::<Vec<_>>()
            .join(", ");
        (
            format!("{}: {shown}{}", others.len(), if others.len() > 6 { ", ..." } else { "" }),
            format!("these run before the 1 kHz loops (priority {DEFAULT_FIFO_PRIORITY}) whenever they are ready: lower them, or raise [runtime] fifo_priority above them"),
        )
    };
    check(
        "rt_tasks",
        value,
        meaning,
        "chrt -p -f PRIO PID (or the task's own settings); [runtime] fifo_priority",
    )
}

fn read(path: &str) -> Option<String> {
    auv_shared::fs_bounded::read_to_string_bounded(
        std::path::Path::new(path),
        auv_shared::fs_bounded::SMALL,
    )
    .ok()
}

fn check(name: &'static str, value: String, meaning: String, setting: &'static str) -> Check {
    Check {
        name,
        value,
        meaning,
        setting,
    }
}

/// `uname -v`: the kernel's build string, which names its preemption model.
pub fn uname_version() -> String {
    // SAFETY: a zeroed utsname is valid; uname fills NUL-terminated fields.
    let mut u: libc::utsname = unsafe { std::mem::zeroed() };
    if unsafe { libc::uname(&mut u) } != 0 {
        return String::new();
    }
    // SAFETY: `version` is NUL-terminated by uname (and zeroed before).
    unsafe { std::ffi::CStr::from_ptr(u.version.as_ptr()) }
        .to_string_lossy()
        .into_owned()
}

fn preemption() -> Check {
    let v = uname_version();
    let model = parse::classify_preemption(
        &v,
        read("/sys/kernel/realtime").as_deref(),
        read("/sys/kernel/debug/sched/preempt").as_deref(),
    );
    let (value, meaning) = match model {
        Preemption::Rt => (
            "PREEMPT_RT".to_string(),
            "fully preemptible, threaded interrupts: the lowest worst-case wake-up".to_string(),
        ),
        Preemption::Full => (
            "PREEMPT (full)".to_string(),
            "preemptible kernel; worst case set by interrupts and long locked sections".to_string(),
        ),
        Preemption::Dynamic(mode) => {
            let m = mode.clone().unwrap_or_else(|| "mode unreadable".into());
            let meaning = match mode.as_deref() {
                Some("full") | Some("lazy") => "preemptible at boot's choice; not PREEMPT_RT",
                Some(_) => "chosen at boot, not fully preemptible: kernel paths delay wake-ups",
                None => "chosen at boot (debugfs closed); not PREEMPT_RT",
            };
            (format!("PREEMPT_DYNAMIC ({m})"), meaning.to_string())
        }
        Preemption::NotPreemptible => (
            "voluntary/none".to_string(),
            "kernel code is not preempted: ms-long wake-up delays are possible".to_string(),
        ),
    };
    check(
        "preemption",
        value,
        meaning,
        "kernel parameter preempt=full (PREEMPT_DYNAMIC); a PREEMPT_RT kernel (e.g. linux-image-rt)",
    )
}

const CPUIDLE: &str = "/sys/devices/system/cpu/cpuidle";

fn cpuidle_driver() -> Check {
    let driver = read(&format!("{CPUIDLE}/current_driver")).map(|s| s.trim().to_string());
    let governor = read(&format!("{CPUIDLE}/current_governor_ro"))
        .or_else(|| read(&format!("{CPUIDLE}/current_governor")))
        .map(|s| s.trim().to_string());
    let (value, meaning) = match (&driver, &governor) {
        (None, _) => (
            "absent".to_string(),
            "no cpuidle: idle CPUs run the architecture's default halt".to_string(),
        ),
        (Some(d), g) => (
            format!("{d} (governor {})", g.as_deref().unwrap_or("?")),
            match d.as_str() {
                "haltpoll" => "a VM guest: polls briefly, then halts and waits for the host",
                "intel_idle" | "acpi_idle" => "idle CPUs enter C-states; deep ones wake slowly",
                "none" => "no idle states: CPUs halt",
                _ => "idle CPUs enter the states below",
            }
            .to_string(),
        ),
    };
    check(
        "cpuidle_driver",
        value,
        meaning,
        "kernel parameter idle=poll, processor.max_cstate=1, intel_idle.max_cstate=0",
    )
}

fn cpuidle_states() -> Check {
    let mut states = Vec::new();
    for i in 0..32 {
        let dir = format!("/sys/devices/system/cpu/cpu0/cpuidle/state{i}");
        let Some(name) = read(&format!("{dir}/name")) else {
            break;
        };
        let lat: Option<u64> = read(&format!("{dir}/latency")).and_then(|s| s.trim().parse().ok());
        let off = read(&format!("{dir}/disable")).map(|s| s.trim() == "1") == Some(true);
        states.push((name.trim().to_string(), lat, off));
    }
    if states.is_empty() {
        return check(
            "cpuidle_states",
            "absent".into(),
            "no idle states listed for cpu0".into(),
            "PM QoS (/dev/cpu_dma_latency), kernel parameter idle=poll",
        );
    }
    let value = states
        .iter()
        .map(|(n, l, off)| {
            let l = l.map_or("?".to_string(), |l| l.to_string());
            format!("{n} {l}us{}", if *off { " (off)" } else { "" })
        })
        .collect::<Vec<_>>()
        .join(", ");
    let deepest = states
        .iter()
        .filter(|s| !s.2)
        .filter_map(|s| s.1)
        .max()
        .unwrap_or(0);
    let meaning = format!(
        "deepest enabled exit latency {deepest} us (the kernel's figure; a VM's halt costs more)"
    );
    check(
        "cpuidle_states",
        value,
        meaning,
        "PM QoS (/dev/cpu_dma_latency held at 0; [runtime] cpu_dma_latency_us), kernel parameter idle=poll",
    )
}

fn pm_qos_check() -> Check {
    let (value, meaning) = match pm_qos::PmQos::hold(0) {
        Ok(held) => {
            let now = pm_qos::current_us();
            drop(held);
            (
                "writable".to_string(),
                format!(
                    "PM QoS permitted: idle CPUs can be kept polling (target now {})",
                    match pm_qos::current_us().or(now) {
                        Some(2_000_000_000) => "none".to_string(),
                        Some(us) => format!("{us} us"),
                        None => "unreadable".to_string(),
                    }
                ),
            )
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => (
            "absent".to_string(),
            "no PM QoS device: idle states cannot be limited from user space".to_string(),
        ),
        Err(e) => (
            format!("refused ({e})"),
            "cannot keep idle CPUs awake: wake-ups pay the idle exit latency".to_string(),
        ),
    };
    check(
        "pm_qos",
        value,
        meaning,
        "root, or a udev rule: KERNEL==\"cpu_dma_latency\", GROUP=\"auv\", MODE=\"0660\"",
    )
}

use auv_shared::runtime::rt_setup::{try_fifo, try_mlockall};

/// Whether SCHED_FIFO at `priority` is permitted (tried on a thread of its own).
pub fn fifo_permitted(priority: i32) -> bool {
    try_fifo(priority).is_ok()
}

fn sched_fifo() -> Check {
    let (value, meaning) = match (try_fifo(1), try_fifo(DEFAULT_FIFO_PRIORITY)) {
        (Ok(()), Ok(())) => (
            format!("permitted (1 and {DEFAULT_FIFO_PRIORITY} tried)"),
            "the services can preempt normal tasks on their CPU".to_string(),
        ),
        (Ok(()), Err(e)) => (
            format!("permitted at 1, refused at {DEFAULT_FIFO_PRIORITY} ({e})"),
            "RLIMIT_RTPRIO caps the priority below the scenarios' default".to_string(),
        ),
        (Err(e), _) => (
            format!("refused ({e})"),
            "services asking for SCHED_FIFO run at normal priority (and say so)".to_string(),
        ),
    };
    check(
        "sched_fifo",
        value,
        meaning,
        "[runtime] sched_fifo, fifo_priority; unit: LimitRTPRIO=99, AmbientCapabilities=CAP_SYS_NICE",
    )
}

fn mlockall() -> Check {
    let (value, meaning) = match try_mlockall() {
        Ok(()) => (
            "permitted".to_string(),
            "pages can be locked: no page faults on the tick".to_string(),
        ),
        Err(e) => (
            format!("refused ({e})"),
            "a service asking to lock memory may take page faults on the tick".to_string(),
        ),
    };
    check(
        "mlockall",
        value,
        meaning,
        "[runtime] lock_memory; unit: LimitMEMLOCK=infinity, AmbientCapabilities=CAP_IPC_LOCK",
    )
}

#[allow(clippy::unnecessary_cast)] // rlim_t is 32 bits on some 32-bit targets
fn rlimit(resource: libc::__rlimit_resource_t) -> Option<(u64, u64)> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: a valid rlimit pointer.
    (unsafe { libc::getrlimit(resource, &mut r) } == 0)
        .then_some((r.rlim_cur as u64, r.rlim_max as u64))
}

/// Whether this process has `cap` in its effective set (from /proc/self/status).
fn has_capability(cap: u32) -> bool {
    read("/proc/self/status")
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("CapEff:"))
                .and_then(|h| u64::from_str_radix(h.trim(), 16).ok())
        })
        .is_some_and(|mask| mask & (1 << cap) != 0)
}

const CAP_IPC_LOCK: u32 = 14;
const CAP_SYS_NICE: u32 = 23;

fn rlimit_rtprio() -> Check {
    let nice = has_capability(CAP_SYS_NICE);
    let (value, meaning) = match rlimit(libc::RLIMIT_RTPRIO) {
        Some((cur, max)) => (
            format!(
                "{} (hard {})",
                parse::rlimit_text(cur, false),
                parse::rlimit_text(max, false)
            ),
            if nice {
                "CAP_SYS_NICE held: the limit does not apply".to_string()
            } else if cur == 0 {
                "without CAP_SYS_NICE, no SCHED_FIFO at all".to_string()
            } else if cur >= DEFAULT_FIFO_PRIORITY as u64 {
                format!("SCHED_FIFO up to {cur} without privileges")
            } else {
                format!("without CAP_SYS_NICE, SCHED_FIFO only up to priority {cur}")
            },
        ),
        None => ("unreadable".into(), "getrlimit failed".into()),
    };
    check(
        "rlimit_rtprio",
        value,
        meaning,
        "unit: LimitRTPRIO=99; /etc/security/limits.conf: auv - rtprio 99",
    )
}

fn rlimit_memlock() -> Check {
    let lock = has_capability(CAP_IPC_LOCK);
    let (value, meaning) = match rlimit(libc::RLIMIT_MEMLOCK) {
        Some((cur, max)) => (
            format!(
                "{} (hard {})",
                parse::rlimit_text(cur, true),
                parse::rlimit_text(max, true)
            ),
            if lock {
                "CAP_IPC_LOCK held: the limit does not apply".to_string()
            } else if cur == parse::RLIM_INFINITY {
                "any amount of memory may be locked".to_string()
            } else {
                "mlockall of a whole service fails above this size".to_string()
            },
        ),
        None => ("unreadable".into(), "getrlimit failed".into()),
    };
    check(
        "rlimit_memlock",
        value,
        meaning,
        "unit: LimitMEMLOCK=infinity; /etc/security/limits.conf: auv - memlock unlimited",
    )
}

fn governor() -> Check {
    let g =
        read("/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor").map(|s| s.trim().to_string());
    let (value, meaning) = match g.as_deref() {
        None => (
            "absent".to_string(),
            "no cpufreq: a VM or a fixed clock; nothing to set".to_string(),
        ),
        Some("performance") => (
            "performance".to_string(),
            "the clock stays at its highest: no ramp-up after idle".to_string(),
        ),
        Some(g) => (
            g.to_string(),
            "the clock drops when idle and ramps up on load: slower first ticks after idle"
                .to_string(),
        ),
    };
    check(
        "cpufreq_governor",
        value,
        meaning,
        "cpupower frequency-set -g performance; kernel parameter cpufreq.default_governor=performance",
    )
}

fn cpus_text(cpus: &[usize]) -> String {
    if cpus.is_empty() {
        "none".into()
    } else {
        cpus.iter()
            .map(|c| c.to_string())
            .collect::<Vec<_>>()
            .join(",")
    }
}

/// The CPUs of a sysfs list file: `None` when absent or unreadable.
fn sys_cpus(path: &str) -> Option<Vec<usize>> {
    read(path).and_then(|s| parse::cpu_list(&s))
}

fn isolcpus(cmdline: &str) -> Check {
    let param = parse::cmdline_param(cmdline, "isolcpus");
    let isolated = sys_cpus("/sys/devices/system/cpu/isolated");
    let value = format!(
        "{} (cmdline: {})",
        isolated.as_deref().map_or("absent".into(), cpus_text),
        param.as_deref().unwrap_or("not given")
    );
    let meaning = match &isolated {
        Some(c) if !c.is_empty() => {
            "the scheduler keeps other tasks off these CPUs: pin the services there"
        }
        _ => "no CPU kept for the services: other tasks share their CPUs",
    };
    check(
        "isolcpus",
        value,
        meaning.into(),
        "kernel parameter isolcpus=<cpus>, then [runtime] cpu = <one of them>",
    )
}

fn nohz_full(cmdline: &str) -> Check {
    let param = parse::cmdline_param(cmdline, "nohz_full");
    let cpus = sys_cpus("/sys/devices/system/cpu/nohz_full");
    let value = format!(
        "{} (cmdline: {})",
        cpus.as_deref().map_or("absent".into(), cpus_text),
        param.as_deref().unwrap_or("not given")
    );
    let meaning = match &cpus {
        Some(c) if !c.is_empty() => "no scheduler tick on these CPUs while one task runs",
        _ => "every CPU takes the periodic scheduler tick",
    };
    check(
        "nohz_full",
        value,
        meaning.into(),
        "kernel parameter nohz_full=<cpus> (with isolcpus= and rcu_nocbs=)",
    )
}

/// The CPUs this process may run on (its affinity mask), in order.
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: a zeroed cpu_set_t is valid; the kernel fills it.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    if r != 0 {
        return vec![0];
    }
    (0..libc::CPU_SETSIZE as usize)
        // SAFETY: `c` is below CPU_SETSIZE.
        .filter(|c| unsafe { libc::CPU_ISSET(*c, &set) })
        .collect()
}

fn cores() -> Check {
    // SAFETY: sysconf has no preconditions.
    let online = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    let allowed = allowed_cpus();
    let value = format!("{online} online, {} allowed here", allowed.len());
    let meaning = if allowed.len() <= 2 {
        "four 1 kHz services and everything else share few CPUs".to_string()
    } else {
        "enough CPUs to keep the services apart from other work".to_string()
    };
    check(
        "cores",
        value,
        meaning,
        "[runtime] cpu (pins every service to one CPU); unit: CPUAffinity=",
    )
}

fn timer_slack() -> Check {
    // SAFETY: PR_GET_TIMERSLACK takes no pointer; it returns the slack in ns.
    let ns = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) };
    let (value, meaning) = if ns < 0 {
        ("unreadable".to_string(), "prctl refused".to_string())
    } else {
        (
            format!("{ns} ns"),
            "the inherited slack added to sleeps; each service sets 1 ns for itself".to_string(),
        )
    };
    check(
        "timer_slack",
        value,
        meaning,
        "none needed (services set PR_SET_TIMERSLACK 1 ns); unit: TimerSlackNSec=1",
    )
}

fn rt_throttling() -> Check {
    let runtime = read("/proc/sys/kernel/sched_rt_runtime_us").map(|s| s.trim().to_string());
    let period = read("/proc/sys/kernel/sched_rt_period_us").map(|s| s.trim().to_string());
    let (value, meaning) = match (runtime.as_deref(), period.as_deref()) {
        (None, _) | (_, None) => ("absent".to_string(), "no RT throttling knobs".to_string()),
        (Some("-1"), Some(_)) => (
            "off".to_string(),
            "a runaway SCHED_FIFO task can starve its CPU".to_string(),
        ),
        (Some(r), Some(p)) => (
            format!("{r} of {p} us"),
            "SCHED_FIFO tasks together get at most this share of each period".to_string(),
        ),
    };
    check(
        "rt_throttling",
        value,
        meaning,
        "sysctl kernel.sched_rt_runtime_us (default 950000 of 1000000)",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_check_is_named_in_order_and_filled() {
        let checks = all();
        let names: Vec<_> = checks.iter().map(|c| c.name).collect();
        assert_eq!(names, NAMES);
        for c in &checks {
            assert!(!c.value.is_empty(), "{}", c.name);
            assert!(!c.meaning.is_empty(), "{}", c.name);
            assert!(!c.setting.is_empty(), "{}", c.name);
        }
    }

    #[test]
    fn allowed_cpus_are_at_least_one() {
        assert!(!allowed_cpus().is_empty());
    }
}
