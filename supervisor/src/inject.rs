//! The supervisor's side of a fault schedule: the signals it sends when their time comes
//! (`kill`, `term`, `stop`/`cont`), and what it saw of every fault (the [`Observed`] of the
//! report): injected ones, and deaths nobody injected.
//!
//! Time is run time: in realtime the wall time since the epoch, in lockstep the plant's
//! tick (no wall time passes for the vehicle while a service is down).

use std::time::Instant;

use auv_shared::faults::{Fault, FaultAction};
use auv_shared::DT;

use crate::faults::Observed;

use super::Child;

/// An observation and what the supervisor needs to match later events to it.
struct Entry {
    obs: Observed,
    action: Option<FaultAction>,
    injected: Instant,
    /// The tick it acts until (`stop`: SIGCONT then; in-service: its end).
    until_tick: u64,
    continued: bool,
    /// The process has died of it (or was killed because of it): waiting for the restart.
    died: bool,
}

pub struct FaultDriver {
    /// Not yet fired, in schedule order.
    pending: Vec<Fault>,
    entries: Vec<Entry>,
}

impl FaultDriver {
    pub fn new(mut faults: Vec<Fault>) -> Self {
        faults.sort_by_key(|f| f.at_tick);
        Self {
            pending: faults,
            entries: Vec::new(),
        }
    }

    /// Fire what is due at run tick `tick`; `SIGCONT` the stopped processes whose stop has
    /// ended. In-service faults are only noted (the service acts on them itself).
    pub fn step(&mut self, tick: u64, kids: &[Child]) {
        while self.pending.first().is_some_and(|f| f.at_tick <= tick) {
            let f = self.pending.remove(0);
            let name = f.service.name();
            let kid = kids.iter().find(|k| k.name == name && k.exit.is_none());
            let sig = match f.action {
                FaultAction::Kill => Some(libc::SIGKILL),
                FaultAction::Term => Some(libc::SIGTERM),
                FaultAction::Stop => Some(libc::SIGSTOP),
                _ => None,
            };
            if let (Some(sig), Some(k)) = (sig, kid) {
                k.signal(sig);
            }
            self.entries.push(Entry {
                obs: Observed {
                    service: name.to_string(),
                    action: f.action.name().to_string(),
                    // A signal lands when it is sent; an in-service fault acts at its
                    // exact tick, whenever the supervisor notices the run has passed it
                    // (in lockstep, heartbeats later: up to a hundred ticks or more).
                    at_s: if sig.is_some() { tick } else { f.at_tick } as f64 * DT,
                    duration_s: f.duration_s,
                    planned: true,
                    pid: kid.map(|k| k.pid as u32),
                    ..Default::default()
                },
                action: Some(f.action),
                injected: Instant::now(),
                until_tick: f.until_tick,
                continued: false,
                died: false,
            });
        }
        for e in self.entries.iter_mut() {
            // Also by the wall clock: in lockstep the run's tick stands still while the
            // stopped process holds the others up.
            let over = tick >= e.until_tick
                || e.obs
                    .duration_s
                    .is_some_and(|d| e.injected.elapsed().as_secs_f64() >= d);
            if e.action == Some(FaultAction::Stop) && !e.continued && !e.died && over {
                e.continued = true;
                if let Some(k) = kids
                    .iter()
                    .find(|k| Some(k.pid as u32) == e.obs.pid && k.exit.is_none())
                {
                    k.signal(libc::SIGCONT);
                }
            }
        }
    }

    /// Whether a fault that kills, stops or hangs `name` is in progress (a heartbeat
    /// timeout of it is expected).
    pub fn expects_silence(&self, name: &str, pid: i32) -> bool {
        self.entries.iter().any(|e| {
            e.obs.service == name
                && e.obs.pid == Some(pid as u32)
                && matches!(e.action, Some(FaultAction::Stop | FaultAction::Hang))
                && !e.died
        })
    }

    /// Whether a `term` was sent to `name` (pid) and it has not been seen to end yet.
    pub fn terminated(&self, name: &str, pid: i32) -> bool {
        self.entries.iter().any(|e| {
            e.obs.service == name
                && e.obs.pid == Some(pid as u32)
                && e.action == Some(FaultAction::Term)
                && !e.died
        })
    }

    /// `name` (pid) is gone at run tick `tick`: `how` it ended, `by` whom it was seen
    /// (`supervisor`: its exit; `heartbeat timeout`). Returns whether a fault of the
    /// schedule explains it (else it is noted as an unplanned death).
    pub fn death(&mut self, name: &str, pid: i32, how: String, by: &str, tick: u64) -> bool {
        let lethal = |a: Option<FaultAction>| {
            matches!(
                a,
                Some(FaultAction::Kill | FaultAction::Term | FaultAction::Stop | FaultAction::Hang)
            )
        };
        let live: Vec<usize> = (0..self.entries.len())
            .filter(|&i| {
                let e = &self.entries[i];
                e.obs.service == name && e.obs.pid == Some(pid as u32) && !e.died
            })
            .collect();
        // Of the faults that could have ended it, the one the way it ended names: SIGKILL
        // a `kill`, SIGTERM a `term`, a heartbeat timeout a `stop` or `hang`; else the
        // latest.
        let named = |a: FaultAction| match a {
            FaultAction::Kill => how.contains("SIGKILL") && by == "supervisor",
            FaultAction::Term => by == "supervisor" && !how.contains("SIGKILL"),
            FaultAction::Stop | FaultAction::Hang => by == "heartbeat timeout",
            _ => false,
        };
        let cause = live
            .iter()
            .rev()
            .copied()
            .filter(|&i| lethal(self.entries[i].action))
            .find(|&i| self.entries[i].action.is_some_and(named))
            .or_else(|| {
                live.iter()
                    .rev()
                    .copied()
                    .find(|&i| lethal(self.entries[i].action))
            });
        let Some(cause) = cause else {
            self.entries.push(Entry {
                obs: Observed {
                    service: name.to_string(),
                    action: "died".into(),
                    at_s: tick as f64 * DT,
                    planned: false,
                    pid: Some(pid as u32),
                    detected_after_ms: Some(0.0),
                    detected_by: Some(by.to_string()),
                    exit: Some(how),
                    ..Default::default()
                },
                action: None,
                injected: Instant::now(),
                until_tick: 0,
                continued: true,
                died: true,
            });
            return false;
        };
        // Every fault still acting on that process ends with it: each entry says how the
        // process ended (and, at its restart, which one replaced it).
        for i in live {
            let e = &mut self.entries[i];
            e.died = true;
            e.obs.exit = Some(how.clone());
            if i == cause {
                e.obs.detected_after_ms = Some(e.injected.elapsed().as_secs_f64() * 1e3);
                e.obs.detected_by = Some(by.to_string());
            }
        }
        true
    }

    /// The process that replaces `old_pid` is `new_pid`.
    pub fn restarted(&mut self, name: &str, old_pid: i32, new_pid: i32) {
        for e in self.entries.iter_mut().filter(|e| {
            e.obs.service == name
                && e.obs.pid == Some(old_pid as u32)
                && e.died
                && e.obs.new_pid.is_none()
        }) {
            e.obs.new_pid = Some(new_pid as u32);
        }
    }

    /// The first tick of `new_pid` was seen now.
    pub fn first_tick(&mut self, new_pid: u32) {
        for e in self.entries.iter_mut() {
            if e.obs.new_pid == Some(new_pid) && e.obs.restarted_after_ms.is_none() {
                e.obs.restarted_after_ms = Some(e.injected.elapsed().as_secs_f64() * 1e3);
            }
        }
    }

    /// Processes restarted whose first tick has not been seen yet.
    pub fn awaiting_first_tick(&self) -> impl Iterator<Item = u32> + '_ {
        self.entries
            .iter()
            .filter(|e| e.obs.restarted_after_ms.is_none())
            .filter_map(|e| e.obs.new_pid)
    }

    /// Deaths nobody injected, of the services that act on the vehicle (a bridge that
    /// dies is restarted and reported, but the 1 kHz services never depended on it).
    pub fn unplanned(&self) -> Vec<&Observed> {
        self.entries
            .iter()
            .filter(|e| !e.obs.planned && e.obs.service != "bridge")
            .map(|e| &e.obs)
            .collect()
    }

    /// The planned faults: `(at tick, tick their effect ends)` — for the exit rules, which
    /// do not hold the failsafe an injected fault caused against the run.
    pub fn planned_spans(&self) -> Vec<(u64, u64)> {
        self.entries
            .iter()
            .filter(|e| e.obs.planned)
            .map(|e| {
                let at = (e.obs.at_s / DT).round() as u64;
                let restart = e.obs.restarted_after_ms.unwrap_or(0.0) * 1e-3 / DT;
                // A fault with no end (`silent` for ever) owns the rest of the run.
                let end = e.until_tick.max(at.saturating_add(restart.round() as u64));
                (at, end)
            })
            .collect()
    }

    pub fn observed(&self) -> Vec<Observed> {
        self.entries.iter().map(|e| e.obs.clone()).collect()
    }

    /// Faults never fired (the run ended first).
    pub fn unfired(&self) -> usize {
        self.pending.len()
    }
}
