//! Faults injected on purpose (issue 8): the schedule ([`spec`]) and what a service's tick
//! loop does with its part of it ([`inject`]). The supervisor's part (signals, restarts,
//! the report) is in the `auv` crate's supervisor.

pub mod inject;
pub mod spec;

pub use inject::{Active, Faultable, Injector};
pub use spec::{parse_time, resolve_all, Fault, FaultAction, FaultSpec};
