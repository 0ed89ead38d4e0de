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

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use auv_shared::faults::FaultAction;
use auv_shared::runtime::clock::ClockMode;
use serde::{Deserialize, Serialize};

use auv_supervisor::faults::report::{label, opt, peak_pos_att};
use auv_supervisor::faults::{FaultEntry, FaultReport};

/// The services, in the order the campaign takes them.
pub const SERVICES: [&str; 5] = ["plant", "controller", "disturbance", "recorder", "bridge"];

/// One case of the campaign.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// Its directory under `--out` (`controller-stop-300ms`).
    pub name: String,
    pub service: String,
    pub action: String,
    /// The `--fault` of its run.
    pub spec: String,
}

impl Case {
    fn new(
        service: &str,
        action: FaultAction,
        at_s: f64,
        duration: Option<&str>,
        arg: Option<&str>,
    ) -> Self {
        let mut name = format!("{service}-{}", action.name());
        let mut spec = format!("{service}:{}@{at_s}s", action.name());
        if let Some(d) = duration {
            name.push('-');
            name.push_str(d);
            spec.push('+');
            spec.push_str(d);
        }
        if let Some(a) = arg {
            spec.push(':');
            spec.push_str(a);
        }
        Self {
            name,
            service: service.into(),
            action: action.name().into(),
            spec,
        }
    }

    fn action(&self) -> Option<FaultAction> {
        FaultAction::from_name(&self.action)
    }
}

/// The standard cases, each fault at `at_s` (see the module doc); without the bridge's
/// when `bridge` is false.
pub fn standard(at_s: f64, bridge: bool) -> Vec<Case> {
    use FaultAction::*;
    let mut cases = Vec::new();
    for service in SERVICES.into_iter().filter(|s| bridge || *s != "bridge") {
        cases.push(Case::new(service, Kill, at_s, None, None));
        cases.push(Case::new(service, Stop, at_s, Some("300ms"), None));
        cases.push(Case::new(service, Stop, at_s, Some("3s"), None));
    }
    cases.push(Case::new("controller", Nan, at_s, Some("100ms"), None));
    cases.push(Case::new(
        "controller",
        Late,
        at_s,
        Some("1s"),
        Some("1500us"),
    ));
    cases.push(Case::new("controller", Silent, at_s, Some("300ms"), None));
    cases.push(Case::new("controller", Stuck, at_s, Some("300ms"), None));
    cases.push(Case::new("controller", Reset, at_s, None, None));
    cases
}

/// How a case's run ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Exit {
    /// The exit status; None: killed by a signal, timed out or never started.
    pub code: Option<i32>,
    /// `0`, `3`, `signal 9`, `timed out after 60 s`, `did not start: ...`.
    pub text: String,
}

impl Exit {
    pub fn of(status: ExitStatus) -> Self {
        use std::os::unix::process::ExitStatusExt;
        match (status.code(), status.signal()) {
            (Some(c), _) => Self {
                code: Some(c),
                text: c.to_string(),
            },
            (None, Some(s)) => Self {
                code: None,
                text: format!("signal {s}"),
            },
            (None, None) => Self {
                code: None,
                text: "unknown".into(),
            },
        }
    }

    fn failed(text: String) -> Self {
        Self { code: None, text }
    }
}

/// The result of one case (an element of `faults.json`'s `cases`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    #[serde(flatten)]
    pub case: Case,
    pub exit: Exit,
    pub wall_s: f64,
    /// The planned fault's entry of the run's `faults.json`.
    pub entry: Option<FaultEntry>,
    /// The other entries (unplanned deaths), if any.
    pub others: Vec<FaultEntry>,
    pub restarts: BTreeMap<String, u32>,
    pub pass: bool,
    /// Why not (empty when it passed).
    pub reasons: Vec<String>,
}

/// The whole campaign (`DIR/faults.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Campaign {
    pub scenario: String,
    pub clock: String,
    pub duration_s: f64,
    pub at_s: f64,
    pub command_timeout_ms: f64,
    pub passed: usize,
    pub failed: usize,
    pub wall_s: f64,
    pub cases: Vec<CaseResult>,
}

/// The expectations of a case (the module doc's table).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Expect {
    pub detected: bool,
    pub restarted: bool,
    /// `failsafe_after_ms` within `T + 2` ticks (and `zeroed_after_ms`, if any).
    pub failsafe: bool,
    pub refused: bool,
    pub plant_refusal: bool,
    /// `recovered_after_s` set.
    pub recovered: bool,
    /// `recovered_after_s == 0`.
    pub untouched: bool,
    /// `recovered_after_s == 0` and no peak error.
    pub no_trace: bool,
}

pub fn expect(case: &Case, clock: ClockMode) -> Expect {
    use FaultAction::*;
    let realtime = clock == ClockMode::Realtime;
    let action = case.action();
    let long_stop = action == Some(Stop) && case.name.ends_with("-3s");
    let short_stop = action == Some(Stop) && !long_stop;
    let vehicle = matches!(
        case.service.as_str(),
        "plant" | "controller" | "disturbance"
    );
    let controller = case.service == "controller";
    let mut e = Expect {
        // In lockstep no heartbeat times out: a long stop is waited out (and leaves no trace).
        detected: action == Some(Kill) || (long_stop && realtime),
        restarted: action == Some(Kill) || (long_stop && realtime),
        recovered: vehicle,
        untouched: !vehicle,
        no_trace: !realtime && matches!(action, Some(Kill | Stop)),
        ..Default::default()
    };
    if short_stop && realtime && matches!(case.service.as_str(), "controller" | "disturbance") {
        e.detected = true;
    }
    if controller {
        match action {
            Some(Kill | Stop) if realtime => e.failsafe = true,
            Some(Silent) => {
                e.detected = true;
                e.failsafe = true;
            }
            Some(Nan) => {
                e.detected = true;
                e.plant_refusal = true;
                e.refused = true;
                e.failsafe = true;
            }
            Some(Late) if realtime => e.detected = true,
            _ => {}
        }
    }
    e
}

/// Judge one case: its planned entry, the others, and why it failed (empty: it passed).
/// `report` is the run's `faults.json`, or why there is none.
pub fn judge(
    case: &Case,
    clock: ClockMode,
    command_timeout_ms: f64,
    exit: &Exit,
    report: Result<&FaultReport, String>,
) -> (Option<FaultEntry>, Vec<FaultEntry>, Vec<String>) {
    let mut why = Vec::new();
    if exit.code != Some(0) {
        why.push(format!("exit {}", exit.text));
    }
    let report = match report {
        Ok(r) => r,
        Err(e) => {
            why.push(format!("no faults.json: {e}"));
            return (None, Vec::new(), why);
        }
    };
    let (mine, others): (Vec<&FaultEntry>, Vec<&FaultEntry>) = report
        .faults
        .iter()
        .partition(|f| f.planned && f.service == case.service && f.action == case.action);
    let others: Vec<FaultEntry> = others.into_iter().cloned().collect();
    for o in &others {
        if !o.planned {
            why.push(format!("an unplanned fault: {}", label(o)));
        }
    }
    let Some(e) = mine.first().map(|e| (*e).clone()) else {
        why.push("the planned fault is not in faults.json".into());
        return (None, others, why);
    };
    if e.rows_lost > 0 {
        why.push(format!("{} rows lost", e.rows_lost));
    }
    let x = expect(case, clock);
    let bound = command_timeout_ms + 2.0;
    if x.detected && e.detected_by.is_none() {
        why.push("not detected".into());
    }
    if x.plant_refusal
        && e.detected_by
            .as_deref()
            .is_some_and(|b| b != "plant refusal")
    {
        why.push(format!(
            "detected by {}, not by a plant refusal",
            e.detected_by.as_deref().unwrap_or("-")
        ));
    }
    if x.restarted && e.restarted_after_ms.is_none() {
        why.push("not restarted".into());
    }
    if x.failsafe {
        match e.failsafe_after_ms {
            None => why.push("no failsafe at the plant".into()),
            Some(ms) if ms > bound => why.push(format!("failsafe after {ms} ms > {bound} ms")),
            Some(_) => {}
        }
        if let Some(ms) = e.zeroed_after_ms.filter(|ms| *ms > bound) {
            why.push(format!("tau zeroed after {ms} ms > {bound} ms"));
        }
    }
    if x.refused && e.refused == 0 {
        why.push("no command refused".into());
    }
    if x.recovered && e.recovered_after_s.is_none() {
        why.push("not recovered within the run".into());
    }
    if (x.untouched || x.no_trace) && e.recovered_after_s.is_some_and(|r| r > 0.0) {
        why.push(format!(
            "the pose left the fault-free band for {} s",
            opt(e.recovered_after_s, 3)
        ));
    }
    if (x.untouched || x.no_trace) && e.recovered_after_s.is_none() {
        why.push("the pose left the fault-free band for good".into());
    }
    if x.no_trace && e.peak_error.iter().any(|p| *p != 0.0) {
        let (pos, att) = peak_pos_att(&e);
        why.push(format!(
            "a trace in lockstep: peak error {pos:.3e} m, {att:.3e} rad"
        ));
    }
    (Some(e), others, why)
}

/// What every case's run shares.
pub struct Plan {
    /// `auv` itself.
    pub exe: PathBuf,
    /// `--scenario` as given (a name or a path).
    pub scenario_arg: String,
    pub clock: ClockMode,
    pub duration_s: f64,
    pub command_timeout_ms: f64,
    pub out: PathBuf,
}

impl Plan {
    fn clock_name(&self) -> &'static str {
        match self.clock {
            ClockMode::Realtime => "realtime",
            ClockMode::Lockstep => "lockstep",
        }
    }

    /// Run case `index` (its vehicle `fcNN`), its output in `DIR/<case>/`, its stdout and
    /// stderr in `DIR/<case>.log`, then judge it.
    pub fn run_case(&self, index: usize, case: &Case, log: std::fs::File) -> CaseResult {
        let t0 = Instant::now();
        let dir = self.out.join(&case.name);
        // An earlier campaign's report must not pass for this run's, should this run fail
        // before it claims the directory (which removes it).
        let _ = std::fs::remove_file(dir.join("faults.json"));
        let exit = self.spawn(index, case, &dir, log);
        let wall_s = t0.elapsed().as_secs_f64();
        let mut exit = exit;
        if exit.code != Some(0) {
            if let Some(line) = last_line(&self.out.join(format!("{}.log", case.name))) {
                exit.text = format!("{}: {line}", exit.text);
            }
        }
        let report = read_report(&dir);
        let (entry, others, reasons) = judge(
            case,
            self.clock,
            self.command_timeout_ms,
            &exit,
            report.as_ref().map_err(Clone::clone),
        );
        CaseResult {
            case: case.clone(),
            exit,
            wall_s,
            entry,
            others,
            restarts: report.map(|r| r.restarts).unwrap_or_default(),
            pass: reasons.is_empty(),
            reasons,
        }
    }

    fn spawn(&self, index: usize, case: &Case, dir: &Path, log: std::fs::File) -> Exit {
        let mut cmd = Command::new(&self.exe);
        cmd.arg("run")
            .args(["--scenario", &self.scenario_arg])
            .args(["--clock", self.clock_name()])
            .args(["--duration", &self.duration_s.to_string()])
            .args(["--fault", &case.spec])
            .arg("--out")
            .arg(dir)
            .arg("--overwrite")
            .args(["--vehicle", &format!("fc{:02}", index + 1)]);
        if case.service == "bridge" {
            match free_port() {
                Ok(port) => cmd.args(["--zenoh-listen", &format!("tcp/127.0.0.1:{port}")]),
                Err(e) => return Exit::failed(format!("no free port for the bridge: {e}")),
            };
        } else {
            cmd.arg("--no-bridge");
        }
        let err = match log.try_clone() {
            Ok(f) => f,
            Err(e) => return Exit::failed(format!("cannot share the log: {e}")),
        };
        cmd.stdin(Stdio::null()).stdout(log).stderr(err);
        let mut child = match cmd.spawn() {
            Ok(c) => c,
            Err(e) => return Exit::failed(format!("did not start: {e}")),
        };
        // A run that hangs must not hang the campaign: its duration, start-up, a restart
        // budget and the grace of its stop.
        let limit = Duration::from_secs_f64(self.duration_s + 60.0);
        let t0 = Instant::now();
        loop {
            match child.try_wait() {
                Ok(Some(status)) => return Exit::of(status),
                Ok(None) if t0.elapsed() < limit => std::thread::sleep(Duration::from_millis(50)),
                Ok(None) => break,
                Err(e) => return Exit::failed(format!("cannot wait for it: {e}")),
            }
        }
        // SIGTERM (the supervisor stops its services), then SIGKILL after 10 s.
        // SAFETY: kill(2) on the pid of the child this function started and still holds.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        let t1 = Instant::now();
        while t1.elapsed() < Duration::from_secs(10) {
            if let Ok(Some(_)) = child.try_wait() {
                return Exit::failed(format!("timed out after {:.0} s", limit.as_secs_f64()));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = child.kill();
        let _ = child.wait();
        Exit::failed(format!(
            "timed out after {:.0} s (killed)",
            limit.as_secs_f64()
        ))
    }
}

/// A loopback port that was free a moment ago.
fn free_port() -> std::io::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// `DIR/faults.json`, or why not.
pub fn read_report(dir: &Path) -> Result<FaultReport, String> {
    let path = dir.join("faults.json");
    let text =
        auv_shared::fs_bounded::read_to_string_bounded(&path, 64 << 20).map_err(|e| {
            match e.io_kind() {
                Some(std::io::ErrorKind::NotFound) => "the run wrote none".to_string(),
                _ => e.to_string(),
            }
        })?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// The line of a log that says why a run failed (at most 160 characters): its last
/// `auv: ` or `error: ` line, else its last non-empty one.
fn last_line(path: &Path) -> Option<String> {
    let text = auv_shared::fs_bounded::read_to_string_bounded(path, 64 << 20).ok()?;
    let lines = || text.lines().rev().map(str::trim).filter(|l| !l.is_empty());
    let line = lines()
        .find(|l| l.starts_with("auv: ") || l.starts_with("error: "))
        .or_else(|| lines().next())?;
    Some(line.chars().take(160).collect())
}

/// `faults.md`: one row per case.
pub fn markdown(c: &Campaign) -> String {
    let mut s = format!(
        "# auv faults: {} ({}), {} s runs, faults at {} s\n\n{} of {} cases passed; {:.1} s in all. \
         Times in ms after the fault (recovery in s); peak error: largest of x, y, z (m) / of \
         phi, theta, psi (rad), against the fault-free run.\n\n",
        c.scenario,
        c.clock,
        c.duration_s,
        c.at_s,
        c.passed,
        c.passed + c.failed,
        c.wall_s
    );
    s.push_str("| case | exit | detected_by | detected_after_ms | failsafe_after_ms | restarted_after_ms | recovered_after_s | max peak error (m / rad) | rows_lost | refused | result |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in &c.cases {
        let result = if r.pass {
            "pass".to_string()
        } else {
            format!("FAIL: {}", r.reasons.join("; ").replace('|', "\\|"))
        };
        let exit = r
            .exit
            .code
            .map_or_else(|| r.exit.text.clone(), |c| c.to_string());
        let row = match &r.entry {
            Some(e) => {
                let (pos, att) = peak_pos_att(e);
                [
                    e.detected_by.clone().unwrap_or_else(|| "-".into()),
                    opt(e.detected_after_ms, 0),
                    opt(e.failsafe_after_ms, 0),
                    opt(e.restarted_after_ms, 0),
                    opt(e.recovered_after_s, 3),
                    format!("{pos:.2e} / {att:.2e}"),
                    e.rows_lost.to_string(),
                    e.refused.to_string(),
                ]
            }
            None => std::array::from_fn(|_| "-".to_string()),
        };
        s.push_str(&format!(
            "| `{}` | {} | {} | {} |\n",
            r.case.spec,
            exit.replace('|', "\\|"),
            row.join(" | "),
            result
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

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
