//! The page in headless Chromium (Debian's `chromium` and `chromium-driver`, driven over
//! WebDriver): during a realtime run the DOM shows the vehicle, a tick counter that
//! advances and its services alive; a screenshot is taken; the controller, SIGKILLed,
//! shows dead, then alive again when the supervisor has restarted it. The page's frame
//! rate (requestAnimationFrame callbacks) is printed. When the run is over the vehicle stays
//! on the page, greyed.
//!
//! Without /usr/bin/chromium and /usr/bin/chromedriver the test says so and passes, unless
//! AUV_REQUIRE_BROWSER=1 (as in .ci/run, which installs them). AUV_SCREENSHOT=FILE keeps
//! the screenshot there; AUV_FPS_SECONDS sets the frame-rate window (default 3 s).

use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::{Client, ClientBuilder};
use serde_json::{json, Value};

mod common;
use common::*;
#[path = "common/page.rs"]
mod page;

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";

/// ChromeDriver in a process group of its own, with the Chromium it starts: dropped (the
/// test done, or failed), the whole group is killed, and any Chromium left of this test's
/// profile too, so no browser outlives the test and steals the CPU from the realtime tests
/// after it.
struct Killed(Child, std::path::PathBuf);
impl Drop for Killed {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child's process group.
        unsafe { libc::kill(-(self.0.id() as i32), libc::SIGKILL) };
        let _ = self.0.kill();
        let _ = self.0.wait();
        let _ = Command::new("pkill")
            .args(["-KILL", "-f"])
            .arg(format!("user-data-dir={}", self.1.display()))
            .status();
    }
}

fn browser_present() -> bool {
    if Path::new(CHROMIUM).exists() && Path::new(CHROMEDRIVER).exists() {
        return true;
    }
    let msg =
        format!("{CHROMIUM} or {CHROMEDRIVER} missing (apt-get install chromium chromium-driver)");
    assert!(
        std::env::var("AUV_REQUIRE_BROWSER").as_deref() != Ok("1"),
        "AUV_REQUIRE_BROWSER=1 but {msg}"
    );
    eprintln!("SKIPPED: the browser test needs headless Chromium: {msg}");
    false
}

async fn webdriver(user_data: &Path) -> (Killed, Client) {
    let port = free_port();
    let driver = Killed(
        Command::new(CHROMEDRIVER)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .process_group(0)
            .spawn()
            .unwrap(),
        user_data.to_path_buf(),
    );
    let mut caps = serde_json::Map::new();
    caps.insert(
        "goog:chromeOptions".into(),
        json!({
            "binary": CHROMIUM,
            "args": [
                "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--window-size=1500,1500",
                format!("--user-data-dir={}", user_data.display()),
            ],
        }),
    );
    let t0 = Instant::now();
    loop {
        let connector = hyper_util::client::legacy::connect::HttpConnector::new();
        match ClientBuilder::new(connector)
            .capabilities(caps.clone())
            .connect(&format!("http://127.0.0.1:{port}"))
            .await
        {
            Ok(c) => return (driver, c),
            Err(e) => assert!(t0.elapsed() < Duration::from_secs(30), "chromedriver: {e}"),
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// What the page's card of `vehicle` shows, or null before it has one.
const CARD: &str = r#"
const c = document.querySelector('[data-vehicle="' + arguments[0] + '"]');
if (!c) return null;
return {
  tick: Number(c.querySelector('.tick').textContent),
  gone: c.classList.contains('gone'),
  services: Object.fromEntries([...c.querySelectorAll('.svc')].map(e => [e.dataset.service, e.classList.contains('alive')])),
  zenoh: document.getElementById('zenoh').textContent,
};"#;

async fn card_until(c: &Client, vehicle: &str, what: &str, f: impl Fn(&Value) -> bool) -> Value {
    let t0 = Instant::now();
    loop {
        let card = c.execute(CARD, vec![json!(vehicle)]).await.unwrap();
        if !card.is_null() && f(&card) {
            return card;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the page never showed {what}: {card}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

#[tokio::test(flavor = "current_thread")]
async fn the_page_shows_the_vehicle_live_and_a_restarted_controller() {
    if !browser_present() {
        return;
    }
    let _serial = serial();
    let secs: f64 = std::env::var("AUV_FPS_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3.0);
    let (v, dir, port, http) = (
        vehicle("dbrowser"),
        tmp("dbrowser"),
        free_port(),
        free_port(),
    );
    std::fs::create_dir_all(&dir).unwrap();
    // The paper scenario, with a restart backoff long enough for the page to see the death.
    let scenario = dir.join("scenario.toml");
    let paper = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/deploy/scenarios/paper.toml"
    ))
    .unwrap();
    std::fs::write(
        &scenario,
        format!("{paper}\n[supervision]\nbackoff_ms = 1500\n"),
    )
    .unwrap();
    let _dash = page::dashboard(http, &["--connect", &endpoint(port)], &dir.join("dash.log"));
    let run = auv()
        .args([
            "run",
            "--clock",
            "realtime",
            "--duration",
            &format!("{}", 11.0 + secs),
            "--vehicle",
            &v,
        ])
        .arg("--scenario")
        .arg(&scenario)
        .args(["--zenoh-listen", &endpoint(port), "--out"])
        .arg(dir.join("run"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (_driver, c) = webdriver(&dir.join("chromium")).await;
    c.goto(&format!("http://127.0.0.1:{http}/")).await.unwrap();
    assert_eq!(c.title().await.unwrap(), "auv dashboard");
    let services = ["plant", "controller", "disturbance", "recorder", "bridge"];
    let all_alive = |card: &Value| services.iter().all(|s| card["services"][s] == true);
    let first = card_until(&c, &v, "the services alive and a tick", |card| {
        all_alive(card) && card["tick"].as_u64() > Some(0) && card["gone"] == false
    })
    .await;
    let t1 = first["tick"].as_u64().unwrap();
    card_until(&c, &v, "the tick counter advancing", |card| {
        card["tick"].as_u64() > Some(t1)
    })
    .await;
    // Frame rate: requestAnimationFrame callbacks over a window.
    let f0 = c
        .execute("return window.auvFrames", vec![])
        .await
        .unwrap()
        .as_f64()
        .unwrap();
    let t0 = Instant::now();
    tokio::time::sleep(Duration::from_secs_f64(secs)).await;
    let f1 = c
        .execute("return window.auvFrames", vec![])
        .await
        .unwrap()
        .as_f64()
        .unwrap();
    eprintln!(
        "page frame rate: {:.1} frames/s over {secs} s",
        (f1 - f0) / t0.elapsed().as_secs_f64()
    );
    // The run's progress against its duration, and the actuator box of its info.
    let detail = c
        .execute(
            "return [document.getElementById('progress').textContent, document.getElementById('limits').textContent]",
            vec![],
        )
        .await
        .unwrap();
    let total = format!(" of {:.0} s (", 11.0 + secs);
    assert!(detail[0].as_str().unwrap().contains(&total), "{detail}");
    assert!(
        detail[1]
            .as_str()
            .unwrap()
            .contains("+-113, 113, 160, 30, 30, 30"),
        "{detail}"
    );
    let png = c.screenshot().await.unwrap();
    assert!(png.starts_with(b"\x89PNG"), "a PNG screenshot");
    std::fs::write(dir.join("dashboard.png"), &png).unwrap();
    if let Ok(path) = std::env::var("AUV_SCREENSHOT") {
        std::fs::write(&path, &png).unwrap();
        eprintln!("screenshot: {path}");
    }
    // SIGKILL the controller: dead on the page, then alive again (restarted).
    let pid = service_pid(&v, "controller").expect("the controller's pid");
    signal(pid, libc::SIGKILL);
    card_until(&c, &v, "the controller dead", |card| {
        card["services"]["controller"] == false
    })
    .await;
    card_until(&c, &v, "the controller alive again", all_alive).await;
    assert_ne!(
        service_pid(&v, "controller"),
        Some(pid),
        "a new controller process"
    );
    let out = run.wait_with_output().unwrap();
    // The run is over: the vehicle stays on the page, greyed, its services dead.
    let last = card_until(&c, &v, "the vehicle greyed", |card| card["gone"] == true).await;
    assert!(
        services.iter().all(|s| last["services"][s] == false),
        "{last}"
    );
    c.close().await.unwrap();
    // An unplanned death fails the run (exit 3) after the restart; anything else is wrong.
    // (or 4: the failsafe covered more than 1 % of the ticks while it was down).
    let code = out.status.code();
    assert!(
        matches!(code, Some(3 | 4)),
        "{code:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// One forged health sample with NaN fields (`null` in the frame) for the vehicle the page
/// shows in detail, and a state with a NaN: the page goes on, and another vehicle's card
/// goes on counting its ticks.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_null_field_stops_no_vehicle_from_updating() {
    if !browser_present() {
        return;
    }
    use auv_bridge::envelope::{encode, Envelope, Payload, FORMAT_VERSION};
    use auv_bridge::zenoh::Wait;
    let (port, http, dir) = (free_port(), free_port(), tmp("dnull"));
    std::fs::create_dir_all(&dir).unwrap();
    let env = |vehicle: &str, tick: u64, payload: Payload| {
        encode(&Envelope {
            format_version: FORMAT_VERSION,
            vehicle_id: vehicle.into(),
            run_id: 1,
            tick,
            timestamp_ns: tick,
            payload,
        })
    };
    let state = |eta0: f64| Payload::State {
        eta: [eta0, 0.0, 0.0, 0.0, 0.0, 0.0],
        nu: [0.0; 6],
        status: 0,
        input_status: 0,
        source_ns: 0,
    };
    // "a" sorts first: the vehicle the page selects, whose health table is drawn.
    let (a, b) = (vehicle("a-nan"), vehicle("b-live"));
    let peer = page::peer(port);
    let _dash = page::dashboard(http, &["--connect", &endpoint(port)], &dir.join("dash.log"));
    let (_driver, c) = webdriver(&dir.join("chromium")).await;
    c.goto(&format!("http://127.0.0.1:{http}/")).await.unwrap();
    let put = |vehicle: &str, topic: &str, bytes: Vec<u8>| {
        let _ = peer.put(format!("auv/{vehicle}/{topic}"), bytes).wait();
    };
    let mut tick = 0;
    // Both vehicles on the page first.
    loop {
        tick += 1;
        put(&a, "state", env(&a, tick, state(0.0)));
        put(&b, "state", env(&b, tick, state(0.0)));
        let card = c.execute(CARD, vec![json!(b)]).await.unwrap();
        if !card.is_null() && card["tick"].as_u64() > Some(0) {
            break;
        }
        assert!(tick < 600, "the page never showed {b}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let nan = Payload::Health {
        service: "plant".into(),
        phase: 2,
        status: 0,
        ticks: 1,
        deadline_misses: 0,
        lateness_p50_us: f64::NAN,
        lateness_p99_us: f64::NAN,
        lateness_max_us: f64::INFINITY,
        tick_rate_hz: f64::NAN,
    };
    put(&a, "health/plant", env(&a, tick, nan));
    put(&a, "state", env(&a, tick + 1, state(f64::NAN)));
    let sent = tick + 1;
    // b goes on: its card counts past every tick sent before the NaN.
    for _ in 0..40 {
        tick += 1;
        put(&b, "state", env(&b, tick, state(0.0)));
        tokio::time::sleep(Duration::from_millis(25)).await;
    }
    let last = tick;
    card_until(&c, &b, "the other vehicle's ticks after the NaN", |card| {
        card["tick"].as_u64() == Some(last)
    })
    .await;
    // The NaN's vehicle still drawn, its missing numbers shown as "?".
    let row = c
        .execute(
            "const r = document.querySelector('#services tr[data-service=\"plant\"]'); return r && r.textContent",
            vec![],
        )
        .await
        .unwrap();
    assert!(row.as_str().is_some_and(|t| t.contains("? Hz")), "{row}");
    assert!(sent > 0);
    c.close().await.unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}
