//! The receiving thread: ArduSub's messages into [`Shared`].

use std::sync::atomic::Ordering;
use std::sync::Arc;

use auv_shared::runtime::clock::now_ns;
use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavResult, MavState, MavType,
};

use super::shared::{Shared, StateWords as W, STATE_WORDS};
use super::streams::WANTED;
use crate::link::{Counts, Frame, Receiver};
use mavlink::Message;

/// Run until `shared.done` (the sender's way out is over); returns the link's counts.
pub fn run(mut rx: Receiver, shared: Arc<Shared>) -> (Counts, Option<String>) {
    let mut words = [0u64; STATE_WORDS];
    let mut error = None;
    let mut forged = 0;
    while !shared.done.load(Ordering::Acquire) {
        let got = rx.poll(|f| accept(f, &shared, &mut words));
        // Said once (this thread, not the tick), then counted in vehicle-link.json.
        let now = rx.counts().forged_datagrams;
        if forged == 0 && now > 0 {
            tracing::warn!(
                "datagrams from another address than the vehicle's first heartbeat came from: ignored (a forger, or a second sender on the vehicle's port); counted as forged_datagrams"
            );
        }
        forged = now;
        if let Err(e) = got {
            // A broken stream (TCP closed, serial unplugged): the state goes stale and
            // the failsafes act; the service says why at the end.
            error = Some(e.to_string());
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    }
    (rx.counts(), error)
}

fn f(v: f32) -> u64 {
    f64::from(v).to_bits()
}

fn accept(frame: &Frame, shared: &Shared, words: &mut [u64; STATE_WORDS]) -> bool {
    let sys = frame.header.system_id;
    let ours = shared.vehicle_sysid.load(Ordering::Acquire);
    if let MavMessage::HEARTBEAT(h) = &frame.message {
        let sub = h.mavtype == MavType::MAV_TYPE_SUBMARINE
            && h.autopilot == MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA;
        if ours == 0 && sub && frame.header.component_id == 1 {
            shared.vehicle_sysid.store(sys, Ordering::Release);
            shared
                .vehicle_compid
                .store(frame.header.component_id.into(), Ordering::Release);
        } else if ours == 0
            && !sub
            && h.mavtype != MavType::MAV_TYPE_GCS
            && h.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
        {
            shared
                .foreign_type
                .store(h.mavtype as u32 + 1, Ordering::Release);
            return false;
        }
        if shared.vehicle_sysid.load(Ordering::Acquire) != sys || !sub {
            return false;
        }
        shared.mode.store(h.custom_mode, Ordering::Release);
        shared.armed.store(
            h.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
            Ordering::Release,
        );
        shared.failsafe.store(
            h.system_status == MavState::MAV_STATE_CRITICAL,
            Ordering::Release,
        );
        shared.heartbeat_ns.store(now_ns(), Ordering::Release);
        shared.received[super::streams::HEARTBEAT].fetch_add(1, Ordering::AcqRel);
        return true;
    }
    if ours == 0 {
        // Before the vehicle's first heartbeat its system is not known: these frames
        // are neither its own nor another system's.
        shared.before_heartbeat.fetch_add(1, Ordering::AcqRel);
        return true;
    }
    if sys != ours {
        return false;
    }
    let id = frame.message.message_id();
    if let Some(i) = WANTED.iter().position(|w| w.id == id) {
        shared.received[i].fetch_add(1, Ordering::AcqRel);
    }
    let now = now_ns();
    match &frame.message {
        MavMessage::ATTITUDE(a) => {
            let v = [
                a.roll,
                a.pitch,
                a.yaw,
                a.rollspeed,
                a.pitchspeed,
                a.yawspeed,
            ]
            .map(f64::from);
            // Refused here as the estimate refuses it: its time is not the state's, so
            // the sender never takes a refused attitude for a fresh state.
            if !crate::estimate::attitude_ok(&[v[0], v[1], v[2]], &[v[3], v[4], v[5]]) {
                shared.state_refused.fetch_add(1, Ordering::AcqRel);
                return true;
            }
            words[W::ATT_NS] = now;
            for (i, v) in v.into_iter().enumerate() {
                words[W::ATT + i] = v.to_bits();
            }
        }
        MavMessage::LOCAL_POSITION_NED(p) => {
            words[W::POS_NS] = now;
            for (i, v) in [p.x, p.y, p.z, p.vx, p.vy, p.vz].into_iter().enumerate() {
                words[W::POS + i] = f(v);
            }
        }
        // The depth sensor's reading: `relative_alt` (mm, up) is the height above home,
        // measured by the Bar30 with or without a position source. `VFR_HUD.alt` is
        // not: it is the EKF origin's altitude plus the height above it, and 0 without
        // an origin (no GPS, no DVL), however deep the vehicle goes.
        MavMessage::GLOBAL_POSITION_INT(g) => {
            words[W::DEPTH_NS] = now;
            words[W::DEPTH] = (-f64::from(g.relative_alt) / 1000.0).to_bits();
            words[W::DEPTH_RATE] = (f64::from(g.vz) / 100.0).to_bits();
        }
        MavMessage::SCALED_PRESSURE2(_) => {
            shared.depth_sensor.store(true, Ordering::Release);
            return true;
        }
        MavMessage::SYS_STATUS(b) => {
            let mv = if b.voltage_battery == u16::MAX {
                0
            } else {
                u32::from(b.voltage_battery)
            };
            shared.battery_mv.store(mv, Ordering::Release);
            let pct = if (0..=100).contains(&b.battery_remaining) {
                b.battery_remaining as u32 + 1
            } else {
                0
            };
            shared.battery_pct.store(pct, Ordering::Release);
            return true;
        }
        // Motors 1-8 are port 0's; another bank (`port` 1: outputs 9-16 of a vehicle with
        // more) is not them, and must not be read back as them.
        MavMessage::SERVO_OUTPUT_RAW(s) if s.port != 0 => return true,
        MavMessage::SERVO_OUTPUT_RAW(s) => {
            words[W::SERVO_NS] = now;
            let p = [
                s.servo1_raw,
                s.servo2_raw,
                s.servo3_raw,
                s.servo4_raw,
                s.servo5_raw,
                s.servo6_raw,
                s.servo7_raw,
                s.servo8_raw,
            ];
            for (i, v) in p.into_iter().enumerate() {
                words[W::SERVO + i] = v.into();
            }
        }
        MavMessage::COMMAND_ACK(a) => {
            // Another ground station on system 255 (QGC beside us) gets acks too: only
            // those addressed to our component are ours.
            if a.target_component != crate::ardusub::OUR_COMPID {
                return true;
            }
            let accepted = a.result == MavResult::MAV_RESULT_ACCEPTED;
            match a.command {
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                    shared.arm_ack.store(a.result as u32 + 1, Ordering::Release);
                    match (accepted, shared.arm_sent.swap(0, Ordering::AcqRel)) {
                        (true, 1) => shared.armed.store(true, Ordering::Release),
                        (true, 2) => shared.armed.store(false, Ordering::Release),
                        (false, 1) => {
                            shared.arm_refused.fetch_add(1, Ordering::AcqRel);
                        }
                        _ => {}
                    }
                }
                MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                    shared
                        .interval_ack
                        .store(a.result as u32 + 1, Ordering::Release);
                }
                MavCmd::MAV_CMD_USER_1 if accepted => {
                    let k = u64::try_from(a.result_param2).unwrap_or(0);
                    shared.step_done.fetch_max(k + 1, Ordering::AcqRel);
                }
                MavCmd::MAV_CMD_USER_1 if shared.lockstep.load(Ordering::Acquire) => {
                    shared
                        .step_refused
                        .store(a.result as u32 + 1, Ordering::Release);
                }
                MavCmd::MAV_CMD_DO_SET_MODE
                    if accepted && shared.manual_sent.swap(false, Ordering::AcqRel) =>
                {
                    shared
                        .mode
                        .store(crate::ardusub::mode::MANUAL, Ordering::Release);
                }
                _ => {}
            }
            return true;
        }
        MavMessage::PARAM_VALUE(p) => {
            if p.param_id.to_str().unwrap_or("").trim_end_matches('\0') == "FRAME_CONFIG"
                && p.param_value.is_finite()
                && (0.0..1000.0).contains(&p.param_value)
            {
                shared
                    .frame_config
                    .store(p.param_value as u32 + 1, Ordering::Release);
            }
            return true;
        }
        MavMessage::STATUSTEXT(t) => {
            let text = t.text.to_str().unwrap_or("").trim_end_matches('\0');
            tracing::info!("ArduSub: {text}");
            // Why an arm was refused: "Arm: Roll (RC2) is not neutral", "PreArm: ...".
            if text.starts_with("Arm: ") || text.starts_with("PreArm: ") {
                if let Ok(mut r) = shared.refusal.lock() {
                    *r = Some(text.to_string());
                }
            }
            return true;
        }
        _ => return true,
    }
    shared.state.write(words);
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{MavModeFlag, ATTITUDE_DATA, HEARTBEAT_DATA};
    use mavlink::MavHeader;

    fn frame(message: MavMessage) -> Frame {
        Frame {
            header: MavHeader {
                system_id: 1,
                component_id: 1,
                sequence: 0,
            },
            message,
        }
    }

    /// An `ATTITUDE` the estimate would refuse (NaN, a roll of 5 rad) never becomes the
    /// state's time: the sender judges freshness by the attitudes taken, not by any.
    #[test]
    fn a_refused_attitude_is_not_a_fresh_state() {
        let shared = Shared::default();
        let mut words = [0u64; STATE_WORDS];
        accept(
            &frame(MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                mavtype: MavType::MAV_TYPE_SUBMARINE,
                autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                custom_mode: 19,
                ..Default::default()
            })),
            &shared,
            &mut words,
        );
        let att = |roll: f32| {
            frame(MavMessage::ATTITUDE(ATTITUDE_DATA {
                roll,
                ..Default::default()
            }))
        };
        accept(&att(0.1), &shared, &mut words);
        let (_, w) = shared.state.read().unwrap();
        let taken = w[W::ATT_NS];
        assert_ne!(taken, 0);
        std::thread::sleep(std::time::Duration::from_millis(2));
        for bad in [f32::NAN, 5.0, f32::INFINITY] {
            accept(&att(bad), &shared, &mut words);
        }
        let (_, w) = shared.state.read().unwrap();
        assert_eq!(
            w[W::ATT_NS],
            taken,
            "a refused attitude made the state fresh"
        );
        assert_eq!(f64::from_bits(w[W::ATT]), f64::from(0.1f32));
        assert_eq!(shared.state_refused.load(Ordering::Acquire), 3);
    }

    /// Only port 0's pulses are motors 1-8: a second bank (outputs 9-16) is never taken for
    /// them (it would read back as someone else flying the vehicle).
    #[test]
    fn a_second_bank_of_servo_outputs_is_not_the_motors() {
        use mavlink::dialects::ardupilotmega::SERVO_OUTPUT_RAW_DATA;
        let shared = Shared::default();
        let mut words = [0u64; STATE_WORDS];
        accept(
            &frame(MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                mavtype: MavType::MAV_TYPE_SUBMARINE,
                autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                ..Default::default()
            })),
            &shared,
            &mut words,
        );
        let servo = |port: u8, p: u16| {
            frame(MavMessage::SERVO_OUTPUT_RAW(SERVO_OUTPUT_RAW_DATA {
                port,
                servo1_raw: p,
                ..Default::default()
            }))
        };
        accept(&servo(0, 1600), &shared, &mut words);
        accept(&servo(1, 1100), &shared, &mut words);
        let (_, w) = shared.state.read().unwrap();
        assert_eq!(w[W::SERVO], 1600);
    }
}
