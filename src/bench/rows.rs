//! A report as the table's rows: what was measured, the result, its ratio to the floor or
//! the ring of the same run, and the target where it has one.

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
    let over_ring = ring.and_then(|(c, _)| targets::ratio(tps, c));
    let per_hop = ring.and_then(|(c, h)| targets::per_hop(tps, c, h));
    let result = format!(
        "{:.2} s = {} ticks/s (the whole command; the run alone {} ticks/s), {:.2} CPU-s",
        l.wall_s,
        num(tps),
        opt(l.run_ticks_per_s),
        l.cpu_s
    );
    let ratio = format!(
        "{} ring (ticks/s / ring cycles/s, same PM QoS); {} per hop ({} hops a tick, {} a cycle)",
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
            "{} ticks/s / {} cycles/s",
            num(tps),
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
    rows
}
