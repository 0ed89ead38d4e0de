//! What a dashboard without `--trust` concedes to the network, and what it keeps: vehicles
//! invented in a burst fill its fleet only while they talk (a vehicle that comes later
//! appears once they stop); the pages are capped (one more gets HTTP 503 and why); its
//! threads run at nice 10, below a vehicle's services.

use std::net::TcpStream;
use std::time::{Duration, Instant};

use auv_bridge::zenoh::Wait;

mod common;
use common::*;
#[path = "common/page.rs"]
mod page;
use page::{dashboard, peer, sample, state, Page};

const T: Duration = Duration::from_secs(30);

fn wait_zenoh(page: &mut Page) {
    page.until(T, "zenoh connected", |v| {
        (v["type"] == "status" && v["zenoh"] == true).then_some(())
    });
}

#[test]
fn invented_vehicles_that_stop_talking_make_room_for_a_real_one() {
    let (v, port, http) = (vehicle("devict"), free_port(), free_port());
    let session = peer(port);
    let log = tmp("devict").with_extension("log");
    let mut dash = dashboard(http, &["--connect", &endpoint(port)], &log);
    let mut page = Page::open(http, T);
    wait_zenoh(&mut page);
    // 3 s of 100 invented vehicles, 20 samples a second each: the fleet's 64 are full.
    let t0 = Instant::now();
    let mut tick = 0;
    while t0.elapsed() < Duration::from_secs(3) {
        tick += 1;
        for i in 0..100 {
            let f = format!("{v}-forged{i}");
            let _ = session
                .put(format!("auv/{f}/state"), state(&f, tick))
                .wait();
        }
        while page.next_now().is_some() {}
        std::thread::sleep(Duration::from_millis(50));
    }
    page.until(T, "the fleet over its limit", |f| {
        (f["type"] == "status"
            && f["rejected"]["over the vehicle or service limit"].as_u64() > Some(0))
        .then_some(())
    });
    // Then the real vehicle, talking all along: shown once the invented ones are silent.
    let real = format!("{v}-real");
    let mut evicted = 0;
    let t0 = Instant::now();
    let shown = loop {
        tick += 1;
        let _ = session
            .put(format!("auv/{real}/state"), state(&real, tick))
            .wait();
        let mut shown = false;
        while let Some(f) = page.next_now() {
            shown |= sample(&f).is_some_and(|(id, _, _)| id == real);
            evicted += u64::from(f["type"] == "evicted");
        }
        if shown || t0.elapsed() > Duration::from_secs(25) {
            break shown;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    assert!(
        shown,
        "the real vehicle never appeared (the fleet stayed full)"
    );
    assert!(evicted > 0, "the pages were told of the vehicles forgotten");
    let snap = Page::open(http, T).next().unwrap();
    let vehicles = snap["fleet"]["vehicles"].as_object().unwrap();
    assert!(vehicles.contains_key(&real), "{snap}");
    assert!(vehicles.len() <= 64);
    let _ = dash.kill();
    let _ = dash.wait();
    let stderr = std::fs::read_to_string(&log).unwrap();
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// A WebSocket handshake's refusal: its status and body, or `None` if it was accepted.
fn refused(http: u16) -> Option<(u16, String)> {
    let tcp = TcpStream::connect(("127.0.0.1", http)).unwrap();
    match tungstenite::client(format!("ws://127.0.0.1:{http}/ws"), tcp) {
        Ok(_) => None,
        Err(tungstenite::HandshakeError::Failure(tungstenite::Error::Http(r))) => Some((
            r.status().as_u16(),
            String::from_utf8_lossy(r.body().as_deref().unwrap_or_default()).into_owned(),
        )),
        Err(e) => panic!("the handshake: {e}"),
    }
}

#[test]
fn the_seventeenth_page_is_refused_with_503_and_why() {
    let (port, http) = (free_port(), free_port());
    let log = tmp("dcap").with_extension("log");
    let mut dash = dashboard(http, &["--connect", &endpoint(port)], &log);
    let mut pages: Vec<Page> = (0..16).map(|_| Page::open(http, T)).collect();
    for p in &mut pages {
        assert_eq!(p.next().unwrap()["type"], "snapshot");
    }
    let (status, body) = refused(http).expect("a 17th page was accepted");
    assert_eq!(status, 503, "{body}");
    assert!(
        body.contains("16 pages") && body.contains("--max-clients"),
        "{body}"
    );
    // One closed: its seat is given back.
    drop(pages.pop());
    let t0 = Instant::now();
    while refused(http).is_some() {
        assert!(
            t0.elapsed() < T,
            "the seat of a closed page was not given back"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let _ = dash.kill();
    let _ = dash.wait();
    // The flag, and its bounds.
    let mut two = dashboard(
        http,
        &["--connect", &endpoint(port), "--max-clients", "2"],
        &log,
    );
    let _pages: Vec<Page> = (0..2).map(|_| Page::open(http, T)).collect();
    assert_eq!(refused(http).map(|r| r.0), Some(503));
    let _ = two.kill();
    let _ = two.wait();
    let out = auv()
        .args(["dashboard", "--listen", "127.0.0.1:0", "--max-clients", "0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        stderr_of(&out).contains("--max-clients 0: 1 to 1024"),
        "{}",
        stderr_of(&out)
    );
}

/// The nice value of every thread of `pid`.
fn nices(pid: u32) -> Vec<i64> {
    let mut out = Vec::new();
    for t in std::fs::read_dir(format!("/proc/{pid}/task"))
        .unwrap()
        .flatten()
    {
        let stat = std::fs::read_to_string(t.path().join("stat")).unwrap();
        let after = &stat[stat.rfind(')').unwrap() + 2..];
        // Field 19 of proc(5), the 17th after the state.
        out.push(after.split(' ').nth(16).unwrap().parse().unwrap());
    }
    out
}

#[test]
fn the_dashboard_runs_below_the_vehicle_services() {
    let (port, http) = (free_port(), free_port());
    let log = tmp("dnice").with_extension("log");
    for (args, want) in [(vec![], 10), (vec!["--nice", "0"], 0)] {
        let mut a = vec!["--connect".to_string(), endpoint(port)];
        a.extend(args.iter().map(|s| s.to_string()));
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let mut dash = dashboard(http, &a, &log);
        let mut page = Page::open(http, T);
        assert!(page.next().is_some());
        let n = nices(dash.id());
        assert!(n.len() > 2, "the dashboard's threads: {n:?}");
        assert!(
            n.iter().all(|x| *x == want),
            "{args:?}: nice of its threads {n:?}"
        );
        let _ = dash.kill();
        let _ = dash.wait();
    }
}
