//! Robustness sweeps: the scenario over many model and disturbance parameters, the gains
//! fixed, one in-process run per sample, in parallel; and the parts a shard writes.

use auv_shared::model::VehicleParams;
use auv_shared::scenario::Scenario;
use serde::{Deserialize, Serialize};

use super::interrupt::Interrupt;
use super::objective::{evaluate, Weights};
use super::shard::Shard;
use super::vary::{check_design, sample, Design, Vary};

/// What a sweep is: enough to tell whether two parts belong to the same sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spec {
    pub scenario: String,
    pub controller: String,
    pub duration_s: f64,
    pub vary: Vec<String>,
    /// `grid` or `random`.
    pub design: String,
    pub seed: Option<u64>,
    pub samples: usize,
    /// The objective's weights, for the worst case.
    pub objective: String,
    /// What the sweep is, whole: SHA-256 of the resolved scenario (every key, after the
    /// command line's overrides) and of the `--vary` list. Two parts of one scenario name
    /// whose `kp` was edited between them differ here. Empty in parts written before it.
    #[serde(default)]
    pub digest: String,
}

/// One run of the sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Record {
    pub sample: usize,
    /// One per `--vary`, in order.
    pub values: Vec<f64>,
    pub diverged_at_s: Option<f64>,
    pub settling_time_s: [Option<f64>; 6],
    pub rms_error: [Option<f64>; 6],
    pub max_error: [Option<f64>; 6],
    /// The objective `J` (none: diverged).
    pub cost: Option<f64>,
}

/// What one shard writes (`part.json`), and what `auv sweep merge` reads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Part {
    pub format: String,
    pub spec: Spec,
    pub shard: Shard,
    /// Interrupted (SIGINT): `records` are the `done` of the shard's `total` runs that
    /// finished. Never merged.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub partial: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub done: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub total: Option<usize>,
    pub records: Vec<Record>,
}

/// The digest of a sweep (see [`Spec::digest`]). The scenario's `Debug` form holds every
/// key with every number in its round-trip form; it is this build's, so parts of two
/// builds whose scenario type differs are refused too (their runs may differ as well).
pub fn digest(scenario: &Scenario, vary: &[String], design: &Design) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    h.update(format!("{scenario:?}\n{vary:?}\n{design:?}").as_bytes());
    hex::encode(&h.finalize()[..16])
}

pub const PART_FORMAT: &str = "auv-sweep-part/1";

/// A sweep ready to run: every sample checked.
pub struct Plan {
    pub nominal: Scenario,
    pub vary: Vec<Vary>,
    pub design: Design,
    pub weights: Weights,
    pub spec: Spec,
}

impl Plan {
    /// Check the design, and every sample's scenario the way the loader checks a file: a
    /// sample that would make an invalid scenario fails the sweep before anything runs.
    pub fn new(
        nominal: Scenario,
        vary: Vec<Vary>,
        design: Design,
        weights: Weights,
    ) -> Result<Self, String> {
        let total = check_design(&vary, &design)?;
        let spec = Spec {
            scenario: nominal.name.clone(),
            controller: nominal.controller.kind.as_str().to_string(),
            duration_s: nominal.duration_s,
            vary: vary.iter().map(|v| v.text.clone()).collect(),
            design: match design {
                Design::Grid => "grid".into(),
                Design::Random { .. } => "random".into(),
            },
            seed: match design {
                Design::Grid => None,
                Design::Random { seed, .. } => Some(seed),
            },
            samples: total,
            objective: weights.describe(),
            digest: digest(
                &nominal,
                &vary.iter().map(|v| v.text.clone()).collect::<Vec<_>>(),
                &design,
            ),
        };
        let plan = Plan {
            nominal,
            vary,
            design,
            weights,
            spec,
        };
        for k in 0..total {
            plan.scenario_of(k)?;
        }
        Ok(plan)
    }

    /// Sample `k`: the scenario the controller is built from (the nominal vehicle, the
    /// other varied keys applied) and the plant's vehicle.
    pub fn scenario_of(&self, k: usize) -> Result<(Scenario, VehicleParams), String> {
        let values = sample(&self.vary, &self.design, k);
        let mut varied = self.nominal.clone();
        for (v, x) in self.vary.iter().zip(&values) {
            v.apply(&mut varied, *x)?;
        }
        auv_shared::scenario::revalidate(&varied).map_err(|(key, why)| {
            let at: Vec<String> = self
                .vary
                .iter()
                .zip(&values)
                .map(|(v, x)| format!("{} {x}", v.key_and_op()))
                .collect();
            format!(
                "sweep sample {k} ({}) is not a valid scenario: key {key}: {why}",
                at.join(", ")
            )
        })?;
        let plant = varied.vehicle.clone();
        varied.vehicle = self.nominal.vehicle.clone();
        Ok((varied, plant))
    }

    /// Run the samples of `shard` on `pool`, `tick` after each; in sample order. Once
    /// `stop` is set no run starts (those under way finish): the records are then those
    /// done, still in sample order.
    pub fn run(
        &self,
        shard: Shard,
        pool: &rayon::ThreadPool,
        stop: &Interrupt,
        tick: impl Fn() + Sync,
    ) -> Vec<Record> {
        use rayon::prelude::*;
        let ks: Vec<usize> = shard.samples(self.spec.samples).collect();
        let done: Vec<Option<Record>> = pool.install(|| {
            ks.par_iter()
                .map(|&k| {
                    if stop.is_set() {
                        return None;
                    }
                    let r = self.run_one(k);
                    tick();
                    Some(r)
                })
                .collect()
        });
        done.into_iter().flatten().collect()
    }

    pub fn run_one(&self, k: usize) -> Record {
        let (s, plant) = self.scenario_of(k).expect("checked by Plan::new");
        let actuator = s.actuator.clone();
        let c = evaluate(
            s,
            Some(super::objective::Truth {
                vehicle: plant,
                actuator,
            }),
            &self.weights,
        );
        Record {
            sample: k,
            values: sample(&self.vary, &self.design, k),
            diverged_at_s: c.diverged_at_s,
            settling_time_s: c.metrics.settling_time_s,
            rms_error: c.metrics.rms_error,
            max_error: c.metrics.max_error,
            cost: c.total.is_finite().then_some(c.total),
        }
    }
}

impl Vary {
    /// `vehicle.m` or `vehicle.m*` (a factor), as the column of runs.csv.
    pub fn key_and_op(&self) -> String {
        match self.op {
            super::vary::Op::Set => self.key.clone(),
            super::vary::Op::Scale => format!("{}*", self.key),
        }
    }
}

/// Put parts back together: one sweep, every shard exactly once. Records in sample order.
pub fn merge(parts: Vec<(String, Part)>) -> Result<(Spec, Vec<Record>), String> {
    let Some((first_dir, first)) = parts.first() else {
        return Err("sweep merge: no parts given".into());
    };
    let spec = first.spec.clone();
    let count = first.shard.count;
    let mut seen = vec![None::<&str>; count];
    for (dir, p) in &parts {
        if p.format != PART_FORMAT {
            return Err(format!(
                "{dir}: part format {:?}, expected {PART_FORMAT:?}",
                p.format
            ));
        }
        if p.partial {
            return Err(format!(
                "{dir}: a partial part (interrupted after {} of {} runs): run shard {} again",
                p.done.unwrap_or(p.records.len()),
                p.total.map_or_else(|| "?".to_string(), |t| t.to_string()),
                p.shard
            ));
        }
        if p.spec.digest != spec.digest {
            return Err(format!(
                "{dir}: a part of another sweep than {first_dir}: digest {} there, {} here (the resolved scenario or the --vary list differ)",
                show_digest(&spec.digest),
                show_digest(&p.spec.digest)
            ));
        }
        if p.spec != spec {
            return Err(format!("{dir}: a part of another sweep than {first_dir} (scenario, keys, design or objective differ)"));
        }
        if p.shard.count != count {
            return Err(format!(
                "{dir}: shard {} of a split into {} (the others: {count})",
                p.shard, p.shard.count
            ));
        }
        let slot = &mut seen[p.shard.index - 1];
        if let Some(other) = slot {
            return Err(format!("{dir}: shard {} is also in {other}", p.shard));
        }
        *slot = Some(dir);
        if p.records
            .iter()
            .any(|r| !p.shard.contains(r.sample) || r.sample >= spec.samples)
        {
            return Err(format!(
                "{dir}: holds samples that are not shard {}'s",
                p.shard
            ));
        }
        if p.records.len() != p.shard.samples(spec.samples).count() {
            return Err(format!("{dir}: shard {} is incomplete", p.shard));
        }
    }
    if let Some(i) = seen.iter().position(Option::is_none) {
        return Err(format!("sweep merge: shard {}/{count} is missing", i + 1));
    }
    let mut records: Vec<Record> = parts.into_iter().flat_map(|(_, p)| p.records).collect();
    records.sort_by_key(|r| r.sample);
    Ok((spec, records))
}

fn show_digest(d: &str) -> &str {
    if d.is_empty() {
        "none (a part written before digests)"
    } else {
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(vary: &[&str]) -> Result<Plan, String> {
        let mut s = auv_shared::scenario::load("paper").unwrap();
        s.duration_s = 0.5;
        let vary = vary.iter().map(|v| Vary::parse(v).unwrap()).collect();
        Plan::new(s, vary, Design::Grid, Weights::default())
    }

    #[test]
    fn a_sample_that_makes_an_invalid_scenario_is_refused_before_running() {
        let e = plan(&["vehicle.m=0..10:2"]).err().unwrap();
        assert!(e.contains("sample 0") && e.contains("vehicle"), "{e}");
        assert!(plan(&["vehicle.m=1..10:2"]).is_ok());
    }

    #[test]
    fn the_controller_keeps_the_nominal_model_and_the_plant_gets_the_sample() {
        let p = plan(&["vehicle.m*=0.5..2:2", "actuator.tau_max*=0.5..1:2"]).unwrap();
        let (s, plant) = p.scenario_of(3).unwrap();
        assert_eq!(s.vehicle, p.nominal.vehicle);
        assert_eq!(plant.m, 2.0 * p.nominal.vehicle.m);
        assert_eq!(s.actuator.tau_max[0], p.nominal.actuator.tau_max[0]);
        let (s, _) = p.scenario_of(0).unwrap();
        assert_eq!(s.actuator.tau_max[0], 0.5 * p.nominal.actuator.tau_max[0]);
    }

    #[test]
    fn merge_needs_every_shard_once_and_of_one_sweep() {
        let p = plan(&["vehicle.m=10..12:3"]).unwrap();
        let pool = super::super::pool::pool(Some(1)).unwrap();
        let part = |i, n| {
            let shard = Shard { index: i, count: n };
            Part {
                format: PART_FORMAT.into(),
                spec: p.spec.clone(),
                shard,
                partial: false,
                done: None,
                total: None,
                records: p.run(shard, &pool, &Interrupt::never(), || {}),
            }
        };
        let whole = p.run(Shard::WHOLE, &pool, &Interrupt::never(), || {});
        let (_, merged) = merge(vec![("a".into(), part(2, 2)), ("b".into(), part(1, 2))]).unwrap();
        assert_eq!(merged, whole);
        assert!(merge(vec![("a".into(), part(1, 2))])
            .unwrap_err()
            .contains("2/2 is missing"));
        assert!(merge(vec![("a".into(), part(1, 2)), ("b".into(), part(1, 2))]).is_err());
        let mut other = part(2, 2);
        other.spec.duration_s = 9.0;
        assert!(merge(vec![("a".into(), part(1, 2)), ("b".into(), other)]).is_err());
        let mut cut = part(2, 2);
        cut.partial = true;
        assert!(merge(vec![("a".into(), part(1, 2)), ("b".into(), cut)])
            .unwrap_err()
            .contains("partial"));
    }

    #[test]
    fn the_digest_tells_apart_sweeps_of_one_name_and_an_edited_gain() {
        let a = plan(&["vehicle.m=10..12:3"]).unwrap();
        let same = plan(&["vehicle.m=10..12:3"]).unwrap();
        assert_eq!(a.spec.digest, same.spec.digest);
        assert_eq!(a.spec.digest.len(), 32);
        let mut s = auv_shared::scenario::load("paper").unwrap();
        s.duration_s = 0.5;
        s.controller.pid_ftsmc.as_mut().unwrap().kp[0] += 1.0;
        let vary = vec![Vary::parse("vehicle.m=10..12:3").unwrap()];
        let edited = Plan::new(s, vary, Design::Grid, Weights::default()).unwrap();
        assert_eq!(edited.spec.scenario, a.spec.scenario);
        assert_ne!(edited.spec.digest, a.spec.digest);
        assert_ne!(
            plan(&["vehicle.m=10..12:4"]).unwrap().spec.digest,
            a.spec.digest
        );
    }
}
