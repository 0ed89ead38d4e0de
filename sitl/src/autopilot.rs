//! What `auv sitl` emulates of ArduSub: arming, modes, pilot input and its failsafe, the
//! message intervals, the mixer. Pure: messages and the time in, replies and motor pulses
//! out. The sources it follows are named in [`auv_vehicle::ardusub`].

use auv_vehicle::ardusub::input::{axes_of_channels, manual_control_channels};
use auv_vehicle::ardusub::mixer::{pwms, DIRECTION_DEFAULT};
use auv_vehicle::ardusub::{mode, GCS_SYSID, PILOT_TIMEOUT_S, SPOOL_TIME_S};
use mavlink::dialects::ardupilotmega::{
    MavCmd, MavMessage, MavModeFlag, MavResult, AUTOPILOT_VERSION_DATA, COMMAND_ACK_DATA,
    COMMAND_LONG_DATA, GPS_GLOBAL_ORIGIN_DATA, TIMESYNC_DATA,
};
use mavlink::MavHeader;

use crate::params::Params;
pub use crate::params::{JS_GAIN_DEFAULT, LOOP_RATE_HZ, OVERRIDE_TIME_S};

/// Messages whose interval can be set, their default intervals (s; 0: off) and the
/// stream parameter (`MAV1_*`) that sets that default, as ArduSub's SERIAL0 has them
/// (measured on ArduSub's own SITL, 4.7.0-dev, `sub-6dof.parm`).
pub const STREAMS: [(u32, f64, &str); 10] = [
    (0, 1.0, ""),                     // HEARTBEAT, 1 Hz
    (30, 0.1, "MAV1_EXTRA1"),         // ATTITUDE, 10 Hz
    (31, 0.0, ""),                    // ATTITUDE_QUATERNION, in no default stream
    (32, 1.0 / 3.0, "MAV1_POSITION"), // LOCAL_POSITION_NED, 3 Hz
    (74, 0.1, "MAV1_EXTRA2"),         // VFR_HUD, 10 Hz
    (36, 0.5, "MAV1_RC_CHAN"),        // SERVO_OUTPUT_RAW, 2 Hz
    (33, 1.0 / 3.0, "MAV1_POSITION"), // GLOBAL_POSITION_INT, 3 Hz
    (178, 1.0 / 3.0, "MAV1_EXTRA3"),  // AHRS2, 3 Hz
    (137, 0.5, "MAV1_RAW_SENS"),      // SCALED_PRESSURE2 (the depth sensor), 2 Hz
    (1, 0.5, "MAV1_EXT_STAT"),        // SYS_STATUS, 2 Hz
];

/// The firmware it says it is (`AUTOPILOT_VERSION.flight_sw_version`): ArduSub 4.7.0-dev,
/// what its own SITL here reports.
pub const FIRMWARE: u32 = 0x0407_0000;

/// A `param_id` as a name (NUL padding off).
fn param_name(id: &mavlink::types::CharArray<16>) -> String {
    id.to_str().unwrap_or("").trim_end_matches('\0').to_string()
}

/// The shortest interval `SET_MESSAGE_INTERVAL` accepts (us): 80 % of the loop rate
/// (`GCS_Common.cpp`), 3125 us at 400 Hz; shorter is DENIED.
pub fn shortest_interval_us() -> f64 {
    1e6 / (0.8 * LOOP_RATE_HZ)
}

/// A parameter that must be a whole number (a mode, a message id): `None` for NaN,
/// negative, fractional or beyond `u32`.
fn whole(p: f32) -> Option<u32> {
    (p.is_finite() && p >= 0.0 && p.fract() == 0.0 && f64::from(p) <= f64::from(u32::MAX))
        .then(|| p as u32)
}

#[derive(Clone, Debug)]
pub struct Autopilot {
    pub sysid: u8,
    pub armed: bool,
    pub mode: u32,
    armed_at: f64,
    /// RC channels 1-8: the pulse, and when its override was last set (None: released).
    channels: [(u16, Option<f64>); 8],
    last_pilot_input: Option<f64>,
    /// The pilot-input failsafe has acted (until the next pilot input).
    pub failsafe: bool,
    /// Per stream: its interval (s, 0 off) and when it is next due.
    pub streams: [(u32, f64, f64); STREAMS.len()],
    /// Pilot input accepted, and messages ignored (another system, another target).
    pub pilot_inputs: u64,
    pub ignored: u64,
    /// A line for `STATUSTEXT`, when something happened.
    pub text: Option<String>,
    /// `FS_PILOT_TIMEOUT` (s, 0.1 to 3; ArduSub's default 3).
    pub pilot_timeout_s: f64,
    /// A heartbeat was asked for (`MAV_CMD_REQUEST_MESSAGE`).
    pub heartbeat_now: bool,
    /// Armed at boot by a pilot, who hands over to whoever sends pilot input next.
    armed_by_pilot: bool,
    /// `MOT_SPOOL_TIME`: neutral this long after arming (0 in lockstep).
    pub spool_time_s: f64,
    /// The parameters it answers for ([`crate::params`]).
    pub params: Params,
    /// The EKF has an origin and a position (`auv sitl --ekf-delay` is over): what a
    /// request for `GPS_GLOBAL_ORIGIN` or `LOCAL_POSITION_NED` is answered with.
    pub origin: bool,
    /// Arm commands refused (sticks off centre).
    pub arm_refused: u64,
}

impl Autopilot {
    pub fn new(sysid: u8) -> Self {
        Self {
            sysid,
            armed: false,
            // ArduSub boots in MANUAL (`init_joystick`).
            mode: mode::MANUAL,
            armed_at: 0.0,
            channels: [(1500, None); 8],
            last_pilot_input: None,
            failsafe: false,
            streams: STREAMS.map(|(id, dt, _)| (id, dt, 0.0)),
            pilot_inputs: 0,
            ignored: 0,
            text: None,
            pilot_timeout_s: PILOT_TIMEOUT_S,
            heartbeat_now: false,
            armed_by_pilot: false,
            spool_time_s: SPOOL_TIME_S,
            params: Params::default(),
            origin: false,
            arm_refused: 0,
        }
    }

    /// A parameter's value, if it answers for it.
    pub fn param(&self, name: &str) -> Option<f32> {
        self.params.get(name)
    }

    /// Set a parameter it knows; a stream parameter (`MAV1_*`, Hz) sets the default rate
    /// of its streams at once (ArduSub takes it on a reboot; `auv sitl` needs none), and
    /// `FS_PILOT_TIMEOUT` the failsafe's timeout (0.1 to 3 s, ArduSub's range).
    pub fn set_param(&mut self, name: &str, value: f32) -> bool {
        if !value.is_finite() {
            return false;
        }
        if name.starts_with("MAV1_") {
            if !(0.0..=50.0 * LOOP_RATE_HZ as f32).contains(&value) {
                return false;
            }
        }
        if name == "FS_PILOT_TIMEOUT" && !(0.1..=3.0).contains(&value) {
            return false;
        }
        if !self.params.set(name, value) {
            return false;
        }
        self.took(name, value);
        true
    }

    /// What a parameter's new value does at once.
    fn took(&mut self, name: &str, value: f32) {
        if name.starts_with("MAV1_") {
            let hz = f64::from(value).min(LOOP_RATE_HZ);
            for (j, (_, _, p)) in STREAMS.iter().enumerate() {
                if *p == name {
                    self.streams[j].1 = if hz > 0.0 { 1.0 / hz } else { 0.0 };
                }
            }
        }
        if name == "FS_PILOT_TIMEOUT" {
            self.pilot_timeout_s = f64::from(value);
        }
    }

    /// `--param NAME=VALUE` at boot: set, or added when it does not have it.
    pub fn boot_param(&mut self, name: &str, value: f32) -> bool {
        if self.params.get(name).is_some() {
            return self.set_param(name, value);
        }
        self.params.set_or_add(name, value)
    }

    /// `MAV_GCS_SYSID`: the only system whose pilot input is taken.
    fn gcs_sysid(&self) -> u32 {
        self.param("MAV_GCS_SYSID")
            .filter(|v| (1.0..=255.0).contains(v))
            .map_or(u32::from(GCS_SYSID), |v| v as u32)
    }

    /// `RC_OVERRIDE_TIME` (s): 0 takes no override, negative never lets one lapse.
    fn override_time_s(&self) -> f64 {
        self.param("RC_OVERRIDE_TIME")
            .map_or(OVERRIDE_TIME_S, f64::from)
    }

    /// `AP_Arming::rc_arm_checks`: roll, pitch and yaw must be centred to arm.
    fn sticks_off_centre(&self) -> Option<&'static str> {
        // Channels (0-based): roll RC2, pitch RC1, yaw RC4.
        [(1, "Roll (RC2)"), (0, "Pitch (RC1)"), (3, "Yaw (RC4)")]
            .into_iter()
            .find(|(c, _)| self.channels[*c].0 != 1500)
            .map(|(_, name)| name)
    }

    /// Armed in MANUAL from the start, as if a pilot had armed it (`auv sitl --armed`).
    pub fn armed_at_boot(mut self) -> Self {
        self.armed = true;
        self.armed_at = -SPOOL_TIME_S;
        self.armed_by_pilot = true;
        self
    }

    fn for_us(&self, target: u8) -> bool {
        target == self.sysid || target == 0
    }

    fn pilot_input(&mut self, now: f64) {
        self.last_pilot_input = Some(now);
        self.pilot_inputs += 1;
        self.failsafe = false;
    }

    /// One received message; `reply` gets what ArduSub would answer.
    pub fn handle(
        &mut self,
        header: &MavHeader,
        msg: &MavMessage,
        now: f64,
        now_ns: i64,
        reply: &mut impl FnMut(MavMessage),
    ) {
        let from_gcs = header.system_id == self.gcs_sysid();
        match msg {
            // `GCS_MAVLink_Sub.cpp`: from MAV_GCS_SYSID only, `target` our system id.
            MavMessage::MANUAL_CONTROL(m) if from_gcs && m.target == self.sysid => {
                let ch =
                    manual_control_channels(m.x, m.y, m.z, m.r, m.s, m.t, JS_GAIN_DEFAULT, 1.0);
                for (c, p) in ch.into_iter().enumerate() {
                    self.channels[c] = (p, Some(now));
                }
                self.pilot_input(now);
            }
            MavMessage::RC_CHANNELS_OVERRIDE(o)
                if from_gcs && self.for_us(o.target_system) && self.override_time_s() != 0.0 =>
            {
                let raw = [
                    o.chan1_raw,
                    o.chan2_raw,
                    o.chan3_raw,
                    o.chan4_raw,
                    o.chan5_raw,
                    o.chan6_raw,
                    o.chan7_raw,
                    o.chan8_raw,
                ];
                for (c, p) in raw.into_iter().enumerate() {
                    match p {
                        u16::MAX => {}
                        0 => self.channels[c] = (1500, None),
                        p => self.channels[c] = (p.clamp(800, 2200), Some(now)),
                    }
                }
                self.pilot_input(now);
            }
            MavMessage::COMMAND_LONG(c) if self.for_us(c.target_system) => {
                let result = self.command(c, now);
                if c.command == MavCmd::MAV_CMD_REQUEST_MESSAGE
                    && result == MavResult::MAV_RESULT_ACCEPTED
                {
                    if let Some(m) = self.requested(c.param1) {
                        reply(m);
                    }
                }
                reply(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                    command: c.command,
                    result,
                    target_system: header.system_id as u8,
                    target_component: header.component_id,
                    ..Default::default()
                }));
            }
            #[allow(deprecated)]
            MavMessage::SET_MODE(m) if self.for_us(m.target_system) => {
                if m.base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
                    && mode::name(m.custom_mode) != "unknown"
                {
                    self.mode = m.custom_mode;
                }
            }
            MavMessage::TIMESYNC(t) if t.tc1 == 0 => reply(MavMessage::TIMESYNC(TIMESYNC_DATA {
                tc1: now_ns,
                ts1: t.ts1,
                ..Default::default()
            })),
            MavMessage::PARAM_REQUEST_LIST(r) if self.for_us(r.target_system) => {
                self.params.start_list();
            }
            MavMessage::PARAM_REQUEST_READ(r) if self.for_us(r.target_system) => {
                match self.params.read(&param_name(&r.param_id), r.param_index) {
                    Some(v) => reply(v),
                    None => self.ignored += 1,
                }
            }
            // Answered with the value it has after the set (the old one if refused).
            MavMessage::PARAM_SET(p) if from_gcs && self.for_us(p.target_system) => {
                let id = param_name(&p.param_id);
                self.set_param(&id, p.param_value);
                match self.params.by_name(&id) {
                    Some(v) => reply(v),
                    None => self.ignored += 1,
                }
            }
            MavMessage::HEARTBEAT(_) | MavMessage::TIMESYNC(_) => {}
            _ => self.ignored += 1,
        }
    }

    /// What `MAV_CMD_REQUEST_MESSAGE` of `id` is answered with besides its ack (the
    /// heartbeat and the position go out with the next loop).
    fn requested(&self, id: f32) -> Option<MavMessage> {
        match id {
            148.0 => Some(MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
                flight_sw_version: FIRMWARE,
                flight_custom_version: *b"auvsitl\0",
                ..Default::default()
            })),
            49.0 => Some(MavMessage::GPS_GLOBAL_ORIGIN(GPS_GLOBAL_ORIGIN_DATA {
                latitude: -353_632_610,
                longitude: 1_491_652_300,
                ..Default::default()
            })),
            _ => None,
        }
    }

    fn command(&mut self, c: &COMMAND_LONG_DATA, now: f64) -> MavResult {
        match c.command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => match c.param1 {
                p if p == 1.0 => {
                    let forced = c.param2 == auv_vehicle::ardusub::FORCE_ARM_DISARM;
                    if let (false, false, Some(stick)) =
                        (self.armed, forced, self.sticks_off_centre())
                    {
                        self.arm_refused += 1;
                        self.text = Some(format!("Arm: {stick} is not neutral"));
                        return MavResult::MAV_RESULT_FAILED;
                    }
                    if !self.armed {
                        self.armed = true;
                        self.armed_at = now;
                        self.text = Some("Arming motors".into());
                    }
                    MavResult::MAV_RESULT_ACCEPTED
                }
                p if p == 0.0 => {
                    if self.armed {
                        self.armed = false;
                        self.text = Some("Disarming motors".into());
                    }
                    MavResult::MAV_RESULT_ACCEPTED
                }
                _ => MavResult::MAV_RESULT_UNSUPPORTED,
            },
            // `MAV_CMD_REQUEST_MESSAGE` of a heartbeat (param1 0): sent with the next loop.
            MavCmd::MAV_CMD_REQUEST_MESSAGE if c.param1 == 0.0 => {
                self.heartbeat_now = true;
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE if c.param1 == 148.0 => MavResult::MAV_RESULT_ACCEPTED,
            // The origin and the position only once the estimate has them (ArduSub: no
            // origin, no answer but the ack's).
            MavCmd::MAV_CMD_REQUEST_MESSAGE if c.param1 == 49.0 || c.param1 == 32.0 => {
                if !self.origin {
                    return MavResult::MAV_RESULT_FAILED;
                }
                if c.param1 == 32.0 {
                    if let Some(i) = self.streams.iter().position(|s| s.0 == 32) {
                        self.streams[i].2 = now;
                    }
                }
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_DO_SET_MODE => {
                let (Some(base), Some(m)) = (whole(c.param1), whole(c.param2)) else {
                    return MavResult::MAV_RESULT_DENIED;
                };
                if base & 1 == 0 {
                    MavResult::MAV_RESULT_DENIED
                } else if mode::name(m) == "unknown" {
                    MavResult::MAV_RESULT_FAILED
                } else {
                    self.mode = m;
                    MavResult::MAV_RESULT_ACCEPTED
                }
            }
            // `GCS_Common.cpp`: param1 the id, param2 the interval (us; 0 default, -1 off).
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let Some(id) = whole(c.param1) else {
                    return MavResult::MAV_RESULT_DENIED;
                };
                let us = c.param2;
                let Some(i) = self.streams.iter().position(|s| s.0 == id) else {
                    return MavResult::MAV_RESULT_DENIED;
                };
                if c.param3 != 0.0 || !us.is_finite() || (us < 0.0 && us != -1.0) {
                    return MavResult::MAV_RESULT_DENIED;
                }
                if us > 0.0 && f64::from(us) < shortest_interval_us() {
                    self.text = Some(format!(
                        "Requested rate for message ID {id} too fast. Increase SCHED_LOOP_RATE"
                    ));
                    return MavResult::MAV_RESULT_DENIED;
                }
                self.streams[i].1 = match us {
                    u if u == -1.0 => 0.0,
                    u if u == 0.0 => STREAMS[i].1,
                    u => (f64::from(u) * 1e-6).clamp(1e-3, 60.0),
                };
                self.streams[i].2 = now;
                MavResult::MAV_RESULT_ACCEPTED
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }

    /// ArduSub's loop at `now`: the override timeouts, the pilot-input failsafe
    /// (`failsafe.cpp`: neutral and disarm after `FS_PILOT_TIMEOUT`), and the motor pulses
    /// (1500 disarmed, spooling up, or in a mode this simulation does not fly).
    pub fn update(&mut self, now: f64) -> [u16; 8] {
        let lapse = self.override_time_s();
        for c in self.channels.iter_mut() {
            if lapse > 0.0 && c.1.is_some_and(|t| now - t > lapse) {
                *c = (1500, None);
            }
        }
        let lost = match self.last_pilot_input {
            Some(t) => now - t >= self.pilot_timeout_s,
            // Armed by a pilot at boot (`--armed`): the clock starts with the first input.
            None => !self.armed_by_pilot,
        };
        // `FS_PILOT_INPUT`: 2 neutral and disarm, 1 warn only, 0 off.
        let action = self.param("FS_PILOT_INPUT").unwrap_or(2.0);
        if self.armed && lost && now - self.armed_at >= self.pilot_timeout_s && !self.failsafe {
            if action == 2.0 {
                self.channels = [(1500, None); 8];
                self.armed = false;
            }
            if action != 0.0 {
                self.failsafe = true;
                self.text = Some("Lost manual control".into());
            }
        }
        if !self.armed || self.mode != mode::MANUAL || now - self.armed_at < self.spool_time_s {
            return [1500; 8];
        }
        let six: [u16; 6] = std::array::from_fn(|i| self.channels[i].0);
        pwms(&axes_of_channels(&six), &DIRECTION_DEFAULT)
    }

    /// `base_mode` as ArduSub sends it: 81 disarmed, 209 armed.
    pub fn base_mode(&self) -> MavModeFlag {
        let mut m = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED;
        if self.armed {
            m |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{MANUAL_CONTROL_DATA, RC_CHANNELS_OVERRIDE_DATA};

    fn gcs() -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 0,
        }
    }

    fn arm(ap: &mut Autopilot, now: f64) {
        let c = COMMAND_LONG_DATA {
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            param1: 1.0,
            target_system: 1,
            ..Default::default()
        };
        let mut acks = Vec::new();
        ap.handle(&gcs(), &MavMessage::COMMAND_LONG(c), now, 0, &mut |m| {
            acks.push(m)
        });
        assert!(
            matches!(&acks[0], MavMessage::COMMAND_ACK(a) if a.result == MavResult::MAV_RESULT_ACCEPTED)
        );
    }

    #[test]
    fn pilot_input_from_another_system_is_ignored() {
        let mut ap = Autopilot::new(1);
        arm(&mut ap, 0.0);
        let o = MavMessage::RC_CHANNELS_OVERRIDE(RC_CHANNELS_OVERRIDE_DATA {
            chan5_raw: 1700,
            target_system: 1,
            ..Default::default()
        });
        let other = MavHeader {
            system_id: 42,
            ..gcs()
        };
        ap.handle(&other, &o, 1.0, 0, &mut |_| {});
        assert_eq!(ap.update(1.0), [1500; 8]);
        assert_eq!((ap.pilot_inputs, ap.ignored), (0, 1));
        ap.handle(&gcs(), &o, 1.0, 0, &mut |_| {});
        assert_eq!(ap.update(1.0)[..4], [1300, 1300, 1700, 1700]);
    }

    #[test]
    fn manual_control_goes_through_the_joystick_gain() {
        let mut ap = Autopilot::new(1);
        arm(&mut ap, 0.0);
        let m = MavMessage::MANUAL_CONTROL(MANUAL_CONTROL_DATA {
            x: 1000,
            z: 500,
            target: 1,
            ..Default::default()
        });
        ap.handle(&gcs(), &m, 1.0, 0, &mut |_| {});
        // forward channel 1700 at gain 0.5: forward 0.5, motors 1-4 at -+0.5.
        assert_eq!(ap.update(1.0)[..4], [1300, 1300, 1700, 1700]);
    }

    #[test]
    fn the_pilot_input_failsafe_neutralises_and_disarms_after_three_seconds() {
        let mut ap = Autopilot::new(1);
        arm(&mut ap, 0.0);
        let o = MavMessage::RC_CHANNELS_OVERRIDE(RC_CHANNELS_OVERRIDE_DATA {
            chan5_raw: 1700,
            chan1_raw: u16::MAX,
            target_system: 1,
            ..Default::default()
        });
        ap.handle(&gcs(), &o, 1.0, 0, &mut |_| {});
        assert_ne!(ap.update(3.9), [1500; 8]);
        assert!(ap.armed);
        assert_eq!(ap.update(4.0), [1500; 8]);
        assert!(!ap.armed && ap.failsafe);
    }

    #[test]
    fn the_motors_stay_neutral_while_spooling_up_and_disarmed() {
        let mut ap = Autopilot::new(1);
        let o = MavMessage::RC_CHANNELS_OVERRIDE(RC_CHANNELS_OVERRIDE_DATA {
            chan5_raw: 1700,
            target_system: 1,
            ..Default::default()
        });
        ap.handle(&gcs(), &o, 0.0, 0, &mut |_| {});
        assert_eq!(ap.update(0.1), [1500; 8]);
        arm(&mut ap, 0.2);
        assert_eq!(ap.update(0.5), [1500; 8]);
        assert_ne!(ap.update(0.75), [1500; 8]);
    }
}
