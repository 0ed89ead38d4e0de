//! What `auv run` is asked to do: a plain plan (no command-line type), and how long its
//! services may take to be ready.

use std::path::PathBuf;
use std::time::Duration;

use auv_shared::runtime::clock::ClockMode;
use auv_shared::scenario::{Restart, Scenario};

/// How long the services may take to be ready: 30 s, and on a vehicle run as long again
/// as the vehicle service may wait for ArduSub's estimate, and its checks.
pub(crate) fn ready_within(plan: &RunPlan) -> Duration {
    Duration::from_secs(30)
        + plan.vehicle_link.as_ref().map_or(Duration::ZERO, |v| {
            Duration::from_secs_f64(v.position_wait_s) + Duration::from_secs(15)
        })
}

/// `--vehicle-link`: the vehicle service in the plant's place.
#[derive(Clone, Debug)]
pub struct VehicleLink {
    pub url: String,
    /// `--arm`.
    pub arm: bool,
    /// `--position-wait` (s).
    pub position_wait_s: f64,
    /// Not `--skip-preflight`: the vehicle service checks the vehicle's parameters first.
    pub preflight: bool,
    /// `--vehicle-link-key` (and `--setup-signing`): MAVLink 2 signing on the link.
    pub key: Option<std::path::PathBuf>,
    pub setup_signing: bool,
}

pub struct RunPlan {
    /// What to pass as `--scenario` to the services (a built-in name or a path).
    pub scenario_arg: String,
    pub scenario: Scenario,
    pub duration_override: Option<f64>,
    /// `--ramp` (or a vehicle run's default), passed on to the services.
    pub ramp_override: Option<f64>,
    /// `--controller`, passed on to the services.
    pub controller_override: Option<String>,
    pub clock: ClockMode,
    pub out: PathBuf,
    pub grace: Duration,
    /// Start the Zenoh bridge with these options (None: no bridge).
    pub bridge: Option<auv_bridge::options::Overrides>,
    /// Replace an earlier run's files in `out`.
    pub overwrite: bool,
    /// A run with more ticks than this fraction without an admitted command (failsafe or
    /// refused) exits with [`EXIT_DEGRADED`].
    pub max_no_command: f64,
    /// `--restart`: one policy for every service, over `[supervision]`.
    pub restart: Option<Restart>,
    /// `--fault` specs, passed on to every service (each takes its own).
    pub cli_faults: Vec<String>,
    /// Lockstep: hold PM QoS while the run lasts (`--no-pm-qos` clears it).
    pub pm_qos: bool,
    /// `--rt`: the real time every 1 kHz service insists on.
    pub rt: auv_shared::runtime::rt_setup::RtPolicy,
    /// `--vehicle-link URL` (and `--arm`): the plant's place is the vehicle service's.
    pub vehicle_link: Option<VehicleLink>,
}
