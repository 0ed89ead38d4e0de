//! One iceoryx2 service-name scheme: `auv/v<layout>/<vehicle_id>/<topic>`, so two vehicles
//! can share a machine and a layout change opens different services.

use crate::messages::LAYOUT_VERSION;

/// A vehicle id names shared memory, lock files and key files: 1-32 characters of
/// `[A-Za-z0-9_-]` (the one rule for `runtime.vehicle_id`, `--vehicle` and `auv keygen`).
pub fn is_vehicle_id(v: &str) -> bool {
    !v.is_empty()
        && v.len() <= 32
        && v.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

#[derive(Clone, Debug)]
pub struct Topics {
    prefix: String,
}

impl Topics {
    pub fn new(vehicle_id: &str) -> Self {
        Self {
            prefix: format!("auv/v{LAYOUT_VERSION}/{vehicle_id}"),
        }
    }

    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    pub fn topic(&self, name: &str) -> String {
        format!("{}/{name}", self.prefix)
    }

    /// The event service that announces new samples of `name`.
    pub fn event(&self, name: &str) -> String {
        format!("{}/{name}.event", self.prefix)
    }

    /// Node names: `auv-<vehicle_id>-<service>`.
    pub fn node_name(vehicle_id: &str, service: &str) -> String {
        format!("auv-{vehicle_id}-{service}")
    }
}

pub const STATE: &str = "state";
pub const COMMAND: &str = "command";
pub const DISTURBANCE: &str = "disturbance";
pub const TELEMETRY: &str = "telemetry";
pub const HEARTBEAT: &str = "heartbeat";
pub const CONTROL: &str = "control";
pub const PROGRESS: &str = "progress";
/// From the supervisor to a restarted service: where the run was (see `messages::Resume`).
pub const RESUME: &str = "resume";
/// From the vehicle service (a vehicle run): what the vehicle says of itself, 10 Hz.
pub const VEHICLE: &str = "vehicle";
