//! `auv sitl`: an ArduSub-compatible simulated BlueROV2 Heavy, so that the vehicle
//! service's whole path (MAVLink, ArduSub's scaling and mixer, the failsafes) runs on one
//! machine and in CI.
//!
//! A crate of its own: it is a vehicle, not a part of the stack. It answers what the
//! vehicle service and a ground station use: `HEARTBEAT` (a submarine, ArduPilot, mode,
//! armed), arm and disarm (`COMMAND_LONG`, `COMMAND_ACK`), `SET_MODE` and
//! `MAV_CMD_DO_SET_MODE`, `MANUAL_CONTROL` and `RC_CHANNELS_OVERRIDE` with ArduSub's
//! scaling and its 6-DOF mixer, `SERVO_OUTPUT_RAW`, the state messages at their requested
//! intervals, `TIMESYNC`, the pilot-input failsafe, its parameters (list, read, set) and
//! `AUTOPILOT_VERSION`. What it does not: ArduSub's other modes' controllers (in them the
//! motors are neutral), missions.
//!
//! - [`autopilot`]: the ArduSub behaviour, pure.
//! - [`run`]: the loop around our plant model.
//! - [`params`]: the parameter table, as ArduSub's own SITL has it.
//! - [`lockstep`]: stepped by the vehicle service, one tick per request.
//! - [`vehicle`]: what the vehicle does and sends each tick, for both.

pub mod autopilot;
pub mod lockstep;
pub mod params;
pub mod run;
pub mod vehicle;
