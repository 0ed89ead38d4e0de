//! Pure readers of what the kernel reports (`uname -v`, `/proc/cmdline`, CPU lists,
//! `/sys/kernel/debug/sched/preempt`): separate from the reads so they can be tested on
//! any machine.

/// The kernel's preemption model, as far as the host lets us see it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Preemption {
    /// PREEMPT_RT: interrupts in threads, sleeping spinlocks; the lowest worst case.
    Rt,
    /// A fully preemptible kernel (CONFIG_PREEMPT).
    Full,
    /// PREEMPT_DYNAMIC: chosen at boot (`preempt=`); the current mode when readable.
    Dynamic(Option<String>),
    /// Neither PREEMPT nor PREEMPT_RT in the version string: voluntary or none.
    NotPreemptible,
}

/// Classify from `uname -v` (e.g. `#1 SMP PREEMPT_DYNAMIC ...`), `/sys/kernel/realtime`
/// (`1` on PREEMPT_RT kernels) and `/sys/kernel/debug/sched/preempt` (e.g.
/// `none voluntary (full) lazy`), each `None` when absent.
pub fn classify_preemption(
    uname_v: &str,
    realtime: Option<&str>,
    sched_preempt: Option<&str>,
) -> Preemption {
    let tokens: Vec<&str> = uname_v.split_whitespace().collect();
    if realtime.map(str::trim) == Some("1") || tokens.contains(&"PREEMPT_RT") {
        return Preemption::Rt;
    }
    if tokens.contains(&"PREEMPT_DYNAMIC") {
        return Preemption::Dynamic(sched_preempt.and_then(current_preempt_mode));
    }
    if tokens.contains(&"PREEMPT") {
        return Preemption::Full;
    }
    Preemption::NotPreemptible
}

/// The bracketed word of `/sys/kernel/debug/sched/preempt`: `none voluntary (full)` is
/// `full`.
pub fn current_preempt_mode(s: &str) -> Option<String> {
    s.split_whitespace()
        .find(|w| w.starts_with('(') && w.ends_with(')') && w.len() > 2)
        .map(|w| w[1..w.len() - 1].to_string())
}

/// The value of `key=` on the kernel command line (`/proc/cmdline`), the last one if it
/// is given twice (the kernel keeps the last). Words after `--` go to init, not the
/// kernel, and are not looked at. `None`: not given.
pub fn cmdline_param(cmdline: &str, key: &str) -> Option<String> {
    let mut found = None;
    for word in cmdline.split_whitespace() {
        if word == "--" {
            break;
        }
        if let Some((k, v)) = word.split_once('=') {
            if k == key {
                found = Some(v.to_string());
            }
        } else if word == key {
            found = Some(String::new());
        }
    }
    found
}

/// The CPUs of a kernel CPU list (`0-3,6`; `isolcpus=` may put flags first:
/// `domain,managed_irq,2-3`, which are skipped). Empty: none. `None`: unreadable.
pub fn cpu_list(s: &str) -> Option<Vec<usize>> {
    let mut cpus = Vec::new();
    for part in s.trim().split(',').filter(|p| !p.is_empty()) {
        if part.chars().all(|c| c.is_ascii_alphabetic() || c == '_') {
            continue; // an isolcpus flag (domain, nohz, managed_irq)
        }
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (usize, usize) = (a.parse().ok()?, b.parse().ok()?);
                if b < a || b - a > 4096 {
                    return None;
                }
                cpus.extend(a..=b);
            }
            None => cpus.push(part.parse().ok()?),
        }
    }
    Some(cpus)
}

/// A task's name, real-time priority and policy from its `/proc/<pid>/task/<tid>/stat`
/// line (fields 2, 40 and 41; the name may hold spaces and parentheses, so the fields
/// are counted from its last `)`). Policy 1 is SCHED_FIFO, 2 SCHED_RR.
pub fn rt_of_stat(line: &str) -> Option<(String, u32, u32)> {
    let open = line.find('(')?;
    let close = line.rfind(')')?;
    let name = line.get(open + 1..close)?.to_string();
    let rest: Vec<&str> = line.get(close + 1..)?.split_whitespace().collect();
    // rest[0] is field 3 (the state): field n is rest[n - 3].
    let prio = rest.get(37)?.parse().ok()?;
    let policy = rest.get(38)?.parse().ok()?;
    Some((name, prio, policy))
}

/// `RLIM_INFINITY` as a u64 (rlim_t is 32 bits on some 32-bit targets).
#[allow(clippy::unnecessary_cast)]
pub const RLIM_INFINITY: u64 = libc::RLIM_INFINITY as u64;

/// An rlimit value as people read it: `unlimited` or the number (`bytes`: in KiB/MiB).
pub fn rlimit_text(v: u64, bytes: bool) -> String {
    if v == RLIM_INFINITY {
        "unlimited".into()
    } else if bytes && v >= 1 << 20 && v.is_multiple_of(1 << 20) {
        format!("{} MiB", v >> 20)
    } else if bytes && v >= 1 << 10 {
        format!("{} KiB", v >> 10)
    } else {
        v.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tasks_real_time_priority_from_its_stat_line() {
        // A kernel thread at SCHED_FIFO 99, and a name with a space and a parenthesis.
        let mut fields = vec!["S"; 36];
        fields.extend(["0", "99", "1", "0", "0"]);
        let line = format!("12 (migration/0) {}", fields.join(" "));
        assert_eq!(rt_of_stat(&line), Some(("migration/0".into(), 99, 1)));
        let line = format!("13 (a b) c) {}", fields.join(" "));
        assert_eq!(rt_of_stat(&line), Some(("a b) c".into(), 99, 1)));
        assert_eq!(rt_of_stat("13 (x) S 1 2"), None);
        assert_eq!(rt_of_stat(""), None);
    }

    #[test]
    fn preemption_from_the_version_string() {
        let c = |v| classify_preemption(v, None, None);
        assert_eq!(c("#1 SMP PREEMPT_RT Debian 6.1.0"), Preemption::Rt);
        assert_eq!(c("#1 SMP PREEMPT_DYNAMIC @0"), Preemption::Dynamic(None));
        assert_eq!(c("#1 SMP PREEMPT Tue Jan 2"), Preemption::Full);
        assert_eq!(c("#1 SMP Tue Jan 2"), Preemption::NotPreemptible);
        // Only whole words: PREEMPTIBLE or a date are not a model.
        assert_eq!(c("#1 SMP PREEMPTIBLE"), Preemption::NotPreemptible);
        // /sys/kernel/realtime wins over the string.
        assert_eq!(
            classify_preemption("#1 SMP", Some("1\n"), None),
            Preemption::Rt
        );
        assert_eq!(
            classify_preemption(
                "#1 SMP PREEMPT_DYNAMIC",
                Some("0"),
                Some("none (voluntary) full\n")
            ),
            Preemption::Dynamic(Some("voluntary".into()))
        );
    }

    #[test]
    fn the_current_preempt_mode_is_the_bracketed_one() {
        assert_eq!(
            current_preempt_mode("none voluntary (full) lazy"),
            Some("full".into())
        );
        assert_eq!(current_preempt_mode("none voluntary full"), None);
        assert_eq!(current_preempt_mode("()"), None);
    }

    #[test]
    fn kernel_parameters_stop_at_init_arguments() {
        let line = "quiet isolcpus=domain,1 nohz_full=1 rcu_nocbs=1 -- isolcpus=0 --flag";
        assert_eq!(cmdline_param(line, "isolcpus"), Some("domain,1".into()));
        assert_eq!(cmdline_param(line, "nohz_full"), Some("1".into()));
        assert_eq!(cmdline_param(line, "quiet"), Some(String::new()));
        assert_eq!(cmdline_param(line, "idle"), None);
        // The last of two wins; a longer key is not a match.
        assert_eq!(
            cmdline_param("idle=halt idle=poll", "idle"),
            Some("poll".into())
        );
        assert_eq!(cmdline_param("isolcpus_x=3", "isolcpus"), None);
    }

    #[test]
    fn cpu_lists_with_ranges_and_flags() {
        assert_eq!(cpu_list("0-3,6\n"), Some(vec![0, 1, 2, 3, 6]));
        assert_eq!(cpu_list("domain,managed_irq,2-3"), Some(vec![2, 3]));
        assert_eq!(cpu_list("\n"), Some(vec![]));
        assert_eq!(cpu_list("3-1"), None);
        assert_eq!(cpu_list("x1"), None);
    }

    #[test]
    fn rlimits_read_as_people_read_them() {
        assert_eq!(rlimit_text(RLIM_INFINITY, true), "unlimited");
        assert_eq!(rlimit_text(8 << 20, true), "8 MiB");
        assert_eq!(rlimit_text(65536, true), "64 KiB");
        assert_eq!(rlimit_text(99, false), "99");
    }
}
