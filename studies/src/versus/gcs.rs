//! ArduSub's own controllers, flown as a ground station flies them: system 255 (the
//! pilot's ground station), sticks centred (`MANUAL_CONTROL` at 10 Hz, so that the
//! pilot-input failsafe stays quiet and nothing but the mode moves the vehicle), armed in
//! MANUAL, then put in GUIDED or ALT_HOLD and given the scenario's reference as ArduSub
//! takes it (10 Hz):
//!
//! - GUIDED: `SET_POSITION_TARGET_LOCAL_NED`, position, velocity and heading (NED from
//!   the EKF's origin: `z` is the depth with the origin at 0 m). With the velocity,
//!   ArduSub flies it as a moving target (its `PosVel` guided control); a position alone
//!   at 10 Hz would start a new waypoint leg from rest each time, and the vehicle would
//!   barely move;
//! - ALT_HOLD: `SET_POSITION_TARGET_GLOBAL_INT`, the altitude only (`-depth`), the one
//!   target ArduSub's depth hold accepts; x and y are not held by that mode.
//!
//! What ArduSub's estimate says (`LOCAL_POSITION_NED`, `ATTITUDE`, 50 Hz) is kept with the
//! reference at that time, in the run's frame (where the vehicle was when the mode was
//! set is the scenario's start), as `auv run` keeps it.

use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use auv_shared::reference::{AnyReference, RefSample, Reference};
use auv_shared::{State, Vector6};
use auv_vehicle::ardusub::mode;
use auv_vehicle::frame::RunFrame;
use auv_vehicle::link::{self, LinkUrl};
use auv_vehicle::mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavCmd, MavFrame, MavMessage, MavModeFlag, MavState, MavType,
    PositionTargetTypemask as Mask, COMMAND_LONG_DATA, HEARTBEAT_DATA, MANUAL_CONTROL_DATA,
    SET_POSITION_TARGET_GLOBAL_INT_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};

use super::Sample;

/// The pilot's ground station: ArduSub takes pilot input from this system only.
const GCS_SYSID: u8 = 255;

/// How long ArduSub's EKF may take to its position after boot.
pub const ESTIMATE_WAIT: Duration = Duration::from_secs(120);

/// What the link says of the vehicle.
#[derive(Default)]
struct Seen {
    armed: Option<bool>,
    mode: Option<u32>,
    /// NED x, y, z (m) and when.
    position: Option<[f64; 3]>,
    /// roll, pitch, yaw (rad).
    attitude: Option<[f64; 3]>,
    texts: Vec<String>,
}

struct Gcs {
    rx: link::Receiver,
    tx: link::Sender,
    seen: Seen,
    started: Instant,
    last_beat: Instant,
    last_sticks: Instant,
}

impl Gcs {
    fn connect(port: u16, timeout: Duration) -> Result<Self> {
        let url = LinkUrl::parse(&format!("tcp:127.0.0.1:{port}")).map_err(anyhow::Error::msg)?;
        let until = Instant::now() + timeout;
        let (rx, tx) = loop {
            match link::open(&url, GCS_SYSID, 190) {
                Ok(l) => break l,
                Err(_) if Instant::now() < until => std::thread::sleep(Duration::from_millis(200)),
                Err(e) => bail!("ArduSub's SITL on TCP {port}: {e}"),
            }
        };
        let long_ago = Instant::now() - Duration::from_secs(10);
        Ok(Self {
            rx,
            tx,
            seen: Seen::default(),
            started: Instant::now(),
            last_beat: long_ago,
            last_sticks: long_ago,
        })
    }

    fn command(&mut self, command: MavCmd, p: [f32; 2]) {
        let _ = self.tx.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            command,
            param1: p[0],
            param2: p[1],
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }));
    }

    fn ask_streams(&mut self) {
        // ATTITUDE, LOCAL_POSITION_NED at 50 Hz; HEARTBEAT at 10 Hz.
        for (id, us) in [(30.0, 20_000.0), (32.0, 20_000.0), (0.0, 100_000.0)] {
            self.command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [id, us]);
        }
    }

    /// Read what came for up to 20 ms; our heartbeat (1 Hz) and centred sticks (10 Hz).
    fn pump(&mut self) -> Result<()> {
        let seen = &mut self.seen;
        self.rx.poll(|f| {
            if u32::from(f.header.system_id) != 1 {
                return false;
            }
            match &f.message {
                MavMessage::HEARTBEAT(h) if h.mavtype == MavType::MAV_TYPE_SUBMARINE => {
                    seen.armed = Some(
                        h.base_mode
                            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
                    );
                    seen.mode = Some(h.custom_mode);
                }
                MavMessage::LOCAL_POSITION_NED(p) => {
                    seen.position = Some([p.x, p.y, p.z].map(f64::from));
                }
                MavMessage::ATTITUDE(a) => {
                    seen.attitude = Some([a.roll, a.pitch, a.yaw].map(f64::from));
                }
                MavMessage::STATUSTEXT(t) => {
                    if let Ok(s) = t.text.to_str() {
                        seen.texts.push(s.trim_end_matches('\0').to_string());
                    }
                }
                _ => {}
            }
            true
        })?;
        if self.last_beat.elapsed() >= Duration::from_secs(1) {
            self.last_beat = Instant::now();
            let _ = self.tx.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: MavType::MAV_TYPE_GCS,
                autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: MavModeFlag::empty(),
                system_status: MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            }));
        }
        if self.last_sticks.elapsed() >= Duration::from_millis(100) {
            self.last_sticks = Instant::now();
            let _ = self
                .tx
                .send(&MavMessage::MANUAL_CONTROL(MANUAL_CONTROL_DATA {
                    x: 0,
                    y: 0,
                    z: 500,
                    r: 0,
                    target: 1,
                    ..Default::default()
                }));
        }
        Ok(())
    }

    /// Pump until `done` holds, or fail with `what` after `timeout`, sending `again`
    /// every second meanwhile.
    fn until(
        &mut self,
        what: &str,
        timeout: Duration,
        mut again: impl FnMut(&mut Self),
        done: impl Fn(&Seen) -> bool,
    ) -> Result<()> {
        let until = Instant::now() + timeout;
        let mut sent = Instant::now() - Duration::from_secs(10);
        while !done(&self.seen) {
            if Instant::now() > until {
                let said = self
                    .seen
                    .texts
                    .iter()
                    .rev()
                    .take(3)
                    .cloned()
                    .collect::<Vec<_>>();
                bail!("ArduSub: {what} not within {timeout:?} (it said: {said:?})");
            }
            if sent.elapsed() >= Duration::from_secs(1) {
                sent = Instant::now();
                again(self);
            }
            self.pump()?;
        }
        Ok(())
    }

    fn state(&self) -> Option<State> {
        let (p, a) = (self.seen.position?, self.seen.attitude?);
        Some(State::new(
            Vector6::new(p[0], p[1], p[2], a[0], a[1], a[2]),
            Vector6::zeros(),
        ))
    }
}

/// Fly `reference` for `duration_s` in ArduSub's `mode` (GUIDED or ALT_HOLD) on the SITL
/// whose SERIAL0 is TCP `port`; what its estimate said, at 50 Hz. `initial` is the
/// scenario's `[initial] eta` (where the start is in the run's frame).
pub fn fly(
    port: u16,
    flight_mode: u32,
    reference: &AnyReference,
    initial: &Vector6,
    duration_s: f64,
) -> Result<Vec<Sample>> {
    let mut g = Gcs::connect(port, Duration::from_secs(30))?;
    g.until(
        "a position estimate",
        ESTIMATE_WAIT,
        Gcs::ask_streams,
        |s| s.position.is_some() && s.attitude.is_some() && s.armed.is_some(),
    )?;
    g.until(
        "armed",
        Duration::from_secs(15),
        |g| g.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0]),
        |s| s.armed == Some(true),
    )?;
    let m = flight_mode as f32;
    g.until(
        mode::name(flight_mode),
        Duration::from_secs(10),
        |g| g.command(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, m]),
        |s| s.mode == Some(flight_mode),
    )?;
    let Some(start) = g.state() else {
        bail!("ArduSub: no state")
    };
    let frame = RunFrame::at_start(&start, initial);
    let t0 = Instant::now();
    let mut samples = Vec::with_capacity((duration_s * 60.0) as usize);
    let mut last_target = Instant::now() - Duration::from_secs(1);
    let mut last_position = None;
    loop {
        let t = t0.elapsed().as_secs_f64();
        if t >= duration_s {
            break;
        }
        let sample = reference.sample(t);
        let r = sample.eta;
        if last_target.elapsed() >= Duration::from_millis(100) {
            last_target = Instant::now();
            let target = target(flight_mode, &frame, &sample, g.started.elapsed());
            let _ = g.tx.send(&target);
        }
        g.pump()?;
        if g.seen.armed == Some(false) || g.seen.mode != Some(flight_mode) {
            bail!(
                "ArduSub left {} at t = {t:.1} s ({}, mode {:?}; it said: {:?})",
                mode::name(flight_mode),
                if g.seen.armed == Some(true) {
                    "armed"
                } else {
                    "disarmed"
                },
                g.seen.mode.map(mode::name),
                g.seen.texts.iter().rev().take(3).collect::<Vec<_>>()
            );
        }
        // A sample per estimate (LOCAL_POSITION_NED at 50 Hz), with the reference of now.
        if g.seen.position != last_position {
            last_position = g.seen.position;
            if let Some(x) = g.state() {
                let eta = frame.apply(&x).eta;
                samples.push(Sample {
                    t,
                    eta: eta.into(),
                    eta_ref: r.into(),
                });
            }
        }
    }
    // Disarmed before we go (again until ArduSub says so, 2 s at most).
    let _ = g.until(
        "disarmed",
        Duration::from_secs(2),
        |g| g.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0, 0.0]),
        |s| s.armed == Some(false),
    );
    Ok(samples)
}

/// The reference as the mode takes it: GUIDED a NED position and heading, ALT_HOLD an
/// altitude.
fn target(
    flight_mode: u32,
    frame: &RunFrame,
    sample: &RefSample,
    since_boot: Duration,
) -> MavMessage {
    let time_boot_ms = since_boot.as_millis() as u32;
    let r = &sample.eta;
    if flight_mode == mode::ALT_HOLD {
        return MavMessage::SET_POSITION_TARGET_GLOBAL_INT(SET_POSITION_TARGET_GLOBAL_INT_DATA {
            time_boot_ms,
            alt: -r[2] as f32,
            type_mask: Mask::all()
                & !Mask::POSITION_TARGET_TYPEMASK_Z_IGNORE
                & !Mask::POSITION_TARGET_TYPEMASK_FORCE_SET,
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_GLOBAL,
            ..Default::default()
        });
    }
    let (x, y, psi) = frame.to_ned(r);
    // The reference's velocity turned from the run's frame into NED.
    let (s, c) = frame.dpsi().sin_cos();
    let v = &sample.eta_dot;
    let (vx, vy) = (c * v[0] + s * v[1], -s * v[0] + c * v[1]);
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms,
        x: x as f32,
        y: y as f32,
        z: r[2] as f32,
        vx: vx as f32,
        vy: vy as f32,
        vz: v[2] as f32,
        yaw: psi as f32,
        type_mask: Mask::POSITION_TARGET_TYPEMASK_AX_IGNORE
            | Mask::POSITION_TARGET_TYPEMASK_AY_IGNORE
            | Mask::POSITION_TARGET_TYPEMASK_AZ_IGNORE
            | Mask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}
