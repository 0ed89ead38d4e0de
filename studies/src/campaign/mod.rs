//! `auv faults`: the standard campaign. Each case is one short run of the real stack
//! (`auv run --fault SPEC`, this same binary, one case after another, each on its own
//! vehicle id `fcNN`), whose `faults.json` and exit status are judged against the
//! expectations below; `DIR/faults.md` and `DIR/faults.json` hold the table.
//!
//! The cases, each fault at `--at` (default 10 s) into a run of `--duration` (default
//! 18 s): each of plant, controller,
//! disturbance, recorder and bridge under `kill`, `stop` 300 ms and `stop` 3 s; the
//! controller under `nan` 100 ms, `late` 1 s at 1500 us, `silent` 300 ms, `stuck` 300 ms
//! and `reset`. The bridge cases listen on a free loopback port; the others run with
//! `--no-bridge`. A scenario without a bridge drops the bridge cases (said so).
//!
//! Expectations (a case passes when all of its rows hold; `T` is the scenario's
//! `runtime.command_timeout_ms`, a tick is 1 ms):
//!
//! | cases | clock | expectation | why |
//! |---|---|---|---|
//! | all | both | `auv run` exits 0 | every death was injected, and restarted |
//! | all | both | the planned fault is in `faults.json` | the report covers what was injected |
//! | all | both | `rows_lost == 0` | the recording loses nothing (publishers' history) |
//! | every `kill` | both | detected, `restarted_after_ms` set | the supervisor sees the exit |
//! | every `stop` 3 s | realtime | detected, `restarted_after_ms` set | the 2 s heartbeat timeout (then the supervisor kills and restarts); in lockstep no heartbeat times out: the stop is waited out |
//! | controller, disturbance `stop` 300 ms | realtime | detected | the plant sees the commands (the disturbance) go stale |
//! | controller `kill`, `stop` | realtime | `failsafe_after_ms <= T + 2` ticks; `zeroed_after_ms`, if any, `<= T + 2` ticks | the plant holds, then zeroes, tau within its timeout |
//! | controller `silent` | both | detected, `failsafe_after_ms <= T + 2` ticks, `zeroed_after_ms`, if any, `<= T + 2` ticks | nothing fresh arrives: held, then failsafe |
//! | controller `nan` | both | detected (`plant refusal`), `refused > 0`, `failsafe_after_ms <= T + 2` ticks | non-finite commands are refused at once, never integrated |
//! | controller `late` | realtime | detected | commands arrive after the plant's tick: held |
//! | plant, controller, disturbance | both | `recovered_after_s` set | the pose comes back within the settle band of the fault-free run, for 1 s |
//! | recorder, bridge | both | `recovered_after_s == 0` | they do not act on the vehicle: the pose never leaves the band |
//! | every `kill` and `stop` | lockstep | `recovered_after_s == 0` and every `peak_error` 0 | no wall time passes while a service is down: no trace (warm restart) |
//!
//! Not expected (reported, not judged): detection of a plant `stop` 300 ms (the plant is
//! what would see it), of a recorder or bridge `stop` 300 ms (no one waits on them within
//! 2 s), of `stuck` (fresh ticks with the last value: indistinguishable at the plant) and
//! of `reset` (the integrators restart; nothing is stale).
//!
//! Why 10 s and 18 s: recovery is measured against the fault-free run, and `paper` is in
//! a thrust-limited transient until about 8 s. There, even a fault-free realtime run
//! departs from the in-process one (its few held commands, 0.4% of the ticks, change the
//! transient: measured up to 0.035 m and 0.22 rad, back within the 0.01 band only at
//! 7.4 s), and a vehicle set back by a fault stays behind the fault-free one until both
//! converge (in process, a controller silent for 300 ms at 2 s is not back within the band
//! by 6 s; at 10 s it is back after 0.92 s, after 0.27 s for 60 ms, after 4.9 s for a 2 s
//! outage). After 8 s a fault-free realtime run stays within 7e-6 of the in-process one.
//! A campaign at `--at 2 --duration 6` runs in a third of the time but its vehicle-side
//! cases cannot show recovery, and its recorder and bridge cases may not either.

mod cases;
mod judge;
mod run;
mod table;

pub use cases::{standard, Campaign, Case, CaseResult, Exit, SERVICES};
pub use judge::{expect, judge, Expect};
pub use run::{read_report, Plan};
pub use table::markdown;

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;
    use std::path::{Path, PathBuf};

    use auv_shared::runtime::clock::ClockMode;
    use auv_supervisor::faults::{FaultEntry, FaultReport};
    use run::last_line;

    const T: f64 = 20.0;

    fn case(name: &str) -> Case {
        standard(2.0, true)
            .into_iter()
            .find(|c| c.name == name)
            .unwrap_or_else(|| panic!("no case {name}"))
    }

    fn ok() -> Exit {
        Exit {
            code: Some(0),
            text: "0".into(),
        }
    }

    /// A report with `entry` the planned fault of `case`, everything as it should be.
    fn good(case: &Case) -> FaultEntry {
        FaultEntry {
            service: case.service.clone(),
            action: case.action.clone(),
            at_s: 2.0,
            planned: true,
            detected_after_ms: Some(2.0),
            detected_by: Some("supervisor".into()),
            failsafe_after_ms: Some(1.0),
            zeroed_after_ms: Some(21.0),
            restarted_after_ms: Some(60.0),
            recovered_after_s: Some(0.0),
            refused: 5,
            ..Default::default()
        }
    }

    fn report(e: FaultEntry) -> FaultReport {
        FaultReport {
            scenario: "paper".into(),
            clock: "realtime".into(),
            faults: vec![e],
            restarts: BTreeMap::new(),
            ..Default::default()
        }
    }

    fn reasons(name: &str, clock: ClockMode, f: impl FnOnce(&mut FaultEntry)) -> Vec<String> {
        let c = case(name);
        let mut e = good(&c);
        f(&mut e);
        judge(&c, clock, T, &ok(), Ok(&report(e))).2
    }

    const RT: ClockMode = ClockMode::Realtime;
    const LS: ClockMode = ClockMode::Lockstep;

    #[test]
    fn the_standard_campaign_has_twenty_cases_with_valid_specs() {
        let cases = standard(2.0, true);
        assert_eq!(cases.len(), 20);
        for c in &cases {
            let f: auv_shared::faults::FaultSpec = c.spec.parse().unwrap();
            f.resolve(6.0).unwrap();
            assert_eq!(
                (f.service.as_str(), f.action.name()),
                (c.service.as_str(), c.action.as_str())
            );
        }
        let names: std::collections::BTreeSet<_> = cases.iter().map(|c| &c.name).collect();
        assert_eq!(names.len(), 20, "case names are directories: unique");
        assert_eq!(
            case("controller-late-1s").spec,
            "controller:late@2s+1s:1500us"
        );
        assert_eq!(case("plant-stop-300ms").spec, "plant:stop@2s+300ms");
        assert_eq!(standard(2.5, false).len(), 17);
        assert!(standard(2.5, false).iter().all(|c| c.service != "bridge"));
    }

    #[test]
    fn a_good_run_passes() {
        for c in standard(2.0, true) {
            let mut e = good(&c);
            if c.action == "nan" {
                e.detected_by = Some("plant refusal".into());
            }
            let (entry, others, why) = judge(&c, RT, T, &ok(), Ok(&report(e.clone())));
            assert!(why.is_empty(), "{}: {why:?}", c.name);
            assert_eq!((entry, others.len()), (Some(e.clone()), 0));
            let (_, _, why) = judge(&c, LS, T, &ok(), Ok(&report(e)));
            assert!(why.is_empty(), "{} lockstep: {why:?}", c.name);
        }
    }

    #[test]
    fn a_bad_exit_or_no_report_fails() {
        let c = case("plant-kill");
        let three = Exit {
            code: Some(3),
            text: "3".into(),
        };
        let why = judge(&c, RT, T, &three, Ok(&report(good(&c)))).2;
        assert_eq!(why, ["exit 3"]);
        let why = judge(&c, RT, T, &ok(), Err("x/faults.json: No such file".into())).2;
        assert_eq!(why, ["no faults.json: x/faults.json: No such file"]);
        // The report holds another fault, not the planned one.
        let mut e = good(&c);
        e.service = "controller".into();
        e.planned = false;
        let (entry, others, why) = judge(&c, RT, T, &ok(), Ok(&report(e)));
        assert_eq!((entry, others.len()), (None, 1));
        assert!(
            why[0].starts_with("an unplanned fault: controller:kill@2s"),
            "{why:?}"
        );
        assert_eq!(why[1], "the planned fault is not in faults.json");
    }

    #[test]
    fn a_lost_row_fails_every_case() {
        for c in standard(2.0, true) {
            let why = reasons(&c.name, RT, |e| {
                e.rows_lost = 3;
                e.detected_by = Some("plant refusal".into());
            });
            assert_eq!(why, ["3 rows lost"], "{}", c.name);
        }
    }

    #[test]
    fn a_kill_must_be_detected_and_restarted() {
        let why = reasons("disturbance-kill", RT, |e| {
            e.detected_by = None;
            e.restarted_after_ms = None;
        });
        assert_eq!(why, ["not detected", "not restarted"]);
        let why = reasons("recorder-stop-3s", RT, |e| e.restarted_after_ms = None);
        assert_eq!(why, ["not restarted"]);
        // In lockstep no heartbeat times out: a long stop is waited out.
        let why = reasons("recorder-stop-3s", LS, |e| {
            e.detected_by = None;
            e.restarted_after_ms = None;
        });
        assert!(why.is_empty(), "{why:?}");
        // A short stop is not restarted, nor need the recorder's be detected.
        let why = reasons("recorder-stop-300ms", RT, |e| {
            e.detected_by = None;
            e.restarted_after_ms = None;
        });
        assert!(why.is_empty(), "{why:?}");
        // The controller's is seen at the plant in realtime, not in lockstep.
        let why = reasons("controller-stop-300ms", RT, |e| e.detected_by = None);
        assert_eq!(why, ["not detected"]);
        let why = reasons("controller-stop-300ms", LS, |e| e.detected_by = None);
        assert!(why.is_empty(), "{why:?}");
    }

    #[test]
    fn a_controller_death_must_reach_failsafe_within_the_timeout_and_two_ticks() {
        let why = reasons("controller-kill", RT, |e| e.failsafe_after_ms = Some(22.0));
        assert!(why.is_empty(), "{why:?}");
        let why = reasons("controller-kill", RT, |e| e.failsafe_after_ms = Some(23.0));
        assert_eq!(why, ["failsafe after 23 ms > 22 ms"]);
        let why = reasons("controller-stop-3s", RT, |e| e.zeroed_after_ms = Some(40.0));
        assert_eq!(why, ["tau zeroed after 40 ms > 22 ms"]);
        let why = reasons("controller-silent-300ms", LS, |e| {
            e.failsafe_after_ms = None
        });
        assert_eq!(why, ["no failsafe at the plant"]);
        // A restart before the timeout: held, never zeroed, is fine.
        let why = reasons("controller-kill", RT, |e| e.zeroed_after_ms = None);
        assert!(why.is_empty(), "{why:?}");
        // Not a rule for the disturbance, nor in lockstep for a kill.
        let why = reasons("disturbance-kill", RT, |e| e.failsafe_after_ms = None);
        assert!(why.is_empty(), "{why:?}");
        let why = reasons("controller-kill", LS, |e| e.failsafe_after_ms = None);
        assert!(why.is_empty(), "{why:?}");
    }

    #[test]
    fn nan_must_be_refused_at_the_plant() {
        let why = reasons("controller-nan-100ms", RT, |e| {
            e.detected_by = Some("plant failsafe".into());
            e.refused = 0;
        });
        assert_eq!(
            why,
            [
                "detected by plant failsafe, not by a plant refusal",
                "no command refused"
            ]
        );
    }

    #[test]
    fn recovery_rules_by_service() {
        // A vehicle-side fault must recover; a late recovery is fine.
        let why = reasons("plant-kill", RT, |e| e.recovered_after_s = None);
        assert_eq!(why, ["not recovered within the run"]);
        let why = reasons("controller-reset", RT, |e| e.recovered_after_s = Some(2.5));
        assert!(why.is_empty(), "{why:?}");
        // The recorder and the bridge must not move the vehicle at all.
        let why = reasons("bridge-kill", RT, |e| e.recovered_after_s = Some(0.2));
        assert_eq!(why, ["the pose left the fault-free band for 0.200 s"]);
        let why = reasons("recorder-stop-3s", RT, |e| e.recovered_after_s = None);
        assert_eq!(why, ["the pose left the fault-free band for good"]);
        // In realtime a vehicle-side kill leaves a trace; in lockstep it must not.
        let why = reasons("plant-kill", RT, |e| {
            e.recovered_after_s = Some(0.5);
            e.peak_error = [0.1, 0.0, 0.0, 0.0, 0.0, 0.0];
        });
        assert!(why.is_empty(), "{why:?}");
        let why = reasons("plant-kill", LS, |e| e.peak_error[4] = 1e-12);
        assert_eq!(
            why,
            ["a trace in lockstep: peak error 0.000e0 m, 1.000e-12 rad"]
        );
        // The in-service faults may leave a trace in lockstep.
        let why = reasons("controller-reset", LS, |e| {
            e.recovered_after_s = Some(0.5);
            e.peak_error = [0.1; 6];
        });
        assert!(why.is_empty(), "{why:?}");
    }

    #[test]
    fn a_failed_run_is_explained_by_its_log_and_its_missing_report() {
        let dir = std::env::temp_dir().join(format!("auv-faults-campaign-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("case")).unwrap();
        let log = dir.join("case.log");
        std::fs::write(&log, "error: unexpected argument '--fault' found\n\nUsage: auv run\n\nFor more information, try '--help'.\n").unwrap();
        assert_eq!(
            last_line(&log).unwrap(),
            "error: unexpected argument '--fault' found"
        );
        std::fs::write(
            &log,
            "starting\nauv: vehicle fc01: the plant died\nwrote x\n",
        )
        .unwrap();
        assert_eq!(
            last_line(&log).unwrap(),
            "auv: vehicle fc01: the plant died"
        );
        std::fs::write(&log, "one\ntwo\n\n").unwrap();
        assert_eq!(last_line(&log).unwrap(), "two");
        assert_eq!(
            read_report(&dir.join("case")).unwrap_err(),
            "the run wrote none"
        );
        std::fs::write(dir.join("case/faults.json"), "{\"scenario\": 3}").unwrap();
        let e = read_report(&dir.join("case")).unwrap_err();
        assert!(
            e.contains("faults.json") && e.contains("invalid type"),
            "{e}"
        );
        let r = report(good(&case("plant-kill")));
        std::fs::write(
            dir.join("case/faults.json"),
            serde_json::to_string(&r).unwrap(),
        )
        .unwrap();
        assert_eq!(read_report(&dir.join("case")).unwrap(), r);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A stand-in for `auv` that prints its arguments, writes `report` (if any) as the
    /// run's faults.json, and exits with `code` after saying why on stderr.
    fn fake_auv(dir: &Path, name: &str, report: Option<&FaultReport>, code: i32) -> PathBuf {
        use std::os::unix::fs::PermissionsExt;
        let json = report.map_or(String::new(), |r| serde_json::to_string(r).unwrap());
        let script = format!(
            "#!/bin/sh\necho \"$@\"\nout=\nprev=\nfor a in \"$@\"; do [ \"$prev\" = --out ] && out=$a; prev=$a; done\n\
             mkdir -p \"$out\"\n{}\necho 'auv: vehicle fc01: the plant died' >&2\necho 'wrote it'\nexit {code}\n",
            if json.is_empty() {
                String::new()
            } else {
                format!("cat > \"$out/faults.json\" <<'EOF'\n{json}\nEOF")
            }
        );
        let path = dir.join(name);
        std::fs::write(&path, script).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
        path
    }

    #[test]
    fn a_case_runs_auv_run_with_its_fault_and_is_judged_on_what_it_wrote() {
        let dir = std::env::temp_dir().join(format!("auv-faults-run-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let cases = standard(10.0, true);
        let (i, recorder) = cases
            .iter()
            .enumerate()
            .find(|(_, c)| c.name == "recorder-kill")
            .unwrap();
        let mut plan = Plan {
            exe: fake_auv(&dir, "good", Some(&report(good(recorder))), 0),
            scenario_arg: "paper".into(),
            clock: RT,
            duration_s: 18.0,
            command_timeout_ms: T,
            out: dir.join("out"),
        };
        std::fs::create_dir_all(&plan.out).unwrap();
        let log_of = |c: &Case| plan_log(&dir.join("out"), c);
        let r = plan.run_case(i, recorder, log_of(recorder));
        assert!(r.pass, "{r:?}");
        assert_eq!(
            (r.exit.code, r.entry.as_ref().map(|e| e.service.as_str())),
            (Some(0), Some("recorder"))
        );
        let log = std::fs::read_to_string(dir.join("out/recorder-kill.log")).unwrap();
        let want = format!(
            "run --scenario paper --clock realtime --duration 18 --fault recorder:kill@10s --out {} --overwrite --vehicle fc{:02} --no-bridge",
            dir.join("out/recorder-kill").display(),
            i + 1
        );
        assert!(log.starts_with(&want), "{log}");
        assert!(
            log.contains("auv: vehicle fc01: the plant died"),
            "stderr too: {log}"
        );
        // A bridge case listens on a loopback port instead of --no-bridge.
        let bridge = cases.iter().find(|c| c.name == "bridge-stop-3s").unwrap();
        let r = plan.run_case(12, bridge, log_of(bridge));
        let log = std::fs::read_to_string(dir.join("out/bridge-stop-3s.log")).unwrap();
        assert!(
            log.contains(" --zenoh-listen tcp/127.0.0.1:") && !log.contains("--no-bridge"),
            "{log}"
        );
        // Its report (the good script's) is the recorder's: the planned fault is missing.
        assert!(
            r.reasons
                .contains(&"the planned fault is not in faults.json".to_string()),
            "{r:?}"
        );
        // A run that fails says why, from its stderr, and an earlier report does not count.
        plan.exe = fake_auv(&dir, "bad", None, 3);
        let r = plan.run_case(i, recorder, log_of(recorder));
        assert_eq!(
            r.reasons,
            [
                "exit 3: auv: vehicle fc01: the plant died",
                "no faults.json: the run wrote none"
            ]
        );
        assert!(!r.pass);
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn plan_log(out: &Path, c: &Case) -> std::fs::File {
        std::fs::File::create(out.join(format!("{}.log", c.name))).unwrap()
    }

    #[test]
    fn the_markdown_table_has_a_row_per_case_and_says_why_one_failed() {
        let a = case("controller-kill");
        let b = case("recorder-stop-300ms");
        let mut e = good(&a);
        e.peak_error = [0.25, 0.0, 0.0, 0.0, 0.0, 0.01];
        let pass = CaseResult {
            case: a.clone(),
            exit: ok(),
            wall_s: 7.0,
            entry: Some(e),
            others: vec![],
            restarts: BTreeMap::new(),
            pass: true,
            reasons: vec![],
        };
        let fail = CaseResult {
            case: b,
            exit: Exit {
                code: Some(64),
                text: "64: error: unexpected argument '--fault' found".into(),
            },
            wall_s: 0.1,
            entry: None,
            others: vec![],
            restarts: BTreeMap::new(),
            pass: false,
            reasons: vec!["exit 64".into(), "no faults.json: gone".into()],
        };
        let c = Campaign {
            scenario: "paper".into(),
            clock: "realtime".into(),
            duration_s: 6.0,
            at_s: 2.0,
            command_timeout_ms: 20.0,
            passed: 1,
            failed: 1,
            wall_s: 7.1,
            cases: vec![pass, fail],
        };
        let md = markdown(&c);
        let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| `")).collect();
        assert_eq!(rows.len(), 2, "{md}");
        assert!(md.contains("1 of 2 cases passed"), "{md}");
        assert!(rows[0].starts_with("| `controller:kill@2s` | 0 | supervisor | 2 | 1 | 60 | 0.000 | 2.50e-1 / 1.00e-2 | 0 | 5 | pass |"), "{}", rows[0]);
        assert!(
            rows[1].contains("FAIL: exit 64; no faults.json: gone"),
            "{}",
            rows[1]
        );
        // Every row has the header's 11 columns.
        let cols = |l: &str| l.matches(" | ").count() + 1;
        let header = md.lines().find(|l| l.starts_with("| case")).unwrap();
        assert!(rows.iter().all(|r| cols(r) == cols(header)), "{md}");
        // faults.json round-trips.
        let json = serde_json::to_string(&c).unwrap();
        assert_eq!(serde_json::from_str::<Campaign>(&json).unwrap(), c);
    }
}
