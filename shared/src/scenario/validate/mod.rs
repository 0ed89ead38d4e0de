//! Checks that serde cannot express: every number finite and in a physical range, the
//! sections a `kind` requires, and a mass matrix the model can invert. What passes here
//! cannot crash a run or mislead its report; the first failure is the error.
//!
//! | key | accepted |
//! |---|---|
//! | `name` | 1-100 characters, no `/`, `\`, control characters, not `.` or `..` (it names the run directory) |
//! | `duration_s`, `--duration` | 0.001 s (one tick) <= d <= 1e6 s |
//! | `vehicle.m` | 0 < m <= 1e4 kg |
//! | `vehicle.W`, `vehicle.B` | 0 < W, B <= 1e6 N |
//! | `vehicle.inertia` | 0 < I <= 1e4 kg m^2 per axis |
//! | `vehicle.z_g` | \|z_g\| <= 10 m, and `M_RB` positive definite (I_x, I_y > m z_g^2) |
//! | `vehicle.added_mass` | \|X_udot\| ... <= 1e5, and `M = M_RB + M_A` symmetric positive definite (Cholesky) |
//! | `vehicle.linear_damping`, `vehicle.quadratic_damping` | -1e5 <= coefficient <= 0 (SNAME sign: `D(nu)` >= 0) |
//! | `actuator.tau_max` | 0 < limit <= 1e6 N, N m |
//! | `actuator.model` | `"box"` or `"heavy-t200"` (the Heavy: `evaluation = "tick"`, `limit = true`) |
//! | `actuator.forward_max_n`, `reverse_max_n` | 0 < thrust <= 1e4 N |
//! | `actuator.dynamics` | `"first-order"` or `"t200"` |
//! | `actuator.time_constant_s` / `time_scale` / `deadband_n` / `rate_max_n_per_s` | 0 to 10 s / 0.1 <= scale <= 100 / 0 to the smaller thrust limit / 0 < rate <= 1e9 N/s |
//! | `current.velocity`, `current.amplitude` | \|v\| <= 10 m/s per axis |
//! | `current.period_s` | 1 to 1e6 s |
//! | `sensors.*_noise_std`, `sensors.*_bias` | 0 <= std <= 100, \|bias\| <= 100 (m, rad, m/s, rad/s) |
//! | `sensors.*_rate_hz` | 0.001 to 1000 Hz (rounded to whole ticks); noisy sensors need `evaluation = "tick"` |
//! | `controller.*` gain vectors | 0 <= k <= 1e9 |
//! | `controller.pid_ftsmc.alpha` / `gamma` / `eps` | 1 < alpha <= 10 / 0 < gamma < 1 / 0 < eps <= 1 |
//! | `controller.pid_ftsmc_robust.*` | gains as above, 1 < alpha < 2, 0 < gamma < 1; `e0` 0 to 100, `v_max` 0 to 1e3, `phi` 0 to 1e6 (all > 0); `observer` 0 to 500 rad/s; `s_dot_filter_s` 0 to 10 s; `lead_s` 0 to 1 s; `lead_filter_s` 0 < t <= 10 s |
//! | `disturbance.wrench` | \|w\| <= 1e6 N, N m |
//! | `reference.eta`, `reference.steps` poses, `initial.eta` | \|x\|, \|y\|, \|z\| <= 1e4 m, \|phi\| <= pi, \|theta\| < pi/2 (T(phi, theta) is singular at +-90 deg), \|psi\| <= 2 pi |
//! | `reference.ramp_s` | 0 to 3600 s (0: no ramp) |
//! | `reference.steps` | 1 to 16 of `[at_s, x, y, z, phi, theta, psi]`, `at_s` after the start and after the last step's ramp, at most 1e6 s |
//! | `initial.nu` | \|u\|, \|v\|, \|w\| <= 100 m/s, \|p\|, \|q\|, \|r\| <= 100 rad/s |
//! | `metrics.window_s` | 0 <= start < end <= 1e6 s |
//! | `metrics.settle_band` | 0 < band <= 1e3 (m or rad) |
//! | `runtime.vehicle_id` | 1-32 characters of `[A-Za-z0-9_-]` |
//! | `runtime.command_timeout_ms`, `runtime.state_timeout_ms` | 1 to 10000 ms |
//! | `runtime.fifo_priority` | 1 to 99 |
//! | `runtime.cpu` | a CPU of this machine: 0 <= cpu < `sysconf(_SC_NPROCESSORS_CONF)` |
//! | `runtime.phase_us.*` | < 1000 us (within the tick) |
//! | `runtime.cpu_dma_latency_us` | 0 to 10000 us |
//! | `runtime.start_timeout_s` | 0 <= s <= 1e6 (0: wait forever) |
//! | `bridge.rates.*` | 0 to 1000 Hz |
//! | `bridge.ros2.domain_id` / `rate` / `diagnostics_rate` | 0 to 232 / above 0, at most 1000 Hz / 0.1 to 100 Hz |
//! | `bridge.ros2.connect` | a Zenoh endpoint, `<protocol>/<address>:<port>` |
//! | `supervision.max_restarts` (and per service) | 0 to 1000 |
//! | `supervision.window_s` / `backoff_ms` | 0.001 to 1e6 s / 0 to 60000 ms |
//! | `[[fault]]` | a service and an action that applies to it, at a time before the end, a duration where one fits (see `auv run --help`) |
//! | `recording.formats` | at least one of `"csv"`, `"mcap"`, `"mcap-json"` (not both MCAPs), nothing else |
//!
//! Every comparison is NaN-safe (TOML accepts `nan` and `inf`), so every number above is
//! also finite.

mod check;
mod environment;
mod motion;
mod runtime;
mod vehicle;

use check::{fail, Check};

use super::schema::Scenario;
use crate::DT;

/// The longest run (s).
pub const MAX_DURATION_S: f64 = 1e6;

/// `duration_s` or `--duration`: at least one tick, at most [`MAX_DURATION_S`]. The
/// message says why not.
pub fn check_duration(seconds: f64) -> Result<(), String> {
    if seconds.is_finite() && (DT..=MAX_DURATION_S).contains(&seconds) {
        return Ok(());
    }
    let why = if seconds.is_finite() && seconds < DT {
        format!(" is shorter than one tick ({DT} s)")
    } else {
        String::new()
    };
    Err(format!(
        "{} s{why}: expected {DT} <= duration <= {MAX_DURATION_S:e} s",
        crate::fmt::num(seconds)
    ))
}

fn name(name: &str) -> Check {
    if name.is_empty()
        || name.chars().count() > 100
        || name == "."
        || name == ".."
        || name
            .chars()
            .any(|c| c == '/' || c == '\\' || c.is_control())
    {
        return fail(
            "name",
            "expected 1-100 characters without `/`, `\\` or control characters, not `.` or `..` (it names the run directory)",
        );
    }
    Ok(())
}

pub(super) fn validate(s: &Scenario) -> Check {
    name(&s.name)?;
    if let Err(message) = check_duration(s.duration_s) {
        return fail("duration_s", message);
    }
    vehicle::vehicle(&s.vehicle)?;
    motion::actuator(&s.actuator, s.evaluation)?;
    environment::current(&s.current)?;
    environment::sensors(&s.sensors, s.evaluation)?;
    motion::controller(&s.controller)?;
    motion::disturbance(&s.disturbance)?;
    motion::reference(&s.reference)?;
    motion::initial(&s.initial)?;
    motion::metrics(&s.metrics)?;
    runtime::runtime(&s.runtime)?;
    runtime::supervision(&s.supervision)?;
    runtime::faults(s)?;
    runtime::recording(&s.recording)?;
    runtime::bridge(&s.bridge)
}
