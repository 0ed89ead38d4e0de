//! The service processes of a run: spawning, reaping (with their CPU time), signalling.

use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

/// How a child ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    Code(i32),
    Signal(i32),
}

impl std::fmt::Display for Exit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Exit::Code(c) => write!(f, "exited with status {c}"),
            Exit::Signal(s) => write!(f, "was killed by signal {s} ({})", signal_name(*s)),
        }
    }
}

pub fn signal_name(s: i32) -> &'static str {
    match s {
        libc::SIGKILL => "SIGKILL",
        libc::SIGTERM => "SIGTERM",
        libc::SIGINT => "SIGINT",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGFPE => "SIGFPE",
        libc::SIGILL => "SIGILL",
        libc::SIGHUP => "SIGHUP",
        libc::SIGPIPE => "SIGPIPE",
        libc::SIGQUIT => "SIGQUIT",
        _ => "signal",
    }
}

pub struct Child {
    pub name: &'static str,
    /// What it was started with (a restart adds `--rejoin`).
    pub args: Vec<String>,
    pub pid: i32,
    /// CPU time of the processes it replaced (restarts).
    pub prior_cpu_s: f64,
    /// The supervisor killed it because it stopped ticking (its death is accounted).
    pub killed_as_hung: bool,
    pub exit: Option<Exit>,
    /// When the exit was seen.
    pub exited_at: Option<Instant>,
    /// User + system CPU time, known once reaped.
    pub cpu_s: f64,
    /// Peak resident memory (KiB, `ru_maxrss`), known once reaped; with the processes it
    /// replaced (the largest of them).
    pub max_rss_kib: u64,
}

impl Child {
    /// Spawn `exe args...` in its own process group (Ctrl-C reaches only the supervisor,
    /// which stops the services in order), with SIGINT sent to it if the supervisor dies
    /// (the plant then ends the run for everyone), and `AUV_SUPERVISED=1` in its
    /// environment.
    pub fn spawn(name: &'static str, exe: &std::path::Path, args: &[String]) -> Result<Self> {
        let mut cmd = Command::new(exe);
        cmd.args(args)
            .env(auv_shared::runtime::stop::SUPERVISED_ENV, "1")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .process_group(0);
        // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec.
        let parent = std::process::id() as libc::pid_t;
        // The bridge is a network tool: its Zenoh start-up (a second of CPU, again at each
        // restart) must never take a core from the 1 kHz loops.
        let nice = if name == "bridge" { 10 } else { 0 };
        unsafe {
            cmd.pre_exec(move || {
                if nice != 0 {
                    libc::nice(nice);
                }
                libc::prctl(
                    libc::PR_SET_PDEATHSIG,
                    libc::SIGINT as libc::c_ulong,
                    0,
                    0,
                    0,
                );
                // The supervisor died before the prctl: nobody would tell us.
                if libc::getppid() != parent {
                    libc::raise(libc::SIGINT);
                }
                Ok(())
            });
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("cannot start the {name} service"))?;
        Ok(Self {
            name,
            args: args.to_vec(),
            pid: child.id() as i32,
            prior_cpu_s: 0.0,
            killed_as_hung: false,
            exit: None,
            exited_at: None,
            cpu_s: 0.0,
            max_rss_kib: 0,
        })
    }

    /// Total CPU time of this service over the run (its restarts included).
    pub fn total_cpu_s(&self) -> f64 {
        self.cpu_s + self.prior_cpu_s
    }

    /// Reap without blocking; true if it has exited (now or before).
    pub fn poll(&mut self) -> bool {
        if self.exit.is_some() {
            return true;
        }
        let mut status = 0;
        // SAFETY: zeroed rusage is valid; wait4 on our own child.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        let r = unsafe { libc::wait4(self.pid, &mut status, libc::WNOHANG, &mut ru) };
        if r == self.pid {
            self.exit = Some(if libc::WIFSIGNALED(status) {
                Exit::Signal(libc::WTERMSIG(status))
            } else {
                Exit::Code(libc::WEXITSTATUS(status))
            });
            self.exited_at = Some(Instant::now());
            let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
            self.cpu_s = tv(ru.ru_utime) + tv(ru.ru_stime);
            self.max_rss_kib = self.max_rss_kib.max(ru.ru_maxrss.max(0) as u64);
            true
        } else {
            false
        }
    }

    pub fn signal(&self, sig: i32) {
        if self.exit.is_none() {
            // SAFETY: signalling our own, not yet reaped child (the pid cannot be reused).
            unsafe { libc::kill(self.pid, sig) };
        }
    }

    /// SIGINT (the supervisor's "the run is over"), wait up to `grace`, then SIGKILL and
    /// reap.
    pub fn stop(&mut self, grace: Duration) {
        if self.poll() {
            return;
        }
        self.signal(libc::SIGINT);
        let until = Instant::now() + grace;
        while Instant::now() < until {
            if self.poll() {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        self.signal(libc::SIGKILL);
        while !self.poll() {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}
