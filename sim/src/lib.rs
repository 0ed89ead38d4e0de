//! The in-process simulator: the services' step code called in a loop, deterministically
//! and as fast as the machine goes. The multi-process lockstep run calls the same steps in
//! the same order and gives the same numbers.
//!
//! The crate may use `shared` and the services' libraries (their step code); it never
//! opens the bus or a file (the caller writes what it wants of the run), and reads the
//! wall clock only to say how fast it ran.

use std::time::Instant;

use auv_controller::{AnyController, ControlError, Controller};
use auv_disturbance::{AnyDisturbance, Disturbance};
use auv_plant::gate::timeout_ticks;
use auv_plant::{InputGate, Plant, PlantError};
use auv_shared::faults::{resolve_all, Active, Injector};
use auv_shared::limits::{admit_wrench, ActuatorLimits, AdmittedWrench};
use auv_shared::messages::ServiceKind;
use auv_shared::metrics::{AxisMetrics, MetricsAccumulator};
use auv_shared::model::{Current, Model, SingularMass, VehicleParams};
use auv_shared::reference::{AnyReference, Reference};
use auv_shared::scenario::{Evaluation, Scenario};
use auv_shared::sensors::Sensors;
use auv_shared::summary::RunSummary;
use auv_shared::trajectory::{Extras, TrajectoryRow};
use auv_shared::{State, Vector6, AXES, DT};

/// Everything one run needs, built once from a scenario.
pub struct Simulation {
    pub scenario: Scenario,
    pub evaluation: Evaluation,
    pub ticks: u64,
    plant: Plant,
    controller: AnyController,
    disturbance: AnyDisturbance,
    reference: AnyReference,
    limits: ActuatorLimits,
    /// What the controller measures of the plant's state.
    sensors: Sensors,
    /// The plant's input gate, as in the process (here every input is fresh).
    gate: InputGate,
    metrics: MetricsAccumulator,
    /// The in-service faults of the scenario (`[[fault]]`, `--fault`), applied as the
    /// services' tick loops apply them.
    faults: SimFaults,
}

/// The data faults of the controller and the disturbance, in process: what each would
/// publish at tick k (see `auv_shared::faults::inject`).
#[derive(Clone, Debug, Default)]
struct SimFaults {
    controller: Injector,
    disturbance: Injector,
    /// The last value each published without a fault (`stuck` publishes it again).
    last_tau: Option<Vector6>,
    last_d: Option<Vector6>,
}

/// What one service publishes at a tick under its faults: `None` for nothing (`silent`).
fn published(f: &Active, v: Vector6, last: &mut Option<Vector6>) -> Option<Vector6> {
    if f.silent {
        None
    } else if f.nan {
        Some(Vector6::repeat(f64::NAN))
    } else if f.stuck {
        Some(last.unwrap_or(v))
    } else {
        *last = Some(v);
        Some(v)
    }
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// Rows produced (ticks `0..ticks_run`).
    pub ticks_run: u64,
    /// `Some((t, why))` if the run diverged at time `t`.
    pub diverged: Option<(f64, String)>,
    pub metrics: AxisMetrics,
    pub wall_s: f64,
}

/// The number of ticks of a duration: `round(duration / dt)`.
pub fn ticks_of(duration_s: f64) -> u64 {
    (duration_s / DT).round() as u64
}

impl Simulation {
    pub fn new(scenario: Scenario) -> Result<Self, SingularMass> {
        let plant = scenario.vehicle.clone();
        Self::with_plant_vehicle(scenario, plant)
    }

    /// A run whose plant is `plant` while the controller keeps the scenario's vehicle: a
    /// model-based controller designed for a vehicle that is not quite the one it drives
    /// (what `auv sweep` studies). `plant = scenario.vehicle` is [`Simulation::new`].
    pub fn with_plant_vehicle(
        scenario: Scenario,
        plant: VehicleParams,
    ) -> Result<Self, SingularMass> {
        let actuator = scenario.actuator.clone();
        Self::with_plant(scenario, plant, actuator)
    }

    /// As [`with_plant_vehicle`](Self::with_plant_vehicle), and the vehicle's thrusters are
    /// `plant_actuator` (their dynamics, say, slower than the controller was told):
    /// what `auv tune --robust` samples.
    pub fn with_plant(
        scenario: Scenario,
        plant: VehicleParams,
        plant_actuator: auv_shared::scenario::ActuatorSection,
    ) -> Result<Self, SingularMass> {
        let model = Model::new(scenario.vehicle.clone())?;
        let plant_model = Model::new(plant)?;
        let actuator = plant_actuator.actuator();
        let limits = actuator.admission();
        let x0 = State::new(
            Vector6::from(scenario.initial.eta),
            Vector6::from(scenario.initial.nu),
        );
        let m = &scenario.metrics;
        Ok(Self {
            evaluation: scenario.evaluation,
            ticks: ticks_of(scenario.duration_s),
            plant: Plant::new(plant_model, actuator.clone(), x0)
                .with_current(Current::from_section(&scenario.current)),
            sensors: Sensors::new(&scenario.sensors),
            controller: AnyController::from_scenario(&scenario, model),
            disturbance: AnyDisturbance::from_scenario(&scenario),
            reference: AnyReference::from_scenario(&scenario),
            limits,
            gate: InputGate::new(limits, timeout_ticks(scenario.runtime.command_timeout_ms)),
            metrics: MetricsAccumulator::new(m.window_s, m.settle_band, DT)
                .with_thrusters(Extras::of(&scenario).thrust),
            faults: {
                // Validated with the scenario (and `--fault` by the command line).
                let f = resolve_all(&scenario.faults, scenario.duration_s).unwrap_or_default();
                SimFaults {
                    controller: Injector::for_service(&f, ServiceKind::Controller),
                    disturbance: Injector::for_service(&f, ServiceKind::Disturbance),
                    ..Default::default()
                }
            },
            scenario,
        })
    }

    /// Run every tick, handing each row to `sink` (which must not allocate if the run is to
    /// stay allocation-free). Divergence ends the run; it is a result, not a panic.
    pub fn run(&mut self, mut sink: impl FnMut(&TrajectoryRow)) -> Outcome {
        let start = Instant::now();
        let mut diverged = None;
        for k in 0..self.ticks {
            if let Err((t, why)) = self.tick(k, &mut sink) {
                diverged = Some((t, why));
                break;
            }
        }
        Outcome {
            ticks_run: self.metrics.ticks(),
            diverged,
            metrics: self.metrics.finish(),
            wall_s: start.elapsed().as_secs_f64(),
        }
    }

    /// Tick k: controller and disturbance on `x_k`, the row of tick k, then the plant
    /// `x_k -> x_k+1`. This is the order of the multi-process schedule.
    fn tick(&mut self, k: u64, sink: &mut impl FnMut(&TrajectoryRow)) -> Result<(), (f64, String)> {
        let t = k as f64 * DT;
        let x = *self.plant.state();
        let x_meas = self.sensors.measure(k, &x);
        let r = self.reference.sample(t);
        let cf = self.faults.controller.at(k);
        let df = self.faults.disturbance.at(k);
        if cf.reset {
            self.controller.reset();
        }
        let out = self
            .controller
            .evaluate(&x_meas, &r)
            .map_err(|e: ControlError| (t, format!("controller failed at t = {t:.3} s: {e}")))?;
        let d = self.disturbance.wrench(t, &x);
        // The inputs of tick k for the step k -> k+1, through the plant's gate, as the
        // services publish them under their faults.
        if let Some(tau) = published(&cf, out.tau, &mut self.faults.last_tau) {
            self.gate.offer_command(k + 1, k, &tau, 0);
        }
        if let Some(d) = published(&df, d, &mut self.faults.last_d) {
            self.gate.offer_disturbance(k + 1, k, &d, 0);
        }
        let applied = self.gate.apply(k + 1);
        let (tau, d_k) = (self.plant.actuate(&applied.tau), applied.d);
        let row = TrajectoryRow {
            t,
            eta: x.eta,
            nu: x.nu,
            eta_ref: r.eta,
            tau: *tau.get(),
            d: *d_k.get(),
            thrust: self.plant.thrust(),
            eta_meas: x_meas.eta,
            nu_meas: x_meas.nu,
        };
        sink(&row);
        // The true error (the controller's `e` is of what it measured).
        self.metrics.push(t, &(x.eta - r.eta), &x.nu, tau.get());
        self.metrics.push_thrust(t, &row.thrust);
        let stepped = match self.evaluation {
            Evaluation::Tick => self.plant.step(&tau, &d_k),
            Evaluation::Stage => {
                // Stages 2-4 re-evaluate the smooth part of the controller (I_k and u_r,k
                // are held: `commit` comes after the step) and the disturbance.
                let (controller, reference, disturbance, limits) = (
                    &self.controller,
                    &self.reference,
                    &mut self.disturbance,
                    &self.limits,
                );
                let mut stage_fault = false;
                let stepped = self.plant.step_with(|stage, ts, xs| {
                    if stage == 0 {
                        return (tau, d_k);
                    }
                    let tau_s = match controller
                        .evaluate(xs, &reference.sample(ts))
                        .map(|o| limits.admit(&o.tau))
                    {
                        Ok(Ok(a)) => a,
                        _ => {
                            stage_fault = true;
                            tau
                        }
                    };
                    (
                        tau_s,
                        admit_wrench(&disturbance.wrench(ts, xs)).unwrap_or(AdmittedWrench::ZERO),
                    )
                });
                if stage_fault {
                    return Err((
                        t,
                        format!("controller failed at an RK4 stage of t = {t:.3} s"),
                    ));
                }
                stepped
            }
        };
        self.controller.commit(&out);
        stepped.map_err(|e: PlantError| {
            let t1 = (k + 1) as f64 * DT;
            (t1, format!("diverged at t = {t1:.3} s: {e}"))
        })
    }
}

/// The summary of a finished in-process run.
pub fn summary(sim: &Simulation, outcome: &Outcome) -> RunSummary {
    let ticks = outcome.ticks_run;
    RunSummary {
        scenario: sim.scenario.name.clone(),
        controller: sim.scenario.controller.kind.as_str().to_string(),
        evaluation: sim.evaluation.as_str().to_string(),
        ticks,
        duration_s: ticks as f64 * DT,
        diverged_at_s: outcome.diverged.as_ref().map(|(t, _)| *t),
        axes: AXES,
        metrics: outcome.metrics.clone(),
        wall_s: outcome.wall_s,
        ticks_per_s: ticks as f64 / outcome.wall_s.max(1e-9),
        services: None,
        recording: None,
        inputs: None,
        complete: true,
        incomplete_reason: None,
        faults: None,
        planned_ticks: None,
        lost: Vec::new(),
        repeated: 0,
        exit_status: None,
        exit_reason: None,
        preflight: None,
    }
}
