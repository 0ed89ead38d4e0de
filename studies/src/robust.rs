//! `auv tune --robust N`: every candidate is flown on the same N seeded vehicles that are
//! not the one the controller was built for, and costs its worst run.
//!
//! Each sample scales, for the plant only (the controller keeps the scenario's model):
//! - the mass `m` (and with it `W`, so the vehicle stays as buoyant as it was relative to
//!   its weight, and the inertia), by a factor uniform in [0.7, 1.3];
//! - every damping coefficient, linear and quadratic, by one factor in [0.7, 1.3];
//! - every added-mass coefficient by one factor in [0.7, 1.3];
//! - the thrusters' time scale (the first-order time constant, or the T200 model's
//!   `time_scale`) by a factor log-uniform in [0.5, 2].
//!
//! The cost is the worst `J` of the N runs (a diverged run costs as in
//! [`Cost::for_optimiser`]): a robust design must hold on every sample, not on average.
//! `--robust-quantile q` takes the `ceil(q N)`-th smallest instead (q = 1: the worst). Where
//! some samples ask more than the thrusters have (`crate::demand`: 30 % more damping
//! does, on the paper's reference), their `J` hardly depends on the gains and the worst is
//! flat: a quantile below them still ranks the candidates.

use auv_shared::scenario::{ActuatorSection, Scenario};
use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};

use super::objective::{evaluate, Cost, Truth, Weights};

/// Most samples `--robust` takes.
pub const MAX_SAMPLES: usize = 1000;

/// The factors of one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Factors {
    pub mass: f64,
    pub damping: f64,
    pub added_mass: f64,
    pub thruster_time: f64,
}

/// `n` samples from `seed` (the same for every candidate: common random numbers, so two
/// candidates are compared on the same vehicles).
pub fn factors(n: usize, seed: u64) -> Vec<Factors> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x726f_6275_7374);
    // Uniform in [lo, hi]: 53 random bits.
    let mut u =
        |lo: f64, hi: f64| lo + (hi - lo) * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64);
    (0..n)
        .map(|_| Factors {
            mass: u(0.7, 1.3),
            damping: u(0.7, 1.3),
            added_mass: u(0.7, 1.3),
            thruster_time: 2f64.powf(u(-1.0, 1.0)),
        })
        .collect()
}

/// The vehicle of `s` scaled by `f`.
pub fn truth(s: &Scenario, f: &Factors) -> Truth {
    let mut v = s.vehicle.clone();
    v.m *= f.mass;
    v.weight *= f.mass;
    v.buoyancy *= f.mass;
    for i in &mut v.inertia {
        *i *= f.mass;
    }
    for d in v
        .linear_damping
        .iter_mut()
        .chain(v.quadratic_damping.iter_mut())
    {
        *d *= f.damping;
    }
    for a in &mut v.added_mass {
        *a *= f.added_mass;
    }
    let actuator = ActuatorSection {
        time_constant_s: s.actuator.time_constant_s * f.thruster_time,
        time_scale: s.actuator.time_scale * f.thruster_time,
        ..s.actuator.clone()
    };
    Truth {
        vehicle: v,
        actuator,
    }
}

/// `--robust N`: 1 to [`MAX_SAMPLES`].
pub fn check_samples(n: usize) -> Result<(), String> {
    if (1..=MAX_SAMPLES).contains(&n) {
        Ok(())
    } else {
        Err(format!("--robust {n}: expected 1 to {MAX_SAMPLES} samples"))
    }
}

/// `--robust-quantile q`: 0 < q <= 1.
pub fn check_quantile(q: f64) -> Result<(), String> {
    if q.is_finite() && q > 0.0 && q <= 1.0 {
        Ok(())
    } else {
        Err(format!(
            "--robust-quantile {q:e}: expected 0 < q <= 1 (1: the worst sample)"
        ))
    }
}

/// The robust objective: the samples and which of their costs counts.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Robust {
    pub samples: Vec<Factors>,
    /// The `ceil(quantile N)`-th smallest cost counts (1: the worst).
    pub quantile: f64,
}

/// The cost of `s` over the samples, the `quantile` one (none: the nominal run).
pub fn worst(s: &Scenario, robust: &Robust, w: &Weights) -> Cost {
    if robust.samples.is_empty() {
        return evaluate(s.clone(), None, w);
    }
    let mut costs: Vec<Cost> = robust
        .samples
        .iter()
        .map(|f| evaluate(s.clone(), Some(truth(s, f)), w))
        .collect();
    costs.sort_by(|a, b| a.for_optimiser().total_cmp(&b.for_optimiser()));
    let n = costs.len();
    let k = ((robust.quantile * n as f64).ceil() as usize).clamp(1, n);
    costs.swap_remove(k - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_are_within_their_ranges_and_reproducible() {
        let a = factors(200, 7);
        assert_eq!(a, factors(200, 7));
        assert_ne!(a, factors(200, 8));
        for f in &a {
            for x in [f.mass, f.damping, f.added_mass] {
                assert!((0.7..=1.3).contains(&x));
            }
            assert!((0.5..=2.0).contains(&f.thruster_time));
        }
        // The range is used, not a corner of it.
        assert!(a.iter().any(|f| f.thruster_time < 0.6) && a.iter().any(|f| f.thruster_time > 1.7));
    }

    #[test]
    fn a_sample_changes_the_plant_and_not_the_signs() {
        let s = auv_shared::scenario::load("heavy").unwrap();
        let f = Factors {
            mass: 1.3,
            damping: 0.7,
            added_mass: 1.2,
            thruster_time: 2.0,
        };
        let t = truth(&s, &f);
        assert!((t.vehicle.m - 1.3 * s.vehicle.m).abs() < 1e-12);
        assert!(t.vehicle.quadratic_damping.iter().all(|d| *d <= 0.0));
        assert!((t.vehicle.linear_damping[0] - 0.7 * s.vehicle.linear_damping[0]).abs() < 1e-12);
        assert_eq!(t.actuator.time_scale, 2.0 * s.actuator.time_scale);
        assert!(check_samples(0).is_err() && check_samples(1001).is_err());
        assert!(check_samples(1).is_ok() && check_samples(1000).is_ok());
    }

    /// The worst of the samples is no better than the nominal run's cost, on a law that
    /// is sensitive to the model (the cost cannot be the nominal one by accident).
    #[test]
    fn the_worst_sample_costs_at_least_what_a_sample_costs() {
        let mut s = auv_shared::scenario::load("heavy").unwrap();
        s.duration_s = 3.0;
        s.controller.kind = auv_shared::scenario::ControllerKind::PidFtsmcRobust;
        let w = Weights::default();
        let samples = factors(3, 1);
        let robust = Robust {
            samples: samples.clone(),
            quantile: 1.0,
        };
        let median = worst(
            &s,
            &Robust {
                quantile: 0.5,
                ..robust.clone()
            },
            &w,
        );
        let worst = worst(&s, &robust, &w);
        assert!(median.for_optimiser() <= worst.for_optimiser());
        assert!(check_quantile(0.0).is_err() && check_quantile(1.5).is_err());
        assert!(check_quantile(f64::NAN).is_err() && check_quantile(1.0).is_ok());
        for f in &samples {
            let c = evaluate(s.clone(), Some(truth(&s, f)), &w);
            assert!(c.for_optimiser() <= worst.for_optimiser());
        }
        let nominal = evaluate(s.clone(), None, &w);
        assert_ne!(nominal.total, worst.total);
    }
}
