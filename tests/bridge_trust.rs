//! Authenticity on Zenoh: with `--trust`, a monitor shows only what the vehicle's bridge
//! signed, whatever a peer on the same Zenoh network forges (unsigned samples, another
//! key's, replays, tampered samples, a sample moved to another key, liveliness tokens, info
//! replies of a fake vehicle). Without `--trust` it says it is not verifying.

use std::process::Stdio;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use auv_bridge::auth::Signer;
use auv_bridge::envelope::{decode_parts, encode, Envelope, Info, Payload, FORMAT_VERSION};
use auv_bridge::zenoh::{self, Wait};

mod common;
use common::*;

const FORGED_TICK: u64 = 999_999;

fn forged_state(vehicle: &str, run_id: u64) -> Envelope {
    Envelope {
        format_version: FORMAT_VERSION,
        vehicle_id: vehicle.to_string(),
        run_id,
        tick: FORGED_TICK,
        timestamp_ns: u64::MAX / 2,
        payload: Payload::State {
            eta: [9.0; 6],
            nu: [0.0; 6],
            status: 0,
            input_status: 0,
            source_ns: 0,
        },
    }
}

fn forged_info(vehicle: &str, other: &Signer) -> Envelope {
    Envelope {
        format_version: FORMAT_VERSION,
        vehicle_id: vehicle.to_string(),
        run_id: u64::MAX / 2,
        tick: 0,
        timestamp_ns: 0,
        payload: Payload::Info(Info {
            vehicle_id: vehicle.to_string(),
            scenario: "forged".into(),
            software_version: "0".into(),
            format_version: FORMAT_VERSION,
            start_time_unix_ns: None,
            tick_rate_hz: 1000.0,
            public_key: hex_of(other),
            duration_s: 60.0,
            actuator: "box".into(),
            tau_max: Some([113.0, 113.0, 160.0, 30.0, 30.0, 30.0]),
            thrust_limits: None,
        }),
    }
}

fn hex_of(s: &Signer) -> String {
    s.public()
        .as_bytes()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A real sample with its eta changed, its old signature kept.
fn tampered(real: &[u8]) -> Option<Vec<u8>> {
    let p = decode_parts(real).ok()?;
    let (id, sig) = p.trailer?;
    let mut env = p.env;
    if let Payload::State { eta, .. } = &mut env.payload {
        eta[0] += 1.0;
    }
    let mut b = encode(&env);
    b.extend_from_slice(id);
    b.extend_from_slice(sig);
    Some(b)
}

#[test]
fn a_trusting_monitor_shows_nothing_forged() {
    let _serial = serial();
    let (v, dir, keys, port) = (
        vehicle("ztrust"),
        tmp("ztrust"),
        tmp("ztrust-keys"),
        free_port(),
    );
    let fake = format!("{v}-fake");
    // keygen: a 0600 secret key, never overwritten without --force.
    let k = auv()
        .args(["keygen", "--vehicle", &v, "--out"])
        .arg(&keys)
        .output()
        .unwrap();
    assert_ok(&k);
    let (secret, public) = (keys.join(format!("{v}.key")), keys.join(format!("{v}.pub")));
    use std::os::unix::fs::PermissionsExt;
    assert_eq!(
        std::fs::metadata(&secret).unwrap().permissions().mode() & 0o777,
        0o600
    );
    let before = std::fs::read(&secret).unwrap();
    let again = auv()
        .args(["keygen", "--vehicle", &v, "--out"])
        .arg(&keys)
        .output()
        .unwrap();
    assert!(!again.status.success() && stderr_of(&again).contains("exists"));
    assert_eq!(std::fs::read(&secret).unwrap(), before);

    let run = auv()
        .args([
            "run",
            "--clock",
            "realtime",
            "--duration",
            "8",
            "--vehicle",
            &v,
            "--zenoh-listen",
            &endpoint(port),
            "--signing-key",
        ])
        .arg(&secret)
        .arg("--out")
        .arg(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    // The forger: a peer of the same Zenoh network, connected to the bridge.
    // A Zenoh client: the bridge routes what its clients put to the other sessions that
    // reach it (a second peer would be expected to mesh with the monitor directly).
    let mut config = auv_bridge::zconfig::monitor(None, Some(&endpoint(port))).unwrap();
    config.insert_json5("mode", "\"client\"").unwrap();
    let t0 = Instant::now();
    let session = loop {
        // A client needs its router up: retry while the bridge starts.
        match zenoh::open(config.clone()).wait() {
            Ok(s) => break s,
            Err(e) if t0.elapsed() > Duration::from_secs(20) => panic!("forger: {e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    };
    let other = Signer::new(ed25519_dalek_key(7));
    let real_state: Arc<Mutex<Option<Vec<u8>>>> = Arc::default();
    let real_command: Arc<Mutex<Option<Vec<u8>>>> = Arc::default();
    let _real_state_sub = {
        let r = real_state.clone();
        session
            .declare_subscriber(format!("auv/{v}/state"))
            .callback(move |s| {
                let b = s.payload().to_bytes().to_vec();
                // Only the bridge's samples (ours carry the forged tick).
                if decode_parts(&b).is_ok_and(|p| p.env.tick != FORGED_TICK) {
                    *r.lock().unwrap() = Some(b);
                }
            })
            .wait()
            .unwrap()
    };
    let _real_command_sub = {
        let r = real_command.clone();
        session
            .declare_subscriber(format!("auv/{v}/command"))
            .callback(move |s| *r.lock().unwrap() = Some(s.payload().to_bytes().to_vec()))
            .wait()
            .unwrap()
    };
    let _ghost = session
        .liveliness()
        .declare_token(format!("auv/{v}/alive/ghost"))
        .wait()
        .unwrap();
    let _fake_token = session
        .liveliness()
        .declare_token(format!("auv/{fake}/alive/bridge"))
        .wait()
        .unwrap();
    let mut queryables = Vec::new();
    for vehicle in [v.clone(), fake.clone()] {
        let key = format!("auv/{vehicle}/info");
        let mut signer = other.clone();
        let body = Mutex::new(signer.seal(&key, &forged_info(&vehicle, &other)));
        queryables.push(
            session
                .declare_queryable(key.clone())
                .callback(move |q| {
                    let b = body.lock().unwrap().clone();
                    let _ = q.reply(key.clone(), b).wait();
                })
                .wait()
                .unwrap(),
        );
    }
    let t0 = Instant::now();
    while real_state.lock().unwrap().is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the forger saw no state from the bridge"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let stop = Arc::new(AtomicBool::new(false));
    let forger = {
        let (stop, v, fake, session) = (stop.clone(), v.clone(), fake.clone(), session.clone());
        let (real_state, real_command, mut other) =
            (real_state.clone(), real_command.clone(), other.clone());
        std::thread::spawn(move || {
            let state_key = format!("auv/{v}/state");
            let roster_key = format!("auv/{v}/roster");
            let fake_roster_key = format!("auv/{fake}/roster");
            let mut n = 0u64;
            while !stop.load(Ordering::Relaxed) {
                let real = real_state.lock().unwrap().clone().unwrap();
                let run_id = decode_parts(&real).unwrap().env.run_id;
                let mut forged = vec![
                    encode(&forged_state(&v, run_id)),
                    other.seal(&state_key, &forged_state(&v, run_id)),
                    real.clone(),
                ];
                forged.extend(tampered(&real));
                forged.extend(real_command.lock().unwrap().clone());
                let mut roster = forged_state(&v, run_id);
                roster.payload = Payload::Roster {
                    alive: vec!["ghost".into()],
                };
                roster.timestamp_ns += n;
                for b in forged {
                    if let Err(e) = session.put(&state_key, b).wait() {
                        eprintln!("forger: {e}");
                    }
                }
                let _ = session.put(&roster_key, encode(&roster)).wait();
                let _ = session
                    .put(&roster_key, other.seal(&roster_key, &roster))
                    .wait();
                roster.vehicle_id = fake.clone();
                let _ = session
                    .put(&fake_roster_key, other.seal(&fake_roster_key, &roster))
                    .wait();
                n += 1;
                std::thread::sleep(Duration::from_millis(15));
            }
        })
    };

    let spawn = |args: Vec<String>| {
        auv()
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let s = |a: &[&str]| a.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let ep = endpoint(port);
    let public_s = public.display().to_string();
    let trusted = spawn(s(&[
        "monitor",
        "--connect",
        &ep,
        "--vehicle",
        &v,
        "--trust",
        &public_s,
        "--json",
        "120",
        "--alive",
        "--timeout",
        "20",
    ]));
    let untrusted = spawn(s(&[
        "monitor",
        "--connect",
        &ep,
        "--vehicle",
        &v,
        "--json",
        "100",
        "--timeout",
        "20",
    ]));
    let listing = spawn(s(&["monitor", "--connect", &ep, "--trust", &public_s]));
    let (trusted, untrusted, listing) = (
        trusted.wait_with_output().unwrap(),
        untrusted.wait_with_output().unwrap(),
        listing.wait_with_output().unwrap(),
    );
    stop.store(true, Ordering::Relaxed);
    forger.join().unwrap();
    let out = run.wait_with_output().unwrap();
    assert_completed(&out);
    drop(queryables);
    let _ = session.close().wait();

    // Without --trust: the one line, and the forgeries get through (so they do reach a
    // monitor on this network, and the trusted monitor's silence about them means something).
    assert_ok(&untrusted);
    assert!(
        stderr_of(&untrusted).contains("not verifying authenticity"),
        "{}",
        stderr_of(&untrusted)
    );
    let shown: Vec<serde_json::Value> = String::from_utf8_lossy(&untrusted.stdout)
        .lines()
        .map(json)
        .collect();
    assert!(
        shown.iter().any(|l| l["tick"] == FORGED_TICK),
        "an untrusting monitor shows the forged tick: {} lines, {}",
        shown.len(),
        stderr_of(&untrusted)
    );

    // With --trust: every state is the recorded one, no ghost, and each kind of forgery
    // was seen and refused for its reason.
    assert_ok(&trusted);
    let err = stderr_of(&trusted);
    assert!(!err.contains("not verifying"), "{err}");
    for kind in ["unsigned", "wrong key", "bad signature", "replayed"] {
        assert!(err.contains(kind), "no {kind} sample refused: {err}");
    }
    let rows = csv_lines(&dir.join("trajectory.csv"));
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&trusted.stdout)
        .lines()
        .map(json)
        .collect();
    let mut last = None;
    let mut states = 0;
    let mut alive = std::collections::BTreeSet::new();
    let mut proven = false;
    for l in &lines {
        if l["fresh"] == true {
            proven = true;
            continue;
        }
        assert!(
            proven,
            "shown before the vehicle answered our challenge: {l}"
        );
        if let Some(s) = l["alive"].as_str() {
            assert_ne!(s, "ghost", "a forged service shown alive");
            if l["event"] == "put" {
                alive.insert(s.to_string());
            }
            continue;
        }
        states += 1;
        assert_eq!(l["vehicle_id"], v.as_str());
        assert_eq!(l["topic"], "state");
        let tick = l["tick"].as_u64().unwrap();
        assert!(last.is_none_or(|t| tick > t), "{last:?} then {tick}");
        last = Some(tick);
        let eta: Vec<f64> = l["payload"]["state"]["eta"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let row: Vec<f64> = rows
            .get(tick as usize)
            .unwrap_or_else(|| panic!("tick {tick} is not in the recording"))
            .split(',')
            .skip(1)
            .take(6)
            .map(|f| f.parse().unwrap())
            .collect();
        assert_eq!(eta, row, "tick {tick}: the shown state is the recorded one");
    }
    assert_eq!(states, 120);
    assert!(
        alive.contains("plant") && alive.contains("bridge"),
        "aliveness from the signed roster: {alive:?}"
    );

    eprintln!("trusted monitor: {err}\nlisting: {}", stderr_of(&listing));
    // A trusting listing: our vehicle, with its real services; not the fake one.
    assert_ok(&listing);
    let list = String::from_utf8_lossy(&listing.stdout);
    assert!(list.contains(&format!("{v}: scenario paper")), "{list}");
    assert!(list.contains("plant"), "{list}");
    assert!(
        !list.contains(&fake) && !list.contains("ghost") && !list.contains("forged"),
        "{list}"
    );

    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&keys);
}

fn ed25519_dalek_key(seed: u8) -> auv_bridge::auth::SigningKey {
    auv_bridge::auth::SigningKey::from_bytes(&[seed; 32])
}

#[test]
fn the_dashboard_without_a_terminal_is_one_line_and_exit_1() {
    let out = auv()
        .args([
            "monitor",
            "--vehicle",
            "nobody",
            "--connect",
            "tcp/127.0.0.1:1",
        ])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", stderr_of(&out));
    let err = stderr_of(&out);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("needs a terminal") && err.contains("--json"),
        "{err}"
    );
    assert!(out.stdout.is_empty());
}

#[test]
fn a_bridge_that_cannot_listen_exits_non_zero_before_ready() {
    let _serial = serial();
    let held = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = held.local_addr().unwrap().port();
    let v = vehicle("zheld");
    let out = auv()
        .args([
            "service",
            "bridge",
            "--vehicle",
            &v,
            "--wait-start",
            "5",
            "--zenoh-listen",
            &endpoint(port),
        ])
        .output()
        .unwrap();
    let err = stderr_of(&out);
    assert!(!out.status.success(), "{err}");
    let last = err.lines().last().unwrap_or("");
    assert!(last.contains("Zenoh"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_no_leftovers(&v);
    drop(held);
}
