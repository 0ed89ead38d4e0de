//! The run after the epoch: the fault schedule, deaths and their restarts, hung services,
//! and the end. A restarted service rejoins the running epoch (`--rejoin`): the run
//! control is in its topic's history, and where the run was (the plant's last state, the
//! controller's last command) goes to it as a [`Resume`].

use std::path::PathBuf;
use std::time::{Duration, Instant};

use auv_shared::messages::{resume_valid, Resume, RunControl, ServiceKind};
use auv_shared::runtime::bus::{self, publish};
use auv_shared::runtime::clock::{now_ns, ClockMode, TICK_NS};
use auv_shared::runtime::stop::StopFlag;

use super::inject::FaultDriver;
use super::monitor::Monitor;
use super::restart::{Refusal, Restarts};
use super::{Child, Ending, Exit};

/// No heartbeat for this long (realtime) and a service counts as hung.
pub const HUNG_AFTER: Duration = Duration::from_secs(2);

/// Realtime: this many ticks past the planned end with the plant still short of it, the
/// run is over.
const OVERRUN_TICKS: u64 = 2000;

pub struct Running<'a> {
    pub kids: &'a mut Vec<Child>,
    pub mon: &'a mut Monitor,
    pub stop: &'a StopFlag,
    pub epoch_ns: u64,
    pub ticks: u64,
    pub clock: ClockMode,
    /// The plant's place is the vehicle service's (`--vehicle-link`).
    pub vehicle: bool,
    pub restarts: &'a mut Restarts,
    pub driver: &'a mut FaultDriver,
    pub resume: &'a bus::Pub<Resume>,
    /// The run control (its history is how a restarted service learns the epoch).
    pub control: &'a bus::Pub<RunControl>,
    pub exe: PathBuf,
}

impl Running<'_> {
    /// Run time as a tick: realtime, the wall time since the epoch; lockstep, the plant's.
    fn tick(&self) -> u64 {
        match self.clock {
            ClockMode::Realtime => now_ns().saturating_sub(self.epoch_ns) / TICK_NS,
            ClockMode::Lockstep => self.mon.plant_tick(),
        }
    }

    fn t_s(&self) -> f64 {
        self.tick() as f64 * 1e-3
    }

    pub fn supervise(&mut self) -> Ending {
        let hard_end = self.epoch_ns + self.ticks * TICK_NS + 60_000_000_000;
        // Restarts waiting for their backoff: (due, index into kids).
        let mut due: Vec<(Instant, usize)> = Vec::new();
        loop {
            self.mon.drain();
            self.mon.progress(self.epoch_ns);
            bus::refresh(self.resume);
            bus::refresh(self.control);
            let tick = self.tick();
            self.driver.step(tick, self.kids);
            let ticked: Vec<u32> = self
                .driver
                .awaiting_first_tick()
                .filter(|p| self.mon.has_ticked(*p))
                .collect();
            for p in ticked {
                self.driver.first_tick(p);
            }
            let run_over = self.mon.run_over();
            for i in 0..self.kids.len() {
                let was_running = self.kids[i].exit.is_none();
                if !(self.kids[i].poll() && was_running) {
                    continue;
                }
                let k = &self.kids[i];
                let exit = k.exit.expect("polled");
                // Finished: the plant's last state is out, or (realtime) the run's planned
                // time is over and the service left on its clock. What the run did not
                // get to is named in the report, not taken for a death.
                let time_over = self.clock == ClockMode::Realtime && tick >= self.ticks;
                // A `term` makes a clean exit too: one sent to this process is its end,
                // however far the plant has run meanwhile.
                let termed = self.driver.terminated(k.name, k.pid);
                if exit == Exit::Code(0) && (run_over || time_over) && !termed {
                    continue;
                }
                if exit == Exit::Code(0) && k.name == "bridge" {
                    // A bridge that leaves by itself is restarted only under `always`; one
                    // that a `term` fault ended has failed as far as the policy goes.
                    let pid = k.pid;
                    let injected =
                        self.driver
                            .death("bridge", pid, exit.to_string(), "supervisor", tick);
                    let why = if injected { "as injected" } else { "by itself" };
                    eprintln!(
                        "auv: the Zenoh bridge (pid {pid}) {exit} at t = {:.3} s ({why})",
                        self.t_s()
                    );
                    match self.restarts.grant("bridge", !injected, Instant::now()) {
                        Ok(backoff) => due.push((Instant::now() + backoff, i)),
                        Err(why) => {
                            if why != Refusal::Never {
                                eprintln!("auv: the bridge is not restarted: {why}");
                            }
                            eprintln!(
                                "auv: remote monitoring is gone: the 1 kHz services go on without the bridge"
                            );
                        }
                    }
                    continue;
                }
                let (name, pid) = (k.name, k.pid);
                if !k.killed_as_hung {
                    let planned =
                        self.driver
                            .death(name, pid, exit.to_string(), "supervisor", tick);
                    let what = if planned { "as injected" } else { "unplanned" };
                    eprintln!(
                        "auv: the {name} service (pid {pid}) {exit} at t = {:.3} s ({what})",
                        self.t_s()
                    );
                }
                // Once the plant has ended the run (its last state out, and it or its
                // process gone) a restart has nothing to rejoin: the run ends here, and what is
                // missing is named in the report. Until then even a late restart pays
                // (a recorder takes the rows the lingering plant still holds).
                let plant_gone = self
                    .kids
                    .iter()
                    .any(|p| p.name == "plant" && p.exit.is_some() && p.pid != pid);
                let nothing_to_rejoin = run_over && (name == "plant" || plant_gone);
                let grant = if nothing_to_rejoin {
                    Err(Refusal::RunOver)
                } else if name == "plant" && self.vehicle && self.clock == ClockMode::Lockstep {
                    Err(Refusal::VehicleLockstep)
                } else {
                    self.restarts
                        .grant(name, exit == Exit::Code(0), Instant::now())
                };
                match grant {
                    Ok(backoff) => due.push((Instant::now() + backoff, i)),
                    Err(why) if name == "bridge" => {
                        if why != Refusal::Never {
                            eprintln!("auv: the bridge is not restarted: {why}");
                        }
                        eprintln!("auv: the 1 kHz services go on without remote monitoring");
                    }
                    Err(why) => {
                        if why != Refusal::Never {
                            eprintln!("auv: the {name} service is not restarted: {why}");
                        }
                        return Ending::Died {
                            name,
                            pid,
                            exit,
                            t_s: self.t_s(),
                        };
                    }
                }
            }
            let now = Instant::now();
            let mut j = 0;
            while j < due.len() {
                if due[j].0 <= now {
                    let (_, i) = due.remove(j);
                    if let Err(e) = self.respawn(i) {
                        eprintln!("auv: {e:#}");
                        let k = &self.kids[i];
                        return Ending::Died {
                            name: k.name,
                            pid: k.pid,
                            exit: k.exit.unwrap_or(Exit::Code(-1)),
                            t_s: self.t_s(),
                        };
                    }
                } else {
                    j += 1;
                }
            }
            let ticking = |k: &&Child| k.name != "bridge";
            if due.is_empty() && self.kids.iter().filter(ticking).all(|k| k.exit.is_some()) {
                return Ending::Completed;
            }
            // The recorder has written the run: the others are on their way out. (Not
            // while a restart is due: a recorder that a `term` ended also exits 0.)
            if run_over
                && due.is_empty()
                && self
                    .kids
                    .iter()
                    .any(|k| k.name == "recorder" && k.exit == Some(Exit::Code(0)))
            {
                return Ending::Completed;
            }
            if self.stop.is_set() {
                return Ending::Interrupted;
            }
            if self.clock == ClockMode::Realtime {
                if let Some((name, pid)) = self.mon.silent_service(self.kids, HUNG_AFTER) {
                    let t_s = self.t_s();
                    let planned = self.driver.expects_silence(name, pid);
                    if self.restarts.policy(name).restart == auv_shared::scenario::Restart::Never {
                        return Ending::Hung { name, pid, t_s };
                    }
                    self.driver.death(
                        name,
                        pid,
                        "stopped ticking (no heartbeat for 2 s)".into(),
                        "heartbeat timeout",
                        tick,
                    );
                    let what = if planned { "as injected" } else { "unplanned" };
                    eprintln!(
                        "auv: the {name} service (pid {pid}) stopped ticking (no heartbeat for 2 s) at t = {t_s:.3} s ({what}); killed"
                    );
                    if let Some(k) = self.kids.iter_mut().find(|k| k.pid == pid) {
                        k.killed_as_hung = true;
                        k.signal(libc::SIGKILL);
                    }
                }
            }
            // Realtime has a clock: 2 s past the planned end, a plant that is still
            // behind it (a `late` one) will not catch up. The run ends; the report names
            // what it did not get to.
            if self.clock == ClockMode::Realtime && tick >= self.ticks + OVERRUN_TICKS && !run_over
            {
                return Ending::Overrun {
                    plant_t_s: self.mon.plant_tick() as f64 * 1e-3,
                };
            }
            if now_ns() > hard_end {
                return Ending::Timeout;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Start kids[i] again, into the running epoch.
    fn respawn(&mut self, i: usize) -> anyhow::Result<()> {
        // What the dead process published last is taken before its node is cleaned up:
        // the resume must be where it really was.
        self.mon.drain();
        bus::cleanup_dead_nodes();
        let old = &self.kids[i];
        let mut args = old.args.clone();
        if !args.iter().any(|a| a == "--rejoin") {
            args.push("--rejoin".into());
        }
        let mut new = Child::spawn(old.name, &self.exe, &args)?;
        new.prior_cpu_s = old.total_cpu_s();
        new.max_rss_kib = old.max_rss_kib;
        let (name, old_pid) = (old.name, old.pid);
        self.driver.restarted(name, old_pid, new.pid);
        if let Some(kind) = ServiceKind::from_name(name) {
            self.mon.restarted(kind, new.pid as u32);
            self.mon.drain();
            let (state, command) = (self.mon.last_state, self.mon.last_command);
            let valid = state.map_or(0, |_| resume_valid::STATE)
                | command.map_or(0, |_| resume_valid::COMMAND);
            publish(
                self.resume,
                Resume {
                    service: kind as u32,
                    valid,
                    pid: new.pid as u32,
                    _reserved: 0,
                    state: state.unwrap_or_default(),
                    command: command.unwrap_or_default(),
                },
            );
        }
        eprintln!(
            "auv: the {name} service restarted (pid {} replaces {old_pid}) at t = {:.3} s",
            new.pid,
            self.t_s()
        );
        self.kids[i] = new;
        Ok(())
    }
}
