//! Scenarios: TOML files in `deploy/scenarios/`, loadable by name (built in) or by path.
//!
//! A scenario declares the vehicle, the actuator limits, the controller and its gains, the
//! disturbance, the reference, the duration, the evaluation scheme and the runtime options.

mod environment;
mod error;
mod load;
mod schema;
pub mod study;
mod validate;

pub use environment::{CurrentSection, SensorsSection};
pub use error::ScenarioError;
pub use load::{builtin_names, load, load_with_source, parse, revalidate, Source};
pub use schema::*;
pub use validate::{check_duration, MAX_DURATION_S};
