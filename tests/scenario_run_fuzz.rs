//! What the scenario loader accepts runs without a panic: random scenarios with every
//! number drawn from its documented range (the ends included) are loaded and simulated
//! for 50 ticks in process; the run ends normally or as a reported divergence, and its
//! summary is written.

use auv_shared::scenario;
use auv_sim::{self as sim, Simulation};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;

/// A number in `[lo, hi]`, the ends and zero (when inside) often.
fn num(lo: f64, hi: f64) -> BoxedStrategy<f64> {
    let mut ends = vec![Just(lo).boxed(), Just(hi).boxed(), (lo..=hi).boxed()];
    if lo < 0.0 && hi > 0.0 {
        ends.push(Just(0.0).boxed());
        ends.push((lo / 1e3..=hi / 1e3).boxed());
    }
    proptest::strategy::Union::new(ends).boxed()
}

fn vec6(lo: f64, hi: f64) -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(num(lo, hi), 6)
}

fn toml_list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// A vehicle in the ranges whose mass matrix is mostly positive definite: `z_g` a
/// fraction of `sqrt(I / m)` (M_RB positive definite iff I_x, I_y > m z_g^2), added mass
/// of the physical sign (SNAME: <= 0), or now and then positive up to a fraction of m.
fn vehicle() -> impl Strategy<Value = String> {
    (
        num(1e-3, 1e4),
        num(1e-3, 1e6),
        num(1e-3, 1e6),
        proptest::collection::vec(num(1e-3, 1e4), 3),
        -0.99f64..0.99,
        vec6(-1e5, 0.0),
        proptest::option::weighted(0.2, vec6(0.0, 0.99)),
        vec6(-1e5, 0.0),
        vec6(-1e5, 0.0),
    )
        .prop_map(|(m, w, b, i, zg_fraction, mut am, positive, ld, qd)| {
            let zg = (zg_fraction * (i[0].min(i[1]) / m).sqrt()).clamp(-10.0, 10.0);
            if let Some(f) = positive {
                // A positive added mass that M still carries: at most 0.99 of what M_RB has.
                let own = [m, m, m, i[0], i[1], i[2]];
                for k in 0..6 {
                    am[k] = f[k] * own[k] * (1.0 - zg_fraction.abs());
                }
            }
            format!(
                "[vehicle]\nm = {m:?}\nW = {w:?}\nB = {b:?}\ninertia = {}\nz_g = {zg:?}\nadded_mass = {}\nlinear_damping = {}\nquadratic_damping = {}\n",
                toml_list(&i),
                toml_list(&am),
                toml_list(&ld),
                toml_list(&qd)
            )
        })
}

fn controller() -> impl Strategy<Value = String> {
    let gains = || vec6(0.0, 1e9);
    prop_oneof![
        (
            proptest::collection::vec(gains(), 6),
            1.0001f64..=10.0,
            1e-6f64..0.999_999,
            num(1e-9, 1.0)
        )
            .prop_map(|(g, alpha, gamma, eps)| format!(
                "[controller]\nkind = \"pid-ftsmc\"\n[controller.pid_ftsmc]\nkp = {}\nki = {}\nk1 = {}\nk2 = {}\nk3 = {}\na = {}\nalpha = {alpha:?}\ngamma = {gamma:?}\neps = {eps:?}\n",
                toml_list(&g[0]),
                toml_list(&g[1]),
                toml_list(&g[2]),
                toml_list(&g[3]),
                toml_list(&g[4]),
                toml_list(&g[5])
            )),
        (gains(), gains()).prop_map(|(kp, kd)| format!(
            "[controller]\nkind = \"ctc\"\n[controller.ctc]\nkp = {}\nkd = {}\n",
            toml_list(&kp),
            toml_list(&kd)
        )),
        (gains(), gains()).prop_map(|(l, k)| format!(
            "[controller]\nkind = \"smc\"\n[controller.smc]\nlambda = {}\nK = {}\n",
            toml_list(&l),
            toml_list(&k)
        )),
    ]
}

/// A pose within the ranges: theta up to just inside +-90 deg.
fn pose() -> impl Strategy<Value = Vec<f64>> {
    let theta = num(-1.5707, 1.5707);
    (
        proptest::collection::vec(num(-1e4, 1e4), 3),
        num(-std::f64::consts::PI, std::f64::consts::PI),
        theta,
        num(-std::f64::consts::TAU, std::f64::consts::TAU),
    )
        .prop_map(|(mut p, phi, theta, psi)| {
            p.extend([phi, theta, psi]);
            p
        })
}

fn rest() -> impl Strategy<Value = String> {
    (
        any::<bool>(),
        vec6(1e-3, 1e6),
        prop_oneof![
            Just("kind = \"none\"".to_string()),
            Just("kind = \"paper\"".to_string()),
            vec6(-1e6, 1e6).prop_map(|w| format!("kind = \"constant\"\nwrench = {}", toml_list(&w))),
        ],
        prop_oneof![
            Just("kind = \"paper\"".to_string()),
            pose().prop_map(|e| format!("kind = \"hold\"\neta = {}", toml_list(&e))),
        ],
        pose(),
        vec6(-100.0, 100.0),
        any::<bool>(),
    )
        .prop_map(|(limit, tau, dist, reference, eta, nu, stage)| {
            format!(
                "duration_s = 0.05\nevaluation = \"{}\"\n[actuator]\nlimit = {limit}\ntau_max = {}\n[disturbance]\n{dist}\n[reference]\n{reference}\n[initial]\neta = {}\nnu = {}\n",
                if stage { "stage" } else { "tick" },
                toml_list(&tau),
                toml_list(&eta),
                toml_list(&nu)
            )
        })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 300,
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("proptest-regressions"))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn a_scenario_that_loads_runs_without_a_panic(
        top in rest(),
        vehicle in vehicle(),
        controller in controller(),
    ) {
        let src = format!("{top}{vehicle}{controller}");
        // Some draws fail a check that spans keys (M positive definite): those are errors.
        let Ok(s) = scenario::parse(&src, "fuzz.toml", "fuzz") else {
            return Ok(());
        };
        let mut sim = Simulation::new(s).expect("a loaded scenario builds its model");
        let mut rows = 0u64;
        let outcome = sim.run(|_| rows += 1);
        prop_assert_eq!(rows, outcome.ticks_run);
        prop_assert!(outcome.diverged.is_some() || outcome.ticks_run == 50);
        let summary = sim::summary(&sim, &outcome);
        let _ = summary.to_json();
        let _ = summary.table();
    }
}
