//! The vehicle service's 1 kHz tick: commands in (through the plant's [`InputGate`], so a
//! non-finite or out-of-box command never reaches the vehicle), the newest admitted one
//! into the command slot, and ArduSub's newest estimate out as the plant state.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use auv_plant::gate::{InputGate, Offer};
use auv_shared::actuator::Matrix6x8;
use auv_shared::limits::ActuatorLimits;
use auv_shared::messages::{
    depth_source, input_status, plant_status, vehicle_flags, Command, DisturbanceWrench,
    PlantState, VehicleStatus, VEHICLE_STATUS_EVERY,
};
use auv_shared::runtime::clock::now_ns;
use auv_shared::runtime::input::{Input, ProgressInput};
use auv_shared::runtime::output::Output;
use auv_shared::runtime::tick_loop::{Flow, Poll, TickContext, Ticker};
use auv_shared::runtime::wait::{wait_any, Woke};
use auv_shared::{State, Vector6};

use super::shared::{Shared, StateWords as W, CMD_WORDS};
use super::slot::pack;
use crate::ardusub::mixer;
use crate::estimate::{Estimate, STALE_NS};
use crate::frame::RunFrame;
use auv_plant::service::recorder_keeps_up;

pub struct VehicleTicker {
    pub shared: Arc<Shared>,
    pub gate: InputGate,
    pub cmd: Input<Command>,
    /// The disturbance service runs beside a vehicle too (its wrench is recorded), but the
    /// sea's is the one that acts: nothing of it is applied.
    pub dist: Input<DisturbanceWrench>,
    pub state: Output<PlantState>,
    pub msg: PlantState,
    /// What the vehicle says of itself, for the operator ([`VehicleStatus`], 10 Hz).
    pub status: Output<VehicleStatus>,
    /// Where the published depth came from ([`depth_source`]).
    pub depth_source: u32,
    pub estimate: Estimate,
    pub last: State,
    pub b: Matrix6x8,
    pub ticks: u64,
    /// The box a command is admitted into (the gate's).
    pub limits: ActuatorLimits,
    /// The state's age at each publish.
    pub state_ages: super::report::AgeHistogram,
    /// The sending thread, woken at ArduSub's 400 Hz (2 ticks of 5).
    pub sender: Option<std::thread::Thread>,
    /// Lockstep: the recorder's progress (the plant's flow control), and the last tick
    /// whose step was requested.
    pub progress: ProgressInput,
    pub recorded: Option<u64>,
    pub requested: u64,
    /// The run's frame ([`crate::frame`]): set by the first state (or a rejoined run's
    /// file), re-based once when a position comes after a start without one.
    pub frame: Option<RunFrame>,
    pub frame_has_position: bool,
    /// The last NED state put into the run's frame.
    pub last_published: State,
    /// The scenario's `[initial] eta`: where the vehicle's start is in the run's frame.
    pub initial: Vector6,
}

impl VehicleTicker {
    /// The newest admitted command to the sending thread, with when it was handed over
    /// (the watchdog's clock) and the controller's publish time (the command's age).
    fn hand_over(&self, tau: &Vector6, publish_ns: u64, tick: u64) {
        let mut words = [0u64; CMD_WORDS];
        words[..6].copy_from_slice(&pack(&[tau[0], tau[1], tau[2], tau[3], tau[4], tau[5]]));
        words[6] = now_ns();
        words[7] = publish_ns;
        words[8] = tick;
        self.shared.command.write(&words);
    }

    fn drain(&mut self, k: u64, ctx: &mut TickContext) {
        while let Some(c) = self.cmd.next() {
            match self
                .gate
                .offer_command(k, c.tick, &Vector6::from(c.tau), c.status)
            {
                Offer::Admitted => {
                    ctx.stats
                        .record_loop_latency(c.publish_ns.saturating_sub(c.state_publish_ns));
                    // To the sender at once, not at our next tick: the gate admitted it
                    // (finite, within the box, of a tick before this one). Lockstep: the
                    // step request carries the tick's command instead.
                    if ctx.lockstep() {
                        continue;
                    }
                    if let Ok(tau) = self.limits.admit(&Vector6::from(c.tau)) {
                        let mut tau = *tau.get();
                        if self.estimate.position.is_none() {
                            // No position source: x and y are held, not measured, so
                            // their errors make no thrust (surge and sway stay free).
                            tau[0] = 0.0;
                            tau[1] = 0.0;
                        }
                        self.hand_over(&tau, c.publish_ns, c.tick);
                    }
                }
                Offer::Refused => {
                    ctx.stats.rejected += 1;
                    self.msg.input_status |= input_status::COMMAND_REJECTED;
                }
                Offer::Old | Offer::Withheld => {}
            }
        }
        // Offered to the gate for its bookkeeping (lockstep waits for the disturbance of
        // each tick too); never applied: the sea's is the one that acts.
        while let Some(d) = self.dist.next() {
            let _ = self
                .gate
                .offer_disturbance(k, d.tick, &Vector6::from(d.wrench), d.status);
        }
        while let Some(p) = self.progress.next() {
            self.recorded = Some(p.tick);
        }
    }

    /// Lockstep: tick k runs when the command of k-1 is in, the recorder at most
    /// [`auv_plant::service::RECORDER_WINDOW`] behind, and the vehicle has stepped to k (asked once).
    fn lockstep_ready(&mut self, k: u64) -> bool {
        if !self.gate.has_inputs_for(k) || !recorder_keeps_up(k, self.recorded) {
            return false;
        }

        if self.requested < k {
            let applied = self.gate.apply(k);
            let mut tau = *applied.tau.get();
            if self.estimate.position.is_none() {
                tau[0] = 0.0;
                tau[1] = 0.0;
            }
            self.hand_over(&tau, 0, k - 1);
            self.shared.step_request.store(k + 1, Ordering::Release);
            self.requested = k;
            if let Some(t) = &self.sender {
                t.unpark();
            }
        }
        self.shared.step_done.load(Ordering::Acquire) > k
    }

    /// The newest estimate into the message; returns the status bits it sets.
    fn fill(&mut self, k: u64, now: u64) -> u32 {
        let mut status = 0;
        if let Some((_, w)) = self.shared.state.read() {
            let g = |i: usize| f64::from_bits(w[i]);
            if w[W::ATT_NS] != 0 {
                self.estimate.attitude(
                    w[W::ATT_NS],
                    [g(W::ATT), g(W::ATT + 1), g(W::ATT + 2)],
                    [g(W::ATT + 3), g(W::ATT + 4), g(W::ATT + 5)],
                );
            }
            if w[W::POS_NS] != 0 {
                self.estimate.position(
                    w[W::POS_NS],
                    [g(W::POS), g(W::POS + 1), g(W::POS + 2)],
                    [g(W::POS + 3), g(W::POS + 4), g(W::POS + 5)],
                );
            }
            if w[W::DEPTH_NS] != 0 {
                self.estimate
                    .depth(w[W::DEPTH_NS], g(W::DEPTH), g(W::DEPTH_RATE));
            }
            if w[W::SERVO_NS] != 0 {
                let pwm: [u16; 8] = std::array::from_fn(|i| w[W::SERVO + i].min(3000) as u16);
                let f = mixer::thrusts(&pwm);
                self.msg.thrust = f.into();
                self.msg.tau_applied = (self.b * f).into();
            }
        }
        let mut published = None;
        match self.estimate.state(&self.last) {
            Some((x, known)) => {
                self.last = x;
                published = Some(self.in_run_frame(&x, known.position));
                let age = now.saturating_sub(known.oldest_ns);
                // The age of the estimate is that of its oldest part used.
                self.msg.state_age_ns = age;
                self.state_ages.record(self.msg.state_age_ns);
                if age > STALE_NS && !self.shared.lockstep.load(Ordering::Acquire) {
                    status |= input_status::VEHICLE_STALE | input_status::FAILSAFE;
                }
                if !known.position {
                    status |= input_status::VEHICLE_NO_POSITION;
                }
                self.depth_source = if known.position {
                    depth_source::ESTIMATE
                } else if known.depth {
                    depth_source::SENSOR
                } else {
                    depth_source::NONE
                };
            }
            None => {
                status |= input_status::VEHICLE_STALE | input_status::FAILSAFE;
                self.msg.state_age_ns = u64::MAX;
                self.depth_source = depth_source::NONE;
            }
        }
        // No attitude yet: the held state, flagged stale (no frame is set from it).
        let x = published.unwrap_or(self.last);
        self.msg.tick = k;
        self.msg.eta = x.eta.into();
        self.msg.nu = x.nu.into();
        // What the controller sees is ArduSub's estimate: measured and true are one here.
        self.msg.eta_meas = x.eta.into();
        self.msg.nu_meas = x.nu.into();
        self.msg.d_applied = [0.0; 6];
        self.msg.thrust_hidden = [0.0; 16];
        if self.shared.not_commanded.load(Ordering::Acquire) {
            status |= input_status::VEHICLE_NOT_COMMANDED;
        }
        if self.shared.overridden.load(Ordering::Acquire) {
            status |= input_status::VEHICLE_OVERRIDDEN;
        }
        status
    }

    /// A NED state in the run's frame, the frame set by the first one.
    fn in_run_frame(&mut self, x: &State, position: bool) -> State {
        let frame = match self.frame {
            None => {
                self.frame_has_position = position;
                *self.frame.insert(RunFrame::at_start(x, &self.initial))
            }
            // A position after a start without one: x and y go on from where they were
            // held, no jump.
            Some(f) if position && !self.frame_has_position => {
                self.frame_has_position = true;
                let held = f.apply(&self.last_published);
                let mut g = f;
                g.vehicle_xy = [x.eta[0], x.eta[1]];
                g.initial_xy = [held.eta[0], held.eta[1]];
                g.vehicle_psi = x.eta[5];
                g.initial_psi = x.eta[5] + f.dpsi();
                *self.frame.insert(g)
            }
            Some(f) => f,
        };
        self.last_published = *x;
        frame.apply(x)
    }

    /// The first state (tick 0), before the loop.
    pub fn publish_first(&mut self, stats: &mut auv_shared::runtime::stats::TickStats) {
        let now = now_ns();
        let status = self.fill(0, now);
        self.msg.input_status = status;
        self.msg.publish_ns = now_ns();
        self.state.publish(self.msg, stats);
        self.status.publish(self.vehicle_status(0, now), stats);
    }

    /// What the vehicle says of itself now: atomics only (no lock, no allocation).
    pub fn vehicle_status(&self, k: u64, now: u64) -> VehicleStatus {
        let sh = &self.shared;
        let heard = sh.heartbeat_ns.load(Ordering::Acquire);
        let flag = |on: bool, bit: u32| if on { bit } else { 0 };
        let mode = sh.mode.load(Ordering::Acquire);
        let mut mode_name = [0u8; 20];
        let name = if heard == 0 {
            ""
        } else {
            crate::ardusub::mode::name(mode)
        };
        let n = name.len().min(mode_name.len());
        mode_name[..n].copy_from_slice(&name.as_bytes()[..n]);
        VehicleStatus {
            tick: k,
            heartbeat_age_us: if heard == 0 {
                u64::MAX
            } else {
                now.saturating_sub(heard) / 1_000
            },
            state_age_us: match self.msg.state_age_ns {
                u64::MAX => u64::MAX,
                a => a / 1_000,
            },
            state_refused: sh.state_refused.load(Ordering::Acquire),
            flags: flag(heard != 0, vehicle_flags::HEARD)
                | flag(sh.armed.load(Ordering::Acquire), vehicle_flags::ARMED)
                | flag(sh.failsafe.load(Ordering::Acquire), vehicle_flags::FAILSAFE)
                | flag(
                    sh.not_commanded.load(Ordering::Acquire),
                    vehicle_flags::NOT_COMMANDED,
                )
                | flag(sh.given_up.load(Ordering::Acquire), vehicle_flags::GIVEN_UP)
                | flag(
                    sh.depth_sensor.load(Ordering::Acquire),
                    vehicle_flags::DEPTH_SENSOR,
                )
                | flag(
                    sh.overridden.load(Ordering::Acquire),
                    vehicle_flags::OVERRIDDEN,
                ),
            mode: if heard == 0 { u32::MAX } else { mode },
            depth_source: self.depth_source,
            battery_mv: sh.battery_mv.load(Ordering::Acquire),
            battery_pct: sh.battery_pct.load(Ordering::Acquire) as i32 - 1,
            overridden_events: sh.overridden_events.load(Ordering::Acquire),
            rate_hz: std::array::from_fn(|i| sh.rate_hz(i) as f32),
            mode_name,
        }
    }
}

impl Ticker for VehicleTicker {
    fn poll(&mut self, ctx: &mut TickContext) -> Poll {
        let k = ctx.tick;
        self.drain(k, ctx);
        // The sender gone (it ends only when asked): nothing flies the vehicle; stop.
        let sender_gone = self.shared.done.load(Ordering::Acquire);
        if ctx.stop.is_set() || sender_gone || self.shared.step_refused.load(Ordering::Acquire) != 0
        {
            Poll::End
        } else if ctx.lockstep() && !self.lockstep_ready(k) {
            Poll::Wait
        } else {
            Poll::Ready(k)
        }
    }

    fn wait(&self, deadline_ns: u64) -> Woke {
        // Lockstep, waiting for the vehicle's step: its reply comes on the link, not on
        // the bus; look again every 20 us.
        let deadline_ns = if self.requested > 0
            && self.shared.step_done.load(Ordering::Acquire) <= self.requested
        {
            deadline_ns.min(now_ns() + 20_000)
        } else {
            deadline_ns
        };
        wait_any(
            &[self.cmd.event(), self.dist.event(), self.progress.event()],
            deadline_ns,
        )
    }

    fn refresh(&self) {
        self.state.refresh();
    }

    fn tick(&mut self, ctx: &mut TickContext, k: u64) -> Flow {
        let applied = self.gate.apply(k);
        let now = now_ns();
        if k == 0 || (k * 2) / 5 != ((k - 1) * 2) / 5 {
            if let Some(t) = &self.sender {
                // A futex wake: no allocation, no wait.
                t.unpark();
            }
        }
        let stale = input_status::STALE_COMMAND;
        if !ctx.overran && applied.status & stale != 0 {
            ctx.stats.deadline_misses += 1;
        }
        let status = self.fill(k, now);
        let msg = &mut self.msg;
        msg.input_status = (msg.input_status & input_status::COMMAND_REJECTED)
            | (applied.status
                & !(input_status::STALE_DISTURBANCE | input_status::DISTURBANCE_TIMEOUT))
            | status;
        msg.command_tick = applied.command_tick.unwrap_or(u64::MAX);
        if k == self.ticks {
            msg.status |= plant_status::FINAL;
        }
        msg.publish_ns = now_ns();
        let sent = *msg;
        ctx.publish(&self.state, sent);
        if k % VEHICLE_STATUS_EVERY == 0 || sent.status & plant_status::FINAL != 0 {
            let s = self.vehicle_status(k, now);
            // Not through the fault plan: a fault acts on the state, not on what the
            // operator is told of the vehicle.
            self.status.publish(s, ctx.stats);
        }
        self.msg.input_status &= !input_status::COMMAND_REJECTED;
        if sent.status & plant_status::FINAL != 0 {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }
}
