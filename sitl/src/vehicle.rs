//! What the simulated vehicle does each tick, in realtime and in lockstep alike: ArduSub's
//! loop (its override timeouts and failsafe, the motor pulses), the physics step, and what
//! it sends (its heartbeat, its streams in ArduSub's units and ranges).

use auv_disturbance::{AnyDisturbance, Disturbance};
use auv_plant::Plant;
use auv_shared::limits::{admit_wrench, AdmittedWrench};
use auv_shared::model::kinematics::rotation;
use auv_shared::State;
use auv_vehicle::ardusub::mixer::thrusts;
use auv_vehicle::link::{self};
use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavMessage, MavSeverity, MavState, MavType, AHRS2_DATA, ATTITUDE_DATA,
    ATTITUDE_QUATERNION_DATA, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA,
    SCALED_PRESSURE2_DATA, SERVO_OUTPUT_RAW_DATA, STATUSTEXT_DATA, SYS_STATUS_DATA, VFR_HUD_DATA,
};
use nalgebra::{UnitQuaternion, Vector3};

use crate::autopilot::Autopilot;

fn wrap(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI {
        w + std::f64::consts::TAU
    } else {
        w
    }
}

/// ArduSub's heartbeat: a submarine, ArduPilot, the mode, armed or not, CRITICAL in a
/// failsafe.
pub fn heartbeat(ap: &Autopilot) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: ap.mode,
        mavtype: MavType::MAV_TYPE_SUBMARINE,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: ap.base_mode(),
        system_status: if ap.failsafe {
            MavState::MAV_STATE_CRITICAL
        } else if ap.armed {
            MavState::MAV_STATE_ACTIVE
        } else {
            MavState::MAV_STATE_STANDBY
        },
        mavlink_version: 3,
    })
}

/// One of the state messages, from the plant's state `x`; `position`: the estimate has a
/// position source and an origin (else no `LOCAL_POSITION_NED`, and `VFR_HUD.alt` is 0:
/// ArduSub's is the EKF origin's altitude plus the height above it). The depth sensor's
/// depth is in `GLOBAL_POSITION_INT.relative_alt`, `AHRS2.altitude` and the pressure of
/// `SCALED_PRESSURE2` either way.
pub fn stream(
    id: u32,
    x: &State,
    pwm: &[u16; 8],
    boot_ms: u32,
    now: u64,
    position: bool,
) -> Option<MavMessage> {
    let (phi, theta, psi) = (x.eta[3], x.eta[4], x.eta[5]);
    let r = rotation(phi, theta, psi);
    let v_ned = r * Vector3::new(x.nu[0], x.nu[1], x.nu[2]);
    let f = |v: f64| v as f32;
    // As ArduSub has its attitude: the Euler angles of the rotation, roll and yaw in
    // (-pi, pi], pitch in [-pi/2, pi/2]. The model's angles run on past them: a vehicle
    // rolled over to -4 rad is at 2.28 rad to ArduSub.
    let (roll, pitch, yaw) = UnitQuaternion::from_euler_angles(phi, theta, psi).euler_angles();
    let yaw = wrap(yaw);
    Some(match id {
        30 => MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: boot_ms,
            roll: f(roll),
            pitch: f(pitch),
            yaw: f(yaw),
            rollspeed: f(x.nu[3]),
            pitchspeed: f(x.nu[4]),
            yawspeed: f(x.nu[5]),
        }),
        31 => {
            let q = UnitQuaternion::from_euler_angles(phi, theta, psi);
            MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
                time_boot_ms: boot_ms,
                q1: f(q.w),
                q2: f(q.i),
                q3: f(q.j),
                q4: f(q.k),
                rollspeed: f(x.nu[3]),
                pitchspeed: f(x.nu[4]),
                yawspeed: f(x.nu[5]),
                ..Default::default()
            })
        }
        32 if position => MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: boot_ms,
            x: f(x.eta[0]),
            y: f(x.eta[1]),
            z: f(x.eta[2]),
            vx: f(v_ned[0]),
            vy: f(v_ned[1]),
            vz: f(v_ned[2]),
        }),
        74 => MavMessage::VFR_HUD(VFR_HUD_DATA {
            alt: if position { f(-x.eta[2]) } else { 0.0 },
            climb: f(-v_ned[2]),
            heading: (wrap(psi).to_degrees().rem_euclid(360.0)) as i16,
            throttle: 50,
            ..Default::default()
        }),
        33 => MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: boot_ms,
            relative_alt: (-x.eta[2] * 1000.0) as i32,
            vz: (v_ned[2] * 100.0).clamp(-32768.0, 32767.0) as i16,
            hdg: (wrap(psi).to_degrees().rem_euclid(360.0) * 100.0) as u16,
            ..Default::default()
        }),
        178 => MavMessage::AHRS2(AHRS2_DATA {
            roll: f(roll),
            pitch: f(pitch),
            yaw: f(yaw),
            altitude: f(-x.eta[2]),
            ..Default::default()
        }),
        // The Bar30 in fresh water: surface pressure plus rho g depth (hPa).
        137 => MavMessage::SCALED_PRESSURE2(SCALED_PRESSURE2_DATA {
            time_boot_ms: boot_ms,
            press_abs: f(1013.25 + 1000.0 * 9.80665 * x.eta[2].max(0.0) / 100.0),
            temperature: 1500,
            ..Default::default()
        }),
        1 => MavMessage::SYS_STATUS(SYS_STATUS_DATA {
            voltage_battery: 15_800,
            current_battery: -1,
            battery_remaining: 90,
            ..Default::default()
        }),
        36 => MavMessage::SERVO_OUTPUT_RAW(SERVO_OUTPUT_RAW_DATA {
            time_usec: (now / 1000) as u32,
            servo1_raw: pwm[0],
            servo2_raw: pwm[1],
            servo3_raw: pwm[2],
            servo4_raw: pwm[3],
            servo5_raw: pwm[4],
            servo6_raw: pwm[5],
            servo7_raw: pwm[6],
            servo8_raw: pwm[7],
            ..Default::default()
        }),
        _ => return None,
    })
}

/// ArduSub's loop, on the ticks where `floor(0.4 k)` moves on (400 Hz): the pulses, and a
/// `STATUSTEXT` when something happened.
pub fn ardusub_loop(
    ap: &mut Autopilot,
    k: u64,
    now_s: f64,
    pwm: &mut [u16; 8],
    sender: &mut link::Sender,
) {
    if k == 0 || (k * 2) / 5 != ((k - 1) * 2) / 5 {
        *pwm = ap.update(now_s);
        if let Some(text) = ap.text.take() {
            let mut s = STATUSTEXT_DATA {
                severity: MavSeverity::MAV_SEVERITY_INFO,
                ..Default::default()
            };
            let b = text.as_bytes();
            let mut arr = [0u8; 50];
            arr[..b.len().min(50)].copy_from_slice(&b[..b.len().min(50)]);
            s.text = arr.into();
            let _ = sender.send(&MavMessage::STATUSTEXT(s));
        }
    }
}

/// The plant's step `x_k -> x_k+1` at `t = k DT` with the thrust of the pulses; false if
/// it diverged (said on stderr).
pub fn step(plant: &mut Plant, disturbance: &mut AnyDisturbance, t: f64, pwm: &[u16; 8]) -> bool {
    let x = *plant.state();
    let d = admit_wrench(&disturbance.wrench(t, &x)).unwrap_or(AdmittedWrench::ZERO);
    let tau = plant.actuate_thrusts(&thrusts(pwm));
    if plant.step(&tau, &d).is_err() {
        eprintln!("auv sitl: the simulated vehicle diverged at t = {t:.3} s");
        return false;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_shared::Vector6;

    fn attitude(eta: [f64; 6]) -> [f32; 3] {
        let x = State::new(Vector6::from(eta), Vector6::zeros());
        match stream(30, &x, &[1500; 8], 0, 0, true) {
            Some(MavMessage::ATTITUDE(a)) => [a.roll, a.pitch, a.yaw],
            m => panic!("{m:?}"),
        }
    }

    /// ArduSub's attitude is the rotation's, in its ranges, however far the model's
    /// angles ran: a vehicle rolled over to -4 rad reads 2.28 rad (never refused as
    /// absurd), a pitch past 90 degrees reads back under it, rolled and turned by pi.
    #[test]
    fn the_attitude_is_sent_in_ardusubs_ranges() {
        let pi = std::f32::consts::PI;
        let a = attitude([0.0, 0.0, 0.0, -4.0, 0.1, 7.0]);
        assert!((a[0] - (-4.0 + 2.0 * pi)).abs() < 1e-5, "{a:?}");
        assert!(
            (a[1] - 0.1).abs() < 1e-6 && (a[2] - (7.0 - 2.0 * pi)).abs() < 1e-5,
            "{a:?}"
        );
        let a = attitude([0.0, 0.0, 0.0, 0.2, 2.0, 0.5]);
        assert!((a[1] - (pi - 2.0)).abs() < 1e-5, "{a:?}");
        assert!(
            (a[0] - (0.2 - pi)).abs() < 1e-5 && (a[2] - (0.5 - pi)).abs() < 1e-5,
            "{a:?}"
        );
        let a = attitude([0.0, 0.0, 0.0, 0.3, -0.2, 1.0]);
        assert!(
            (a[0] - 0.3).abs() < 1e-6 && (a[1] + 0.2).abs() < 1e-6 && (a[2] - 1.0).abs() < 1e-6
        );
    }
}
