//! The plant: BlueROV2 6-DOF dynamics integrated by RK4 at 1 ms (sheet sec. 2).
//!
//! Pure step code: [`Plant::step`] for the tick scheme (inputs held over the step),
//! [`Plant::step_with`] for the stage scheme. Commands arrive as [`AdmittedTau`], so a
//! non-finite or out-of-box command cannot reach the integrator. [`gate`] decides which
//! inputs a step applies (fresh, held, failsafe, refused), for the process and for
//! `auv sim` alike. [`service`] wraps both as a 1 kHz process.

pub mod gate;
pub mod service;

pub use gate::{Applied, InputGate, Offer};

use auv_shared::integrator::rk4;
use auv_shared::limits::{ActuatorLimits, AdmittedTau, AdmittedWrench};
use auv_shared::model::{Model, Singularity};
use auv_shared::{State, DT};

/// `|nu|` above this is absurd for a BlueROV2: the run has diverged.
pub const NU_ABSURD: f64 = 1e6;
/// `|eta|` above this (m or rad) is absurd as well.
pub const ETA_ABSURD: f64 = 1e9;

#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Singular(#[from] Singularity),
    #[error("the state diverged (non-finite, |nu| > 1e6 or |eta| > 1e9)")]
    Diverged,
}

#[derive(Clone, Debug)]
pub struct Plant {
    model: Model,
    limits: ActuatorLimits,
    x: State,
    k: u64,
}

impl Plant {
    pub fn new(model: Model, limits: ActuatorLimits, x0: State) -> Self {
        Self {
            model,
            limits,
            x: x0,
            k: 0,
        }
    }

    /// A restarted plant: `x_k` as its predecessor last published it.
    pub fn resume(&mut self, x: State, k: u64) {
        self.x = x;
        self.k = k;
    }

    /// The state `x_k`.
    pub fn state(&self) -> &State {
        &self.x
    }

    /// The tick `k` of [`state`](Self::state).
    pub fn tick(&self) -> u64 {
        self.k
    }

    pub fn time(&self) -> f64 {
        self.k as f64 * DT
    }

    pub fn limits(&self) -> &ActuatorLimits {
        &self.limits
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Tick scheme: `x_k -> x_k+1` with `tau_k` and `d_k` held over the step.
    pub fn step(&mut self, tau: &AdmittedTau, d: &AdmittedWrench) -> Result<(), PlantError> {
        self.step_with(|_, _, _| (*tau, *d))
    }

    /// Stage scheme: `inputs(stage, t, x_stage)` gives the command and disturbance at each
    /// RK4 stage (sheet sec. 6). The step is kept only if the new state is finite.
    pub fn step_with(
        &mut self,
        mut inputs: impl FnMut(usize, f64, &State) -> (AdmittedTau, AdmittedWrench),
    ) -> Result<(), PlantError> {
        let model = &self.model;
        let next = rk4(&self.x, self.time(), DT, |stage, t, x| {
            let (tau, d) = inputs(stage, t, x);
            model.state_rate(x, tau.get(), d.get())
        })?;
        if !next.is_finite() {
            return Err(PlantError::Diverged);
        }
        self.x = next;
        self.k += 1;
        if next.nu.amax() > NU_ABSURD || next.eta.amax() > ETA_ABSURD {
            return Err(PlantError::Diverged);
        }
        Ok(())
    }
}
