//! The BlueROV2 Heavy's actuators: eight T200 thrusters in the vectored 6-DOF frame.
//!
//! - [`heavy`]: where the thrusters are and which way they push, and the 6x8
//!   configuration matrix `B` with `tau = B f`.
//! - [`t200`]: the T200's thrust limits (Blue Robotics' performance data at 16 V).
//! - [`allocate`]: from a commanded `tau` to eight thrusts within their limits, and what
//!   happens when `tau` is not attainable.
//! - [`dynamics`]: one thruster's response, first-order or the T200's identified model.
//! - [`lag`]: the thrusters' response: dead band, dynamics, rate limit.
//! - [`model`]: the scenario's choice (`[actuator] model`), the box or the Heavy, as one
//!   type that the controller and the plant share.
//!
//! Everything here is plain data and arithmetic on fixed-size matrices: no heap, no I/O,
//! so it runs on the 1 kHz tick path.

pub mod allocate;
pub mod dynamics;
pub mod heavy;
pub mod lag;
pub mod model;
pub mod t200;

use nalgebra::{SMatrix, SVector};

/// Number of thrusters of the Heavy frame.
pub const N_THRUSTERS: usize = 8;

pub type Vector8 = SVector<f64, N_THRUSTERS>;
pub type Matrix6x8 = SMatrix<f64, 6, N_THRUSTERS>;
pub type Matrix8x6 = SMatrix<f64, N_THRUSTERS, 6>;

pub use allocate::{Allocation, Allocator};
pub use dynamics::Dynamics;
pub use lag::ThrusterLag;
pub use model::Actuator;
