//! The entry's two children, the dashboard and the run, and the orphans it reaps as PID 1.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

use crate::env::Config;
use crate::{say, Options};

/// How long the run gets to stop (disarm, write its summary) after SIGINT.
const RUN_GRACE: Duration = Duration::from_secs(20);

pub struct Children {
    exe: PathBuf,
    dir: PathBuf,
    runs: PathBuf,
    port: u16,
    zenoh_listen: String,
    dashboard: Option<Child>,
    /// When the dashboard was last started (one restart per [`RESTART_EVERY`] at most).
    started: Instant,
    run: Option<Child>,
}

/// The least time between two starts of the dashboard (a dashboard that cannot run is
/// retried, and said, this often, not on every poll).
const RESTART_EVERY: Duration = Duration::from_secs(5);

impl Children {
    pub fn new(o: &Options, runs: &Path) -> Self {
        Self {
            exe: o.exe.clone(),
            dir: o.dir.clone(),
            runs: runs.to_path_buf(),
            port: o.port,
            zenoh_listen: o.zenoh_listen.clone(),
            dashboard: None,
            started: Instant::now(),
            run: None,
        }
    }

    pub fn dashboard(&mut self) -> Result<()> {
        let child = Command::new(&self.exe)
            .arg("dashboard")
            .arg("--listen")
            .arg(format!("0.0.0.0:{}", self.port))
            .arg("--connect")
            .arg(&self.zenoh_listen)
            .arg("--runs")
            .arg(&self.runs)
            .stdin(Stdio::null())
            .spawn()
            .context("starting the dashboard")?;
        self.dashboard = Some(child);
        self.started = Instant::now();
        Ok(())
    }

    /// Start the dashboard again if it ended (it holds nothing a restart loses).
    pub fn keep_dashboard(&mut self) {
        let ended = match self.dashboard.as_mut().map(Child::try_wait) {
            Some(Ok(Some(s))) => Some(s.to_string()),
            Some(Err(e)) => Some(e.to_string()),
            None => Some("not running".into()),
            Some(Ok(None)) => None,
        };
        if let Some(why) = ended {
            if self.started.elapsed() >= RESTART_EVERY {
                say(format!("the dashboard ended ({why}); starting it again"));
                if let Err(e) = self.dashboard() {
                    say(format!("{e:#}"));
                    self.dashboard = None;
                    self.started = Instant::now();
                }
            }
        }
        reap_orphans(&[&self.dashboard, &self.run]);
    }

    /// `auv run` on the vehicle, in the extension's folder.
    pub fn start_run(&mut self, c: &Config) -> Result<()> {
        let mut cmd = Command::new(&self.exe);
        cmd.current_dir(&self.dir)
            .stdin(Stdio::null())
            .args(["run", "--scenario", &c.scenario, "--vehicle", &c.vehicle])
            .args(["--vehicle-link", &c.vehicle_link])
            .args(["--zenoh-listen", &self.zenoh_listen]);
        if c.arm {
            cmd.arg("--arm");
        }
        if let Some(d) = c.duration {
            cmd.arg("--duration").arg(d.to_string());
        }
        if let Some(rt) = &c.rt {
            cmd.args(["--rt", rt]);
        }
        if let Some(k) = &c.vehicle_link_key {
            cmd.arg("--vehicle-link-key").arg(k);
        }
        say(format!(
            "starting: auv run --scenario {} --vehicle-link {}{}",
            c.scenario,
            c.vehicle_link,
            if c.arm { " --arm" } else { " (not armed)" }
        ));
        self.run = Some(cmd.spawn().context("starting auv run")?);
        Ok(())
    }

    /// Until the run ends, or a stop: then SIGINT, the grace, SIGKILL. None: no status.
    pub fn wait_run(&mut self, stop: &AtomicBool) -> Option<ExitStatus> {
        loop {
            match self.run.as_mut()?.try_wait() {
                Ok(Some(s)) => return Some(s),
                Ok(None) => {}
                Err(_) => return None,
            }
            if stop.load(Ordering::Relaxed) {
                return stop_child(self.run.as_mut()?, libc::SIGINT, RUN_GRACE);
            }
            self.keep_dashboard();
            sleep_unless(stop, Duration::from_millis(100));
        }
    }

    pub fn stop_all(&mut self) {
        if let Some(r) = self.run.as_mut() {
            if matches!(r.try_wait(), Ok(None)) {
                stop_child(r, libc::SIGINT, RUN_GRACE);
            }
        }
        if let Some(d) = self.dashboard.as_mut() {
            stop_child(d, libc::SIGTERM, Duration::from_secs(3));
        }
    }
}

/// `sig`, then up to `grace` for it to end, then SIGKILL.
fn stop_child(c: &mut Child, sig: i32, grace: Duration) -> Option<ExitStatus> {
    // SAFETY: kill(2) on our own child's pid, which it still is until we wait for it.
    unsafe { libc::kill(c.id() as i32, sig) };
    let until = Instant::now() + grace;
    while Instant::now() < until {
        if let Ok(Some(s)) = c.try_wait() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = c.kill();
    c.wait().ok()
}

/// Sleep `d` in short steps, ending early on a stop.
pub fn sleep_unless(stop: &AtomicBool, d: Duration) {
    let until = Instant::now() + d;
    while Instant::now() < until && !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The entry's exit code for the run's status: its code, 128 + a signal, 1 for none.
pub fn exit_code(s: Option<ExitStatus>) -> u8 {
    use std::os::unix::process::ExitStatusExt;
    match s {
        Some(s) => match (s.code(), s.signal()) {
            (Some(c), _) => c.clamp(0, 255) as u8,
            (None, Some(sig)) => (128 + sig).clamp(0, 255) as u8,
            _ => 1,
        },
        None => 1,
    }
}

/// As PID 1, wait for the exited children that are not ours (a run's service orphaned
/// when the run died): peek with WNOWAIT, and reap only a pid that is neither of ours.
fn reap_orphans(ours: &[&Option<Child>]) {
    if std::process::id() != 1 {
        return;
    }
    let mine: Vec<i32> = ours
        .iter()
        .filter_map(|c| c.as_ref().map(|c| c.id() as i32))
        .collect();
    for _ in 0..64 {
        // SAFETY: waitid(2) into a zeroed siginfo_t we own.
        let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
        let r = unsafe {
            libc::waitid(
                libc::P_ALL,
                0,
                &mut info,
                libc::WEXITED | libc::WNOHANG | libc::WNOWAIT,
            )
        };
        // SAFETY: si_pid of a siginfo_t that waitid filled (0 when no child had exited).
        let pid = unsafe { info.si_pid() };
        if r != 0 || pid == 0 || mine.contains(&pid) {
            return;
        }
        let mut status = 0;
        // SAFETY: waitpid(2) on an exited child that is not one std holds a handle of.
        unsafe { libc::waitpid(pid, &mut status, libc::WNOHANG) };
    }
}
