//! Replay on Zenoh: a monitor that trusts the vehicle's key shows nothing of a recording
//! played back (signed samples and signed `info` replies of an earlier run), neither with
//! the vehicle off nor beside its live run, and a vehicle that stops answering its
//! challenge turns stale, then live again when it answers.

use std::io::{BufRead, BufReader};
use std::process::Stdio;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use auv_bridge::envelope::decode_parts;
use auv_bridge::zenoh::{self, Wait};

mod common;
use common::*;

type Recording = Arc<Mutex<Vec<(String, Vec<u8>)>>>;

/// A Zenoh client of the bridge on `port` (retried while the bridge starts).
fn client_of(port: u16) -> zenoh::Session {
    let mut config = auv_bridge::zconfig::monitor(None, Some(&endpoint(port))).unwrap();
    config.insert_json5("mode", "\"client\"").unwrap();
    let t0 = Instant::now();
    loop {
        match zenoh::open(config.clone()).wait() {
            Ok(s) => return s,
            Err(e) if t0.elapsed() > Duration::from_secs(20) => panic!("client: {e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    }
}

fn keygen(v: &str, keys: &std::path::Path) -> (String, String) {
    assert_ok(
        &auv()
            .args(["keygen", "--vehicle", v, "--out"])
            .arg(keys)
            .output()
            .unwrap(),
    );
    let f = |ext: &str| keys.join(format!("{v}.{ext}")).display().to_string();
    (f("key"), f("pub"))
}

/// The attacker's player: the recording's samples put again and again, and its `info`
/// replies as the answer to every query.
struct Player {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
    _queryable: zenoh::query::Queryable<()>,
    session: zenoh::Session,
}

impl Player {
    fn start(session: zenoh::Session, v: &str, samples: Recording, replies: Vec<Vec<u8>>) -> Self {
        let key = format!("auv/{v}/info");
        let queryable = session
            .declare_queryable(key.clone())
            .callback(move |q| {
                for r in &replies {
                    let _ = q.reply(key.clone(), r.clone()).wait();
                }
            })
            .wait()
            .unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (stop, session) = (stop.clone(), session.clone());
            std::thread::spawn(move || {
                let samples = samples.lock().unwrap().clone();
                while !stop.load(Ordering::Relaxed) {
                    for (i, (k, b)) in samples.iter().enumerate() {
                        let _ = session.put(k, b.clone()).wait();
                        if i % 20 == 0 {
                            std::thread::sleep(Duration::from_millis(1));
                        }
                    }
                }
            })
        };
        Player {
            stop,
            thread: Some(thread),
            _queryable: queryable,
            session,
        }
    }
}

impl Drop for Player {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = self.session.close().wait();
    }
}

fn monitor(ep: &str, v: &str, public: &str, n: u64, timeout: u64) -> std::process::Output {
    auv()
        .args([
            "monitor",
            "--connect",
            ep,
            "--vehicle",
            v,
            "--trust",
            public,
        ])
        .args(["--json", &n.to_string(), "--timeout", &timeout.to_string()])
        .output()
        .unwrap()
}

fn lines(out: &std::process::Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(json)
        .collect()
}

#[test]
fn a_recording_played_back_is_never_shown() {
    let _serial = serial();
    let (v, keys, port) = (vehicle("zreplay"), tmp("zreplay-keys"), free_port());
    let (secret, public) = keygen(&v, &keys);
    let ep = endpoint(port);
    let run = |secs: &str, dir: &std::path::Path| {
        auv()
            .args([
                "run",
                "--clock",
                "realtime",
                "--duration",
                secs,
                "--vehicle",
                &v,
            ])
            .args(["--zenoh-listen", &ep, "--signing-key", &secret, "--out"])
            .arg(dir)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };

    // Run A, recorded by a client of its bridge: every sample, and two info replies (to a
    // plain query, and an answer to a nonce of the attacker's own).
    let (dir_a, dir_b) = (tmp("zreplay-a"), tmp("zreplay-b"));
    let run_a = run("3", &dir_a);
    let session = client_of(port);
    let recorded: Recording = Arc::default();
    let _sub = {
        let r = recorded.clone();
        session
            .declare_subscriber(format!("auv/{v}/**"))
            .callback(move |s| {
                if s.kind() == zenoh::sample::SampleKind::Put {
                    let b = s.payload().to_bytes().to_vec();
                    r.lock().unwrap().push((s.key_expr().to_string(), b));
                }
            })
            .wait()
            .unwrap()
    };
    let t0 = Instant::now();
    while recorded.lock().unwrap().len() < 20 {
        assert!(t0.elapsed() < Duration::from_secs(20), "nothing recorded");
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut replies = Vec::new();
    for sel in [
        format!("auv/{v}/info"),
        format!("auv/{v}/info?nonce={}", "ab".repeat(16)),
    ] {
        let r = session.get(sel).wait().unwrap();
        while let Ok(r) = r.recv() {
            replies.extend(r.result().ok().map(|s| s.payload().to_bytes().to_vec()));
        }
    }
    assert_eq!(replies.len(), 2, "the bridge answered both queries");
    assert_completed(&run_a.wait_with_output().unwrap());
    drop(_sub);
    session.close().wait().unwrap();
    let run_a_id = decode_parts(&recorded.lock().unwrap()[0].1)
        .unwrap()
        .env
        .run_id;

    // The vehicle off: the player listens where the monitor connects.
    let listener = zenoh::open(auv_bridge::zconfig::bridge(None, Some(&ep)).unwrap())
        .wait()
        .unwrap();
    let player = Player::start(listener, &v, recorded.clone(), replies.clone());
    let out = monitor(&ep, &v, &public, 20, 6);
    drop(player);
    let shown = lines(&out);
    assert!(
        shown.is_empty() && !out.status.success(),
        "the vehicle off, a player alone got {} of 20 lines shown: {}",
        shown.len(),
        stderr_of(&out)
    );
    let err = stderr_of(&out);
    assert!(err.contains("0 of 20 samples"), "{err}");
    assert!(err.contains("unproven"), "{err}");

    // The vehicle on (run B), the player a client of its bridge: only run B is shown.
    let run_b = run("6", &dir_b);
    let player = Player::start(client_of(port), &v, recorded.clone(), replies);
    let out = monitor(&ep, &v, &public, 60, 20);
    drop(player);
    assert_completed(&run_b.wait_with_output().unwrap());
    assert_ok(&out);
    let shown = lines(&out);
    assert_eq!(shown.len(), 60);
    let run_b_id = shown[0]["run_id"].as_u64().unwrap();
    assert_ne!(
        run_b_id, run_a_id,
        "the first line shown is of the earlier run"
    );
    for l in &shown {
        assert_eq!(l["run_id"].as_u64(), Some(run_b_id), "{l}");
    }
    let err = stderr_of(&out);
    assert!(
        err.contains("replayed"),
        "the replays were seen and refused: {err}"
    );
    for d in [dir_a, dir_b, keys] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_vehicle_that_stops_answering_turns_stale() {
    let _serial = serial();
    let (v, keys, port) = (vehicle("zstale"), tmp("zstale-keys"), free_port());
    let (secret, public) = keygen(&v, &keys);
    let ep = endpoint(port);
    // A bridge alone: it publishes its signed roster every second and answers `info`.
    let mut bridge = auv()
        .args(["service", "bridge", "--vehicle", &v, "--zenoh-listen", &ep])
        .args(["--signing-key", &secret])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut mon = auv()
        .args([
            "monitor",
            "--connect",
            &ep,
            "--vehicle",
            &v,
            "--trust",
            &public,
        ])
        .args([
            "--topic",
            "roster",
            "--alive",
            "--json",
            "1000",
            "--timeout",
            "30",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<serde_json::Value>();
    let stdout = mon.stdout.take().unwrap();
    std::thread::spawn(move || {
        for l in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(json(&l)).is_err() {
                return;
            }
        }
    });
    let pid = bridge.id() as i32;
    let next = |what: &str, within: Duration| -> serde_json::Value {
        rx.recv_timeout(within)
            .unwrap_or_else(|_| panic!("no line within {within:?}: {what}"))
    };
    // Live: proven fresh, then its rosters shown.
    let mut rosters = 0;
    let mut fresh = false;
    while rosters < 2 {
        let l = next("a live vehicle", Duration::from_secs(20));
        if l["fresh"] == true {
            fresh = true;
        } else if l["topic"] == "roster" {
            assert!(fresh, "a roster shown before the vehicle proved live: {l}");
            rosters += 1;
        }
    }
    // Stopped: stale within the proof's life (3 s) and the challenge's period (1 s).
    signal(pid, libc::SIGSTOP);
    let stopped = Instant::now();
    loop {
        let l = next("stale after SIGSTOP", Duration::from_secs(8));
        if l["fresh"] == false {
            break;
        }
        assert!(
            stopped.elapsed() < Duration::from_millis(500) || l["topic"] != "roster",
            "a roster shown from a stopped bridge: {l}"
        );
    }
    // Going on: live again, and its rosters shown again.
    signal(pid, libc::SIGCONT);
    let mut again = false;
    loop {
        let l = next("live again after SIGCONT", Duration::from_secs(10));
        if l["fresh"] == true {
            again = true;
        } else if l["topic"] == "roster" {
            assert!(again, "a roster shown while stale: {l}");
            break;
        }
    }
    let _ = mon.kill();
    let _ = mon.wait();
    signal(pid, libc::SIGTERM);
    let _ = bridge.wait();
    let _ = std::fs::remove_dir_all(&keys);
}
