//! The fault report: each observed fault with what the recording says of it.
//!
//! [`analyse`] reads the run directory (`trajectory.csv`, `status.csv`), runs the same
//! scenario without faults in process (a fraction of a second) and measures each fault
//! against both. The rules, tick by tick (tick k is row k of both files, `t = k * DT`;
//! `status.csv` row k says how the plant obtained the inputs it applied over
//! `[t_k, t_k+1)`):
//!
//! - **The fault's window.** A fault acts on `[at, active_end)`: its duration, or until the
//!   new process's first tick (`restarted_after_ms`) for a death, or to the end of the run
//!   for a death with no restart and for an in-service action with no duration; one tick
//!   for `reset`. A plant tick is put down to the fault only inside
//!   `[at, active_end + command_timeout + 2 ticks)`, so a stray stale command later in a
//!   realtime run is not charged to it.
//! - **Which plant bits belong to which service.** Controller: `STALE_COMMAND`, `FAILSAFE`,
//!   `COMMAND_REJECTED`; disturbance: `STALE_DISTURBANCE`, `DISTURBANCE_TIMEOUT`; plant:
//!   any bit (`PLANT_DOWN` among them); recorder and bridge: none (they do not act on the
//!   vehicle); none for `stuck` and `reset`, which go on publishing fresh commands (a
//!   realtime run holds a few commands anyway, 0.4% of the ticks of `paper`: those are
//!   not theirs). `failsafe_after_ms` is the first such tick; `zeroed_after_ms` the first with
//!   the input zeroed (`FAILSAFE`; `DISTURBANCE_TIMEOUT` for the disturbance; `FAILSAFE` or
//!   `PLANT_DOWN` for the plant).
//! - **Detection.** The supervisor's when it saw the fault; otherwise the plant's first
//!   tick as above: `plant refusal` if a command was refused then, else `plant failsafe`.
//! - **Recovery.** A tick is within band when its row exists and every axis of
//!   `|eta - eta_fault_free|` is at most `metrics.settle_band` (a missing row is not within
//!   band: nothing shows it was). Recovered at the first tick `r >= at` from which every
//!   tick is within band for 1 s **and** to the end of the fault's window (a fault whose
//!   effect grows slowly cannot count as recovered before it is over); the whole second
//!   must lie inside the run: a pose back in band less than 1 s before the end is not shown
//!   recovered (None). `recovered_after_s = (r - at) * DT`: 0 if it never left.
//! - **Peak error, refused.** Over `[at, max(r, end of the attribution window))`, to the end
//!   of the run if never recovered.
//!   The fault-free run is the in-process one; a realtime run matches it closely only
//!   once the vehicle has settled (see `campaign` for the numbers): a fault during a
//!   thrust-limited transient is measured against a reference the realtime run itself
//!   does not follow.
//! - **Rows lost.** Ticks of `[at, round(duration_s / DT))` with no row in
//!   `trajectory.csv`.

use std::path::Path;

use anyhow::Result;
use auv_shared::faults::FaultAction;
use auv_shared::messages::input_status as bits;
use auv_shared::scenario::Scenario;
use auv_shared::trajectory::parse_row;
use auv_shared::DT;

use super::{FaultEntry, Observed};
use auv_sim::{ticks_of, Simulation};

/// 1 s of ticks: how long the pose must stay within band to count as recovered.
pub const HOLD_TICKS: u64 = 1000;

/// One entry per observed fault, from the run directory `dir` (`trajectory.csv`,
/// `status.csv`; the latter may be absent, as after `auv sim`) and a fault-free in-process
/// run of `scenario` (the scenario as run: `--duration` applied; its faults are ignored).
pub fn analyse(scenario: &Scenario, dir: &Path, observed: &[Observed]) -> Result<Vec<FaultEntry>> {
    let ticks = ticks_of(scenario.duration_s);
    let run = Recording::read(dir, ticks)?;
    let fault_free = fault_free(scenario)?;
    let rules = Rules {
        ticks,
        band: scenario.metrics.settle_band,
        timeout_ticks: (scenario.runtime.command_timeout_ms / (DT * 1e3)).ceil() as u64,
    };
    Ok(observed
        .iter()
        .map(|o| entry(o, &run, &fault_free, &rules))
        .collect())
}

/// What the run directory holds, by tick (`None`: no row for that tick).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recording {
    pub eta: Vec<Option<[f64; 6]>>,
    pub status: Vec<Option<u32>>,
}

impl Recording {
    /// `trajectory.csv` and `status.csv` of `dir`, for a run of `ticks` ticks. A row that
    /// does not parse is an error naming the file and line, except a last line without its
    /// newline (a writer cut short); rows past the run's end and repeated ticks are ignored.
    pub fn read(dir: &Path, ticks: u64) -> Result<Self> {
        let n = ticks as usize;
        let mut eta = vec![None; n];
        let path = dir.join("trajectory.csv");
        // A run's CSV: hours of rows are a few hundred MB; a device or a forged file is not.
        let text = auv_shared::fs_bounded::read_to_string_bounded(&path, RUN_CSV_MAX)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        for_rows(&path, &text, |line| {
            let row = parse_row(line)?;
            let k = tick_of(row.t)?;
            if let Some(slot) = eta.get_mut(k) {
                slot.get_or_insert(std::array::from_fn(|i| row.eta[i]));
            }
            Some(())
        })?;
        let mut status = vec![None; n];
        let path = dir.join("status.csv");
        match auv_shared::fs_bounded::read_to_string_bounded(&path, RUN_CSV_MAX) {
            Ok(text) => for_rows(&path, &text, |line| {
                let mut f = line.split(',');
                let k: usize = f.next()?.parse().ok()?;
                let _t = f.next()?;
                let s: u32 = f.next()?.parse().ok()?;
                if let Some(slot) = status.get_mut(k) {
                    slot.get_or_insert(s);
                }
                Some(())
            })?,
            Err(e) if e.io_kind() == Some(std::io::ErrorKind::NotFound) => {}
            Err(e) => return Err(anyhow::anyhow!("{e}")),
        }
        Ok(Self { eta, status })
    }
}

/// Each data line of a CSV text (after its header) to `f`; `None` from `f` is a bad row.
fn for_rows(path: &Path, text: &str, mut f: impl FnMut(&str) -> Option<()>) -> Result<()> {
    let cut_short = !text.is_empty() && !text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate().skip(1) {
        if line.is_empty() {
            continue;
        }
        if f(line).is_none() && !(cut_short && i + 1 == lines.len()) {
            anyhow::bail!("{}:{}: not a row of this file", path.display(), i + 1);
        }
    }
    Ok(())
}

/// The tick of a time written as `k * DT`.
fn tick_of(t: f64) -> Option<usize> {
    let k = (t / DT).round();
    (t.is_finite() && k >= 0.0 && (k * DT - t).abs() < 0.25 * DT).then_some(k as usize)
}

/// The pose of every tick of the scenario run in process without its faults.
pub fn fault_free(scenario: &Scenario) -> Result<Vec<[f64; 6]>> {
    let mut s = scenario.clone();
    s.faults.clear();
    let mut sim = Simulation::new(s)
        .map_err(|e| anyhow::anyhow!("the fault-free run of {}: {e}", scenario.name))?;
    let mut eta = Vec::with_capacity(sim.ticks as usize);
    sim.run(|row| eta.push(std::array::from_fn(|i| row.eta[i])));
    Ok(eta)
}

/// The largest run CSV the report reads.
const RUN_CSV_MAX: u64 = 4 << 30;

/// A fault's `rows_lost` counts from this many ticks before it: what a killed process had
/// not handed on (the recorder hands its rows to disk every 50 ms; the plant's history
/// dies with it) is lost just before the fault, not after.
pub const LOST_BEFORE_TICKS: u64 = 200;

/// The numbers of the run that the rules need.
#[derive(Clone, Copy, Debug)]
pub struct Rules {
    /// Ticks the run should have.
    pub ticks: u64,
    pub band: f64,
    pub timeout_ticks: u64,
}

/// The entry of one observed fault (the rules of the module doc).
pub fn entry(o: &Observed, run: &Recording, fault_free: &[[f64; 6]], rules: &Rules) -> FaultEntry {
    let n = rules.ticks;
    let at = ((o.at_s / DT).round().max(0.0) as u64).min(n);
    let active_end = active_end(o, at, n);
    let window_end = active_end.saturating_add(rules.timeout_ticks + 2).min(n);
    let (any, zeroed) = match FaultAction::from_name(&o.action) {
        // Fresh commands go on: a held one meanwhile (realtime has a few) is not theirs.
        Some(FaultAction::Stuck | FaultAction::Reset) => (0, 0),
        _ => plant_bits(&o.service),
    };
    let status = |k: u64| run.status.get(k as usize).copied().flatten().unwrap_or(0);
    let first = |mask: u32| (at..window_end).find(|&k| mask != 0 && status(k) & mask != 0);
    let ms = |k: u64| (k - at) as f64 * DT * 1e3;

    let held = first(any);
    let (detected_after_ms, detected_by) = match (&o.detected_by, held) {
        (Some(by), _) => (o.detected_after_ms, Some(by.clone())),
        (None, Some(k)) => {
            let by = if status(k) & bits::COMMAND_REJECTED != 0 {
                "plant refusal"
            } else {
                "plant failsafe"
            };
            (Some(ms(k)), Some(by.to_string()))
        }
        (None, None) => (o.detected_after_ms, None),
    };

    let within = |k: u64| {
        let (Some(Some(e)), Some(f)) = (run.eta.get(k as usize), fault_free.get(k as usize)) else {
            return false;
        };
        (0..6).all(|i| (e[i] - f[i]).abs() <= rules.band)
    };
    let compared = n.min(fault_free.len() as u64);
    let recovered = recovery(at, active_end, compared, within);
    let span_end = recovered.map_or(n, |r| r.max(window_end));
    let mut peak_error = [0.0f64; 6];
    for k in at..span_end.min(compared) {
        if let (Some(Some(e)), Some(f)) = (run.eta.get(k as usize), fault_free.get(k as usize)) {
            for i in 0..6 {
                peak_error[i] = peak_error[i].max((e[i] - f[i]).abs());
            }
        }
    }
    let refused = (at..span_end)
        .filter(|&k| status(k) & bits::COMMAND_REJECTED != 0)
        .count() as u64;
    let rows_lost = (at.saturating_sub(LOST_BEFORE_TICKS)..n)
        .filter(|&k| !matches!(run.eta.get(k as usize), Some(Some(_))))
        .count() as u64;

    FaultEntry {
        service: o.service.clone(),
        action: o.action.clone(),
        at_s: o.at_s,
        duration_s: o.duration_s,
        planned: o.planned,
        detected_after_ms,
        detected_by,
        failsafe_after_ms: held.map(ms),
        zeroed_after_ms: first(zeroed).map(ms),
        restarted_after_ms: o.restarted_after_ms,
        recovered_after_s: recovered.map(|r| (r - at) as f64 * DT),
        peak_error,
        rows_lost,
        refused,
        pid: o.pid,
        new_pid: o.new_pid,
        exit: o.exit.clone(),
    }
}

/// The first tick after the fault stops acting (see the module doc), at most `n`.
fn active_end(o: &Observed, at: u64, n: u64) -> u64 {
    let ticks = |s: f64| (s / DT).round().max(1.0) as u64;
    let action = FaultAction::from_name(&o.action);
    let mut end = match (action, o.duration_s) {
        (_, Some(d)) => at.saturating_add(ticks(d)),
        (Some(FaultAction::Reset), None) => at + 1,
        // A death (kill, term, an unplanned one): until the new process ticks, if one does.
        (Some(FaultAction::Kill | FaultAction::Term) | None, None) => match o.restarted_after_ms {
            Some(ms) => at.saturating_add(ticks(ms * 1e-3)),
            None => n,
        },
        // hang, silent, late, nan, stuck without a duration: to the end.
        (Some(_), None) => n,
    };
    // A stop longer than the heartbeat timeout ends in a kill and a restart.
    if let Some(ms) = o.restarted_after_ms {
        end = end.max(at.saturating_add(ticks(ms * 1e-3)));
    }
    end.min(n)
}

/// The plant's input bits that a fault of `service` causes: (held, zeroed or refused; zeroed).
fn plant_bits(service: &str) -> (u32, u32) {
    match service {
        "controller" => (
            bits::STALE_COMMAND | bits::FAILSAFE | bits::COMMAND_REJECTED,
            bits::FAILSAFE,
        ),
        "disturbance" => (
            bits::STALE_DISTURBANCE | bits::DISTURBANCE_TIMEOUT,
            bits::DISTURBANCE_TIMEOUT,
        ),
        "plant" => (u32::MAX, bits::FAILSAFE | bits::PLANT_DOWN),
        _ => (0, 0),
    }
}

/// The first tick `r >= at` from which every tick of `[r, max(r + 1 s, active_end))` is
/// within band, that span inside `0..n`; None if there is none.
fn recovery(at: u64, active_end: u64, n: u64, within: impl Fn(u64) -> bool) -> Option<u64> {
    if at >= n {
        return None;
    }
    // next_out[k - at]: the first tick >= k not within band (n if none).
    let len = (n - at) as usize;
    let mut next_out = vec![n; len + 1];
    for i in (0..len).rev() {
        let k = at + i as u64;
        next_out[i] = if within(k) { next_out[i + 1] } else { k };
    }
    let mut r = at;
    while r < n {
        let need = (r + HOLD_TICKS).max(active_end);
        if need > n {
            return None;
        }
        let out = next_out[(r - at) as usize];
        if out >= need {
            return Some(r);
        }
        r = out + 1;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::faults::table::round3;
    use std::fmt::Write as _;
    use std::path::PathBuf;
    use std::sync::atomic::{AtomicU32, Ordering};

    /// A fresh empty directory under the system's temporary directory.
    fn temp_dir(name: &str) -> PathBuf {
        static N: AtomicU32 = AtomicU32::new(0);
        let d = std::env::temp_dir().join(format!(
            "auv-faults-report-{}-{}-{name}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// `paper`, 4 s.
    fn scenario() -> Scenario {
        let mut s = auv_shared::scenario::load("paper").unwrap();
        s.duration_s = 4.0;
        s
    }

    /// A run directory whose pose is `eta(k, fault_free_k)` (None: the row is missing) and
    /// whose status is `status(k)`.
    fn write_run(
        dir: &Path,
        ff: &[[f64; 6]],
        eta: impl Fn(u64, [f64; 6]) -> Option<[f64; 6]>,
        status: impl Fn(u64) -> u32,
    ) {
        let mut t = String::from(auv_shared::trajectory::HEADER);
        t.push('\n');
        let mut s = String::from("tick,t,input_status,failsafe,stale_command,command_tick\n");
        for (k, f) in ff.iter().enumerate() {
            let k = k as u64;
            let time = k as f64 * DT;
            if let Some(e) = eta(k, *f) {
                write!(t, "{time}").unwrap();
                for v in e.iter().chain([0.0; 24].iter()) {
                    write!(t, ",{v}").unwrap();
                }
                t.push('\n');
            }
            let b = status(k);
            writeln!(
                s,
                "{k},{time},{b},{},{},{}",
                (b & bits::FAILSAFE != 0) as u8,
                (b & bits::STALE_COMMAND != 0) as u8,
                k as i64 - 1
            )
            .unwrap();
        }
        std::fs::write(dir.join("trajectory.csv"), t).unwrap();
        std::fs::write(dir.join("status.csv"), s).unwrap();
    }

    fn kill(service: &str, restarted_after_ms: Option<f64>) -> Observed {
        Observed {
            service: service.into(),
            action: "kill".into(),
            at_s: 1.0,
            planned: true,
            detected_after_ms: Some(3.0),
            detected_by: Some("supervisor".into()),
            restarted_after_ms,
            pid: Some(10),
            new_pid: restarted_after_ms.map(|_| 11),
            exit: Some("was killed by signal 9 (SIGKILL)".into()),
            ..Default::default()
        }
    }

    #[test]
    fn a_run_equal_to_the_fault_free_one_recovers_at_once_with_no_error() {
        let s = scenario();
        let ff = fault_free(&s).unwrap();
        assert_eq!(ff.len(), 4000);
        let dir = temp_dir("same");
        write_run(&dir, &ff, |_, f| Some(f), |_| 0);
        let e = &analyse(&s, &dir, &[kill("recorder", Some(80.0))]).unwrap()[0];
        assert_eq!(e.recovered_after_s, Some(0.0));
        assert_eq!(e.peak_error, [0.0; 6]);
        assert_eq!((e.rows_lost, e.refused), (0, 0));
        assert_eq!((e.failsafe_after_ms, e.zeroed_after_ms), (None, None));
        // The supervisor's fields are copied.
        assert_eq!(e.detected_by.as_deref(), Some("supervisor"));
        assert_eq!(e.detected_after_ms, Some(3.0));
        assert_eq!(
            (e.pid, e.new_pid, e.restarted_after_ms),
            (Some(10), Some(11), Some(80.0))
        );
        assert_eq!(e.exit.as_deref(), Some("was killed by signal 9 (SIGKILL)"));
    }

    #[test]
    fn an_excursion_of_half_a_second_recovers_after_it_with_its_peak() {
        let s = scenario();
        let ff = fault_free(&s).unwrap();
        let dir = temp_dir("excursion");
        // From 1.0 s to 1.5 s the pose is off by 0.05 m in y, 0.2 m at its peak (1.2 s), and
        // 0.02 rad in psi; a single tick at 1.7 s is off too (back in band before 1 s of
        // calm, so it moves the recovery past itself).
        write_run(
            &dir,
            &ff,
            |k, mut f| {
                if (1000..1500).contains(&k) {
                    f[1] += if k == 1200 { 0.2 } else { 0.05 };
                    f[5] -= 0.02;
                }
                if k == 1700 {
                    f[0] += 0.011;
                }
                Some(f)
            },
            |_| 0,
        );
        let e = &analyse(&s, &dir, &[kill("plant", Some(50.0))]).unwrap()[0];
        let r = e.recovered_after_s.unwrap();
        assert!((r - 0.701).abs() < 1e-9, "{r}");
        assert!((e.peak_error[1] - 0.2).abs() < 1e-9, "{:?}", e.peak_error);
        assert!((e.peak_error[5] - 0.02).abs() < 1e-9, "{:?}", e.peak_error);
        assert!((e.peak_error[0] - 0.011).abs() < 1e-9, "{:?}", e.peak_error);
        assert_eq!(e.peak_error[2], 0.0);
        // An excursion to the end of the run never recovers.
        write_run(
            &dir,
            &ff,
            |k, mut f| {
                if k >= 1000 {
                    f[2] += if k >= 3500 { 1.0 } else { 0.5 };
                }
                Some(f)
            },
            |_| 0,
        );
        let e = &analyse(&s, &dir, &[kill("plant", Some(50.0))]).unwrap()[0];
        assert_eq!(e.recovered_after_s, None);
        assert!((e.peak_error[2] - 1.0).abs() < 1e-9);
        // Back in band with less than 1 s left: not shown recovered.
        write_run(
            &dir,
            &ff,
            |k, mut f| {
                if (1000..3200).contains(&k) {
                    f[2] += 1.0;
                }
                Some(f)
            },
            |_| 0,
        );
        let e = &analyse(&s, &dir, &[kill("plant", Some(50.0))]).unwrap()[0];
        assert_eq!(e.recovered_after_s, None);
    }

    #[test]
    fn a_fault_must_be_over_before_it_counts_as_recovered() {
        let s = scenario();
        let ff = fault_free(&s).unwrap();
        let dir = temp_dir("slow");
        // A 2 s stop whose effect shows only after 1.5 s in band: recovery after it.
        write_run(
            &dir,
            &ff,
            |k, mut f| {
                if (2500..2600).contains(&k) {
                    f[0] += 0.5;
                }
                Some(f)
            },
            |_| 0,
        );
        let stop = Observed {
            service: "controller".into(),
            action: "stop".into(),
            at_s: 1.0,
            duration_s: Some(2.0),
            planned: true,
            ..Default::default()
        };
        let e = &analyse(&s, &dir, std::slice::from_ref(&stop)).unwrap()[0];
        // Back at 2.6 s, then 1 s in band to 3.6 s <= 4 s.
        assert_eq!(e.recovered_after_s.map(round3), Some(1.6));
    }

    #[test]
    fn missing_rows_are_counted_from_the_fault_on() {
        let s = scenario();
        let ff = fault_free(&s).unwrap();
        let dir = temp_dir("lost");
        // 30 rows lost long before the fault (not its), 25 just before it (the rows the
        // killed process had not handed on: its), 120 after it.
        write_run(
            &dir,
            &ff,
            |k, f| {
                (!(500..530).contains(&k)
                    && !(1975..2000).contains(&k)
                    && !(2000..2120).contains(&k))
                .then_some(f)
            },
            |_| 0,
        );
        let mut o = kill("recorder", Some(100.0));
        o.at_s = 2.0;
        let e = &analyse(&s, &dir, std::slice::from_ref(&o)).unwrap()[0];
        assert_eq!(e.rows_lost, 145);
        // Missing rows are not within band: recovered after the gap.
        assert_eq!(e.recovered_after_s.map(round3), Some(0.12));
        // The run cut short: every tick from the cut is lost.
        write_run(&dir, &ff, |k, f| (k < 3000).then_some(f), |_| 0);
        let e = &analyse(&s, &dir, &[o]).unwrap()[0];
        assert_eq!(e.rows_lost, 1000);
    }

    #[test]
    fn a_controller_fault_is_seen_at_the_plant_when_the_supervisor_saw_nothing() {
        let s = scenario();
        let ff = fault_free(&s).unwrap();
        let dir = temp_dir("plant-sees");
        // stop@1s+300ms: held from 1.001 s, zeroed from 1.021 s to 1.3 s; a stale tick at
        // 3.5 s is long after the fault and is not its.
        write_run(
            &dir,
            &ff,
            |_, f| Some(f),
            |k| match k {
                1001..=1020 => bits::STALE_COMMAND,
                1021..=1300 => bits::STALE_COMMAND | bits::FAILSAFE,
                3500 => bits::STALE_COMMAND,
                _ => 0,
            },
        );
        let stop = Observed {
            service: "controller".into(),
            action: "stop".into(),
            at_s: 1.0,
            duration_s: Some(0.3),
            planned: true,
            ..Default::default()
        };
        let e = &analyse(&s, &dir, std::slice::from_ref(&stop)).unwrap()[0];
        assert_eq!(e.detected_by.as_deref(), Some("plant failsafe"));
        assert_eq!(e.detected_after_ms.map(round3), Some(1.0));
        assert_eq!(e.failsafe_after_ms.map(round3), Some(1.0));
        assert_eq!(e.zeroed_after_ms.map(round3), Some(21.0));
        // The same bits are no disturbance fault's, nor the recorder's.
        let mut d = stop.clone();
        d.service = "disturbance".into();
        let e = &analyse(&s, &dir, std::slice::from_ref(&d)).unwrap()[0];
        assert_eq!((e.detected_by.as_ref(), e.failsafe_after_ms), (None, None));
        d.service = "recorder".into();
        let e = &analyse(&s, &dir, std::slice::from_ref(&d)).unwrap()[0];
        assert_eq!((e.detected_by.as_ref(), e.failsafe_after_ms), (None, None));
        // Nor are they a stuck controller's, which goes on publishing fresh commands.
        let mut stuck = stop.clone();
        stuck.action = "stuck".into();
        let e = &analyse(&s, &dir, std::slice::from_ref(&stuck)).unwrap()[0];
        assert_eq!((e.detected_by.as_ref(), e.failsafe_after_ms), (None, None));
        // A stale tick only long after a fault is not put down to it.
        let mut late = stop.clone();
        late.at_s = 3.0;
        let e = &analyse(&s, &dir, std::slice::from_ref(&late)).unwrap()[0];
        assert_eq!(e.failsafe_after_ms, None);
    }

    #[test]
    fn refused_commands_are_a_plant_refusal_and_are_counted() {
        let s = scenario();
        let ff = fault_free(&s).unwrap();
        let dir = temp_dir("nan");
        // nan@1s+100ms: refused for 100 ticks, held meanwhile; failsafe after 20.
        write_run(
            &dir,
            &ff,
            |_, f| Some(f),
            |k| match k {
                1000..=1019 => bits::COMMAND_REJECTED | bits::STALE_COMMAND,
                1020..=1099 => bits::COMMAND_REJECTED | bits::STALE_COMMAND | bits::FAILSAFE,
                _ => 0,
            },
        );
        let nan = Observed {
            service: "controller".into(),
            action: "nan".into(),
            at_s: 1.0,
            duration_s: Some(0.1),
            planned: true,
            ..Default::default()
        };
        let e = &analyse(&s, &dir, &[nan]).unwrap()[0];
        assert_eq!(e.detected_by.as_deref(), Some("plant refusal"));
        assert_eq!(e.failsafe_after_ms, Some(0.0));
        assert_eq!(e.zeroed_after_ms.map(round3), Some(20.0));
        // The pose never left the band, yet the refusals of the fault's span count.
        assert_eq!(e.recovered_after_s, Some(0.0));
        assert_eq!(e.refused, 100);
    }

    #[test]
    fn a_bad_row_is_an_error_naming_the_file_and_line_but_a_cut_last_line_is_not() {
        let s = scenario();
        let dir = temp_dir("bad");
        let header = auv_shared::trajectory::HEADER;
        let row = |k: u64| {
            let mut r = format!("{}", k as f64 * DT);
            for _ in 0..30 {
                r.push_str(",0");
            }
            r
        };
        std::fs::write(
            dir.join("trajectory.csv"),
            format!("{header}\n{}\nnot,a,row\n{}\n", row(0), row(2)),
        )
        .unwrap();
        let e = analyse(&s, &dir, &[]).unwrap_err().to_string();
        assert!(e.contains("trajectory.csv:3") && !e.contains('\n'), "{e}");
        // A cut-short last line (no newline) is dropped; no status.csv is no error.
        std::fs::write(
            dir.join("trajectory.csv"),
            format!("{header}\n{}\n{}\n0.002,1,2", row(0), row(1)),
        )
        .unwrap();
        let r = Recording::read(&dir, 4000).unwrap();
        assert!(r.eta[0].is_some() && r.eta[1].is_some() && r.eta[2].is_none());
        assert!(r.status.iter().all(Option::is_none));
        // No trajectory.csv at all: an error naming it.
        std::fs::remove_file(dir.join("trajectory.csv")).unwrap();
        let e = analyse(&s, &dir, &[]).unwrap_err().to_string();
        assert!(e.contains("trajectory.csv"), "{e}");
    }
}
