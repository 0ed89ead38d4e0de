//! `auv doctor`: the host's real-time readiness (each setting, what it means, what
//! changes it) and a short wake-up probe, the floor under every timing number of the
//! stack on this machine. The work is in `auv_bench::host`.

use std::process::ExitCode;

use clap::Args;

use auv_bench::host::{checks, probe};

#[derive(Args, Debug)]
pub struct DoctorArgs {
    /// How long each of the four probe variants runs (s).
    #[arg(long, default_value_t = 5.0, value_name = "S")]
    pub probe_seconds: f64,
    /// Only the checks, no wake-up probe.
    #[arg(long)]
    pub no_probe: bool,
    /// One JSON object (`checks`, `probe`) for scripts.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: DoctorArgs) -> anyhow::Result<ExitCode> {
    if !(args.probe_seconds.is_finite() && args.probe_seconds > 0.0 && args.probe_seconds <= 600.0)
    {
        anyhow::bail!(
            "--probe-seconds {}: give a duration above 0 and at most 600 s",
            args.probe_seconds
        );
    }
    let checks = checks::all();
    if !args.json {
        print_checks(&checks);
        if !args.no_probe {
            eprintln!(
                "probing wake-ups: 4 variants x {} s, one thread per CPU ...",
                args.probe_seconds
            );
        }
    }
    let probe = (!args.no_probe).then(|| probe::run_all(args.probe_seconds));
    if args.json {
        let doc = serde_json::json!({
            "checks": checks,
            "probe": probe.as_ref().map(|p| serde_json::json!({
                "seconds_per_variant": args.probe_seconds,
                "interval_us": probe::INTERVAL_NS / 1000,
                "late_threshold_us": probe::LATE_NS / 1000,
                "memory_locked": p.memory_locked,
                "variants": p.variants,
            })),
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else if let Some(p) = &probe {
        println!();
        print_probe(&p.variants);
        if !p.memory_locked {
            println!("(memory not locked during the probe: mlockall refused)");
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Left-aligned columns, each as wide as its widest cell; a row's last cell is never
/// padded and does not widen its column (a variant's "not permitted: ..." line).
fn print_table(rows: &[Vec<String>]) {
    let cols = rows.iter().map(Vec::len).max().unwrap_or(0);
    let widths: Vec<usize> = (0..cols)
        .map(|c| {
            rows.iter()
                .filter(|r| c + 1 < r.len())
                .map(|r| r[c].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    for row in rows {
        let line: Vec<String> = row
            .iter()
            .enumerate()
            .map(|(c, s)| {
                if c + 1 == row.len() {
                    s.clone()
                } else {
                    format!("{s:<w$}", w = widths[c])
                }
            })
            .collect();
        println!("{}", line.join("  ").trim_end());
    }
}

fn print_checks(checks: &[checks::Check]) {
    let mut rows = vec![vec![
        "check".to_string(),
        "value".to_string(),
        "meaning".to_string(),
        "what changes it".to_string(),
    ]];
    for c in checks {
        rows.push(vec![
            c.name.to_string(),
            c.value.clone(),
            c.meaning.clone(),
            c.setting.to_string(),
        ]);
    }
    print_table(&rows);
}

fn print_probe(variants: &[probe::VariantResult]) {
    let us = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
    let mut rows = vec![vec![
        "probe (1 ms, us late)".to_string(),
        "p50".to_string(),
        "p99".to_string(),
        "p99.9".to_string(),
        "max".to_string(),
        ">900us %".to_string(),
        "wakes".to_string(),
    ]];
    for v in variants {
        if v.status != "ok" {
            rows.push(vec![v.variant.clone(), v.status.clone()]);
            continue;
        }
        rows.push(vec![
            v.variant.clone(),
            us(v.p50_us),
            us(v.p99_us),
            us(v.p999_us),
            us(v.max_us),
            v.late_900us_fraction
                .map_or("-".into(), |f| format!("{:.3}", f * 100.0)),
            format!("{} ({} missed) on CPUs {:?}", v.samples, v.missed, v.cpus),
        ]);
    }
    print_table(&rows);
}
