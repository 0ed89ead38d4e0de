//! `auv sitl --lockstep`: the simulated vehicle steps one tick per step request, so that
//! `auv run --clock lockstep --vehicle-link` gives the same numbers every time.
//!
//! MAVLink has no step message: a step is `COMMAND_LONG` `MAV_CMD_USER_1` (31010, one of
//! the commands MAVLink leaves to users) from the ground station's system, the tick in
//! `param1` (low 16 bits) and `param2` (high 16 bits), both exact in an `f32`. For tick
//! `k + 1` (the next one) the sitl runs ArduSub's loop (at its 400 Hz ticks, on the
//! simulated clock) and the plant's step, then sends the state of the new tick
//! (`ATTITUDE`, `LOCAL_POSITION_NED`, `GLOBAL_POSITION_INT`, `VFR_HUD`, `SERVO_OUTPUT_RAW`, `time_boot_ms` the
//! tick) and a `COMMAND_ACK` whose `result_param2` is the tick. A request for the tick it
//! is at (a lost reply, or tick 0 before the start) sends that state again; one further
//! ahead is denied. The pilot-input failsafe and the override timeouts run on the
//! simulated clock; the motors do not spool up (there is no time before the run).

use std::io::Write;
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use auv_disturbance::AnyDisturbance;
use auv_plant::Plant;
use auv_shared::runtime::clock::now_ns;
use auv_shared::runtime::stop::StopFlag;
use auv_shared::DT;
use auv_vehicle::ardusub::GCS_SYSID;
use auv_vehicle::link::{Frame, Sender};
use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage, MavResult, COMMAND_ACK_DATA};

use crate::autopilot::Autopilot;
use crate::vehicle::{ardusub_loop, heartbeat, step, stream};

pub struct Parts<'a> {
    pub plant: &'a mut Plant,
    pub disturbance: &'a mut AnyDisturbance,
    pub ap: &'a mut Autopilot,
    pub sender: &'a mut Sender,
    pub rx: &'a Receiver<Frame>,
    pub events: Option<&'a mut std::io::BufWriter<std::fs::File>>,
    pub no_position: bool,
}

/// The tick of a step request (`MAV_CMD_USER_1`: param1 low, param2 high 16 bits).
pub fn step_tick(param1: f32, param2: f32) -> Option<u64> {
    let ok = |p: f32| p.is_finite() && p >= 0.0 && p < 65536.0 && p.fract() == 0.0;
    (ok(param1) && ok(param2)).then(|| (param2 as u64) << 16 | param1 as u64)
}

/// The two params of a step request for tick `k`.
pub fn step_params(k: u64) -> (f32, f32) {
    ((k & 0xFFFF) as f32, ((k >> 16) & 0xFFFF) as f32)
}

/// Until SIGINT/SIGTERM; returns the ticks stepped, and when the vehicle diverged.
pub fn run(p: Parts, stop: &StopFlag) -> (u64, Option<f64>) {
    let Parts {
        plant,
        disturbance,
        ap,
        sender,
        rx,
        mut events,
        no_position,
    } = p;
    ap.spool_time_s = 0.0;
    let mut k: u64 = 0;
    let mut pwm = [1500u16; 8];
    let mut next_heartbeat = Instant::now();
    let send_state = |k: u64, pwm: &[u16; 8], plant: &Plant, sender: &mut Sender| {
        let x = *plant.state();
        for id in [30u32, 32, 33, 74, 36, 137] {
            if let Some(m) = stream(id, &x, pwm, k as u32, now_ns(), !no_position) {
                let _ = sender.send(&m);
            }
        }
    };
    // Addressed to the requester (system and component), as ArduSub addresses its acks.
    let ack = |sender: &mut Sender, result: MavResult, k: u64, to: (u8, u8)| {
        let _ = sender.send(&MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: MavCmd::MAV_CMD_USER_1,
            result,
            result_param2: k.min(i32::MAX as u64) as i32,
            target_system: to.0,
            target_component: to.1,
            ..Default::default()
        }));
    };
    let log =
        |w: &mut std::io::BufWriter<std::fs::File>, k: u64, pwm: &[u16; 8], ap: &Autopilot| {
            let _ = writeln!(
            w,
            "{{\"t_ns\":{},\"tick\":{k},\"pwm\":{:?},\"armed\":{},\"mode\":{},\"failsafe\":{}}}",
            now_ns(),
            pwm,
            ap.armed,
            ap.mode,
            ap.failsafe
        );
            if k % 100 == 0 {
                let _ = w.flush();
            }
        };
    if let Some(w) = events.as_mut() {
        log(w, 0, &pwm, ap);
    }
    while !stop.is_set() {
        if Instant::now() >= next_heartbeat || std::mem::take(&mut ap.heartbeat_now) {
            next_heartbeat = Instant::now() + Duration::from_secs(1);
            let _ = sender.send(&heartbeat(ap));
        }
        let f = match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(f) => f,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        let t = k as f64 * DT;
        let from_gcs = f.header.system_id == u32::from(GCS_SYSID);
        let to = (f.header.system_id as u8, f.header.component_id);
        let request = match &f.message {
            MavMessage::COMMAND_LONG(c)
                if from_gcs
                    && c.command == MavCmd::MAV_CMD_USER_1
                    && (c.target_system == ap.sysid || c.target_system == 0) =>
            {
                Some(step_tick(c.param1, c.param2))
            }
            _ => None,
        };
        match request {
            None => {
                let mut replies: [Option<MavMessage>; 2] = [None, None];
                let mut n = 0;
                ap.handle(&f.header, &f.message, t, now_ns() as i64, &mut |m| {
                    if n < 2 {
                        replies[n] = Some(m);
                        n += 1;
                    }
                });
                for m in replies.into_iter().flatten() {
                    let _ = sender.send(&m);
                }
                while let Some(m) = ap.params.next_listed() {
                    let _ = sender.send(&m);
                }
            }
            Some(Some(want)) if want == k + 1 => {
                ardusub_loop(ap, k, t, &mut pwm, sender);
                if !step(plant, disturbance, t, &pwm) {
                    ack(sender, MavResult::MAV_RESULT_FAILED, k, to);
                    return (k, Some(t));
                }
                k += 1;
                if let Some(w) = events.as_mut() {
                    log(w, k, &pwm, ap);
                }
                send_state(k, &pwm, plant, sender);
                ack(sender, MavResult::MAV_RESULT_ACCEPTED, k, to);
            }
            Some(Some(want)) if want <= k => {
                send_state(k, &pwm, plant, sender);
                ack(sender, MavResult::MAV_RESULT_ACCEPTED, k, to);
            }
            Some(_) => ack(sender, MavResult::MAV_RESULT_DENIED, k, to),
        }
    }
    (k, None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_tick_round_trips_through_two_f32_params() {
        for k in [0u64, 1, 65535, 65536, 3_600_000, (1 << 32) - 1] {
            let (a, b) = step_params(k);
            assert_eq!(step_tick(a, b), Some(k));
        }
        assert_eq!(step_tick(f32::NAN, 0.0), None);
        assert_eq!(step_tick(1.5, 0.0), None);
        assert_eq!(step_tick(-1.0, 0.0), None);
        assert_eq!(step_tick(70000.0, 0.0), None);
    }
}
