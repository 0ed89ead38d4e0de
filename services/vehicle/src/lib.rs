//! The vehicle service: a real BlueROV2 Heavy, flown by ArduSub, in the plant's place on
//! the bus. The controller, recorder, bridge and fault injection work unchanged on top of
//! it.
//!
//! A crate of its own because it is the one part of the stack that talks to hardware
//! through a protocol of someone else's (MAVLink), and `auv sitl` reuses its ArduSub
//! model from the other side.
//!
//! - [`link`]: MAVLink URLs, transports and checked framing (counted, never panicking).
//! - [`ardusub`]: ArduSub's input scaling and 6-DOF mixer, and their inverse.
//! - [`estimate`]: ArduSub's estimate as `x = (eta, nu)`.
//! - [`frame`]: the run's frame: the vehicle's start is the scenario's initial pose.
//! - [`preflight`]: the vehicle's parameters and state checked before anything is armed.
//! - [`watchdog`]: what is sent when the commands stop.
//! - [`service`]: the process (1 kHz tick, 400 Hz link).

pub mod ardusub;
pub mod estimate;
pub mod frame;
pub mod link;
pub mod preflight;
pub mod service;
pub mod watchdog;
pub use mavlink;
