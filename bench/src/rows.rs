//! A report as the table's rows: what was measured, the result, its ratio to the floor or
//! the ring of the same run, and the target where it has one.

use super::runs::RealtimeRun;
use super::table::{num, opt, pct, times, Row};
use super::targets::{self, Bound, Target};
use super::{floor, Report};
use crate::host::probe::VariantResult;

/// The services in the order the table lists them.
const SERVICES: [&str; 5] = ["plant", "controller", "disturbance", "recorder", "bridge"];

/// Every row of `report`, in the order measured.
pub fn rows(report: &Report) -> Vec<Row> {
    let plan = &report.plan;
    let mut rows = Vec::new();
    let s = &report.sim;
    rows.push(Row::new(
        format!(
            "in-process `paper`, {} s simulated, no output (median of {})",
            num(plan.sim_s),
            plan.sim_repeats
        ),
        match s.ticks_per_s {
            Some(r) if s.status == "ok" => format!("{} ticks/s ({:.3} s)", num(r), s.wall_s),
            _ => s.status.clone(),
        },
    ));
    for f in &report.floor {
        rows.push(Row::new(
            format!("floor: probe {} ({} s)", f.variant, num(plan.probe_s)),
            floor_text(f),
        ));
    }
    for c in &report.cyclictest {
        let result = if c.status == "ok" {
            format!(
                "{}; {} of wakes past 900 us (`{}`)",
                quad(c.p50_us, c.p99_us, c.p999_us, c.max_us),
                c.late_900us_fraction.map_or("-".into(), pct),
                c.command
            )
        } else {
            format!("skipped: {}", c.status)
        };
        rows.push(Row::new(format!("floor: cyclictest {}", c.variant), result));
    }
    for r in &report.ring {
        rows.push(Row::new(
            format!(
                "iceoryx2 ring, {} processes, PM QoS {}",
                super::ring::NODES,
                if r.pm_qos { "0" } else { "off" }
            ),
            match r.cycles_per_s {
                Some(c) if r.status == "ok" => format!(
                    "{} cycles/s ({} cycles in {:.2} s; {} us per hop, {} hops a cycle)",
                    num(c),
                    r.cycles,
                    r.seconds,
                    opt(r.us_per_hop),
                    r.hops_per_cycle
                ),
                _ => r.status.clone(),
            },
        ));
    }
    for l in &report.lockstep {
        rows.extend(lockstep_rows(report, l));
    }
    for rt in &report.realtime {
        rows.extend(realtime_rows(report, rt));
    }
    if let Some(v) = &report.vehicle {
        rows.extend(vehicle_rows(v));
    }
    rows
}

fn quad(a: Option<f64>, b: Option<f64>, c: Option<f64>, d: Option<f64>) -> String {
    format!(
        "p50 / p99 / p99.9 / max {} / {} / {} / {} us",
        opt(a),
        opt(b),
        opt(c),
        opt(d)
    )
}

fn floor_text(f: &VariantResult) -> String {
    if f.status != "ok" {
        return f.status.clone();
    }
    format!(
        "{}; {} of periods past 900 us",
        quad(f.p50_us, f.p99_us, f.p999_us, f.max_us),
        f.late_900us_fraction.map_or("-".into(), pct)
    )
}

fn lockstep_rows(report: &Report, l: &super::runs::LockstepResult) -> Vec<Row> {
    let qos = if l.pm_qos {
        "PM QoS 0 (the default)"
    } else {
        "`--no-pm-qos`"
    };
    let what = format!(
        "lockstep, {} s simulated, {qos}",
        num(report.plan.lockstep_s)
    );
    let (Some(tps), "ok") = (l.ticks_per_s, l.status.as_str()) else {
        let mut r = Row::new(what, l.status.clone());
        if l.pm_qos {
            r = r.target(
                Target::new(
                    "lockstep ticks/s",
                    None,
                    Bound::AtLeast,
                    targets::LOCKSTEP_TICKS_PER_S,
                ),
                " ticks/s",
            );
        }
        return vec![r];
    };
    let ring = report
        .ring
        .iter()
        .find(|r| r.pm_qos == l.pm_qos)
        .and_then(|r| r.cycles_per_s.map(|c| (c, r.hops_per_cycle)));
    // The ring's time leaves its start-up out: so does the run's own rate.
    let run_tps = l.run_ticks_per_s.unwrap_or(tps);
    let over_ring = ring.and_then(|(c, _)| targets::ratio(run_tps, c));
    let per_hop = ring.and_then(|(c, h)| targets::per_hop(run_tps, c, h));
    let result = format!(
        "{:.2} s = {} ticks/s (the whole command; the run alone {} ticks/s), {:.2} CPU-s",
        l.wall_s,
        num(tps),
        opt(l.run_ticks_per_s),
        l.cpu_s
    );
    let ratio = format!(
        "{} ring (the run's ticks/s / ring cycles/s, same PM QoS); {} per hop ({} hops a tick, {} a cycle)",
        times(over_ring),
        times(per_hop),
        num(targets::LOCKSTEP_HOPS_PER_TICK),
        super::ring::HOPS_PER_CYCLE
    );
    let mut row = Row::new(what, result).ratio(ratio);
    if !l.pm_qos {
        return vec![row];
    }
    row = row.target(
        Target::new(
            "lockstep ticks/s",
            Some(tps),
            Bound::AtLeast,
            targets::LOCKSTEP_TICKS_PER_S,
        ),
        " ticks/s",
    );
    let vs = Row::new(
        "lockstep / ring, PM QoS 0",
        format!(
            "{} ticks/s (the run alone) / {} cycles/s",
            num(run_tps),
            ring.map_or("-".into(), |(c, _)| num(c))
        ),
    )
    .ratio(times(over_ring))
    .target(
        Target::new(
            "lockstep over ring",
            over_ring,
            Bound::AtLeast,
            targets::LOCKSTEP_OVER_RING,
        ),
        "x",
    );
    vec![row, vs]
}

fn realtime_rows(report: &Report, rt: &super::RealtimeResult) -> Vec<Row> {
    let secs = num(report.plan.realtime_s);
    let name = &rt.variant;
    let mut rows = vec![Row::new(
        format!(
            "realtime {name}: floor beside it (probe {})",
            rt.floor.variant
        ),
        floor_text(&rt.floor),
    )];
    let Some(run) = &rt.run else {
        rows.push(Row::new(
            format!("realtime {secs} s, {name}"),
            rt.status.clone(),
        ));
        return rows;
    };
    let lateness: Vec<String> = SERVICES
        .iter()
        .filter(|s| **s != "bridge")
        .filter_map(|s| run.services.get(*s).map(|st| (s, st)))
        .map(|(s, st)| {
            format!(
                "{s} {} / {} / {} / {}",
                num(st.lateness_p50_us),
                num(st.lateness_p99_us),
                num(st.lateness_p999_us),
                num(st.lateness_max_us)
            )
        })
        .collect();
    rows.push(Row::new(
        format!("realtime {secs} s, {name}: lateness p50 / p99 / p99.9 / max (us)"),
        lateness.join("; "),
    ));
    let plant_p99 = run.services.get("plant").map(|p| p.lateness_p99_us);
    let over_floor = plant_p99
        .zip(rt.floor.p99_us)
        .and_then(|(p, f)| targets::ratio(p, f));
    rows.push(
        Row::new(
            format!("realtime {name}: plant p99 / floor p99"),
            format!("{} / {} us", opt(plant_p99), opt(rt.floor.p99_us)),
        )
        .ratio(times(over_floor))
        .target(
            Target::new(
                format!("{name} plant p99 over floor"),
                over_floor,
                Bound::AtMost,
                targets::PLANT_P99_OVER_FLOOR,
            ),
            "x",
        ),
    );
    let predicted = floor::predicted_stale(&rt.floor);
    let stale = Target::stale(
        format!("{name} stale commands over prediction"),
        run.stale_fraction,
        predicted,
    );
    rows.push(
        Row::new(
            format!("realtime {name}: stale commands"),
            format!(
                "{} of {} ticks ({}); the floor predicts {} ({} wakes x {})",
                run.stale_commands,
                run.ticks,
                pct(run.stale_fraction),
                predicted.map_or("-".into(), pct),
                num(floor::CHAIN_WAKES),
                rt.floor.late_900us_fraction.map_or("-".into(), pct)
            ),
        )
        .ratio(times(stale.value))
        .target(stale, "x"),
    );
    let cpu: Vec<String> = SERVICES
        .iter()
        .filter_map(|s| run.services.get(*s).map(|st| (s, st)))
        .map(|(s, st)| {
            let rss = st
                .max_rss_kib
                .map_or("-".into(), |k| format!("{} MiB", num(k as f64 / 1024.0)));
            format!("{s} {}% {rss}", num(st.cpu_pct))
        })
        .collect();
    let mut row = Row::new(
        format!("realtime {name}: CPU (% of one core), peak RSS"),
        format!(
            "{}; the stack {}% of one core",
            cpu.join("; "),
            num(run.stack_cpu_pct)
        ),
    );
    if rt.bridge {
        row = row.target(
            Target::new(
                format!("{name} stack CPU %"),
                Some(run.stack_cpu_pct),
                Bound::AtMost,
                targets::STACK_CPU_PCT,
            ),
            "%",
        );
    }
    rows.push(row);
    if let Some(n) = run.ros2_samples {
        rows.extend(ros2_rows(report, rt, run, n));
    }
    rows
}

/// The `+ros2` variant: what its subscriber received, and the plant's p99 and the stale
/// commands against the same variant without the gateway, in this bench run.
fn ros2_rows(report: &Report, rt: &super::RealtimeResult, run: &RealtimeRun, n: u64) -> Vec<Row> {
    let name = &rt.variant;
    // Four topics at 50 Hz and /diagnostics at 1 Hz.
    let expected = (report.plan.realtime_s * (4.0 * 50.0 + 1.0)).round() as u64;
    let mut rows = vec![Row::new(
        format!("realtime {name}: ROS 2 samples received by a subscriber"),
        format!("{n} (4 topics x 50 Hz + /diagnostics 1 Hz over the run: about {expected})"),
    )];
    let base_name = name.trim_end_matches("+ros2");
    let Some(base) = report
        .realtime
        .iter()
        .find(|r| r.variant == base_name)
        .and_then(|r| r.run.as_ref())
    else {
        return rows;
    };
    let p99 = |r: &RealtimeRun| r.services.get("plant").map(|p| p.lateness_p99_us);
    let over = p99(run)
        .zip(p99(base))
        .and_then(|(a, b)| targets::ratio(a, b));
    rows.push(
        Row::new(
            format!("realtime {name} vs {base_name}: plant p99, stale commands"),
            format!(
                "p99 {} / {} us; stale {} / {} ({} / {})",
                opt(p99(run)),
                opt(p99(base)),
                run.stale_commands,
                base.stale_commands,
                pct(run.stale_fraction),
                pct(base.stale_fraction)
            ),
        )
        .ratio(times(over))
        .target(
            Target::new(
                format!("{name} plant p99 over {base_name}"),
                over,
                Bound::AtMost,
                targets::PLANT_P99_OVER_FLOOR,
            ),
            "x",
        ),
    );
    rows
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::super::plan::Plan;
    use super::super::ring::RingResult;
    use super::super::runs::{LockstepResult, RealtimeRun, ServiceRow};
    use super::super::{RealtimeResult, SimResult};
    use super::*;
    use crate::host::probe::Variant;

    fn service(p99: f64, cpu_pct: f64) -> ServiceRow {
        ServiceRow {
            lateness_p50_us: 10.0,
            lateness_p99_us: p99,
            lateness_p999_us: 2.0 * p99,
            lateness_max_us: 1000.0,
            cpu_s: 0.0,
            cpu_pct,
            max_rss_kib: Some(10 * 1024),
        }
    }

    /// A floor whose p99 is 50 us, with 1% of its periods past 900 us.
    fn floor() -> VariantResult {
        let mut wakes = vec![50_000u64; 99];
        wakes.push(950_000);
        VariantResult::from_samples(Variant::ALL[0], &[0], 100, vec![(wakes, 0)])
    }

    fn report() -> Report {
        let services: BTreeMap<String, ServiceRow> = [
            ("plant", service(60.0, 3.0)),
            ("controller", service(90.0, 2.0)),
            ("bridge", service(0.0, 5.0)),
        ]
        .into_iter()
        .map(|(n, s)| (n.to_string(), s))
        .collect();
        Report {
            vehicle: None,
            plan: Plan::scaled(1.0),
            started: "now".into(),
            checks: vec![],
            sim: SimResult {
                status: "ok".into(),
                ticks: 1000,
                wall_s: 0.002,
                ticks_per_s: Some(500_000.0),
            },
            floor: vec![floor()],
            cyclictest: vec![],
            ring: vec![RingResult {
                pm_qos: true,
                status: "ok".into(),
                cycles: 1000,
                seconds: 0.04,
                cycles_per_s: Some(25_000.0),
                hops_per_cycle: 3,
                us_per_hop: Some(13.3),
            }],
            lockstep: vec![LockstepResult {
                pm_qos: true,
                status: "ok".into(),
                ticks: 1000,
                wall_s: 0.04,
                ticks_per_s: Some(25_000.0),
                run_ticks_per_s: Some(30_000.0),
                cpu_s: 0.05,
            }],
            realtime: vec![RealtimeResult {
                variant: "normal+bridge".into(),
                fifo_pmqos: false,
                bridge: true,
                floor: floor(),
                status: "ok".into(),
                run: Some(RealtimeRun {
                    ticks: 1000,
                    wall_s: 1.0,
                    stale_commands: 40,
                    stale_fraction: 0.04,
                    stack_cpu_pct: 10.0,
                    services,
                    ros2_samples: None,
                }),
            }],
        }
    }

    fn target<'a>(rows: &'a [Row], what: &str) -> &'a Target {
        rows.iter()
            .filter_map(|r| r.target.as_ref())
            .find(|t| t.what == what)
            .unwrap_or_else(|| panic!("no target {what}"))
    }

    #[test]
    fn each_target_is_a_ratio_to_the_floor_or_the_ring_of_the_same_run() {
        let rows = rows(&report());
        // The whole command's rate against 20k; the run's own rate against the ring.
        let t = target(&rows, "lockstep ticks/s");
        assert_eq!((t.value, t.met), (Some(25_000.0), Some(true)));
        let t = target(&rows, "lockstep over ring");
        assert_eq!((t.value, t.met), (Some(1.2), Some(true)));
        // 60 us against the floor's 50.
        let t = target(&rows, "normal+bridge plant p99 over floor");
        assert_eq!(t.met, Some(true));
        assert!((t.value.unwrap() - 1.2).abs() < 1e-12);
        // 4% stale against 2 wakes x 1%: twice the prediction.
        let t = target(&rows, "normal+bridge stale commands over prediction");
        assert_eq!((t.value, t.met), (Some(2.0), Some(false)));
        let t = target(&rows, "normal+bridge stack CPU %");
        assert_eq!((t.value, t.met), (Some(10.0), Some(true)));
        // Per hop: 2 hops a tick at 30k ticks/s over 3 a cycle at 25k cycles/s.
        let lockstep = rows
            .iter()
            .find(|r| r.what.starts_with("lockstep, "))
            .unwrap();
        assert!(lockstep.ratio.contains("1.2x ring"), "{}", lockstep.ratio);
        assert!(
            lockstep.ratio.contains("0.8x per hop"),
            "{}",
            lockstep.ratio
        );
        // The bridge has no lateness of its own: not in the lateness row, in the CPU row.
        let late = rows.iter().find(|r| r.what.contains("lateness")).unwrap();
        assert!(late
            .result
            .starts_with("plant 10 / 60 / 120 / 1000; controller"));
        assert!(!late.result.contains("bridge"));
        let cpu = rows.iter().find(|r| r.what.contains("CPU")).unwrap();
        assert!(cpu.result.contains("bridge 5% 10 MiB"), "{}", cpu.result);
    }
}

/// The vehicle link's rows: the floor beside it, the two ages against their targets.
fn vehicle_rows(v: &super::vehicle::VehicleResult) -> Vec<Row> {
    let mut rows = vec![Row::new(
        format!(
            "vehicle link: floor probe {} (right before)",
            v.floor.variant
        ),
        floor_text(&v.floor),
    )];
    let Some(link) = &v.link else {
        rows.push(Row::new(
            "vehicle link (auv run --vehicle-link, auv sitl)",
            v.status.clone(),
        ));
        return rows;
    };
    let age = |what: &str, key: &str, target: &str| {
        let a = &link[key];
        let p99 = a["p99_us"].as_f64();
        Row::new(
            format!("vehicle link: {what} (UDP loopback, {} samples)", a["n"]),
            format!(
                "p50 {} us, p99 {} us, max {} us",
                opt(a["p50_us"].as_f64()),
                opt(p99),
                opt(a["max_us"].as_f64())
            ),
        )
        .ratio(match (p99, v.floor.p99_us) {
            (Some(p), Some(f)) if f > 0.0 => format!("p99 {} x the floor's", num(p / f)),
            _ => "-".into(),
        })
        .target(Target::new(target, p99, Bound::AtMost, 2000.0), "us")
    };
    rows.push(age(
        "command age, the controller's publish to the MAVLink datagram",
        "command_age",
        "vehicle command age p99",
    ));
    rows.push(age(
        "state age, ArduSub's estimate received to the plant state published",
        "state_age",
        "vehicle state age p99",
    ));
    rows.push(Row::new(
        "vehicle link: frames received, ignored, sent",
        format!("{}, {}, {}", link["frames"], link["ignored"], link["sent"]),
    ));
    // The signed run right after: its command age beside the unsigned one's.
    let p99 = |l: &serde_json::Value| l["command_age"]["p99_us"].as_f64();
    rows.push(match &v.signed {
        Some(s) => Row::new(
            "vehicle link, signed: command age (MAVLink 2 signing both ways)",
            format!(
                "p50 {} us, p99 {} us; refused {} unsigned, {} bad signature, {} replayed",
                opt(s["command_age"]["p50_us"].as_f64()),
                opt(p99(s)),
                s["unsigned"],
                s["bad_signature"],
                s["replayed"]
            ),
        )
        .ratio(match (p99(s), p99(link)) {
            (Some(a), Some(b)) if b > 0.0 => format!("p99 {} x unsigned", num(a / b)),
            _ => "-".into(),
        }),
        None => Row::new(
            "vehicle link, signed: command age (MAVLink 2 signing both ways)",
            "not measured: the signed run failed",
        ),
    });
    rows
}
