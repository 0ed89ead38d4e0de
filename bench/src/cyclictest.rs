//! `cyclictest` (Debian's `rt-tests`) beside our own probe, when it is installed: the
//! reference measurement of the host's wake-up floor. Its histogram (`-h`, one line per
//! microsecond, one count per thread) is summed over the threads and read as ours is.

use std::path::PathBuf;
use std::process::Command;

use serde::Serialize;

/// The histogram's range (us): later wakes are counted as overflows.
pub const HISTOGRAM_US: u64 = 20_000;

/// What one cyclictest run measured (us), or why it did not run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CyclicResult {
    /// `normal` or `fifo80+pmqos0`, as the probe's variants.
    pub variant: String,
    /// `ok`, `absent: ...` or `failed: ...`.
    pub status: String,
    pub command: String,
    pub samples: u64,
    pub p50_us: Option<f64>,
    pub p99_us: Option<f64>,
    pub p999_us: Option<f64>,
    pub max_us: Option<f64>,
    /// Wakes later than 900 us, over all wakes (0..1).
    pub late_900us_fraction: Option<f64>,
}

/// The histogram summed over the threads: `counts[us]`, and the wakes past its end.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Histogram {
    pub counts: Vec<u64>,
    pub overflows: u64,
    /// The largest of the threads' `Max Latencies` (us).
    pub max_us: Option<u64>,
}

impl Histogram {
    pub fn total(&self) -> u64 {
        self.counts.iter().sum::<u64>() + self.overflows
    }

    /// The nearest-rank `q` quantile (us); an overflow reads as the histogram's end.
    pub fn quantile(&self, q: f64) -> Option<u64> {
        let total = self.total();
        if total == 0 {
            return None;
        }
        let rank = ((q.clamp(0.0, 1.0) * total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (us, n) in self.counts.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return Some(us as u64);
            }
        }
        Some(self.counts.len() as u64)
    }

    /// The fraction of wakes later than `limit_us` (overflows included).
    pub fn fraction_above(&self, limit_us: u64) -> Option<f64> {
        let total = self.total();
        (total > 0).then(|| {
            let above: u64 = self.counts.iter().skip(limit_us as usize + 1).sum();
            (above + self.overflows) as f64 / total as f64
        })
    }
}

/// Parse cyclictest's `-q -h N` output: `NNNNNN c0 c1 ...` lines, then `# Max Latencies:`
/// and `# Histogram Overflows:` lines. Anything else is ignored; no histogram line at all
/// is an error.
pub fn parse(text: &str) -> Result<Histogram, String> {
    let mut h = Histogram::default();
    let numbers = |rest: &str| -> Vec<u64> {
        rest.split_whitespace()
            .filter_map(|w| w.parse().ok())
            .collect()
    };
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("# Max Latencies:") {
            h.max_us = numbers(rest).into_iter().max();
        } else if let Some(rest) = line.strip_prefix("# Histogram Overflows:") {
            h.overflows = numbers(rest).iter().sum();
        } else if !line.starts_with('#') {
            let words: Vec<&str> = line.split_whitespace().collect();
            let Some((first, counts)) = words.split_first() else {
                continue;
            };
            let (Ok(us), Ok(counts)) = (
                first.parse::<usize>(),
                counts
                    .iter()
                    .map(|c| c.parse::<u64>())
                    .collect::<Result<Vec<_>, _>>(),
            ) else {
                continue;
            };
            if us > HISTOGRAM_US as usize {
                continue;
            }
            if h.counts.len() <= us {
                h.counts.resize(us + 1, 0);
            }
            h.counts[us] += counts.iter().sum::<u64>();
        }
    }
    if h.counts.is_empty() {
        return Err("no histogram in cyclictest's output".into());
    }
    Ok(h)
}

/// `cyclictest` on the PATH, if any.
pub fn find() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join("cyclictest"))
        .find(|p| p.is_file())
}

/// The cyclictest arguments of a variant: one thread per CPU, pinned, memory locked,
/// every 1 ms. `--laptop` leaves PM QoS alone (normal); without it cyclictest holds
/// `/dev/cpu_dma_latency` at 0 (the FIFO + PM QoS variant).
pub fn args(fifo_pmqos: bool, loops: u64) -> Vec<String> {
    let mut a: Vec<String> = ["-q", "-m", "-t", "-a", "-i1000"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    a.push(format!("-l{loops}"));
    a.push(format!("-h{HISTOGRAM_US}"));
    if fifo_pmqos {
        a.push(format!("-p{}", crate::host::probe::FIFO_PRIORITY));
    } else {
        a.push("--laptop".into());
    }
    a
}

/// Run one variant (`absent` when cyclictest is not installed).
pub fn run(fifo_pmqos: bool, loops: u64) -> CyclicResult {
    let variant = crate::host::probe::Variant {
        fifo: fifo_pmqos,
        pm_qos: fifo_pmqos,
    }
    .name();
    let args = args(fifo_pmqos, loops);
    let mut r = CyclicResult {
        variant,
        status: "ok".into(),
        command: format!("cyclictest {}", args.join(" ")),
        samples: 0,
        p50_us: None,
        p99_us: None,
        p999_us: None,
        max_us: None,
        late_900us_fraction: None,
    };
    let Some(exe) = find() else {
        r.status = "absent: not installed (apt-get install rt-tests)".into();
        return r;
    };
    let out = match Command::new(exe).args(&args).output() {
        Ok(o) => o,
        Err(e) => {
            r.status = format!("failed: {e}");
            return r;
        }
    };
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        r.status = format!(
            "failed: {} {}",
            out.status,
            err.lines().last().unwrap_or("").trim()
        );
        return r;
    }
    match parse(&String::from_utf8_lossy(&out.stdout)) {
        Ok(h) => {
            let f = |v: Option<u64>| v.map(|v| v as f64);
            r.samples = h.total();
            r.p50_us = f(h.quantile(0.5));
            r.p99_us = f(h.quantile(0.99));
            r.p999_us = f(h.quantile(0.999));
            r.max_us = f(h.max_us);
            r.late_900us_fraction = h.fraction_above(900);
        }
        Err(e) => r.status = format!("failed: {e}"),
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    const OUT: &str = "# /dev/cpu_dma_latency set to 0us\n# Histogram\n000000 000000\t000000\n\
000001 000002\t000001\n000002 000001\t000003\n000950 000000\t000001\n\
# Total: 000000004 000000005\n# Min Latencies: 00001 00001\n# Avg Latencies: 00002 00003\n\
# Max Latencies: 00002 25000\n# Histogram Overflows: 00000 00001\n\
# Histogram Overflow at cycle number:\n# Thread 0:\n# Thread 1: 00012\n";

    #[test]
    fn the_histogram_is_summed_over_threads_with_its_overflows() {
        let h = parse(OUT).unwrap();
        assert_eq!(h.total(), 9);
        assert_eq!(h.overflows, 1);
        assert_eq!(h.max_us, Some(25000));
        assert_eq!(h.quantile(0.5), Some(2)); // 5th of 9: 3 at 1 us, 4 at 2 us
        assert_eq!(h.quantile(0.3), Some(1));
        assert_eq!(h.quantile(0.85), Some(950));
        assert_eq!(h.quantile(1.0), Some(951)); // the overflow: past the end
                                                // The 950 us wake and the overflow.
        assert_eq!(h.fraction_above(900), Some(2.0 / 9.0));
    }

    #[test]
    fn output_without_a_histogram_is_an_error() {
        assert!(parse("WARN: something\n# Total: 0\n").is_err());
        assert_eq!(Histogram::default().quantile(0.5), None);
    }

    #[test]
    fn normal_leaves_pm_qos_alone_and_fifo_holds_it() {
        let n = args(false, 100);
        assert!(n.contains(&"--laptop".to_string()) && !n.iter().any(|a| a.starts_with("-p")));
        let f = args(true, 100);
        assert!(f.contains(&"-p80".to_string()) && !f.contains(&"--laptop".to_string()));
        assert!(f.contains(&"-l100".to_string()));
    }
}
