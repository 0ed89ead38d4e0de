//! The sending thread, at ArduSub's 400 Hz: the newest command through the watchdog as
//! `RC_CHANNELS_OVERRIDE`, our heartbeat, the message intervals, arming and the mode; and
//! on the way out, neutral and disarmed.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use auv_shared::runtime::clock::now_ns;
use auv_shared::Vector6;
use mavlink::dialects::ardupilotmega::{
    MavCmd, MavMessage, COMMAND_LONG_DATA, PARAM_REQUEST_READ_DATA, RC_CHANNELS_OVERRIDE_DATA,
};

use super::authority::{Authority, Seen, Send, HEARTBEAT_LOST_NS, STATE_LOST_NS};
use super::shared::{Shared, CMD_WORDS, STATE_WORDS};
use super::slot::{unpack, Latest};
use super::streams::{Answer, Streams, WANTED};
use crate::ardusub::input::{override_message, Axes, NEUTRAL};
use crate::ardusub::mode;
use crate::ardusub::wrench::WrenchToAxes;
use crate::estimate::STALE_NS;
use crate::link::Sender;
use crate::watchdog::judge;

/// Without the tick thread's wake-up, the sender goes on at this period (ns).
pub const SELF_PACED_NS: u64 = 3_000_000;
const SECOND: u64 = 1_000_000_000;
/// How long the way out repeats its disarm until ArduSub says disarmed (ns).
pub const FINAL_DISARM_NS: u64 = 2_000_000_000;

pub struct Tx {
    pub sender: Sender,
    pub shared: Arc<Shared>,
    pub convert: WrenchToAxes,
    /// `--arm`: arm and enter MANUAL at the start (and after our own watchdog disarmed).
    pub arm: bool,
    /// Command ages at the send, for the report: fixed size, no allocation.
    pub ages: super::report::AgeHistogram,
    /// When the sender started (ns): a state never received is lost from then on.
    pub started_ns: u64,
    /// The last whole copies of the state and the command (a read the writer kept busy
    /// gives the one before, never "no state").
    pub state: Latest<STATE_WORDS>,
    pub command: Latest<CMD_WORDS>,
    /// The streams asked of ArduSub and what it granted.
    pub streams: Streams,
    /// The overrides that went on the wire, by kind.
    pub overrides: super::report::Overrides,
    /// ArduSub's motor outputs read back against the overrides sent.
    pub readback: super::readback::Readback,
}

struct Timers {
    heartbeat: u64,
    params: u64,
    request: u64,
    arming: u64,
    /// The next disarm of ours may go (they repeat until ArduSub says disarmed).
    disarm: u64,
    /// The rate window: when it started and the counts then.
    window: u64,
    counts: [u64; WANTED.len()],
    /// When a granted stream last had to be asked again.
    renewed: u64,
}

impl Tx {
    fn target(&self) -> (u8, u8) {
        (
            self.shared.vehicle_sysid.load(Ordering::Acquire) as u8,
            self.shared.vehicle_compid.load(Ordering::Acquire) as u8,
        )
    }

    /// Whether it went out. A failed send is a datagram lost; the watchdogs on both
    /// sides cover it.
    fn send(&mut self, m: &MavMessage) -> bool {
        matches!(self.sender.send(m), Ok(true))
    }

    fn heartbeat(&mut self) {
        self.send(&crate::ardusub::gcs_heartbeat());
    }

    fn command_long(&mut self, command: MavCmd, p: [f32; 7]) {
        let (sys, comp) = self.target();
        self.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command,
            target_system: sys,
            target_component: comp,
            confirmation: 0,
        }));
    }

    pub fn arm_disarm(&mut self, arm: bool) {
        self.shared
            .arm_sent
            .store(if arm { 1 } else { 2 }, Ordering::Release);
        let p2 = if arm {
            0.0
        } else {
            crate::ardusub::FORCE_ARM_DISARM
        };
        self.command_long(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [if arm { 1.0 } else { 0.0 }, p2, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
    }

    /// The last disarm: sent again every 50 ms until ArduSub says disarmed (its ack or
    /// heartbeat; the receiver still reads), for at most [`FINAL_DISARM_NS`], else said
    /// loudly. A disarm written just before the process exits can be lost: a TCP socket
    /// closed with unread state in it is reset, and the reset drops what the other end had
    /// not read yet.
    fn disarm_until_disarmed(&mut self) {
        let until = now_ns() + FINAL_DISARM_NS;
        loop {
            self.arm_disarm(false);
            std::thread::sleep(std::time::Duration::from_millis(50));
            if !self.shared.armed.load(Ordering::Acquire) {
                return;
            }
            if now_ns() >= until {
                tracing::error!(
                    "ArduSub still says armed {} s after our disarms: disarm it from the ground station",
                    FINAL_DISARM_NS / SECOND
                );
                return;
            }
        }
    }

    /// `MAV_CMD_DO_SET_MODE` (ArduSub acks it; `SET_MODE` is deprecated and unacked).
    fn set_manual(&mut self) {
        self.shared.manual_sent.store(true, Ordering::Release);
        self.command_long(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, mode::MANUAL as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
    }

    /// A lockstep step request for tick `k` (see `auv_sitl::lockstep`): `MAV_CMD_USER_1`,
    /// the tick's low and high 16 bits in param1 and param2.
    fn step(&mut self, k: u64) {
        let (lo, hi) = ((k & 0xFFFF) as f32, ((k >> 16) & 0xFFFF) as f32);
        self.command_long(MavCmd::MAV_CMD_USER_1, [lo, hi, 0.0, 0.0, 0.0, 0.0, 0.0]);
    }

    /// Lockstep: step the vehicle to each tick the tick thread asks for, with the command
    /// it left in the slot; a request not answered in 50 ms is sent again.
    fn lockstep(&mut self, now: u64, sent: &mut (u64, u64)) {
        let want = self.shared.step_request.load(Ordering::Acquire);
        if want == 0 || self.shared.step_done.load(Ordering::Acquire) >= want {
            return;
        }
        if sent.0 == want && now.saturating_sub(sent.1) < 50_000_000 {
            return;
        }
        let axes = match self.shared.command.read() {
            Some((seq, w)) if seq > 0 => {
                let v = unpack(&w);
                self.convert.axes(&Vector6::from_fn(|i, _| v[i]))
            }
            _ => NEUTRAL,
        };
        // Pilot input only to a vehicle known to step (it answered the request of tick
        // 0): a real ArduSub refuses the request, and must not get a command with it.
        if self.shared.step_done.load(Ordering::Acquire) > 0 {
            self.rc_override(&axes);
        }
        self.step(want - 1);
        *sent = (want, now);
    }

    /// The streams: ArduSub's answer to the request outstanding, the next request, and
    /// each stream's rate over the last second; a granted stream that comes at under a
    /// quarter of its rate (the vehicle rebooted) is asked again, at most every 5 s.
    fn streams(&mut self, now: u64, t: &mut Timers) {
        let before = self.streams.asks;
        match self.shared.interval_ack.swap(0, Ordering::AcqRel) {
            0 => {}
            r => self.streams.answer(match r - 1 {
                0 => Answer::Accepted,
                3 => Answer::Unsupported,
                _ => Answer::Denied,
            }),
        }
        let next = self.streams.next(now);
        if before != self.streams.asks {
            if let Ok(mut s) = self.shared.streams.lock() {
                *s = self.streams.clone();
            }
        }
        if let Some((id, us)) = next {
            self.command_long(
                MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                [id as f32, us, 0.0, 0.0, 0.0, 0.0, 0.0],
            );
        }
        let dt = now.saturating_sub(t.window);
        if dt < SECOND {
            return;
        }
        for i in 0..WANTED.len() {
            let n = self.shared.received[i].load(Ordering::Acquire);
            let hz = n.saturating_sub(t.counts[i]) as f64 * 1e9 / dt as f64;
            self.shared.rate_mhz[i].store((hz * 1e3) as u64, Ordering::Release);
            t.counts[i] = n;
            let lapsed = self.streams.granted_hz(i).is_some_and(|g| hz < g / 4.0);
            if lapsed && t.window != 0 && now.saturating_sub(t.renewed) > 5 * SECOND {
                t.renewed = now;
                self.streams.renew(i);
            }
        }
        t.window = now;
    }

    /// `PARAM_REQUEST_READ` of `FRAME_CONFIG`: the mixer's inverse is the Heavy's (2).
    fn request_frame_config(&mut self) {
        let (sys, comp) = self.target();
        self.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: sys,
            target_component: comp,
            param_id: "FRAME_CONFIG".into(),
        }));
    }

    /// Channels 1-8 released (0): ArduSub takes the pilot's input again.
    fn release(&mut self) {
        let (sys, comp) = self.target();
        let o = RC_CHANNELS_OVERRIDE_DATA {
            target_system: sys,
            target_component: comp,
            ..Default::default()
        };
        self.send_override(o);
    }

    fn rc_override(&mut self, axes: &Axes) {
        let (sys, comp) = self.target();
        self.send_override(override_message(axes, sys, comp));
    }

    /// An override, counted by what it says once it went out.
    fn send_override(&mut self, o: RC_CHANNELS_OVERRIDE_DATA) {
        let channels = [
            o.chan1_raw,
            o.chan2_raw,
            o.chan3_raw,
            o.chan4_raw,
            o.chan5_raw,
            o.chan6_raw,
        ];
        if self.send(&MavMessage::RC_CHANNELS_OVERRIDE(o)) {
            self.overrides.count(&channels);
            self.readback.sent(now_ns(), &channels);
        }
    }

    /// The newest motor pulses ArduSub reported against what we sent; `on`: the
    /// comparison means something now ([`super::readback`]). What it finds is said once
    /// per event, and flagged for the tick (the run's `vehicle_overridden`) and the
    /// operator.
    fn read_back(&mut self, now: u64, on: bool, servo: (u64, [u16; 8]), seen_ns: &mut u64) {
        use super::readback::Change;
        let mut change = self.readback.comparable(now, on);
        if servo.0 != 0 && servo.0 != *seen_ns {
            *seen_ns = servo.0;
            change = change.or(self.readback.servo(servo.0, &servo.1));
        }
        match change {
            Some(Change::Started {
                for_s,
                thruster,
                read_n,
                ours_n,
            }) => tracing::warn!(
                "ArduSub's motor outputs are not what we command: thruster {} reads back {read_n:.0} N against {ours_n:.0} N commanded, for {for_s:.1} s now; someone else is flying the vehicle (a second ground station or joystick on system {}?); counted as vehicle_overridden",
                thruster + 1,
                crate::ardusub::GCS_SYSID
            ),
            Some(Change::Ended { lasted_s }) => tracing::warn!(
                "ArduSub's motor outputs are ours again, after {lasted_s:.1} s of someone else's"
            ),
            None => {}
        }
        self.shared
            .overridden
            .store(self.readback.on(), Ordering::Release);
        self.shared
            .overridden_events
            .store(self.readback.report.events as u32, Ordering::Release);
    }

    /// The 400 Hz loop, until `shared.quit`; then the way out.
    pub fn run(mut self) -> Self {
        let shared = self.shared.clone();
        let mut timers = Timers {
            heartbeat: 0,
            params: 0,
            request: 0,
            arming: 0,
            disarm: 0,
            window: 0,
            counts: [0; WANTED.len()],
            renewed: 0,
        };
        let mut last_seq = 0;
        let mut axes = NEUTRAL;
        let mut refused_said = 0;
        let mut authority = Authority::new(self.arm);
        let mut step_sent = (0u64, 0u64);
        let mut servo_seen = 0u64;
        while !shared.quit.load(Ordering::Acquire) {
            // Paced by the tick thread, which wakes us on 2 ticks of 5 (400 Hz) right
            // after it took the newest command; on our own clock (a little slower) when
            // it does not (before the run, or hung: then the watchdog acts).
            std::thread::park_timeout(std::time::Duration::from_nanos(SELF_PACED_NS));
            let now = now_ns();
            if shared.lockstep.load(Ordering::Acquire) {
                self.lockstep(now, &mut step_sent);
                if now >= timers.heartbeat {
                    timers.heartbeat = now + SECOND;
                    self.heartbeat();
                }
                continue;
            }
            if now >= timers.heartbeat {
                timers.heartbeat = now + SECOND;
                self.heartbeat();
            }
            if !shared.heard() {
                // ArduSub sends its heartbeat at 1 Hz; ask for one now
                // (`MAV_CMD_REQUEST_MESSAGE`, answered by ArduPilot since 4.1).
                if now >= timers.request {
                    timers.request = now + SECOND / 5;
                    self.command_long(
                        MavCmd::MAV_CMD_REQUEST_MESSAGE,
                        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    );
                }
                continue;
            }
            let (_, state) = self.state.read(&shared.state);
            let att_ns = state[super::shared::StateWords::ATT_NS];
            let servo = {
                use super::shared::StateWords as W;
                let p = std::array::from_fn(|i| state[W::SERVO + i].min(3000) as u16);
                (state[W::SERVO_NS], p)
            };
            let state_fresh = att_ns != 0 && now.saturating_sub(att_ns) < STALE_NS;
            if att_ns == 0 && now >= timers.request {
                // A vehicle that steps (lockstep) sends its state only when asked: ask
                // for tick 0 (ArduSub answers UNSUPPORTED, harmlessly).
                timers.request = now + SECOND / 5;
                self.step(0);
            }
            self.streams(now, &mut timers);
            let armed = shared.armed.load(Ordering::Acquire);
            let m = shared.mode.load(Ordering::Acquire);
            // The command and the watchdog's verdict on its age.
            let cmd = self.command.read(&shared.command);
            let (verdict, seq, tau, publish_ns) = match cmd {
                (seq, w) if seq > 0 => {
                    let v = unpack(&w);
                    let age = now.saturating_sub(w[6]);
                    (judge(Some(age)), seq, Vector6::from_fn(|i, _| v[i]), w[7])
                }
                _ => (judge(None), 0, Vector6::zeros(), 0),
            };
            let hb_ns = shared.heartbeat_ns.load(Ordering::Acquire);
            let seen = Seen {
                armed,
                mode: m,
                verdict,
                state_fresh,
                state_lost: now.saturating_sub(att_ns.max(self.started_ns)) > STATE_LOST_NS,
                heartbeat_lost: now.saturating_sub(hb_ns) > HEARTBEAT_LOST_NS,
                failsafe: shared.failsafe.load(Ordering::Acquire),
            };
            let d = authority.decide(&seen);
            if let Some(line) = d.say {
                tracing::warn!("{line}");
            }
            let refused = shared.arm_refused.load(Ordering::Acquire);
            if refused != refused_said {
                refused_said = refused;
                tracing::warn!(
                    "ArduSub refused to arm ({refused} time(s) so far): {}",
                    shared
                        .refusal()
                        .unwrap_or_else(|| "it said no reason".to_string())
                );
            }
            shared
                .not_commanded
                .store(!authority.commanding(&seen), Ordering::Release);
            shared.given_up.store(authority.given_up, Ordering::Release);
            if shared.frame_config.load(Ordering::Acquire) == 0 && now >= timers.params {
                timers.params = now + SECOND / 2;
                self.request_frame_config();
            }
            let cleared = shared.cleared.load(Ordering::Acquire);
            if cleared && (d.arm || d.set_manual) && now >= timers.arming {
                timers.arming = now + SECOND / 2;
                if d.set_manual {
                    self.set_manual();
                } else {
                    self.arm_disarm(true);
                }
            }
            if d.disarm && now >= timers.disarm {
                timers.disarm = now + SECOND / 10;
                self.arm_disarm(false);
            }
            // Before the start's checks passed nothing of ours is pilot input: a pilot
            // may be flying the vehicle we have not decided to fly.
            let send = if cleared { d.send } else { Send::Nothing };
            match send {
                Send::Nothing => {}
                Send::Release => {
                    for _ in 0..3 {
                        self.release();
                    }
                }
                Send::Neutral => self.rc_override(&NEUTRAL),
                Send::Command => {
                    if seq != last_seq {
                        axes = self.convert.axes(&tau);
                        last_seq = seq;
                    }
                    self.rc_override(&axes);
                    if publish_ns != 0 {
                        self.ages.record(now_ns().saturating_sub(publish_ns));
                    }
                }
            }
            let ours = matches!(send, Send::Neutral | Send::Command);
            let on = ours && armed && m == mode::MANUAL && !authority.given_up;
            self.read_back(now, on, servo, &mut servo_seen);
        }
        self.readback.finish();
        self.shared.overridden.store(false, Ordering::Release);
        // The way out: neutral; then disarmed if it is ours, released if a pilot's.
        let lost = now_ns().saturating_sub(shared.heartbeat_ns.load(Ordering::Acquire))
            > HEARTBEAT_LOST_NS;
        if shared.heard()
            && !authority.given_up
            && !lost
            && !shared.lockstep.load(Ordering::Acquire)
        {
            for _ in 0..3 {
                self.rc_override(&NEUTRAL);
            }
            let ours = authority.armed_by_us
                || (self.arm
                    && !authority.disarmed_by_other
                    && shared.armed.load(Ordering::Acquire));
            if ours {
                self.disarm_until_disarmed();
            } else {
                for _ in 0..3 {
                    self.release();
                }
            }
        } else if shared.lockstep.load(Ordering::Acquire) && authority.armed_by_us {
            for _ in 0..3 {
                self.arm_disarm(false);
            }
        }
        shared.done.store(true, Ordering::Release);
        self
    }
}
