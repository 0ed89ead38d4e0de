//! Gain tuning: CMA-ES (the `cmaes` crate) over the [`GainSpace`] of a controller, each
//! candidate a whole in-process run of the scenario (limits, disturbance and all), a
//! generation's candidates in parallel.
//!
//! Reproducible: CMA-ES draws from its own generator seeded with `seed`, draws a whole
//! generation before evaluating it, and rayon collects the costs in order, so the result
//! is the same for any number of threads.

use auv_shared::scenario::{ControllerKind, Scenario};
use cmaes::{CMAESOptions, DVector, TerminationReason};

use super::gains::{gains_of, set_gains, GainSpace};
use super::interrupt::Interrupt;
use super::objective::{Cost, Weights};
use super::robust::worst;

/// What to tune and how hard.
#[derive(Clone, Debug)]
pub struct TuneConfig {
    /// The scenario as it is to be run (duration included).
    pub scenario: Scenario,
    pub kind: ControllerKind,
    pub space: GainSpace,
    pub weights: Weights,
    /// Runs the optimiser may make (whole generations: at most this many).
    pub budget: usize,
    pub seed: u64,
    /// Candidates per generation (default: CMA-ES's `4 + 3 ln d`).
    pub population: Option<usize>,
    /// Initial step in the unit box (1 spans it).
    pub sigma: f64,
    /// `--robust N`: the vehicles every candidate is flown on, costing its worst (none:
    /// the scenario's own vehicle).
    pub robust: super::robust::Robust,
}

/// One generation.
#[derive(Clone, Debug, PartialEq)]
pub struct HistoryRow {
    pub generation: usize,
    /// Runs so far, the start included.
    pub evaluations: usize,
    /// The best cost so far (the optimiser's cost: finite stand-in for divergence).
    pub best_cost: f64,
}

#[derive(Clone, Debug)]
pub struct TuneResult {
    /// The scenario's own gains, as given, and their cost.
    pub start_gains: Vec<[f64; 6]>,
    pub start: Cost,
    pub tuned_gains: Vec<[f64; 6]>,
    pub tuned: Cost,
    pub history: Vec<HistoryRow>,
    pub evaluations: usize,
    /// Why CMA-ES stopped before the budget, if it did.
    pub stopped_early: Option<String>,
    /// SIGINT ended the search between generations: the result is the best so far of
    /// `evaluations` runs, not of the budget.
    pub interrupted: bool,
}

/// The scenario with `kind`'s gains set to `v`.
pub fn with_gains(base: &Scenario, kind: ControllerKind, v: &[[f64; 6]]) -> Scenario {
    let mut s = base.clone();
    set_gains(&mut s, kind, v);
    s
}

/// The candidates per generation CMA-ES would use for `dims` dimensions.
pub fn default_population(dims: usize) -> usize {
    4 + (3.0 * (dims as f64).ln()).floor() as usize
}

/// Tune. `start_gains` are the gains the search starts from (the scenario's own, or a
/// built-in scenario's when the scenario has none for `kind`); `progress` sees every
/// generation.
pub fn tune(
    cfg: &TuneConfig,
    start_gains: Vec<[f64; 6]>,
    pool: &rayon::ThreadPool,
    stop: &Interrupt,
    mut progress: impl FnMut(&HistoryRow),
) -> anyhow::Result<TuneResult> {
    let space = &cfg.space;
    let lambda = cfg
        .population
        .unwrap_or_else(|| default_population(space.len()));
    anyhow::ensure!(lambda >= 2, "--population {lambda}: expected at least 2");
    let generations = cfg.budget.saturating_sub(1) / lambda;
    anyhow::ensure!(
        generations >= 1,
        "--budget {}: expected at least {} runs (the start and one generation of {lambda})",
        cfg.budget,
        lambda + 1
    );
    let cost_at = |z: &[f64]| -> Cost {
        let s = with_gains(&cfg.scenario, cfg.kind, &space.gains_at(z));
        worst(&s, &cfg.robust, &cfg.weights)
    };
    let z0 = space.point_of(&start_gains);
    let (start, start_cost) = pool.install(|| {
        rayon::join(
            || {
                worst(
                    &with_gains(&cfg.scenario, cfg.kind, &start_gains),
                    &cfg.robust,
                    &cfg.weights,
                )
            },
            || cost_at(&z0).for_optimiser(),
        )
    });
    let mut best = (z0.clone(), start_cost);
    let mut history = vec![HistoryRow {
        generation: 0,
        evaluations: 1,
        best_cost: start_cost,
    }];
    progress(&history[0]);
    let objective = |x: &DVector<f64>| cost_at(x.as_slice()).for_optimiser();
    let mut cmaes = CMAESOptions::new(z0, cfg.sigma)
        .population_size(lambda)
        .max_generations(generations)
        .seed(cfg.seed)
        .build(objective)
        .map_err(|e| anyhow::anyhow!("cannot start CMA-ES: {e:?}"))?;
    let mut stopped_early = None;
    let mut evaluations = 1;
    let mut interrupted = false;
    loop {
        // Between generations (a generation's runs are one parallel map).
        if stop.is_set() {
            interrupted = true;
            stopped_early = Some(format!(
                "interrupted (SIGINT) after {evaluations} of {} runs: PARTIAL, the best so far",
                cfg.budget
            ));
            break;
        }
        let done = pool.install(|| cmaes.next_parallel());
        evaluations += lambda;
        if let Some(ind) = cmaes.current_best_individual() {
            if ind.value < best.1 {
                best = (ind.point.as_slice().to_vec(), ind.value);
            }
        }
        let row = HistoryRow {
            generation: cmaes.generation(),
            evaluations,
            best_cost: best.1,
        };
        progress(&row);
        history.push(row);
        if let Some(data) = done {
            let reasons: Vec<_> = data
                .reasons
                .iter()
                .filter(|r| **r != TerminationReason::MaxGenerations)
                .map(|r| format!("{r:?}"))
                .collect();
            if !reasons.is_empty() {
                stopped_early = Some(reasons.join(", "));
            }
            break;
        }
    }
    let tuned_gains = space.gains_at(&best.0);
    let tuned = worst(
        &with_gains(&cfg.scenario, cfg.kind, &tuned_gains),
        &cfg.robust,
        &cfg.weights,
    );
    Ok(TuneResult {
        start_gains,
        start,
        tuned_gains,
        tuned,
        history,
        evaluations,
        stopped_early,
        interrupted,
    })
}

/// The gains to start from: the scenario's own for `kind`, else those of the built-in
/// scenario of that controller (`paper`, `ctc`, `smc`).
pub fn start_gains(s: &Scenario, kind: ControllerKind) -> anyhow::Result<Vec<[f64; 6]>> {
    if let Some(v) = gains_of(s, kind) {
        return Ok(v);
    }
    let builtin = match kind {
        ControllerKind::PidFtsmc => "paper",
        ControllerKind::PidFtsmcRobust => "heavy",
        ControllerKind::Ctc => "ctc",
        ControllerKind::Smc => "smc",
    };
    let b = auv_shared::scenario::load(builtin)?;
    gains_of(&b, kind).ok_or_else(|| anyhow::anyhow!("{builtin} has no {} gains", kind.as_str()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn config(budget: usize, seed: u64) -> TuneConfig {
        let mut s = auv_shared::scenario::load("smc").unwrap();
        s.duration_s = 4.0;
        TuneConfig {
            space: GainSpace::new(ControllerKind::Smc, false, &BTreeMap::new()).unwrap(),
            scenario: s,
            kind: ControllerKind::Smc,
            weights: Weights::default(),
            budget,
            seed,
            population: Some(4),
            sigma: 0.3,
            robust: Default::default(),
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_result_whatever_the_threads() {
        let cfg = config(13, 5);
        let start = start_gains(&cfg.scenario, cfg.kind).unwrap();
        let one = tune(
            &cfg,
            start.clone(),
            &super::super::pool::pool(Some(1)).unwrap(),
            &Interrupt::never(),
            |_| {},
        )
        .unwrap();
        let two = tune(
            &cfg,
            start,
            &super::super::pool::pool(Some(2)).unwrap(),
            &Interrupt::never(),
            |_| {},
        )
        .unwrap();
        assert_eq!(one.history, two.history);
        assert_eq!(one.tuned_gains, two.tuned_gains);
        assert_eq!(one.evaluations, 13);
        // The best so far never rises.
        assert!(one
            .history
            .windows(2)
            .all(|w| w[1].best_cost <= w[0].best_cost));
    }

    #[test]
    fn a_budget_below_one_generation_is_refused() {
        let cfg = config(4, 1);
        let start = start_gains(&cfg.scenario, cfg.kind).unwrap();
        let e = tune(
            &cfg,
            start,
            &super::super::pool::pool(Some(1)).unwrap(),
            &Interrupt::never(),
            |_| {},
        )
        .unwrap_err();
        assert!(e.to_string().contains("--budget 4"), "{e}");
    }
}
