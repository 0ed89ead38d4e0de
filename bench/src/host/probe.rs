//! The wake-up probe (the cyclictest method): one thread per CPU, pinned, sleeping to an
//! absolute deadline every 1 ms (`clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`); its
//! lateness (wake - deadline) is the floor under any 1 kHz service on this host, at the
//! same scheduling. As cyclictest does, a wake past later deadlines skips them (counted
//! as missed) rather than catching up: one 15 ms stall is one late wake and 14 missed
//! periods, not 15 late wakes. Four variants: normal priority and SCHED_FIFO, each with and without
//! PM QoS (`/dev/cpu_dma_latency` held at 0 while the variant runs).

use std::sync::{Arc, Barrier};

use auv_shared::runtime::clock::{now_ns, set_timer_slack_1ns, sleep_until_ns};
use serde::Serialize;

use super::checks::{allowed_cpus, fifo_permitted};
use super::pm_qos::PmQos;

/// The probe's period (ns): the services' tick.
pub const INTERVAL_NS: u64 = 1_000_000;
/// The chain's budget: a wake later than this makes a stale command likely.
pub const LATE_NS: u64 = 900_000;
/// The SCHED_FIFO priority of the FIFO variants (the scenarios' default).
pub const FIFO_PRIORITY: i32 = 80;

/// One scheduling of the probe threads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Variant {
    pub fifo: bool,
    pub pm_qos: bool,
}

impl Variant {
    pub const ALL: [Variant; 4] = [
        Variant {
            fifo: false,
            pm_qos: false,
        },
        Variant {
            fifo: false,
            pm_qos: true,
        },
        Variant {
            fifo: true,
            pm_qos: false,
        },
        Variant {
            fifo: true,
            pm_qos: true,
        },
    ];

    pub fn name(&self) -> String {
        let s = if self.fifo {
            format!("fifo{FIFO_PRIORITY}")
        } else {
            "normal".to_string()
        };
        if self.pm_qos {
            format!("{s}+pmqos0")
        } else {
            s
        }
    }
}

/// What one variant measured (the times in us), or why it did not run.
#[derive(Clone, Debug, Serialize)]
pub struct VariantResult {
    pub variant: String,
    pub fifo: bool,
    pub pm_qos: bool,
    /// `ok`, or `not permitted: ...`.
    pub status: String,
    pub cpus: Vec<usize>,
    /// The 1 ms periods each CPU's thread ran for.
    pub periods_per_cpu: usize,
    /// Wakes measured (the percentiles are over these).
    pub samples: usize,
    pub samples_per_cpu: Vec<usize>,
    /// Periods skipped because a wake came after their deadline too.
    pub missed: u64,
    pub missed_per_cpu: Vec<u64>,
    pub p50_us: Option<f64>,
    pub p99_us: Option<f64>,
    pub p999_us: Option<f64>,
    pub max_us: Option<f64>,
    /// The fraction of periods without a wake within [`LATE_NS`] of their deadline (0..1):
    /// late wakes plus missed periods, over all periods. For a 1 kHz chain, the share of
    /// ticks that would miss the chain's budget.
    pub late_900us_fraction: Option<f64>,
}

/// The nearest-rank `q` quantile (0..=1) of an ascending slice; `None` when empty.
pub fn percentile(sorted: &[u64], q: f64) -> Option<u64> {
    if sorted.is_empty() {
        return None;
    }
    let rank = (q.clamp(0.0, 1.0) * sorted.len() as f64).ceil() as usize;
    Some(sorted[rank.clamp(1, sorted.len()) - 1])
}

/// The fraction of `sorted` strictly above `limit`.
pub fn fraction_above(sorted: &[u64], limit: u64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let at_or_below = sorted.partition_point(|&x| x <= limit);
    Some((sorted.len() - at_or_below) as f64 / sorted.len() as f64)
}

fn us(ns: Option<u64>) -> Option<f64> {
    ns.map(|n| (n as f64 / 100.0).round() / 10.0)
}

impl VariantResult {
    fn refused(v: Variant, cpus: &[usize], why: String) -> Self {
        VariantResult {
            variant: v.name(),
            fifo: v.fifo,
            pm_qos: v.pm_qos,
            status: format!("not permitted: {why}"),
            cpus: cpus.to_vec(),
            periods_per_cpu: 0,
            samples: 0,
            samples_per_cpu: vec![0; cpus.len()],
            missed: 0,
            missed_per_cpu: vec![0; cpus.len()],
            p50_us: None,
            p99_us: None,
            p999_us: None,
            max_us: None,
            late_900us_fraction: None,
        }
    }

    /// The summary of every CPU's wakes: (lateness in ns of each wake, periods missed),
    /// over `periods` periods per CPU.
    pub fn from_samples(
        v: Variant,
        cpus: &[usize],
        periods: usize,
        per_cpu: Vec<(Vec<u64>, u64)>,
    ) -> Self {
        let samples_per_cpu: Vec<usize> = per_cpu.iter().map(|c| c.0.len()).collect();
        let missed_per_cpu: Vec<u64> = per_cpu.iter().map(|c| c.1).collect();
        let missed: u64 = missed_per_cpu.iter().sum();
        let mut all: Vec<u64> = per_cpu.into_iter().flat_map(|c| c.0).collect();
        all.sort_unstable();
        let all_periods = (periods * cpus.len()) as f64;
        let late = fraction_above(&all, LATE_NS)
            .map(|f| (f * all.len() as f64 + missed as f64) / all_periods.max(1.0));
        VariantResult {
            variant: v.name(),
            fifo: v.fifo,
            pm_qos: v.pm_qos,
            status: "ok".into(),
            cpus: cpus.to_vec(),
            periods_per_cpu: periods,
            samples: all.len(),
            samples_per_cpu,
            missed,
            missed_per_cpu,
            p50_us: us(percentile(&all, 0.50)),
            p99_us: us(percentile(&all, 0.99)),
            p999_us: us(percentile(&all, 0.999)),
            max_us: us(all.last().copied()),
            late_900us_fraction: late,
        }
    }
}

/// Every variant, one after the other.
#[derive(Clone, Debug, Serialize)]
pub struct ProbeRun {
    /// Whether the probe's memory was locked (mlockall) while it ran, as cyclictest does.
    pub memory_locked: bool,
    pub variants: Vec<VariantResult>,
}

/// Run every variant for `seconds` each, one after the other, with the memory locked
/// where permitted (as cyclictest does: a page fault is not the host's wake-up latency).
pub fn run_all(seconds: f64) -> ProbeRun {
    // SAFETY: plain syscalls; munlockall undoes mlockall below.
    let memory_locked = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0;
    let variants = Variant::ALL.iter().map(|v| run(*v, seconds)).collect();
    if memory_locked {
        unsafe { libc::munlockall() };
    }
    ProbeRun {
        memory_locked,
        variants,
    }
}

/// Run one variant for `seconds` on every CPU this process may use.
pub fn run(v: Variant, seconds: f64) -> VariantResult {
    let cpus = allowed_cpus();
    if v.fifo && !fifo_permitted(FIFO_PRIORITY) {
        return VariantResult::refused(v, &cpus, format!("SCHED_FIFO {FIFO_PRIORITY} refused"));
    }
    let _qos = if v.pm_qos {
        match PmQos::hold(0) {
            Ok(q) => Some(q),
            Err(e) => {
                return VariantResult::refused(v, &cpus, format!("/dev/cpu_dma_latency: {e}"))
            }
        }
    } else {
        None
    };
    let wakes = ((seconds.max(0.0) * 1e9) as u64 / INTERVAL_NS).max(1) as usize;
    let barrier = Arc::new(Barrier::new(cpus.len()));
    let threads: Vec<_> = cpus
        .iter()
        .map(|&cpu| {
            let barrier = barrier.clone();
            std::thread::spawn(move || probe_thread(cpu, v.fifo, wakes, &barrier))
        })
        .collect();
    let mut per_cpu = Vec::with_capacity(cpus.len());
    for t in threads {
        match t.join() {
            Ok(Ok(s)) => per_cpu.push(s),
            Ok(Err(why)) => return VariantResult::refused(v, &cpus, why),
            Err(_) => return VariantResult::refused(v, &cpus, "a probe thread panicked".into()),
        }
    }
    VariantResult::from_samples(v, &cpus, wakes, per_cpu)
}

/// One CPU's probe: pin, set the scheduling, then absolute 1 ms sleeps over `periods`
/// periods; returns each wake's lateness (ns) and the periods missed. Every thread
/// reaches the barrier (even when its setup failed) so the others never wait for ever; a
/// failure is returned after it.
fn probe_thread(
    cpu: usize,
    fifo: bool,
    periods: usize,
    barrier: &Barrier,
) -> Result<(Vec<u64>, u64), String> {
    let setup = setup_thread(cpu, fifo);
    // Touch every page before the first deadline: no page fault inside the loop.
    let mut lateness = vec![u64::MAX; periods];
    barrier.wait();
    setup?;
    let periods = periods as u64;
    let start = now_ns() + INTERVAL_NS;
    let (mut i, mut n, mut missed) = (0u64, 0usize, 0u64);
    while i < periods {
        let deadline = start + i * INTERVAL_NS;
        sleep_until_ns(deadline);
        let now = now_ns();
        if now < deadline {
            continue; // woken early (a signal): sleep again to the same deadline
        }
        lateness[n] = now - deadline;
        n += 1;
        let next = next_period(start, now, i).min(periods);
        missed += next - i - 1;
        i = next;
    }
    lateness.truncate(n);
    Ok((lateness, missed))
}

/// The first period after `i` whose deadline (`start + j ms`) is not yet past at `now`.
pub fn next_period(start: u64, now: u64, i: u64) -> u64 {
    (now.saturating_sub(start) / INTERVAL_NS + 1).max(i + 1)
}

fn setup_thread(cpu: usize, fifo: bool) -> Result<(), String> {
    set_timer_slack_1ns();
    if cpu < libc::CPU_SETSIZE as usize {
        // SAFETY: a zeroed cpu_set_t is valid; `cpu` is below CPU_SETSIZE.
        let r = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if r != 0 {
            return Err(format!(
                "cannot pin to CPU {cpu}: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    if fifo {
        let p = libc::sched_param {
            sched_priority: FIFO_PRIORITY,
        };
        // SAFETY: a valid sched_param; pid 0 is this probe thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) } != 0 {
            return Err(format!(
                "SCHED_FIFO {FIFO_PRIORITY}: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let v: Vec<u64> = (1..=1000).collect();
        assert_eq!(percentile(&v, 0.5), Some(500));
        assert_eq!(percentile(&v, 0.99), Some(990));
        assert_eq!(percentile(&v, 0.999), Some(999));
        assert_eq!(percentile(&v, 1.0), Some(1000));
        assert_eq!(percentile(&v, 0.0), Some(1));
        assert_eq!(percentile(&[7], 0.99), Some(7));
        assert_eq!(percentile(&[], 0.5), None);
        // One outlier in a hundred is the p99 of 100 samples, not of 101.
        let mut w = vec![10u64; 99];
        w.push(5000);
        assert_eq!(percentile(&w, 0.99), Some(10));
        assert_eq!(percentile(&w, 0.999), Some(5000));
    }

    #[test]
    fn the_late_fraction_is_strictly_above_the_budget() {
        let v = [100, 900_000, 900_001, 2_000_000];
        assert_eq!(fraction_above(&v, LATE_NS), Some(0.5));
        assert_eq!(fraction_above(&[], LATE_NS), None);
    }

    #[test]
    fn a_summary_in_microseconds_over_all_cpus() {
        let v = Variant::ALL[0];
        let r = VariantResult::from_samples(
            v,
            &[0, 1],
            4,
            vec![(vec![1_000, 3_000, 5_000], 1), (vec![2_000, 950_000], 2)],
        );
        assert_eq!(r.samples, 5);
        assert_eq!(r.samples_per_cpu, vec![3, 2]);
        assert_eq!((r.missed, r.missed_per_cpu.clone()), (3, vec![1, 2]));
        assert_eq!(r.p50_us, Some(3.0));
        assert_eq!(r.max_us, Some(950.0));
        // One late wake and three missed periods of eight.
        assert_eq!(r.late_900us_fraction, Some(0.5));
        assert_eq!(r.variant, "normal");
        assert_eq!(Variant::ALL[3].name(), "fifo80+pmqos0");
    }

    #[test]
    fn a_late_wake_skips_the_deadlines_already_past() {
        let ms = INTERVAL_NS;
        // On time, or late within the period: the next period.
        assert_eq!(next_period(0, 3 * ms + 10, 3), 4);
        // 2.5 ms late for period 3: periods 4 and 5 are past, 6 is next.
        assert_eq!(next_period(0, 5 * ms + ms / 2, 3), 6);
        // Never backwards, even with a clock read before the deadline.
        assert_eq!(next_period(10 * ms, 5 * ms, 3), 4);
    }

    #[test]
    fn a_short_probe_wakes_once_a_millisecond_on_every_cpu() {
        let r = run(Variant::ALL[0], 0.05);
        assert_eq!(r.status, "ok");
        assert_eq!(r.periods_per_cpu, 50);
        for (n, m) in r.samples_per_cpu.iter().zip(&r.missed_per_cpu) {
            assert!(*n >= 1 && *n as u64 + m == 50, "{r:?}");
        }
        assert!(r.p50_us <= r.p99_us && r.p99_us <= r.max_us);
    }
}
