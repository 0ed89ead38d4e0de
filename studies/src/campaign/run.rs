//! Running the campaign: each case one `auv run --fault SPEC` of this same binary, on a
//! vehicle id of its own, its `faults.json` and exit read back.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use auv_shared::runtime::clock::ClockMode;

use auv_supervisor::faults::FaultReport;

use super::cases::{Case, CaseResult, Exit};
use super::judge::judge;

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
pub(crate) fn last_line(path: &Path) -> Option<String> {
    let text = auv_shared::fs_bounded::read_to_string_bounded(path, 64 << 20).ok()?;
    let lines = || text.lines().rev().map(str::trim).filter(|l| !l.is_empty());
    let line = lines()
        .find(|l| l.starts_with("auv: ") || l.starts_with("error: "))
        .or_else(|| lines().next())?;
    Some(line.chars().take(160).collect())
}
