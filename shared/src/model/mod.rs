//! BlueROV2 6-DOF model (sheet sec. 2; Fossen 2011/2021), one textbook object per file.

pub mod coriolis;
pub mod current;
pub mod damping;
pub mod dynamics;
pub mod kinematics;
pub mod mass;
pub mod params;
pub mod restoring;

pub use coriolis::{coriolis, skew};
pub use current::{Current, CurrentAt};
pub use damping::damping;
pub use dynamics::{Model, SingularMass};
pub use kinematics::{attitude_transform, jacobian, jacobian_dot, rotation, Singularity};
pub use mass::{added_mass, mass_matrix, rigid_body_mass};
pub use params::VehicleParams;
pub use restoring::restoring;
