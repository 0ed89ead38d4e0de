//! Controllers: pure functions of the measured state and the reference (no IPC, no clock).
//!
//! - [`pid_ftsmc`]: PID on a fixed-time sliding surface, the paper's controller (sheet sec. 5),
//!   with per-axis clipping and conditional-integration anti-windup (sheet sec. 6).
//! - [`pid_ftsmc_robust`]: the same law made to fly lagging thrusters (docs/src/pid-ftsmc-robust.md).
//! - [`ctc`] and [`smc`]: the computed-torque and conventional SMC baselines (sheet sec. 7).
//!
//! Each tick is split into [`Controller::evaluate`] (no side effects: it can be re-run at
//! RK4 stages for the paper's stage scheme) and [`Controller::commit`] (the once-per-tick
//! update of the integrator states). [`service`] wraps them as a 1 kHz process;
//! [`measured`] takes what a vehicle does not measure on the reference.

pub mod ctc;
pub mod measured;
pub mod pid_ftsmc;
pub mod pid_ftsmc_robust;
pub mod service;
pub mod sig;
pub mod smc;
pub mod surface;
pub mod terms;
pub mod thrust_estimate;

use auv_shared::actuator::Actuator;
use auv_shared::model::{Model, Singularity};
use auv_shared::reference::RefSample;
use auv_shared::scenario::{ControllerKind, Scenario};
use auv_shared::{State, Vector6};

pub use ctc::Ctc;
pub use pid_ftsmc::PidFtsmc;
pub use pid_ftsmc_robust::PidFtsmcRobust;
pub use smc::Smc;

/// What one evaluation gives: the command and the telemetry behind it.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ControlOutput {
    /// The command, clipped to the actuator box or allocated to the thrusters (`B f`).
    pub tau: Vector6,
    /// Whether any axis was clipped, or the allocation scaled the command down (then
    /// PID-FTSMC integrates nothing this tick).
    pub saturated: bool,
    /// `e = eta - eta_ref`.
    pub e: Vector6,
    /// The sliding variable `s` (eq. 14; `e_dot + lambda e` for SMC; 0 for CTC).
    pub s: Vector6,
    /// `s_PID` (eq. 15; 0 for the baselines).
    pub s_pid: Vector6,
    /// The reaching term `u_r,k` used in this evaluation (eq. 26; 0 for the baselines).
    pub u_r: Vector6,
    /// The integral `I_k` used in this evaluation (eq. 26; 0 for the baselines).
    pub i: Vector6,
    /// The law's own states after this tick, where `I`, `u_r` and `s` do not say them all
    /// (the lag-robust law; zero for the others): what a warm restart resumes.
    pub law: LawState,
}

/// A law's states as plain numbers ([`ControlOutput::law`]; the command carries them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawState(pub [f64; LawState::LEN]);

impl LawState {
    pub const LEN: usize = auv_shared::messages::LAW_STATE_LEN;
}

impl Default for LawState {
    fn default() -> Self {
        LawState([0.0; Self::LEN])
    }
}

/// Why no command could be computed.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum ControlError {
    #[error(transparent)]
    Singular(#[from] Singularity),
    #[error("the command is not finite: the state or the gains are out of range")]
    NonFinite,
}

pub trait Controller {
    /// `tau_k` from the state `x` (at `t_k`, or at an RK4 stage) and the reference, with the
    /// integrator states held. No side effects.
    fn evaluate(&self, x: &State, r: &RefSample) -> Result<ControlOutput, ControlError>;
    /// Advance the integrator states once per tick with this tick's evaluation.
    fn commit(&mut self, out: &ControlOutput);
    /// The last tick was not committed, or ticks were skipped (a controller process that
    /// fell behind takes the newest state): forget what spans ticks (the measured `s_dot`).
    fn skipped(&mut self) {}
    /// The integrator states to zero (a `reset` fault; a cold restart starts there).
    fn reset(&mut self) {}
    /// A warm restart: the states as they were after the tick whose evaluation was `last`
    /// was committed (what the controller published as telemetry), so the next tick is the
    /// one the dead process would have computed.
    fn resume(&mut self, _last: &ControlOutput) {}
    /// `evaluate` then `commit`: what a controller does once per tick.
    fn step(&mut self, x: &State, r: &RefSample) -> Result<ControlOutput, ControlError> {
        let out = self.evaluate(x, r)?;
        self.commit(&out);
        Ok(out)
    }
}

/// The controllers a scenario can name, as an enum (no box, no vtable on the tick path).
#[derive(Clone, Debug)]
pub enum AnyController {
    PidFtsmc(PidFtsmc),
    PidFtsmcRobust(PidFtsmcRobust),
    Ctc(Ctc),
    Smc(Smc),
}

impl AnyController {
    /// Build the controller of a scenario (already validated: its gains section is there).
    pub fn from_scenario(s: &Scenario, model: Model) -> Self {
        let actuator = s.actuator.actuator();
        let c = &s.controller;
        match c.kind {
            ControllerKind::PidFtsmc => AnyController::PidFtsmc(PidFtsmc::new(
                model,
                actuator,
                c.pid_ftsmc.clone().expect("validated"),
            )),
            ControllerKind::PidFtsmcRobust => AnyController::PidFtsmcRobust(PidFtsmcRobust::new(
                model,
                actuator,
                c.pid_ftsmc_robust.clone().expect("validated"),
            )),
            ControllerKind::Ctc => {
                AnyController::Ctc(Ctc::new(model, actuator, c.ctc.clone().expect("validated")))
            }
            ControllerKind::Smc => {
                AnyController::Smc(Smc::new(model, actuator, c.smc.clone().expect("validated")))
            }
        }
    }
}

impl Controller for AnyController {
    fn evaluate(&self, x: &State, r: &RefSample) -> Result<ControlOutput, ControlError> {
        match self {
            AnyController::PidFtsmc(c) => c.evaluate(x, r),
            AnyController::PidFtsmcRobust(c) => c.evaluate(x, r),
            AnyController::Ctc(c) => c.evaluate(x, r),
            AnyController::Smc(c) => c.evaluate(x, r),
        }
    }
    fn commit(&mut self, out: &ControlOutput) {
        match self {
            AnyController::PidFtsmc(c) => c.commit(out),
            AnyController::PidFtsmcRobust(c) => c.commit(out),
            AnyController::Ctc(c) => c.commit(out),
            AnyController::Smc(c) => c.commit(out),
        }
    }
    fn skipped(&mut self) {
        match self {
            AnyController::PidFtsmc(c) => c.skipped(),
            AnyController::PidFtsmcRobust(c) => c.skipped(),
            AnyController::Ctc(c) => c.skipped(),
            AnyController::Smc(c) => c.skipped(),
        }
    }
    fn reset(&mut self) {
        match self {
            AnyController::PidFtsmc(c) => c.reset(),
            AnyController::PidFtsmcRobust(c) => c.reset(),
            AnyController::Ctc(c) => c.reset(),
            AnyController::Smc(c) => c.reset(),
        }
    }
    fn resume(&mut self, last: &ControlOutput) {
        match self {
            AnyController::PidFtsmc(c) => c.resume(last),
            AnyController::PidFtsmcRobust(c) => c.resume(last),
            AnyController::Ctc(c) => c.resume(last),
            AnyController::Smc(c) => c.resume(last),
        }
    }
}

/// Refuse a non-finite command, and make the rest what the actuator can do: clipped to
/// the box, or allocated to the Heavy's thrusters (`saturated` when either had to cut).
pub(crate) fn finish(
    actuator: &Actuator,
    out: ControlOutput,
    tau_raw: Vector6,
) -> Result<ControlOutput, ControlError> {
    finish_with(out, tau_raw, |t| actuator.command(t))
}

/// [`finish`] with the actuator's cut chosen by the law.
pub(crate) fn finish_with(
    mut out: ControlOutput,
    tau_raw: Vector6,
    command: impl FnOnce(&Vector6) -> (Vector6, bool),
) -> Result<ControlOutput, ControlError> {
    if !tau_raw.iter().all(|v| v.is_finite()) {
        return Err(ControlError::NonFinite);
    }
    let (tau, saturated) = command(&tau_raw);
    out.tau = tau;
    out.saturated = saturated;
    Ok(out)
}
