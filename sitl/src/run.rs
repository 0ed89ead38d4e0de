//! The simulated vehicle's loop: our plant model (1 kHz RK4, the Heavy's thrusters, the
//! scenario's current and disturbance) behind a MAVLink endpoint that answers as ArduSub.
//!
//! Every 1 ms tick the plant steps with the thrust the motor pulses ask for; at 400 Hz
//! (ticks where `floor(0.4 k)` moves on) the autopilot runs: override timeouts, the
//! pilot-input failsafe, the mixer. The state goes out at the requested intervals.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::Arc;

use anyhow::{Context, Result};
use auv_disturbance::{AnyDisturbance, Disturbance};
use auv_plant::Plant;
use auv_shared::limits::{admit_wrench, AdmittedWrench};
use auv_shared::model::kinematics::rotation;
use auv_shared::model::{Current, Model};
use auv_shared::runtime::clock::{now_ns, sleep_until_ns, TICK_NS};
use auv_shared::runtime::stop::StopFlag;
use auv_shared::scenario::Scenario;
use auv_shared::{State, Vector6, DT};
use auv_vehicle::ardusub::mixer::thrusts;
use auv_vehicle::ardusub::VEHICLE_COMPID;
use auv_vehicle::link::{self, Counts, Frame, LinkUrl};
use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavMessage, MavSeverity, MavState, MavType, AHRS2_DATA, ATTITUDE_DATA,
    ATTITUDE_QUATERNION_DATA, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA,
    SCALED_PRESSURE2_DATA, SERVO_OUTPUT_RAW_DATA, STATUSTEXT_DATA, SYS_STATUS_DATA, VFR_HUD_DATA,
};
use mavlink::MavHeader;
use nalgebra::{UnitQuaternion, Vector3};

use crate::autopilot::Autopilot;

pub struct Options {
    pub link: LinkUrl,
    pub sysid: u8,
    /// Stop after this many seconds (None: until SIGTERM/SIGINT).
    pub duration_s: Option<f64>,
    /// No position source (no DVL): `LOCAL_POSITION_NED` is never sent.
    pub no_position: bool,
    /// Seconds from the start before the estimate has a position (ArduSub's EKF takes
    /// its GPS 10-20 s after boot): no `LOCAL_POSITION_NED` and `VFR_HUD.alt` 0 before.
    pub ekf_delay_s: f64,
    /// Write the motor pulses, arming and mode, at each change, as JSON lines.
    pub events: Option<std::path::PathBuf>,
    /// `FS_PILOT_TIMEOUT` (s).
    pub pilot_timeout_s: f64,
    /// Armed in MANUAL from the start (a pilot armed it).
    pub armed: bool,
    /// `FRAME_CONFIG` as it answers it (2, the Heavy; another value tests the vehicle
    /// service's refusal: the physics stay the Heavy's).
    pub frame_config: u32,
    /// Step the plant one tick per step request of the vehicle service (`auv run
    /// --clock lockstep --vehicle-link`), not on the clock.
    pub lockstep: bool,
}

pub struct Report {
    pub counts: Counts,
    pub pilot_inputs: u64,
    pub ignored: u64,
    pub ticks: u64,
    /// The simulated vehicle diverged at this time (s): the sitl stopped there.
    pub diverged_at_s: Option<f64>,
}

fn wrap(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI {
        w + std::f64::consts::TAU
    } else {
        w
    }
}

pub fn run(scenario: &Scenario, opts: &Options, stop: &StopFlag) -> Result<Report> {
    let actuator = scenario.actuator.actuator();
    anyhow::ensure!(
        actuator.heavy().is_some(),
        "scenario {}: auv sitl simulates a BlueROV2 Heavy (ArduSub's 8-thruster frame); use a scenario with [actuator] model = \"heavy\"",
        scenario.name
    );
    let x0 = State::new(
        Vector6::from(scenario.initial.eta),
        Vector6::from(scenario.initial.nu),
    );
    let mut plant = Plant::new(Model::new(scenario.vehicle.clone())?, actuator, x0)
        .with_current(Current::from_section(&scenario.current));
    let mut disturbance = AnyDisturbance::from_scenario(scenario);
    let (mut receiver, mut sender) = link::open(&opts.link, opts.sysid, VEHICLE_COMPID)
        .with_context(|| format!("cannot open {}", opts.link))?;
    let mut events = match &opts.events {
        Some(p) => Some(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("{}", p.display()))?,
        )),
        None => None,
    };

    // The receiver thread: checked frames to the loop.
    let (tx, rx) = mpsc::sync_channel::<Frame>(4096);
    let quit = Arc::new(AtomicBool::new(false));
    let q = quit.clone();
    let recv = std::thread::Builder::new()
        .name("sitl-rx".into())
        .spawn(move || {
            let mut dropped = 0u64;
            while !q.load(Ordering::Acquire) {
                let r = receiver.poll(|f| {
                    if tx.try_send(f.clone()).is_err() {
                        dropped += 1;
                    }
                    true
                });
                if r.is_err() {
                    std::thread::sleep(std::time::Duration::from_millis(20));
                }
            }
            let mut c = receiver.counts();
            c.flood += dropped;
            c
        })?;

    let mut ap = Autopilot::new(opts.sysid);
    ap.pilot_timeout_s = opts.pilot_timeout_s;
    ap.set_param("FRAME_CONFIG", opts.frame_config as f32);
    ap.set_param("FS_PILOT_TIMEOUT", opts.pilot_timeout_s as f32);
    if opts.armed {
        ap = ap.armed_at_boot();
    }
    if opts.lockstep {
        let (k, diverged) = crate::lockstep::run(
            crate::lockstep::Parts {
                plant: &mut plant,
                disturbance: &mut disturbance,
                ap: &mut ap,
                sender: &mut sender,
                rx: &rx,
                events: events.as_mut(),
                no_position: opts.no_position,
            },
            stop,
        );
        if let Some(mut w) = events {
            let _ = w.flush();
        }
        quit.store(true, Ordering::Release);
        let counts = recv.join().unwrap_or_default();
        return Ok(Report {
            counts,
            pilot_inputs: ap.pilot_inputs,
            ignored: ap.ignored,
            ticks: k,
            diverged_at_s: diverged,
        });
    }
    let epoch = now_ns();
    let ticks = opts.duration_s.map(|d| (d / DT).round() as u64);
    let mut k: u64 = 0;
    let mut pwm = [1500u16; 8];
    let mut last_event: Option<([u16; 8], bool, u32)> = None;
    let mut last_flush = 0.0;
    let mut diverged = None;
    let mut had_position = false;
    let header_ns = epoch;
    while !stop.is_set() && ticks.is_none_or(|n| k < n) {
        let t = k as f64 * DT;
        let now = now_ns();
        let now_s = (now - epoch) as f64 * 1e-9;
        // Messages in.
        while let Ok(f) = rx.try_recv() {
            let mut replies: [Option<MavMessage>; 2] = [None, None];
            let mut n = 0;
            ap.handle(&f.header, &f.message, now_s, now as i64, &mut |m| {
                if n < 2 {
                    replies[n] = Some(m);
                    n += 1;
                }
            });
            for m in replies.into_iter().flatten() {
                let _ = sender.send(&m);
            }
        }
        ardusub_loop(&mut ap, k, now_s, &mut pwm, &mut sender);
        let ev = (pwm, ap.armed, ap.mode);
        if let Some(w) = events.as_mut() {
            if last_event != Some(ev) {
                let _ = writeln!(
                    w,
                    "{{\"t_ns\":{now},\"pwm\":{:?},\"armed\":{},\"mode\":{},\"failsafe\":{}}}",
                    pwm, ap.armed, ap.mode, ap.failsafe
                );
                last_event = Some(ev);
            }
            if now_s - last_flush > 0.05 {
                let _ = w.flush();
                last_flush = now_s;
            }
        }
        if !step(&mut plant, &mut disturbance, t, &pwm) {
            diverged = Some(t);
            break;
        }
        let position = !opts.no_position && now_s >= opts.ekf_delay_s;
        if position && !had_position {
            had_position = true;
            ap.text = Some("EKF3 IMU0 is using GPS".into());
        }
        // What goes out.
        if std::mem::take(&mut ap.heartbeat_now) {
            let _ = sender.send(&heartbeat(&ap));
        }
        let x = *plant.state();
        let boot_ms = ((now - header_ns) / 1_000_000) as u32;
        for i in 0..ap.streams.len() {
            let (id, dt, due) = ap.streams[i];
            if dt <= 0.0 || now_s < due {
                continue;
            }
            ap.streams[i].2 = if now_s - due > dt {
                now_s + dt
            } else {
                due + dt
            };
            if id == 0 {
                let _ = sender.send(&heartbeat(&ap));
            } else if let Some(m) = stream(id, &x, &pwm, boot_ms, now, position) {
                let _ = sender.send(&m);
            }
        }
        k += 1;
        sleep_until_ns(epoch + k * TICK_NS);
    }
    if let Some(mut w) = events {
        let _ = w.flush();
    }
    quit.store(true, Ordering::Release);
    let counts = recv.join().unwrap_or_default();
    let _ = MavHeader::default();
    Ok(Report {
        counts,
        pilot_inputs: ap.pilot_inputs,
        ignored: ap.ignored,
        ticks: k,
        diverged_at_s: diverged,
    })
}

/// ArduSub's heartbeat: a submarine, ArduPilot, the mode, armed or not, CRITICAL in a
/// failsafe.
pub(crate) fn heartbeat(ap: &Autopilot) -> MavMessage {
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
pub(crate) fn stream(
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
pub(crate) fn ardusub_loop(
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
pub(crate) fn step(
    plant: &mut Plant,
    disturbance: &mut AnyDisturbance,
    t: f64,
    pwm: &[u16; 8],
) -> bool {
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
