//! The decoder and the verifier against hostile bytes (proptest): random bytes and random
//! mutations of valid signed envelopes never panic, and a mutated envelope never verifies.
//!
//! The seed corpus (`tests/corpus/*.bin`) is one valid signed envelope per payload kind,
//! signed with the fixed test key below; `corpus_is_the_current_format` regenerates it in
//! memory and compares, so a format change that forgets to bump the corpus fails here.
//! Rewrite it with `AUV_WRITE_CORPUS=1 cargo test --release -p auv-bridge --test
//! envelope_fuzz corpus`.

use std::path::PathBuf;

use auv_bridge::auth::{Signer, SigningKey, Verifier};
use auv_bridge::envelope::{decode, Envelope, Info, Payload, VehicleView, FORMAT_VERSION};
use proptest::prelude::*;

const VEHICLE: &str = "rov1";

fn signer() -> Signer {
    Signer::new(SigningKey::from_bytes(&[42; 32]))
}

fn verifier() -> Verifier {
    Verifier::new(VEHICLE, signer().public())
}

fn env(tick: u64, payload: Payload) -> Envelope {
    Envelope {
        format_version: FORMAT_VERSION,
        vehicle_id: VEHICLE.into(),
        run_id: 1_765_000_000_000_000_000,
        tick,
        timestamp_ns: 1_765_000_001_000_000_000 + tick,
        payload,
    }
}

/// (file stem, key expression, envelope)
fn seeds() -> Vec<(&'static str, String, Envelope)> {
    let k = |t: &str| format!("auv/{VEHICLE}/{t}");
    let v6 = |x: f64| [x, -x, 0.5 * x, 1e-9, -0.0, f64::MAX];
    vec![
        (
            "state",
            k("state"),
            env(
                20,
                Payload::State {
                    eta: v6(1.5),
                    nu: v6(0.25),
                    status: 0,
                    input_status: 1,
                    source_ns: 123_456_789,
                },
            ),
        ),
        (
            "command",
            k("command"),
            env(
                40,
                Payload::Command {
                    tau: v6(10.0),
                    status: 2,
                },
            ),
        ),
        (
            "disturbance",
            k("disturbance"),
            env(60, Payload::Disturbance { wrench: v6(3.0) }),
        ),
        (
            "telemetry",
            k("telemetry"),
            env(
                80,
                Payload::Telemetry {
                    eta_ref: v6(1.0),
                    e: v6(1e-3),
                    s: v6(2e-3),
                    s_pid: v6(3e-3),
                    u_r: v6(4.0),
                    saturated: true,
                },
            ),
        ),
        (
            "health-plant",
            k("health/plant"),
            env(
                1000,
                Payload::Health {
                    service: "plant".into(),
                    phase: 2,
                    status: 0,
                    ticks: 1000,
                    deadline_misses: 3,
                    lateness_p50_us: 12.5,
                    lateness_p99_us: 40.0,
                    lateness_max_us: 900.0,
                    tick_rate_hz: 1000.0,
                },
            ),
        ),
        (
            "roster",
            k("roster"),
            env(
                1000,
                Payload::Roster {
                    alive: vec!["bridge".into(), "controller".into(), "plant".into()],
                },
            ),
        ),
        (
            "info",
            k("info"),
            env(
                0,
                Payload::Info(Info {
                    vehicle_id: VEHICLE.into(),
                    scenario: "paper".into(),
                    software_version: "0.1.0".into(),
                    format_version: FORMAT_VERSION,
                    start_time_unix_ns: Some(1_765_000_000_500_000_000),
                    tick_rate_hz: 1000.0,
                    public_key: "00".repeat(32),
                    duration_s: 60.0,
                    actuator: "box".into(),
                    tau_max: Some([113.0, 113.0, 160.0, 30.0, 30.0, 30.0]),
                    thrust_limits: None,
                }),
            ),
        ),
        (
            "vehicle",
            k("vehicle"),
            env(
                1000,
                Payload::Vehicle(VehicleView {
                    heard: true,
                    armed: true,
                    mode: "MANUAL".into(),
                    commanded: true,
                    heartbeat_age_ms: Some(12.0),
                    state_age_ms: None,
                    rates_hz: vec![("ATTITUDE".into(), 200.0), ("HEARTBEAT".into(), 50.0)],
                    battery_v: Some(15.8),
                    battery_pct: Some(-1),
                    depth_sensor: true,
                    depth_source: "position estimate (LOCAL_POSITION_NED)".into(),
                    state_refused: u64::MAX,
                    ..VehicleView::default()
                }),
            ),
        ),
    ]
}

fn corpus_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/corpus"))
}

/// (key expression, signed bytes) of every committed seed.
fn corpus() -> Vec<(String, Vec<u8>)> {
    seeds()
        .into_iter()
        .map(|(stem, key, _)| {
            let p = corpus_dir().join(format!("{stem}.bin"));
            let b = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            (key, b)
        })
        .collect()
}

#[test]
fn corpus_is_the_current_format() {
    let mut s = signer();
    for (stem, key, e) in seeds() {
        let bytes = s.seal(&key, &e);
        let p = corpus_dir().join(format!("{stem}.bin"));
        if std::env::var_os("AUV_WRITE_CORPUS").is_some() {
            std::fs::write(&p, &bytes).unwrap();
        }
        assert_eq!(
            std::fs::read(&p).unwrap_or_default(),
            bytes,
            "{}: not the current format (see the module doc)",
            p.display()
        );
        assert_eq!(verifier().authentic(&key, &bytes).unwrap(), e);
        assert_eq!(decode(&bytes).unwrap(), e);
    }
}

#[derive(Debug, Clone)]
enum Mutation {
    Flip { at: usize, bit: u8 },
    Set { at: usize, to: u8 },
    Truncate { at: usize },
    Insert { at: usize, byte: u8 },
    Delete { at: usize },
    Swap { a: usize, b: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let at = any::<usize>();
    prop_oneof![
        (at, 0u8..8).prop_map(|(at, bit)| Mutation::Flip { at, bit }),
        (at, any::<u8>()).prop_map(|(at, to)| Mutation::Set { at, to }),
        at.prop_map(|at| Mutation::Truncate { at }),
        (at, any::<u8>()).prop_map(|(at, byte)| Mutation::Insert { at, byte }),
        at.prop_map(|at| Mutation::Delete { at }),
        (at, any::<usize>()).prop_map(|(a, b)| Mutation::Swap { a, b }),
    ]
}

fn apply(b: &mut Vec<u8>, m: &Mutation) {
    let n = b.len();
    if n == 0 && !matches!(m, Mutation::Insert { .. }) {
        return;
    }
    match *m {
        Mutation::Flip { at, bit } => b[at % n] ^= 1 << bit,
        Mutation::Set { at, to } => b[at % n] = to,
        Mutation::Truncate { at } => b.truncate(at % n),
        Mutation::Insert { at, byte } => b.insert(at % (n + 1), byte),
        Mutation::Delete { at } => {
            b.remove(at % n);
        }
        Mutation::Swap { a, b: c } => b.swap(a % n, c % n),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic_and_never_verify(bytes in proptest::collection::vec(any::<u8>(), 0..700)) {
        let _ = decode(&bytes);
        prop_assert!(verifier().authentic("auv/rov1/state", &bytes).is_err());
    }

    #[test]
    fn mutated_envelopes_never_verify(
        seed in 0usize..7,
        ms in proptest::collection::vec(mutation(), 1..4),
    ) {
        let corpus = corpus();
        let (key, good) = &corpus[seed % corpus.len()];
        let mut bad = good.clone();
        for m in &ms {
            apply(&mut bad, m);
        }
        prop_assume!(&bad != good);
        let _ = decode(&bad);
        prop_assert!(verifier().authentic(key, &bad).is_err(), "{:?} verified", ms);
    }

    #[test]
    fn a_valid_envelope_never_verifies_under_another_key_expression(
        seed in 0usize..7,
        topic in "[a-z]{1,12}(/[a-z]{1,8})?",
    ) {
        let corpus = corpus();
        let (key, good) = &corpus[seed % corpus.len()];
        let other = format!("auv/rov1/{topic}");
        prop_assume!(&other != key);
        prop_assert!(verifier().authentic(&other, good).is_err());
    }
}
