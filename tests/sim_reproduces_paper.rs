//! The in-process simulator reproduces the paper (sheet secs. 5, 6).

use auv_shared::scenario::{self, Evaluation};
use auv_sim::{summary, Simulation};

fn run(name: &str) -> (Simulation, auv_sim::Outcome) {
    let mut sim = Simulation::new(scenario::load(name).unwrap()).unwrap();
    let out = sim.run(|_| {});
    (sim, out)
}

#[test]
fn paper_exact_settles_within_the_fixed_time_bound_without_overshoot() {
    let (sim, out) = run("paper-exact");
    assert_eq!(out.diverged, None);
    assert_eq!(out.ticks_run, 60_000);
    let g = sim.scenario.controller.pid_ftsmc.clone().unwrap();
    for i in 0..6 {
        // eq. 33: T_max = 1/(k1 (alpha-1)) + 1/(k2 (1-gamma)); 0.457 s and 0.825 s here.
        let t_max = 1.0 / (g.k1[i] * (g.alpha - 1.0)) + 1.0 / (g.k2[i] * (1.0 - g.gamma));
        let settle = out.metrics.settling_time_s[i].expect("every axis settles");
        assert!(
            settle <= t_max,
            "axis {i}: settled at {settle} s, bound {t_max} s"
        );
        assert!(
            out.metrics.overshoot[i] < 1e-3,
            "axis {i}: overshoot {}",
            out.metrics.overshoot[i]
        );
        assert!(out.metrics.rms_error[i].unwrap() < 1e-3);
    }
}

#[test]
fn paper_tick_scheme_with_limits_converges_and_respects_the_limits() {
    let (sim, out) = run("paper");
    assert_eq!(out.diverged, None);
    assert_eq!(sim.evaluation, Evaluation::Tick);
    let limits = sim.scenario.actuator.tau_max;
    for i in 0..6 {
        let rms = out.metrics.rms_error[i].unwrap();
        assert!(rms < 1e-4, "axis {i}: RMS error over [10, 60] s = {rms}");
        assert!(
            out.metrics.max_error[i].unwrap() < 1e-3,
            "axis {i} does not stay converged"
        );
        assert!(
            out.metrics.peak_tau[i] <= limits[i],
            "axis {i}: |tau| {} above {}",
            out.metrics.peak_tau[i],
            limits[i]
        );
        // Thrust-limited convergence takes seconds (sheet sec. 6), but it does converge.
        let settle = out.metrics.settling_time_s[i].expect("settles");
        assert!(
            settle > 1.0 && settle < 20.0,
            "axis {i}: settled at {settle} s"
        );
        assert!(
            out.metrics.peak_nu[i] < 6.0,
            "axis {i}: peak |nu| {}",
            out.metrics.peak_nu[i]
        );
    }
}

#[test]
fn paper_gains_without_limits_in_the_tick_scheme_diverge_and_say_so() {
    let mut s = scenario::load("paper-exact").unwrap();
    s.evaluation = Evaluation::Tick;
    let mut sim = Simulation::new(s).unwrap();
    let mut rows = 0;
    let out = sim.run(|_| rows += 1);
    let (t, why) = out.diverged.clone().expect("diverges");
    assert!(t > 0.0 && t < 0.1, "diverged at {t}");
    assert!(why.contains("diverged"), "{why}");
    assert_eq!(rows as u64, out.ticks_run);
    assert!(rows < 100);
    let sum = summary(&sim, &out);
    assert_eq!(sum.diverged_at_s, Some(t));
}

#[test]
fn baselines_and_bad_gains_run_to_the_end() {
    for name in ["ctc", "smc", "paper-bad-gains", "paper-no-disturbance"] {
        let (_, out) = run(name);
        assert_eq!(out.diverged, None, "{name}");
        for i in 0..6 {
            assert!(out.metrics.rms_error[i].unwrap() < 0.2, "{name} axis {i}");
        }
    }
    // Conventional SMC chatters far more than PID-FTSMC does in rotation.
    let (_, smc) = run("smc");
    let (_, pid) = run("paper");
    for i in 3..6 {
        assert!(
            smc.metrics.rms_dtau[i].unwrap() > 10.0 * pid.metrics.rms_dtau[i].unwrap(),
            "axis {i}"
        );
    }
}

#[test]
fn the_simulator_is_deterministic() {
    let mut a = Vec::new();
    let mut b = Vec::new();
    let mut s1 = Simulation::new(scenario::load("paper").unwrap()).unwrap();
    let mut s2 = Simulation::new(scenario::load("paper").unwrap()).unwrap();
    s1.ticks = 3000;
    s2.ticks = 3000;
    s1.run(|r| a.push(*r));
    s2.run(|r| b.push(*r));
    assert_eq!(a, b);
}
