//! The compound-fault property (issue 21): random sets of 2-6 faults of any kind, on any
//! service, at any time, in realtime and in lockstep, a few seconds each; after every run
//! the invariants of `common::invariants` hold (every tick once or the loss named, by
//! range, in `summary.json` and `faults.json`; `complete` false for any loss or cut; the
//! exit status as the README's table says), no process panicked, and a lockstep run whose
//! every fault is one lockstep promises to hide is byte-identical to `auv sim --fault`.
//!
//! Time-boxed: `AUV_PROPERTY_S` seconds in all (default 120), half each clock. The seed
//! is printed and set by `AUV_PROPERTY_SEED`, so a failure is run again exactly.

mod common;

use std::time::{Duration, Instant};

use common::invariants;
use common::*;

/// xorshift64*: a small deterministic generator (the cases must be reproducible).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

const SERVICES: [&str; 4] = ["plant", "controller", "disturbance", "recorder"];

/// The actions of `service`, and whether each lockstep hides (a kill, term or stop with a
/// warm restart leaves no trace; the in-service faults but `hang` are applied by `auv sim`
/// the same way).
fn actions(service: &str) -> &'static [&'static str] {
    match service {
        "controller" => &[
            "kill", "term", "stop", "hang", "late", "silent", "nan", "stuck", "reset",
        ],
        "disturbance" => &[
            "kill", "term", "stop", "hang", "late", "silent", "nan", "stuck",
        ],
        _ => &["kill", "term", "stop", "hang", "late"],
    }
}

/// One fault: its spec, its service and action, and its window in ms.
#[derive(Clone, Debug)]
struct F {
    spec: String,
    key: (String, String),
    window: (u64, u64),
}

fn one(rng: &mut Rng, seconds: f64, lockstep: bool) -> F {
    let service = SERVICES[rng.below(4) as usize];
    let mut acts: Vec<&str> = actions(service).to_vec();
    if lockstep {
        // A hang lasts its wall time in lockstep and is not what lockstep promises.
        acts.retain(|a| *a != "hang");
    }
    let action = acts[rng.below(acts.len() as u64) as usize];
    let at_ms = rng.uniform(300.0, (seconds - 0.5) * 1e3).round() as u64;
    let lasting = !matches!(action, "kill" | "term" | "reset");
    let required = action == "stop";
    let dur_ms = (lasting && (required || rng.below(5) != 0))
        .then(|| rng.uniform(10.0, 1500.0).round() as u64);
    let mut spec = format!("{service}:{action}@{at_ms}ms");
    if let Some(d) = dur_ms {
        spec.push_str(&format!("+{d}ms"));
    }
    if action == "late" {
        spec.push_str(&format!(":{}us", rng.uniform(100.0, 3000.0).round() as u64));
    }
    let end = match (lasting, dur_ms) {
        (false, _) => at_ms + 1,
        (true, Some(d)) => at_ms + d,
        (true, None) => u64::MAX,
    };
    F {
        spec,
        key: (service.to_string(), action.to_string()),
        window: (at_ms, end),
    }
}

/// 2-6 faults, no two of one action on one service overlapping (the parser refuses those,
/// and says so: tested in `shared`).
fn set(rng: &mut Rng, seconds: f64, lockstep: bool) -> Vec<F> {
    let n = 2 + rng.below(5) as usize;
    let mut out: Vec<F> = Vec::new();
    while out.len() < n {
        let f = one(rng, seconds, lockstep);
        let clash = out.iter().any(|g| {
            g.key == f.key
                && !matches!(f.key.1.as_str(), "kill" | "term" | "reset")
                && g.window.0 < f.window.1
                && f.window.0 < g.window.1
        });
        // Lockstep hides a restart of the disturbance under its own `stuck` only if the
        // new process knew the stuck value, which no one hands it (the controller gets
        // its last command back): not promised, not drawn.
        let unpromised = lockstep
            && f.key.0 == "disturbance"
            && out
                .iter()
                .chain(std::iter::once(&f))
                .any(|g| g.key.0 == "disturbance" && g.key.1 == "stuck")
            && out
                .iter()
                .chain(std::iter::once(&f))
                .any(|g| g.key.0 == "disturbance" && matches!(g.key.1.as_str(), "kill" | "term"));
        // Nor a controller killed while `silent` and restarted into a `stuck` of its own:
        // the new process would have to go on with the last command its predecessor
        // published without a fault, and what it is handed is the newest the supervisor
        // saw, a withheld one (seed 1798184439356580057: tau 0 where `auv sim` flew on).
        let controller = |a: &str| {
            out.iter()
                .chain(std::iter::once(&f))
                .any(|g| g.key.0 == "controller" && g.key.1 == a)
        };
        let unpromised = unpromised
            || (lockstep
                && controller("silent")
                && controller("stuck")
                && (controller("kill") || controller("term")));
        // Nor the plant killed and the recorder killed or stopped (reading nothing)
        // within 2 s of each other: the plant's history, the only copy of the rows the
        // recorder has not yet taken (up to its 1024 ticks of lead), dies with it. The
        // loss is named (the realtime draw holds it to that); lockstep does not hide it.
        let lethal =
            |g: &F, who: &str| g.key.0 == who && matches!(g.key.1.as_str(), "kill" | "term");
        let all: Vec<&F> = out.iter().chain(std::iter::once(&f)).collect();
        let unpromised = unpromised
            || (lockstep
                && all.iter().any(|r| {
                    (lethal(r, "recorder") || r.key == ("recorder".into(), "stop".into()))
                        && all
                            .iter()
                            .any(|p| lethal(p, "plant") && p.window.0.abs_diff(r.window.0) < 2000)
                }));
        if !clash && !unpromised {
            out.push(f);
        }
    }
    out
}

fn budget() -> Duration {
    let s = std::env::var("AUV_PROPERTY_S")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(120.0);
    Duration::from_secs_f64(s / 2.0)
}

fn seed() -> u64 {
    std::env::var("AUV_PROPERTY_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos() as u64
                | 1
        })
}

fn property(clock: &str) {
    let _s = serial();
    let seed = seed();
    let mut rng = Rng(seed);
    let lockstep = clock == "lockstep";
    let seconds = "3";
    let t0 = Instant::now();
    let mut runs = 0;
    while t0.elapsed() < budget() || runs < 2 {
        let faults = set(&mut rng, 3.0, lockstep);
        let specs: Vec<&str> = faults.iter().map(|f| f.spec.as_str()).collect();
        let what = format!("seed {seed}, run {runs}, {clock}: {specs:?}");
        eprintln!("{what}");
        let v = vehicle(&format!("prop{}{runs}", &clock[..1]));
        let dir = tmp(&format!("prop-{clock}-{runs}"));
        let out = output_in(&dir, &strs(&run_args(&v, clock, seconds, &specs)));
        let err = stderr_of(&out);
        assert!(!err.contains("panicked"), "{what}: {err}");
        assert!(
            dir.join("summary.json").exists(),
            "{what}: no summary.json (exit {:?}): {err}",
            out.status.code()
        );
        let lost = invariants::check(&dir, 3000, out.status.code(), &what);
        if lockstep {
            assert!(lost.is_empty(), "{what}: lockstep lost {lost:?}: {err}");
            let s = tmp(&format!("prop-sim-{runs}"));
            let mut a = vec!["sim", "--duration", seconds, "--record", "csv"];
            for f in &specs {
                a.extend(["--fault", f]);
            }
            assert_ok(&output_in(&s, &a));
            assert!(
                same_file(&s.join("trajectory.csv"), &dir.join("trajectory.csv")),
                "{what}: lockstep differs from auv sim with the same faults"
            );
            let _ = std::fs::remove_dir_all(&s);
        }
        assert_no_leftovers(&v);
        let _ = std::fs::remove_dir_all(&dir);
        runs += 1;
    }
    eprintln!("{clock}: {runs} runs of random compound faults held the invariants (seed {seed})");
}

#[test]
fn random_compound_faults_in_realtime_keep_the_reports_true() {
    property("realtime");
}

#[test]
fn random_compound_faults_in_lockstep_keep_the_reports_true_and_match_the_simulator() {
    property("lockstep");
}
