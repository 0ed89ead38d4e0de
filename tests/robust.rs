//! The lag-robust PID-FTSMC in process against the targets it was built for (issue 20),
//! each a deterministic run of 60 s: what the README's table says, asserted. A target that
//! is physically out of reach (the current asks more reverse thrust than a T200 has) is
//! asserted as what is reached, with the measurement that shows why.

use auv_shared::metrics::AxisMetrics;
use auv_shared::scenario::{self, ControllerKind, Scenario};
use auv_sim::Simulation;

fn run(s: Scenario) -> AxisMetrics {
    let mut sim = Simulation::new(s).unwrap();
    let out = sim.run(|_| {});
    assert!(out.diverged.is_none(), "{:?}", out.diverged);
    out.metrics
}

fn with(name: &str, kind: ControllerKind) -> Scenario {
    let mut s = scenario::load(name).unwrap();
    s.controller.kind = kind;
    s
}

/// RMS error norms over the window, of position and attitude.
fn norms(m: &AxisMetrics) -> (f64, f64) {
    let r = |i: usize| m.rms_error[i].unwrap();
    (
        (r(0).powi(2) + r(1).powi(2) + r(2).powi(2)).sqrt(),
        (r(3).powi(2) + r(4).powi(2) + r(5).powi(2)).sqrt(),
    )
}

fn settled_within(m: &AxisMetrics) -> f64 {
    m.settling_time_s
        .iter()
        .map(|t| t.unwrap_or(f64::INFINITY))
        .fold(0.0, f64::max)
}

fn worst_thrust_rate(m: &AxisMetrics) -> f64 {
    m.thrusters
        .as_ref()
        .unwrap()
        .rms_thrust_rate
        .iter()
        .map(|v| v.unwrap())
        .fold(0.0, f64::max)
}

/// Better than both baselines on RMS position and RMS attitude.
fn beats_the_baselines(name: &str, robust: (f64, f64)) {
    for kind in [ControllerKind::Ctc, ControllerKind::Smc] {
        let b = norms(&run(with(name, kind)));
        assert!(
            robust.0 < b.0 && robust.1 < b.1,
            "{name}: {robust:?} against {} {b:?}",
            kind.as_str()
        );
    }
}

#[test]
fn on_the_heavy_with_t200_thrusters_it_settles_in_12_s_to_millimetres() {
    for name in ["heavy"] {
        let m = run(with(name, ControllerKind::PidFtsmcRobust));
        let (pos, att) = norms(&m);
        assert!(
            settled_within(&m) <= 12.0,
            "{name}: {:?}",
            m.settling_time_s
        );
        assert!(pos <= 5e-3 && att <= 5e-3, "{name}: {pos} m, {att} rad");
        assert!(
            worst_thrust_rate(&m) <= 50.0,
            "{name}: {}",
            worst_thrust_rate(&m)
        );
        beats_the_baselines(name, (pos, att));
    }
}

#[test]
fn on_the_slow_thrusters_it_settles_in_15_s() {
    let m = run(with("heavy-slow", ControllerKind::PidFtsmcRobust));
    let (pos, att) = norms(&m);
    assert!(settled_within(&m) <= 15.0, "{:?}", m.settling_time_s);
    assert!(pos <= 0.01 && att <= 0.01, "{pos} m, {att} rad");
    beats_the_baselines("heavy-slow", (pos, att));
}

/// In the current the trajectory asks, for about 4 s of the window, for more upward thrust
/// and pitch moment together than the T200's reverse thrust (40.2 N) gives (measured in
/// `the_reference_asks_...`). The attitude holds (the moments come first); the position
/// gives way there, and SMC, which lets the attitude go (0.1 rad and more), keeps more of
/// its position: the one baseline comparison this law does not win, marked in the README.
/// With a T200 as strong in reverse as forward, the same law meets the position target:
/// the limit is the thrusters'.
#[test]
fn in_the_current_the_attitude_holds_and_the_reverse_thrust_limits_the_position() {
    let m = run(with("heavy-current", ControllerKind::PidFtsmcRobust));
    let (pos, att) = norms(&m);
    assert!(att <= 5e-3, "{att} rad");
    assert!(pos > 5e-3, "the limit binds: {pos} m");
    let ctc = norms(&run(with("heavy-current", ControllerKind::Ctc)));
    assert!(
        pos < ctc.0 && att < ctc.1,
        "{:?} against ctc {ctc:?}",
        (pos, att)
    );
    let smc = norms(&run(with("heavy-current", ControllerKind::Smc)));
    assert!(
        att * 10.0 < smc.1 && smc.1 > 0.1,
        "{att} against smc {smc:?}"
    );
    let mut strong = with("heavy-current", ControllerKind::PidFtsmcRobust);
    strong.actuator.reverse_max_n = strong.actuator.forward_max_n;
    let (pos, att) = norms(&run(strong));
    assert!(pos <= 5e-3 && att <= 5e-3, "{pos} m, {att} rad");
}

#[test]
fn with_noisy_10_hz_sensors_no_axis_diverges_and_the_attitude_holds() {
    let m = run(with("heavy-noisy", ControllerKind::PidFtsmcRobust));
    let (pos, att) = norms(&m);
    assert!(att <= 0.02, "{att} rad");
    assert!(
        m.max_error.iter().all(|e| e.unwrap() < 0.5),
        "{:?}",
        m.max_error
    );
    beats_the_baselines("heavy-noisy", (pos, att));
    let mut strong = with("heavy-noisy", ControllerKind::PidFtsmcRobust);
    strong.actuator.reverse_max_n = strong.actuator.forward_max_n;
    let (pos, att) = norms(&run(strong));
    assert!(pos <= 0.02 && att <= 0.02, "{pos} m, {att} rad");
}

/// On the box (no lag) it settles no later than 1.2 times the paper's law, and tracks to
/// 1e-4.
#[test]
fn on_the_box_it_is_as_fast_as_the_papers_law() {
    let paper = run(with("paper", ControllerKind::PidFtsmc));
    let m = run(with("paper", ControllerKind::PidFtsmcRobust));
    let (pos, att) = norms(&m);
    assert!(settled_within(&m) <= 1.2 * settled_within(&paper));
    assert!(pos <= 1e-4 && att <= 1e-4, "{pos} m, {att} rad");
}

/// A first-order lag from 0 to 0.2 s, which the law is told of: no divergence, and the
/// attitude within 0.02 rad at every point.
#[test]
fn across_lags_of_0_to_0_2_s_the_attitude_holds() {
    for i in 0..=8 {
        let mut s = with("heavy-slow", ControllerKind::PidFtsmcRobust);
        s.actuator.time_constant_s = 0.025 * i as f64;
        let (_, att) = norms(&run(s));
        assert!(att <= 0.02, "T = {} s: {att} rad", 0.025 * i as f64);
    }
}

/// The measurement behind the targets out of reach: the wrench the reference itself asks
/// for, tick by tick, against what eight T200s can make. In still water the Heavy can fly
/// the whole reference; in the current, or with 30 % more damping, there are stretches
/// where it cannot, and no controller could track there.
/// `cargo test --release --test robust -- --nocapture the_reference_asks` prints them.
#[test]
fn the_reference_asks_more_than_the_thrusters_have_only_where_the_targets_miss() {
    use auv_studies::demand::demand;
    let show = |label: &str, s: &Scenario| {
        let d = demand(s, 10.0, 60.0).unwrap();
        println!(
            "{label:<32} unattainable {:>5} of {} ticks ({:.2} s), min lambda {:.3} at t = {:.2} s, peak thrust needed {:.1} N forward, {:.1} N reverse (T200: {:.2} / {:.2})",
            d.unattainable_ticks,
            d.ticks,
            d.unattainable_ticks as f64 * 1e-3,
            d.min_scale,
            d.min_scale_at_s,
            d.peak_forward_n,
            d.peak_reverse_n,
            s.actuator.forward_max_n,
            s.actuator.reverse_max_n,
        );
        d
    };
    let heavy = scenario::load("heavy").unwrap();
    assert_eq!(show("heavy", &heavy).unattainable_ticks, 0);
    let current = scenario::load("heavy-current").unwrap();
    let d = show("heavy-current", &current);
    assert!(d.unattainable_ticks > 500 && d.peak_reverse_n > current.actuator.reverse_max_n);
    let mut damped = heavy.clone();
    for c in damped
        .vehicle
        .linear_damping
        .iter_mut()
        .chain(damped.vehicle.quadratic_damping.iter_mut())
    {
        *c *= 1.3;
    }
    assert!(show("heavy, damping x1.3", &damped).unattainable_ticks > 0);
    let mut added = heavy.clone();
    for a in &mut added.vehicle.added_mass {
        *a *= 1.3;
    }
    assert!(show("heavy, added mass x1.3", &added).unattainable_ticks > 0);
    assert!(demand(&scenario::load("paper").unwrap(), 10.0, 60.0).is_none());
}

/// Thrusters half or twice as fast as the law is told (the plant's only; the law's lead
/// and thrust estimate keep the nominal model): on `heavy` (the T200, the range the gains
/// were tuned over) the attitude holds within 0.02 rad; on `heavy-slow` (0.05 and 0.2 s for
/// a law told 0.1 s) nothing diverges.
/// `cargo test --release --test robust -- --nocapture thrusters_the_law` prints the numbers.
#[test]
fn thrusters_the_law_misjudges_by_two_either_way_still_hold_the_attitude() {
    for name in ["heavy", "heavy-slow"] {
        for scale in [0.5, 2.0] {
            let s = with(name, ControllerKind::PidFtsmcRobust);
            let mut plant = s.actuator.clone();
            plant.time_scale *= scale;
            plant.time_constant_s *= scale;
            let mut sim = Simulation::with_plant(s.clone(), s.vehicle.clone(), plant).unwrap();
            let out = sim.run(|_| {});
            assert!(out.diverged.is_none(), "{name} x{scale}");
            let (pos, att) = norms(&out.metrics);
            println!(
                "{name:<10} thrusters x{scale} of what the law is told: settled within {:.2} s, {pos:.2e} m, {att:.2e} rad",
                settled_within(&out.metrics)
            );
            if name == "heavy" {
                assert!(att <= 0.02, "{name} x{scale}: {att} rad");
            }
        }
    }
}

/// `heavy` with mass, damping and added mass at 0.7, 1 and 1.3 (27 points, the plant's
/// only): nothing diverges, the attitude holds everywhere, and every point that does not
/// settle within 15 s is one whose reference the thrusters cannot make.
#[test]
fn on_the_27_point_grid_every_miss_is_a_reference_the_thrusters_cannot_make() {
    use auv_studies::demand::demand;
    let nominal = with("heavy", ControllerKind::PidFtsmcRobust);
    let mut settled = 0;
    for m in [0.7, 1.0, 1.3] {
        for d in [0.7, 1.0, 1.3] {
            for a in [0.7, 1.0, 1.3] {
                let mut truth = nominal.clone();
                let v = &mut truth.vehicle;
                v.m *= m;
                for c in v
                    .linear_damping
                    .iter_mut()
                    .chain(v.quadratic_damping.iter_mut())
                {
                    *c *= d;
                }
                for c in &mut v.added_mass {
                    *c *= a;
                }
                let mut sim =
                    Simulation::with_plant_vehicle(nominal.clone(), truth.vehicle.clone()).unwrap();
                let out = sim.run(|_| {});
                assert!(
                    out.diverged.is_none(),
                    "m x{m}, damping x{d}, added mass x{a}"
                );
                let (_, att) = norms(&out.metrics);
                assert!(
                    att <= 0.02,
                    "m x{m}, damping x{d}, added mass x{a}: {att} rad"
                );
                if settled_within(&out.metrics) <= 15.0 {
                    settled += 1;
                } else {
                    let need = demand(&truth, 10.0, 60.0).unwrap();
                    assert!(
                        need.unattainable_ticks > 0,
                        "m x{m}, damping x{d}, added mass x{a}: missed with a reference it can fly"
                    );
                }
            }
        }
    }
    assert!(settled >= 18, "{settled} of 27");
}
