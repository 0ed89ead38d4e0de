//! ArduSub as this service meets it: its modes and ids, its input scaling ([`input`]), its
//! 6-DOF mixer ([`mixer`]), and the inverse of both, a wrench to the six axis inputs
//! ([`wrench`]).
//!
//! Read in ArduPilot's source (master of 2025-07, ArduSub 4.7.0-dev, and the 4.5 line that
//! BlueOS ships where it differs): `ArduSub/GCS_MAVLink_Sub.cpp`, `ArduSub/joystick.cpp`,
//! `ArduSub/mode_manual.cpp`, `ArduSub/radio.cpp`, `ArduSub/failsafe.cpp`,
//! `libraries/AP_Motors/AP_Motors6DOF.cpp`, `libraries/GCS_MAVLink/GCS_Common.cpp`.

pub mod input;
pub mod mixer;
pub mod wrench;

/// ArduSub's custom modes (`ArduSub/mode.h`).
pub mod mode {
    pub const STABILIZE: u32 = 0;
    pub const ACRO: u32 = 1;
    pub const ALT_HOLD: u32 = 2;
    pub const AUTO: u32 = 3;
    pub const GUIDED: u32 = 4;
    pub const CIRCLE: u32 = 7;
    pub const SURFACE: u32 = 9;
    pub const POSHOLD: u32 = 16;
    /// The six axes go straight to the mixer, no rate controller (`mode_manual.cpp`).
    pub const MANUAL: u32 = 19;
    pub const MOTOR_DETECT: u32 = 20;
    pub const SURFTRAK: u32 = 21;

    pub fn name(m: u32) -> &'static str {
        match m {
            STABILIZE => "STABILIZE",
            ACRO => "ACRO",
            ALT_HOLD => "ALT_HOLD",
            AUTO => "AUTO",
            GUIDED => "GUIDED",
            CIRCLE => "CIRCLE",
            SURFACE => "SURFACE",
            POSHOLD => "POSHOLD",
            MANUAL => "MANUAL",
            MOTOR_DETECT => "MOTOR_DETECT",
            SURFTRAK => "SURFTRAK",
            _ => "unknown",
        }
    }
}

/// The ground station's system id ArduSub accepts pilot input from (`MAV_GCS_SYSID`,
/// `SYSID_MYGCS` before 4.7; default 255).
pub const GCS_SYSID: u8 = 255;
/// Our component id: a companion computer's onboard controller.
pub const OUR_COMPID: u8 = 191;
/// ArduSub's own default system id (`MAV_SYSID`, `SYSID_THISMAV`) and component.
pub const VEHICLE_SYSID: u8 = 1;
pub const VEHICLE_COMPID: u8 = 1;

/// `COMMAND_LONG` param2 that forces an arm or a disarm past the checks
/// (`GCS.h`, `magic_force_arm_disarm_value`).
pub const FORCE_ARM_DISARM: f32 = 21196.0;

/// ArduSub's pilot-input failsafe timeout (`FS_PILOT_TIMEOUT`, default 3 s): without
/// `MANUAL_CONTROL` or `RC_CHANNELS_OVERRIDE` this long it neutralises and disarms.
pub const PILOT_TIMEOUT_S: f64 = 3.0;

/// Time from arming to full output (`MOT_SPOOL_TIME` 0.5 s): the motors sit at 1500 us.
pub const SPOOL_TIME_S: f64 = 0.5;

/// Our heartbeat: an onboard controller, no autopilot, active (what ArduSub's GCS
/// failsafe counts as the ground station's, from [`GCS_SYSID`]).
pub fn gcs_heartbeat() -> mavlink::dialects::ardupilotmega::MavMessage {
    use mavlink::dialects::ardupilotmega::{
        MavAutopilot, MavMessage, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}
