//! `auv blueos`: the entry of the BlueOS extension (`deploy/blueos/Dockerfile`), the
//! container's first process.
//!
//! 1. The dashboard's port is bound first: taken, it says so in one line and exits 1.
//! 2. The dashboard (`auv dashboard --listen 0.0.0.0:PORT --runs DIR/runs`) starts, so
//!    BlueOS's scan finds the page (`/`, `/register_service`) whatever comes next.
//! 3. `DIR/auv.env` ([`env`]) is read and checked whole. Missing or malformed, one line
//!    names the file, the line and the key, and the entry waits for it to be right,
//!    reading it again every 2 s: nothing is started, nothing is armed.
//! 4. The stack runs once: `auv run --vehicle-link ... [--arm]` in DIR (its run directory
//!    under `DIR/runs/`, which the dashboard offers as tarballs). Armed or not, real time
//!    strict or not, is the run's own policy (`--rt`): a container without `SYS_NICE`
//!    runs, and an armed run in it refuses to start (exit 5) and says why.
//! 5. Then the dashboard stays until the container is stopped (SIGTERM: the run, if it
//!    still goes, gets SIGINT and stops as `auv run` does, disarming); with
//!    `--exit-after-run`, the entry exits with the run's status.
//!
//! As PID 1 it installs its own SIGTERM and SIGINT handlers (PID 1 has no default ones)
//! and reaps any orphan that the kernel gives it.

pub mod children;
pub mod env;

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};

/// The extension's folder as BlueOS binds it (`/usr/blueos/extensions/<name>`).
pub const DIR: &str = "/usr/blueos/extensions/auv";
/// The dashboard's port: none of BlueOS's (80, 6040, 8080, 9000-9200 and the others of
/// its services), nor Zenoh's 7447 or MAVLink's 14550-14660.
pub const PORT: u16 = 8765;
/// The bridge's Zenoh listener in the extension: not 7447, which BlueOS's own Zenoh
/// router and rmw_zenohd take on the vehicle computer.
pub const ZENOH_LISTEN: &str = "tcp/127.0.0.1:7448";
/// How often a wrong `auv.env` is read again.
pub const POLL: Duration = Duration::from_secs(2);

pub struct Options {
    pub dir: PathBuf,
    pub port: u16,
    /// The bridge's Zenoh listener, which the dashboard connects to ([`ZENOH_LISTEN`]).
    pub zenoh_listen: String,
    pub exit_after_run: bool,
    /// The `auv` binary the children are (this one).
    pub exe: PathBuf,
}

fn say(line: impl std::fmt::Display) {
    eprintln!("auv blueos: {line}");
}

pub fn run(o: Options) -> Result<ExitCode> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, stop.clone()).context("signal handlers")?;
    }
    if let Err(e) = std::net::TcpListener::bind(("0.0.0.0", o.port)) {
        say(format!(
            "port {} is taken ({e}): BlueOS would not find this page there; stop what holds it, or give --port",
            o.port
        ));
        return Ok(ExitCode::from(1));
    }
    let runs = o.dir.join("runs");
    std::fs::create_dir_all(&runs).with_context(|| format!("{}", runs.display()))?;
    let example = o.dir.join(env::EXAMPLE);
    if !example.exists() {
        let _ = std::fs::write(&example, env::example());
    }
    say(real_time_here());
    let mut kids = children::Children::new(&o, &runs);
    kids.dashboard()?;
    say(format!(
        "the dashboard is on port {} (BlueOS lists it as \"auv\"); runs are kept in {}",
        o.port,
        runs.display()
    ));
    let mut last: Option<env::EnvError> = None;
    let config = loop {
        if stop.load(Ordering::Relaxed) {
            kids.stop_all();
            return Ok(ExitCode::SUCCESS);
        }
        match env::load(&o.dir) {
            Ok(c) => break c,
            Err(e) => {
                if last.as_ref() != Some(&e) {
                    say(format!(
                        "{e}; waiting for it to be right (nothing is started or armed until then)"
                    ));
                    last = Some(e);
                }
            }
        }
        kids.keep_dashboard();
        children::sleep_unless(&stop, POLL);
    };
    kids.start_run(&config)?;
    let status = kids.wait_run(&stop);
    let code = children::exit_code(status);
    match status {
        Some(s) => say(format!(
            "the run ended: {s} (its directory is in {})",
            runs.display()
        )),
        None => say("stopped before the run ended"),
    }
    if !o.exit_after_run {
        say("the dashboard stays up with the runs; restart the extension for another run");
        while !stop.load(Ordering::Relaxed) {
            kids.keep_dashboard();
            children::sleep_unless(&stop, POLL);
        }
    }
    kids.stop_all();
    Ok(ExitCode::from(code))
}

/// One line: whether this container grants what an armed run insists on (`--rt strict`).
fn real_time_here() -> String {
    use auv_shared::runtime::rt_setup::{try_fifo, try_mlockall};
    match (try_fifo(80), try_mlockall()) {
        (Ok(()), Ok(())) => "real time here: SCHED_FIFO and mlockall permitted".into(),
        (fifo, lock) => {
            let said = |what: &str, r: std::io::Result<()>| match r {
                Ok(()) => format!("{what} permitted"),
                Err(e) => format!("{what} refused ({e})"),
            };
            format!(
                "real time here: {}, {}: an armed run will refuse to start (--rt strict); grant SYS_NICE and IPC_LOCK (the image's permissions label) and, on a kernel with RT group scheduling, CpuRealtimeRuntime",
                said("SCHED_FIFO", fifo),
                said("mlockall", lock)
            )
        }
    }
}
