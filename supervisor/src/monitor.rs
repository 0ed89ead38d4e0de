//! What the supervisor watches while the stack runs: heartbeats and telemetry, shown as
//! a progress line.

use std::io::Write;
use std::time::{Duration, Instant};

use auv_shared::messages::{
    heartbeat_status, phase, plant_status, Command, Heartbeat, PlantState, ServiceKind, Telemetry,
};
use auv_shared::runtime::bus::Sub;
use auv_shared::runtime::clock::now_ns;

use super::Child;

pub struct Monitor {
    heartbeats: Sub<Heartbeat>,
    telemetry: Sub<Telemetry>,
    state: Sub<PlantState>,
    /// The newest state of the plant (what a restarted plant resumes from).
    pub last_state: Option<PlantState>,
    command: Option<Sub<Command>>,
    /// The newest command of the controller (what a warm restart resumes from).
    pub last_command: Option<Command>,
    last: [Option<(Heartbeat, Instant)>; 5],
    /// The pid of our own child of each kind: heartbeats from any other process are not
    /// ours (none can exist while the instance locks hold, but a heartbeat is not proof).
    pids: [Option<u32>; 5],
    /// Heartbeats ignored because they came from another process.
    pub foreign: u64,
    tel: Option<Telemetry>,
    tty: bool,
    last_print: Instant,
    printed: bool,
    /// The recorder's write failure has been said.
    pub write_failed: bool,
}

impl Monitor {
    pub fn new(
        heartbeats: Sub<Heartbeat>,
        telemetry: Sub<Telemetry>,
        state: Sub<PlantState>,
        tty: bool,
    ) -> Self {
        Self {
            heartbeats,
            telemetry,
            state,
            last_state: None,
            command: None,
            last_command: None,
            last: [None; 5],
            pids: [None; 5],
            foreign: 0,
            tel: None,
            tty,
            last_print: Instant::now(),
            printed: false,
            write_failed: false,
        }
    }

    /// Also keep the controller's newest command.
    pub fn with_commands(mut self, sub: Sub<Command>) -> Self {
        self.command = Some(sub);
        self
    }

    /// Take heartbeats of `kind` only from `pid`.
    pub fn expect(&mut self, kind: ServiceKind, pid: u32) {
        self.pids[kind as usize] = Some(pid);
    }

    /// `kind` was restarted as `pid`: forget its predecessor's heartbeats.
    pub fn restarted(&mut self, kind: ServiceKind, pid: u32) {
        self.pids[kind as usize] = Some(pid);
        self.last[kind as usize] = None;
    }

    /// A heartbeat of `pid` from its tick loop has come (the bridge, which has no tick of
    /// the run: any heartbeat).
    pub fn has_ticked(&self, pid: u32) -> bool {
        self.last.iter().flatten().any(|(h, _)| {
            h.pid == pid
                && ((h.phase >= phase::RUNNING && h.ticks > 0)
                    || (h.service == ServiceKind::Bridge as u32 && h.phase >= phase::READY))
        })
    }

    /// The plant's newest tick (lockstep run time).
    pub fn plant_tick(&self) -> u64 {
        self.last_state.map_or(0, |x| x.tick)
    }

    /// The plant has published its last state: the run is over (services that exit now
    /// have finished, not died).
    pub fn run_over(&self) -> bool {
        self.last_state
            .is_some_and(|x| x.status & plant_status::FINAL != 0)
    }

    pub fn drain(&mut self) {
        while let Ok(Some(s)) = self.heartbeats.receive() {
            let hb = *s.payload();
            if let Some(Some(pid)) = self.pids.get(hb.service as usize) {
                if hb.pid != *pid {
                    self.foreign += 1;
                    continue;
                }
            }
            if hb.service == ServiceKind::Recorder as u32
                && hb.status & heartbeat_status::WRITE_FAILED != 0
                && !self.write_failed
            {
                self.write_failed = true;
                self.finish_line();
                eprintln!(
                    "auv: the recorder cannot write the run's files (a full disk or an I/O error) after {} rows: the rows from there on are lost",
                    hb.tick
                );
            }
            if let Some(slot) = self.last.get_mut(hb.service as usize) {
                // Heartbeats come from the loops themselves (a follower waiting for its
                // input says so, with STATE_MISSING): any heartbeat means the loop is alive.
                *slot = Some((hb, Instant::now()));
            }
        }
        while let Ok(Some(s)) = self.telemetry.receive() {
            self.tel = Some(*s.payload());
        }
        while let Ok(Some(s)) = self.state.receive() {
            self.last_state = Some(*s.payload());
        }
        if let Some(c) = &self.command {
            while let Ok(Some(s)) = c.receive() {
                self.last_command = Some(*s.payload());
            }
        }
    }

    /// The last heartbeat of each service seen.
    pub fn beats(&self) -> Vec<Heartbeat> {
        self.last.iter().flatten().map(|(h, _)| *h).collect()
    }

    pub fn phase(&self, kind: ServiceKind) -> u32 {
        self.last[kind as usize].map(|(h, _)| h.phase).unwrap_or(0)
    }

    /// A running service with no heartbeat for `quiet` (the bridge, which beats once a
    /// second: for `quiet` + 0.5 s).
    pub fn silent_service(&self, kids: &[Child], quiet: Duration) -> Option<(&'static str, i32)> {
        for k in kids
            .iter()
            .filter(|k| k.exit.is_none() && !k.killed_as_hung)
        {
            let kind = ServiceKind::from_name(k.name)?;
            let quiet = if kind == ServiceKind::Bridge {
                quiet + Duration::from_millis(500)
            } else {
                quiet
            };
            if let Some((hb, seen)) = self.last[kind as usize] {
                if hb.phase == phase::RUNNING && seen.elapsed() > quiet {
                    return Some((k.name, k.pid));
                }
            }
        }
        None
    }

    /// Once a second: simulated time, the largest tracking error, deadline misses.
    pub fn progress(&mut self, epoch_ns: u64) {
        if self.last_print.elapsed() < Duration::from_secs(1) {
            return;
        }
        self.last_print = Instant::now();
        let plant_tick = self.last[ServiceKind::Plant as usize]
            .map(|(h, _)| h.tick)
            .unwrap_or(0);
        let wall = now_ns().saturating_sub(epoch_ns) as f64 * 1e-9;
        let (e_pos, e_att) = self
            .tel
            .map(|t| {
                (
                    t.e[..3].iter().fold(0.0_f64, |m, v| m.max(v.abs())),
                    t.e[3..].iter().fold(0.0_f64, |m, v| m.max(v.abs())),
                )
            })
            .unwrap_or((0.0, 0.0));
        let misses: Vec<String> = ServiceKind::TICKING
            .iter()
            .map(|k| {
                format!(
                    "{} {}",
                    k.name(),
                    self.last[*k as usize]
                        .map(|(h, _)| h.deadline_misses)
                        .unwrap_or(0)
                )
            })
            .collect();
        let line = format!(
            "t = {:8.3} s (wall {:7.2} s)  max|e| pos {:.2e} m, att {:.2e} rad  misses: {}",
            plant_tick as f64 * 1e-3,
            wall,
            e_pos,
            e_att,
            misses.join(", ")
        );
        let mut err = std::io::stderr();
        if self.tty {
            let _ = write!(err, "\r{line}");
        } else {
            let _ = writeln!(err, "{line}");
        }
        let _ = err.flush();
        self.printed = true;
    }

    pub fn finish_line(&self) {
        if self.tty && self.printed {
            eprintln!();
        }
    }
}
