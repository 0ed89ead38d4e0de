//! The tuning objective: one number per run, smaller is better.
//!
//! ```text
//! J = w_settle    * sum_i t_s,i               (s; t_s,i = the run's duration if axis i never settles)
//!   + w_ise       * sum_i int_0^T e_i^2 dt    (m^2 s, rad^2 s; over the whole run)
//!   + w_overshoot * sum_i overshoot_i         (m, rad)
//!   + w_chatter   * sum_i rms(dtau_i)         (N, N m; over the metrics window, 0 if it holds no tick)
//! ```
//!
//! over the six axes x y z phi theta psi, with the comparison measures (docs/src/model-and-controller.md) of
//! `auv_shared::metrics` (settling band and window from the scenario's `[metrics]`). A run
//! that diverges costs `+inf`. The optimiser is given a large finite stand-in instead
//! ([`Cost::for_optimiser`]): CMA-ES compares costs by differences, and `inf - inf` is NaN.

use auv_shared::metrics::AxisMetrics;
use auv_shared::model::VehicleParams;
use auv_shared::scenario::{ActuatorSection, Scenario};
use auv_shared::DT;

use auv_sim::Simulation;

/// The weights of the four terms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weights {
    pub settle: f64,
    pub ise: f64,
    pub overshoot: f64,
    pub chatter: f64,
}

impl Default for Weights {
    /// Chosen so that on `paper` each term is of the order of the settling term: the
    /// paper's gains settle in about 8 s per axis and chatter at about 8 N in surge.
    fn default() -> Self {
        Self {
            settle: 1.0,
            ise: 0.1,
            overshoot: 10.0,
            chatter: 1.0,
        }
    }
}

impl Weights {
    /// `settle=1,ise=0.1,overshoot=10,chatter=1`; keys not given keep their defaults.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut w = Self::default();
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| format!("--objective {part:?}: expected NAME=WEIGHT"))?;
            let v: f64 = v
                .trim()
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| format!("--objective {part:?}: expected a finite weight >= 0"))?;
            match k.trim() {
                "settle" => w.settle = v,
                "ise" => w.ise = v,
                "overshoot" => w.overshoot = v,
                "chatter" => w.chatter = v,
                other => {
                    return Err(format!(
                        "--objective: unknown term {other:?}, expected settle, ise, overshoot or chatter"
                    ))
                }
            }
        }
        if [w.settle, w.ise, w.overshoot, w.chatter] == [0.0; 4] {
            return Err("--objective: every weight is 0".into());
        }
        Ok(w)
    }

    pub fn describe(&self) -> String {
        format!(
            "settle={},ise={},overshoot={},chatter={}",
            self.settle, self.ise, self.overshoot, self.chatter
        )
    }
}

/// What one run gives the objective.
#[derive(Clone, Debug, PartialEq)]
pub struct Cost {
    /// `J`; `+inf` when the run diverged.
    pub total: f64,
    /// The four weighted terms (settle, ise, overshoot, chatter), for the reports.
    pub terms: [f64; 4],
    pub metrics: AxisMetrics,
    /// `int e_i^2 dt` per axis over the run.
    pub ise: [f64; 6],
    /// When the run diverged.
    pub diverged_at_s: Option<f64>,
    pub duration_s: f64,
}

/// The finite stand-in for a diverged run: above any cost a run that holds can have in
/// practice, and smaller the later the run diverged, so the optimiser still has a slope.
pub const DIVERGED_COST: f64 = 1e9;

impl Cost {
    pub fn for_optimiser(&self) -> f64 {
        match self.diverged_at_s {
            Some(t) => DIVERGED_COST * (2.0 - (t / self.duration_s).clamp(0.0, 1.0)),
            None => self.total,
        }
    }
}

/// `J` from a run's measures (also what the tests compute from `auv sim`'s files).
pub fn combine(
    w: &Weights,
    m: &AxisMetrics,
    ise: &[f64; 6],
    duration_s: f64,
    diverged: bool,
) -> (f64, [f64; 4]) {
    let settle: f64 = m
        .settling_time_s
        .iter()
        .map(|t| t.unwrap_or(duration_s))
        .sum();
    let ise_sum: f64 = ise.iter().sum();
    let over: f64 = m.overshoot.iter().sum();
    let chatter: f64 = m.rms_dtau.iter().map(|c| c.unwrap_or(0.0)).sum();
    let terms = [
        w.settle * settle,
        w.ise * ise_sum,
        w.overshoot * over,
        w.chatter * chatter,
    ];
    let total = if diverged || terms.iter().any(|t| !t.is_finite()) {
        f64::INFINITY
    } else {
        terms.iter().sum()
    };
    (total, terms)
}

/// The vehicle a run drives where it is not the one the controller was built for.
#[derive(Clone, Debug, PartialEq)]
pub struct Truth {
    pub vehicle: VehicleParams,
    pub actuator: ActuatorSection,
}

/// Run `scenario` in process (its plant `plant`, or the scenario's vehicle) and cost it.
/// A scenario whose mass matrix cannot be inverted costs as a run that diverged at once.
pub fn evaluate(scenario: Scenario, plant: Option<Truth>, w: &Weights) -> Cost {
    let duration_s = scenario.duration_s;
    let plant = plant.unwrap_or_else(|| Truth {
        vehicle: scenario.vehicle.clone(),
        actuator: scenario.actuator.clone(),
    });
    let mut sim = match Simulation::with_plant(scenario, plant.vehicle, plant.actuator) {
        Ok(sim) => sim,
        Err(_) => {
            return Cost {
                total: f64::INFINITY,
                terms: [f64::INFINITY; 4],
                metrics: empty_metrics(),
                ise: [0.0; 6],
                diverged_at_s: Some(0.0),
                duration_s,
            }
        }
    };
    let mut ise = [0.0; 6];
    let outcome = sim.run(|row| {
        for (i, acc) in ise.iter_mut().enumerate() {
            let e = row.eta[i] - row.eta_ref[i];
            *acc += e * e * DT;
        }
    });
    let diverged_at_s = outcome.diverged.as_ref().map(|(t, _)| *t);
    let (total, terms) = combine(
        w,
        &outcome.metrics,
        &ise,
        duration_s,
        diverged_at_s.is_some(),
    );
    Cost {
        total,
        terms,
        metrics: outcome.metrics,
        ise,
        diverged_at_s,
        duration_s,
    }
}

fn empty_metrics() -> AxisMetrics {
    AxisMetrics {
        settling_time_s: [None; 6],
        rms_error: [None; 6],
        max_error: [None; 6],
        overshoot: [0.0; 6],
        peak_nu: [0.0; 6],
        peak_tau: [0.0; 6],
        rms_dtau: [None; 6],
        tv_tau_per_s: [None; 6],
        thrusters: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_parse_partial_and_refuse_nonsense() {
        let w = Weights::parse("chatter=0.5").unwrap();
        assert_eq!(w.chatter, 0.5);
        assert_eq!(w.settle, 1.0);
        assert!(Weights::parse("speed=1").is_err());
        assert!(Weights::parse("ise=-1").is_err());
        assert!(Weights::parse("ise=nan").is_err());
        assert!(Weights::parse("settle=0,ise=0,overshoot=0,chatter=0").is_err());
    }

    #[test]
    fn a_diverged_run_costs_infinity_and_later_divergence_is_cheaper_for_the_optimiser() {
        let mut s = auv_shared::scenario::load("paper-exact").unwrap();
        s.evaluation = auv_shared::scenario::Evaluation::Tick;
        s.duration_s = 1.0;
        let c = evaluate(s, None, &Weights::default());
        assert!(c.diverged_at_s.is_some());
        assert_eq!(c.total, f64::INFINITY);
        assert!(c.for_optimiser().is_finite() && c.for_optimiser() > DIVERGED_COST);
        let early = Cost {
            diverged_at_s: Some(0.1),
            ..c.clone()
        };
        let late = Cost {
            diverged_at_s: Some(0.9),
            ..c
        };
        assert!(late.for_optimiser() < early.for_optimiser());
    }

    #[test]
    fn the_terms_add_up_and_never_settled_counts_the_duration() {
        let mut s = auv_shared::scenario::load("paper").unwrap();
        s.duration_s = 3.0;
        let c = evaluate(s, None, &Weights::default());
        assert!(c.total.is_finite());
        assert_eq!(c.total, c.terms.iter().sum::<f64>());
        // After 3 s the paper's gains have not settled x (about 8 s).
        assert!(c.metrics.settling_time_s[0].is_none());
        assert!(c.terms[0] >= 3.0);
    }
}
