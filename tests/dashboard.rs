//! `auv dashboard` over real processes: the frames a page gets are the recorded states;
//! several pages at once; garbage, foreign and invented vehicles; a page that never reads;
//! a Zenoh peer that goes away and comes back; a fleet of two vehicles through one router;
//! and the errors of a port in use and a bad endpoint.

use std::collections::BTreeMap;
use std::process::Stdio;
use std::time::{Duration, Instant};

use auv_bridge::envelope::encode;
use auv_bridge::zenoh::{self, Wait};
use serde_json::Value;

mod common;
use common::*;
#[path = "common/page.rs"]
mod page;
use page::{dashboard, peer, sample, state, Page};

const T: Duration = Duration::from_secs(30);

fn wait_zenoh(page: &mut Page, up: bool) {
    page.until(T, &format!("zenoh connected = {up}"), |v| {
        (v["type"] == "status" && v["zenoh"] == up).then_some(())
    });
}

/// The six `eta` of a `trajectory.csv` row.
fn eta_of_row(row: &str) -> Vec<f64> {
    row.split(',')
        .skip(1)
        .take(6)
        .map(|f| f.parse().unwrap())
        .collect()
}

#[test]
fn every_page_gets_the_recorded_states() {
    let _serial = serial();
    let (v, dir, port, http) = (vehicle("dstate"), tmp("dstate"), free_port(), free_port());
    let log = dir.with_extension("log");
    let mut dash = dashboard(http, &["--connect", &endpoint(port)], &log);
    let mut pages: Vec<Page> = (0..3).map(|_| Page::open(http, T)).collect();
    for p in &mut pages {
        let first = p.next().expect("a frame at once");
        assert_eq!(
            first["type"], "snapshot",
            "a page starts from a snapshot: {first}"
        );
    }
    let ep = endpoint(port);
    let run = spawn_in(
        &dir,
        &[
            "run",
            "--clock",
            "realtime",
            "--duration",
            "5",
            "--vehicle",
            &v,
            "--zenoh-listen",
            &ep,
        ],
    );
    // Read every page in turn until the run ends (the plant's last state, FINAL).
    let mut states: Vec<BTreeMap<u64, Vec<f64>>> = vec![BTreeMap::new(); pages.len()];
    let mut alive: Vec<BTreeMap<String, bool>> = vec![BTreeMap::new(); pages.len()];
    let mut ended = vec![false; pages.len()];
    let t0 = Instant::now();
    while ended.iter().any(|e| !e) && t0.elapsed() < Duration::from_secs(40) {
        for (i, p) in pages.iter_mut().enumerate() {
            while let Some(f) = p.next_now() {
                if f["type"] == "alive" && f["vehicle"] == v.as_str() {
                    alive[i].insert(f["service"].as_str().unwrap().into(), f["alive"] == true);
                }
                if let Some((id, "state", s)) = sample(&f) {
                    assert_eq!(id, v, "only the one vehicle here");
                    let tick = f["env"]["tick"].as_u64().unwrap();
                    let eta = s["eta"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|x| x.as_f64().unwrap());
                    states[i].insert(tick, eta.collect());
                    ended[i] |= s["status"].as_u64().unwrap() & 1 != 0;
                }
                if ended[i] {
                    break;
                }
            }
        }
    }
    assert_completed(&run.wait_with_output().unwrap());
    let rows = csv_lines(&dir.join("trajectory.csv"));
    for (i, s) in states.iter().enumerate() {
        assert!(ended[i], "page {i} saw the run's last state");
        // From the run's start: a dashboard started before the run connects within
        // 250 ms of the bridge's listen (Zenoh's own retry took up to 3 s of the run).
        let first = *s.keys().next().unwrap();
        assert!(first < 500, "page {i}: the first state is tick {first}");
        assert!(
            s.len() >= 100,
            "page {i}: only {} states of a 5 s run",
            s.len()
        );
        for (tick, eta) in s {
            if *tick as usize == rows.len() {
                // The state after the last step: the run's end, not a row of its own.
                continue;
            }
            let row = eta_of_row(&rows[*tick as usize]);
            assert_eq!(
                eta, &row,
                "page {i}, tick {tick}: the frame is the recorded state"
            );
        }
        for svc in ["plant", "controller", "disturbance", "recorder", "bridge"] {
            assert!(
                alive[i].contains_key(svc),
                "page {i} was told of {svc}: {:?}",
                alive[i]
            );
        }
    }
    // A page that comes now starts from a snapshot with the vehicle, its info and services.
    let mut late = Page::open(http, T);
    let snap = late.next().unwrap();
    let veh = &snap["fleet"]["vehicles"][v.as_str()];
    assert_eq!(veh["info"]["vehicle_id"], v.as_str(), "{snap}");
    assert_eq!(veh["info"]["scenario"], "paper");
    assert!(
        veh["health"]["plant"]["payload"]["health"]["ticks"]
            .as_u64()
            .unwrap()
            > 0
    );
    // Then the run so far: the plotted series from the start, the recorded states (as
    // f32) at their ticks, about 50 Hz.
    let history = late
        .until(T, "the history", |f| {
            (f["type"] == "history").then(|| f.clone())
        })
        .clone();
    assert_eq!(history["vehicle"], v.as_str());
    let run_ = &history["run"];
    let ticks: Vec<u64> = run_["state"]["tick"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_u64().unwrap())
        .collect();
    assert!(ticks[0] < 500, "the history starts at tick {}", ticks[0]);
    // (250 at 50 Hz; fewer on a loaded host, whose samples come in bursts.)
    assert!(ticks.len() >= 100, "{} states in the history", ticks.len());
    assert!(ticks.windows(2).all(|w| w[1] > w[0]), "in order, once each");
    for (j, tick) in ticks.iter().enumerate() {
        if *tick as usize >= rows.len() {
            continue;
        }
        let row = eta_of_row(&rows[*tick as usize]);
        for (k, want) in row.iter().enumerate() {
            let got = run_["state"]["v"][k][j].as_f64().unwrap();
            assert!(
                (got - want).abs() <= 1e-6 * want.abs().max(1.0),
                "tick {tick} eta[{k}]: {got} vs {want}"
            );
        }
    }
    for part in ["e", "tau"] {
        assert!(
            run_[part]["tick"].as_array().unwrap().len() >= 100,
            "{part}: {}",
            run_[part]["tick"]
        );
    }
    let _ = dash.kill();
    let _ = dash.wait();
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn garbage_foreign_and_invented_vehicles_are_counted_not_shown() {
    let (v, port, http) = (vehicle("dgarb"), free_port(), free_port());
    let session = peer(port);
    let log = tmp("dgarb").with_extension("log");
    let mut dash = dashboard(http, &["--connect", &endpoint(port)], &log);
    let mut page = Page::open(http, T);
    wait_zenoh(&mut page, true);
    let key = format!("auv/{v}/state");
    let mut newer = auv_bridge::envelope::decode(&state(&v, 3)).unwrap();
    newer.format_version += 1;
    for bytes in [
        vec![0xff; 3],
        b"not bincode at all".to_vec(),
        vec![],
        state("someone-else", 5),
        encode(&newer),
        state(&v, 7),
    ] {
        session.put(&key, bytes).wait().unwrap();
    }
    // 70 vehicles invented under their own keys: 63 more are kept (64 in all), 7 counted.
    for i in 0..70 {
        let f = format!("{v}-f{i}");
        session
            .put(format!("auv/{f}/state"), state(&f, 1))
            .wait()
            .unwrap();
    }
    let status = page.until(T, "the bad samples counted", |f| {
        if let Some((id, "state", _)) = sample(f) {
            assert!(id == v || id.starts_with(&format!("{v}-f")), "{f}");
            assert_ne!(id, "someone-else");
        }
        (f["type"] == "status" && f["bad"].as_u64().unwrap() >= 12).then(|| f.clone())
    });
    let r = &status["rejected"];
    assert_eq!(r["undecodable"], 4, "{status}");
    assert_eq!(r["wrong vehicle"], 1, "{status}");
    assert_eq!(r["over the vehicle or service limit"], 7, "{status}");
    let mut later = Page::open(http, T);
    let snap = later.next().unwrap();
    let vehicles = snap["fleet"]["vehicles"].as_object().unwrap();
    assert_eq!(vehicles.len(), 64);
    assert_eq!(vehicles[v.as_str()]["tick"], 7);
    assert!(!vehicles.contains_key("someone-else"));
    let _ = dash.kill();
    let _ = dash.wait();
    let stderr = std::fs::read_to_string(&log).unwrap();
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn a_page_that_never_reads_costs_the_others_nothing() {
    let (v, port, http) = (vehicle("dslow"), free_port(), free_port());
    let session = peer(port);
    let log = tmp("dslow").with_extension("log");
    let mut dash = dashboard(http, &["--connect", &endpoint(port)], &log);
    let mut reader = Page::open(http, T);
    wait_zenoh(&mut reader, true);
    let _stalled = Page::open(http, T);
    let mut late = Page::open(http, T);
    // 40 vehicles at 200 Hz: 2000 frames/s after the dashboard's 50 Hz per series.
    let ids: Vec<String> = (0..40).map(|i| format!("{v}-{i}")).collect();
    let mut last = 0;
    let mut seen: BTreeMap<String, u64> = BTreeMap::new();
    let t0 = Instant::now();
    let mut tick = 0u64;
    while t0.elapsed() < Duration::from_secs(5) {
        tick += 1;
        for id in &ids {
            session
                .put(format!("auv/{id}/state"), state(id, tick))
                .wait()
                .unwrap();
        }
        last = tick;
        // The reading page reads all along.
        while let Some(f) = reader.next_now() {
            note(&f, &mut seen);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    // The late page reads now: it lost frames (counted), then got a fresh snapshot.
    let drops = late.until(T, "the late page is told of its drops", |f| {
        (f["type"] == "client" && f["drops"].as_u64().unwrap() > 0)
            .then(|| f["drops"].as_u64().unwrap())
    });
    eprintln!(
        "the late page dropped {drops} frames; the reader {}",
        reader.drops
    );
    // The reading page gets every vehicle's last state: the subscriber was never held up.
    reader.until(T, "the reader sees every vehicle's last tick", |f| {
        note(f, &mut seen);
        (ids.iter().all(|id| seen.get(id) == Some(&last))).then_some(())
    });
    let _ = dash.kill();
    let _ = dash.wait();
}

/// The latest tick of each vehicle, from samples and snapshots.
fn note(f: &Value, seen: &mut BTreeMap<String, u64>) {
    if let Some((id, "state", _)) = sample(f) {
        seen.insert(id.into(), f["env"]["tick"].as_u64().unwrap());
    }
    if f["type"] == "snapshot" {
        for (id, veh) in f["fleet"]["vehicles"].as_object().unwrap() {
            seen.insert(id.clone(), veh["tick"].as_u64().unwrap());
        }
    }
}

#[test]
fn a_lost_zenoh_peer_shows_and_comes_back() {
    let (v, port, http) = (vehicle("dlost"), free_port(), free_port());
    let log = tmp("dlost").with_extension("log");
    let session = peer(port);
    let mut dash = dashboard(http, &["--connect", &endpoint(port)], &log);
    let mut page = Page::open(http, T);
    wait_zenoh(&mut page, true);
    let key = format!("auv/{v}/state");
    let got = |page: &mut Page, session: &zenoh::Session, tick: u64| {
        let t0 = Instant::now();
        loop {
            session.put(&key, state(&v, tick)).wait().unwrap();
            if let Some(f) = page.next() {
                if sample(&f).is_some() && f["env"]["tick"] == tick {
                    return;
                }
            }
            assert!(t0.elapsed() < T, "tick {tick} never arrived");
        }
    };
    got(&mut page, &session, 1);
    session.close().wait().unwrap();
    drop(session);
    wait_zenoh(&mut page, false);
    let session = peer(port);
    wait_zenoh(&mut page, true);
    got(&mut page, &session, 2);
    let _ = dash.kill();
    let _ = dash.wait();
}

#[test]
fn two_vehicles_through_one_router_are_on_one_page() {
    let _serial = serial();
    let (router_port, http) = (free_port(), free_port());
    let dir = tmp("dfleet");
    std::fs::create_dir_all(&dir).unwrap();
    // The router of deploy/zenoh/router.json5, on a port of this test's own.
    let mut rc = zenoh::Config::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/deploy/zenoh/router.json5"
    ))
    .unwrap();
    rc.insert_json5(
        "listen/endpoints",
        &format!("[\"{}\"]", endpoint(router_port)),
    )
    .unwrap();
    let router = zenoh::open(rc).wait().unwrap();
    // The vehicles and the dashboard are its clients (deploy/zenoh/remote-client.json5).
    let client = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/deploy/zenoh/remote-client.json5"
    ))
    .unwrap()
    .replace("tcp/VEHICLE:7447", &endpoint(router_port));
    let client_file = dir.join("client.json5");
    std::fs::write(&client_file, client).unwrap();
    let cf = client_file.to_str().unwrap();
    let log = dir.join("dash.log");
    let mut dash = dashboard(http, &["--config", cf], &log);
    let mut page = Page::open(http, T);
    wait_zenoh(&mut page, true);
    let ids = [vehicle("dfleet-a"), vehicle("dfleet-b")];
    let runs: Vec<_> = ids
        .iter()
        .map(|v| {
            auv()
                .args([
                    "run",
                    "--clock",
                    "realtime",
                    "--duration",
                    "4",
                    "--vehicle",
                    v,
                ])
                .args(["--zenoh-config", cf, "--out"])
                .arg(dir.join(v))
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    let mut states: BTreeMap<String, u64> = BTreeMap::new();
    let mut alive: BTreeMap<String, u64> = BTreeMap::new();
    page.until(
        Duration::from_secs(40),
        "states and services of both vehicles",
        |f| {
            if let Some((id, "state", _)) = sample(f) {
                *states.entry(id.into()).or_default() += 1;
            }
            if f["type"] == "alive" && f["alive"] == true {
                *alive
                    .entry(f["vehicle"].as_str().unwrap().into())
                    .or_default() += 1;
            }
            ids.iter()
                .all(|v| {
                    states.get(v).is_some_and(|n| *n >= 50) && alive.get(v).is_some_and(|n| *n >= 5)
                })
                .then_some(())
        },
    );
    for r in runs {
        assert_completed(&r.wait_with_output().unwrap());
    }
    let mut later = Page::open(http, T);
    let snap = later.next().unwrap();
    for v in &ids {
        assert_eq!(
            snap["fleet"]["vehicles"][v.as_str()]["info"]["vehicle_id"],
            v.as_str(),
            "{snap}"
        );
    }
    let _ = dash.kill();
    let _ = dash.wait();
    drop(router);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_port_in_use_and_a_bad_endpoint_are_one_line_errors() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let out = auv()
        .args(["dashboard", "--listen", &format!("127.0.0.1:{port}")])
        .args(["--connect", &endpoint(free_port())])
        .output()
        .unwrap();
    let err = stderr_of(&out);
    assert!(!out.status.success());
    assert!(
        err.contains(&format!("--listen 127.0.0.1:{port}")) && err.contains("in use"),
        "{err}"
    );
    let out = auv()
        .args([
            "dashboard",
            "--listen",
            "127.0.0.1:0",
            "--connect",
            "nonsense",
        ])
        .output()
        .unwrap();
    let err = stderr_of(&out);
    assert!(!out.status.success());
    assert!(err.contains("endpoint \"nonsense\""), "{err}");
    let out = auv()
        .args(["dashboard", "--listen", "not-an-address"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(64), "{}", stderr_of(&out));
    assert!(!stderr_of(&out).contains("panicked"));
}

/// CPU seconds (user + system) of `pid` so far.
fn cpu_s(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    let after = &stat[stat.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = after.split(' ').collect();
    // Fields 14 and 15 of proc(5), 12 and 13 after the state.
    let ticks: f64 = f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap();
    // SAFETY: sysconf reads a constant of the system.
    ticks / unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64
}

fn pct(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Not a test but the measurement of the README: the dashboard's CPU with one and with
/// five pages, and the delay from the plant's publish (`source_ns`, CLOCK_MONOTONIC) to
/// the frame read by a WebSocket client on the same machine.
#[test]
#[ignore = "a measurement (about 35 s): cargo test --release --test dashboard -- --ignored --nocapture"]
fn measure_cpu_and_delay() {
    let (v, dir, port, http) = (
        vehicle("dmeasure"),
        tmp("dmeasure"),
        free_port(),
        free_port(),
    );
    let secs: f64 = std::env::var("AUV_MEASURE_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let dash = dashboard(
        http,
        &["--connect", &endpoint(port)],
        &dir.with_extension("log"),
    );
    let mut pages = vec![Page::open(http, T)];
    let mut run = auv()
        .args([
            "run",
            "--clock",
            "realtime",
            "--duration",
            &format!("{}", 2.0 * secs + 10.0),
            "--vehicle",
            &v,
        ])
        .args(["--zenoh-listen", &endpoint(port), "--out"])
        .arg(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    pages[0].until(T, "a first state", |f| {
        sample(f).filter(|s| s.1 == "state").map(|_| ())
    });
    drop(pages);
    for n in [1, 5] {
        // One reader thread per page, reading all along: a frame left unread is late.
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let measuring = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let readers: Vec<_> = (0..n)
            .map(|_| {
                let (stop, measuring) = (stop.clone(), measuring.clone());
                let mut p = Page::open(http, T);
                std::thread::spawn(move || {
                    use std::sync::atomic::Ordering::Relaxed;
                    let (mut delays, mut frames) = (Vec::new(), 0u64);
                    while !stop.load(Relaxed) {
                        let Some(f) = p.next() else { continue };
                        if !measuring.load(Relaxed) {
                            continue;
                        }
                        frames += 1;
                        if let Some((_, "state", s)) = sample(&f) {
                            let now = auv_shared::runtime::clock::now_ns();
                            let sent = s["source_ns"].as_u64().unwrap();
                            delays.push(now.saturating_sub(sent) as f64 / 1e6);
                        }
                    }
                    (delays, frames, p.drops)
                })
            })
            .collect();
        std::thread::sleep(Duration::from_secs(1));
        measuring.store(true, std::sync::atomic::Ordering::Relaxed);
        let (c0, t0) = (cpu_s(dash.id()), Instant::now());
        std::thread::sleep(Duration::from_secs_f64(secs));
        let cpu = (cpu_s(dash.id()) - c0) / t0.elapsed().as_secs_f64();
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let (mut delays, mut frames, mut drops) = (Vec::new(), 0, 0);
        for r in readers {
            let (d, f, x) = r.join().unwrap();
            delays.extend(d);
            frames += f;
            drops += x;
        }
        delays.sort_by(f64::total_cmp);
        eprintln!(
            "{n} page(s): dashboard CPU {:.1} % of one core; {frames} frames; plant publish -> frame: p50 {:.2} ms, p99 {:.2} ms ({} states); drops {drops}",
            cpu * 100.0,
            pct(&delays, 0.5),
            pct(&delays, 0.99),
            delays.len()
        );
    }
    signal(run.id() as i32, libc::SIGINT);
    let _ = run.wait();
    let mut dash = dash;
    let _ = dash.kill();
    let _ = dash.wait();
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_trusting_dashboard_shows_only_what_the_vehicle_signed() {
    let _serial = serial();
    let (v, dir, port, http) = (vehicle("dtrust"), tmp("dtrust"), free_port(), free_port());
    let keys = tmp("dtrust-keys");
    assert_ok(
        &auv()
            .args(["keygen", "--vehicle", &v, "--out"])
            .arg(&keys)
            .output()
            .unwrap(),
    );
    let (secret, public) = (keys.join(format!("{v}.key")), keys.join(format!("{v}.pub")));
    let log = dir.with_extension("log");
    let mut dash = dashboard(
        http,
        &[
            "--connect",
            &endpoint(port),
            "--trust",
            public.to_str().unwrap(),
        ],
        &log,
    );
    let mut page = Page::open(http, T);
    let run = auv()
        .args([
            "run",
            "--clock",
            "realtime",
            "--duration",
            "4",
            "--vehicle",
            &v,
        ])
        .args(["--zenoh-listen", &endpoint(port), "--signing-key"])
        .arg(&secret)
        .arg("--out")
        .arg(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The forger: a Zenoh client of the bridge, putting unsigned states (eta = 99) under
    // the vehicle's key and a ghost vehicle's.
    let mut config = auv_bridge::zconfig::monitor(None, Some(&endpoint(port))).unwrap();
    config.insert_json5("mode", "\"client\"").unwrap();
    let t0 = Instant::now();
    let forger = loop {
        match zenoh::open(config.clone()).wait() {
            Ok(s) => break s,
            Err(e) => assert!(t0.elapsed() < T, "the forger never connected: {e}"),
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let ghost = format!("{v}-ghost");
    let (mut states, mut ended, mut alive_plant, mut unsigned) = (0, false, false, 0);
    let t0 = Instant::now();
    while !(ended && unsigned > 0) && t0.elapsed() < Duration::from_secs(40) {
        let _ = forger.put(format!("auv/{v}/state"), state(&v, 99)).wait();
        let _ = forger
            .put(format!("auv/{ghost}/state"), state(&ghost, 99))
            .wait();
        while let Some(f) = page.next_now() {
            if let Some((id, "state", s)) = sample(&f) {
                assert_eq!(id, v, "only the trusted vehicle: {f}");
                assert_ne!(s["eta"][0], 99.0, "a forged state was shown: {f}");
                states += 1;
                ended |= s["status"].as_u64().unwrap() & 1 != 0;
            }
            alive_plant |= f["type"] == "alive" && f["service"] == "plant" && f["alive"] == true;
            if f["type"] == "status" {
                unsigned = f["rejected"]["unsigned"].as_u64().unwrap_or(0);
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_completed(&run.wait_with_output().unwrap());
    assert!(ended && states >= 50, "{states} states, ended {ended}");
    assert!(unsigned > 0, "the forgeries are counted");
    assert!(alive_plant, "aliveness from the signed roster");
    let snap = Page::open(http, T).next().unwrap();
    let vehicles = snap["fleet"]["vehicles"].as_object().unwrap();
    assert_eq!(vehicles.keys().collect::<Vec<_>>(), vec![&v], "{snap}");
    assert_eq!(
        vehicles[v.as_str()]["info"]["vehicle_id"],
        v.as_str(),
        "the signed info"
    );
    let _ = dash.kill();
    let _ = dash.wait();
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&keys);
}
