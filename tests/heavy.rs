//! The Heavy, the current and the sensors in process: the measured-state path with exact
//! sensors changes nothing, noise is reproducible by seed, and what is recorded is what the
//! thrusters made.

use auv_shared::scenario::{self, Scenario};
use auv_shared::trajectory::TrajectoryRow;
use auv_sim::Simulation;

fn rows(s: Scenario) -> Vec<TrajectoryRow> {
    let mut sim = Simulation::new(s).unwrap();
    let mut out = Vec::new();
    let outcome = sim.run(|r| out.push(*r));
    assert!(outcome.diverged.is_none());
    out
}

fn short(name: &str, seconds: f64) -> Scenario {
    let mut s = scenario::load(name).unwrap();
    s.duration_s = seconds;
    s
}

/// Every number of two runs, bit for bit (NaN-safe, -0 != +0).
fn same_bits(a: &[TrajectoryRow], b: &[TrajectoryRow]) -> bool {
    let bits = |r: &TrajectoryRow| {
        let mut v = vec![r.t.to_bits()];
        for m in [
            &r.eta,
            &r.nu,
            &r.eta_ref,
            &r.tau,
            &r.d,
            &r.eta_meas,
            &r.nu_meas,
        ] {
            v.extend(m.iter().map(|x| x.to_bits()));
        }
        v.extend(r.thrust.iter().map(|x| x.to_bits()));
        v
    };
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| bits(x) == bits(y))
}

#[test]
fn exact_sensors_and_still_water_change_nothing() {
    for name in ["paper", "smc", "heavy"] {
        let base = short(name, 3.0);
        let mut explicit = base.clone();
        // The path is taken: a seed, rates of 1 kHz, zero noise and bias, zero current.
        explicit.sensors.seed = 12345;
        explicit.current.period_s = 10.0;
        assert!(explicit.sensors.is_exact() && explicit.current.is_still());
        let (a, b) = (rows(base), rows(explicit));
        assert!(same_bits(&a, &b), "{name}");
        assert!(a.iter().all(|r| r.eta_meas == r.eta && r.nu_meas == r.nu));
    }
}

#[test]
fn noise_is_reproducible_by_seed_and_only_the_controller_sees_it() {
    let a = rows(short("heavy-noisy", 2.0));
    let b = rows(short("heavy-noisy", 2.0));
    assert!(same_bits(&a, &b), "same seed, same run");
    let mut other = short("heavy-noisy", 2.0);
    other.sensors.seed += 1;
    let c = rows(other);
    assert!(!same_bits(&a, &c), "another seed, another run");
    // The measurement differs from the truth; x and y are held at 10 Hz.
    let r = &a[1234];
    assert_ne!(r.eta_meas, r.eta);
    assert_eq!(a[1201].eta_meas[0], a[1299].eta_meas[0]);
    assert_ne!(a[1299].eta_meas[0], a[1300].eta_meas[0]);
}

#[test]
fn the_recorded_tau_is_what_the_thrusters_made() {
    let s = short("heavy", 3.0);
    let b = match s.actuator.actuator() {
        auv_shared::actuator::Actuator::Heavy(h) => *h.allocator.b(),
        _ => panic!("heavy is the Heavy"),
    };
    let out = rows(s);
    let (lo, hi) = (-40.21, 51.48);
    for r in &out {
        assert!((b * r.thrust - r.tau).amax() < 1e-9, "t = {}", r.t);
        assert!(
            r.thrust.iter().all(|f| (lo..=hi).contains(f)),
            "t = {}",
            r.t
        );
    }
    // The lag: on its first tick the T200 (63 % in 20 ms) makes under 1 % of the command.
    assert!(out[0].thrust.amax() > 0.0 && out[0].thrust.amax() < 0.01 * 51.48);
    // Some thruster reaches its limit in the transient.
    let peak = out.iter().map(|r| r.thrust.amax()).fold(0.0, f64::max);
    assert!(peak > 50.0, "peak thrust {peak}");
}

#[test]
fn a_current_pushes_the_vehicle_off_a_hold() {
    // Holding a pose in a 0.2 m/s current takes thrust all the time: the drag of the
    // water going by, 1.5 N. CTC (no integral) holds it 2 cm off.
    let mut s = short("heavy", 30.0);
    s.controller.kind = auv_shared::scenario::ControllerKind::Ctc;
    s.disturbance.kind = auv_shared::scenario::DisturbanceKind::None;
    s.reference.kind = auv_shared::scenario::ReferenceKind::Hold;
    s.reference.eta = Some([0.0; 6]);
    s.current.velocity = [0.2, 0.0, 0.0];
    let out = rows(s);
    let last = out.last().unwrap();
    assert!(
        last.eta.fixed_rows::<3>(0).amax() < 0.05,
        "held: {:?}",
        last.eta
    );
    assert!(
        last.tau[0] < -1.0,
        "pushing against the current: tau_X = {}",
        last.tau[0]
    );
}
