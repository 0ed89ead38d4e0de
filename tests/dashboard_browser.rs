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

/// Run `script` on the page (with `vehicle` as its argument) until `f` holds of what it
/// returns (null: not yet), for at most 30 s.
async fn page_until(
    c: &Client,
    script: &str,
    vehicle: &str,
    what: &str,
    f: impl Fn(&Value) -> bool,
) -> Value {
    let t0 = Instant::now();
    loop {
        let v = c.execute(script, vec![json!(vehicle)]).await.unwrap();
        if !v.is_null() && f(&v) {
            return v;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the page never showed {what}: {v}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

async fn card_until(c: &Client, vehicle: &str, what: &str, f: impl Fn(&Value) -> bool) -> Value {
    page_until(c, CARD, vehicle, what, f).await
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
    use auv_bridge::envelope::Payload;
    use auv_bridge::zenoh::Wait;
    let (port, http, dir) = (free_port(), free_port(), tmp("dnull"));
    std::fs::create_dir_all(&dir).unwrap();
    let env = page::forged;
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
    // (Its p99 lateness: a service not alive shows no rate.)
    assert!(row.as_str().is_some_and(|t| t.contains("? us")), "{row}");
    assert!(sent > 0);
    c.close().await.unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}

/// What the plots of the selected vehicle hold: the first and last time of the pose plot,
/// its points, the card's and the header's words, the services' states.
const PLOTS: &str = r#"
const p = window.auvPlots && window.auvPlots.dof && window.auvPlots.dof[0];
const t = p ? p.data[0] : [];
const c = document.querySelector('[data-vehicle="' + arguments[0] + '"]');
return {
  first: t.length ? t[0] : null,
  last: t.length ? t[t.length - 1] : null,
  points: t.length,
  errors: window.auvPlots.epos ? window.auvPlots.epos.data[0].length : 0,
  force: window.auvPlots.force ? window.auvPlots.force.data[0].length : 0,
  card: c ? c.textContent : null,
  title: document.getElementById('vtitle').textContent,
  zenoh: document.getElementById('zenoh').textContent,
  zenohClass: document.getElementById('zenoh').className,
  services: c ? Object.fromEntries([...c.querySelectorAll('.svc')].map(e => [e.dataset.service, e.className])) : {},
  rows: [...document.querySelectorAll('#services tbody tr')].map(r => r.textContent),
};"#;

async fn plots_until(c: &Client, vehicle: &str, what: &str, f: impl Fn(&Value) -> bool) -> Value {
    page_until(c, PLOTS, vehicle, what, f).await
}

/// A page opened 4 s into a run draws the run from its start (the dashboard's history),
/// not from when it connected; a page opened after the run draws the whole run, says "run
/// finished" and its services finished, not DEAD, and Zenoh's absence is no red alarm.
#[tokio::test(flavor = "current_thread")]
async fn a_page_opened_late_or_after_the_run_shows_the_run_from_its_start() {
    if !browser_present() {
        return;
    }
    let _serial = serial();
    let (v, dir, port, http) = (vehicle("dlate"), tmp("dlate"), free_port(), free_port());
    std::fs::create_dir_all(&dir).unwrap();
    let _dash = page::dashboard(http, &["--connect", &endpoint(port)], &dir.join("dash.log"));
    let ep = endpoint(port);
    let run = spawn_in(
        &dir.join("run"),
        &[
            "run",
            "--clock",
            "realtime",
            "--duration",
            "7",
            "--vehicle",
            &v,
            "--zenoh-listen",
            &ep,
        ],
    );
    wait_for_lines(
        &dir.join("run").join("trajectory.csv"),
        4000,
        Duration::from_secs(30),
    );
    let (_driver, c) = webdriver(&dir.join("chromium")).await;
    c.goto(&format!("http://127.0.0.1:{http}/")).await.unwrap();
    let mid = plots_until(&c, &v, "the run so far", |p| {
        p["points"].as_u64() > Some(100) && p["last"].as_f64() > Some(3.5)
    })
    .await;
    eprintln!("page opened at t = 4 s: {mid}");
    // From the start: the dashboard connected to the bridge within 250 ms of its listen.
    assert!(mid["first"].as_f64().unwrap() < 0.5, "{mid}");
    // Every series from there, not just the samples since the page connected. (How many
    // is the bridge's 50 Hz and the dashboard's wall-clock decimation: fewer on a loaded
    // host, where the samples come in bursts; a fresh clone's CI had 282 of a 7 s run.)
    assert!(
        mid["errors"].as_u64().unwrap() > 100 && mid["force"].as_u64().unwrap() > 100,
        "{mid}"
    );
    let out = run.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A page opened after the run.
    c.goto(&format!("http://127.0.0.1:{http}/")).await.unwrap();
    let end = plots_until(&c, &v, "the finished run", |p| {
        p["last"].as_f64() > Some(6.9)
            && p["card"]
                .as_str()
                .is_some_and(|t| t.contains("run finished"))
            && p["zenoh"]
                .as_str()
                .is_some_and(|t| t.contains("run finished"))
    })
    .await;
    eprintln!("page opened after the run: {end}");
    assert!(end["first"].as_f64().unwrap() < 0.5, "{end}");
    assert!(end["points"].as_u64().unwrap() > 150, "{end}");
    assert!(
        end["card"].as_str().unwrap().contains("ended at t = 7."),
        "{end}"
    );
    assert!(
        end["title"].as_str().unwrap().contains("run finished"),
        "{end}"
    );
    assert!(
        !end["zenohClass"].as_str().unwrap().contains("bad"),
        "{end}"
    );
    for s in ["plant", "controller", "disturbance", "recorder", "bridge"] {
        assert!(
            end["services"][s]
                .as_str()
                .is_some_and(|c| c.contains("finished")),
            "{s}: {end}"
        );
    }
    assert!(
        end["rows"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| !r.as_str().unwrap().contains("DEAD")),
        "{end}"
    );
    let png = c.screenshot().await.unwrap();
    std::fs::write(dir.join("finished.png"), &png).unwrap();
    if let Ok(path) = std::env::var("AUV_SCREENSHOT_FINISHED") {
        std::fs::write(&path, &png).unwrap();
        eprintln!("screenshot: {path}");
    }
    c.close().await.unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}

/// Tick labels as precise as their range: phi within 1 mrad of 0.4 reads 0.4000, 0.4002,
/// ..., never "0.4, 0.4, 0.4"; the log error axis labels powers of ten and never "0"; each
/// y axis names its unit.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn axis_labels_differ_on_a_1_mrad_range() {
    if !browser_present() {
        return;
    }
    use auv_bridge::envelope::Payload;
    use auv_bridge::zenoh::Wait;
    let (port, http, dir) = (free_port(), free_port(), tmp("daxes"));
    std::fs::create_dir_all(&dir).unwrap();
    let v = vehicle("axes");
    let env = |tick: u64, payload: Payload| page::forged(&v, tick, payload);
    let peer = page::peer(port);
    let _dash = page::dashboard(http, &["--connect", &endpoint(port)], &dir.join("dash.log"));
    let (_driver, c) = webdriver(&dir.join("chromium")).await;
    c.goto(&format!("http://127.0.0.1:{http}/")).await.unwrap();
    let put = |topic: &str, bytes: Vec<u8>| {
        let _ = peer.put(format!("auv/{v}/{topic}"), bytes).wait();
    };
    let t0 = Instant::now();
    let mut tick = 0u64;
    let labels = loop {
        for _ in 0..5 {
            tick += 20;
            let w = tick as f64 * 1e-3;
            // phi: 0.4 rad +- 0.5 mrad; the error from 1e-6 to 1e-2 m.
            let phi = 0.4 + 5e-4 * (w * 3.0).sin();
            let e = 1e-6 * 10f64.powf(4.0 * (0.5 + 0.5 * (w * 2.0).sin()));
            put(
                "telemetry",
                env(
                    tick,
                    Payload::Telemetry {
                        eta_ref: [0.0, 0.0, 0.0, 0.4, 0.0, 0.0],
                        e: [e, e / 2.0, e / 3.0, 1e-4, 1e-4, 1e-4],
                        s: [0.0; 6],
                        s_pid: [0.0; 6],
                        u_r: [0.0; 6],
                        saturated: false,
                    },
                ),
            );
            put(
                "state",
                env(
                    tick,
                    Payload::State {
                        eta: [w * 0.1, 0.0, 1.0, phi, 0.0, 0.0],
                        nu: [0.0; 6],
                        status: 0,
                        input_status: 0,
                        source_ns: 0,
                    },
                ),
            );
            put(
                "command",
                env(
                    tick,
                    Payload::Command {
                        tau: [10.0, 0.0, 0.0, 0.1, 0.0, 0.0],
                        status: 0,
                    },
                ),
            );
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
        let l = c
            .execute(
                "const a = window.auvAxes || {}; return {phi: a.phi || [], err: a['e.position'] || [], top: a.top || null}",
                vec![],
            )
            .await
            .unwrap();
        if l["phi"].as_array().is_some_and(|a| a.len() >= 3)
            && l["err"]
                .as_array()
                .is_some_and(|a| a.iter().any(|x| x != ""))
            && tick >= 3000
        {
            break l;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "no axis labels: {l}"
        );
    };
    eprintln!("axis labels: {labels}");
    let phi: Vec<&str> = labels["phi"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    let distinct: std::collections::BTreeSet<&str> = phi.iter().copied().collect();
    assert_eq!(distinct.len(), phi.len(), "labels repeat: {phi:?}");
    assert!(
        phi.iter()
            .all(|l| l.starts_with("0.40") || l.starts_with("0.39")),
        "{phi:?}"
    );
    let err: Vec<&str> = labels["err"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert!(!err.contains(&"0"), "{err:?}");
    assert!(
        err.iter()
            .all(|l| l.is_empty() || l.starts_with("1e-") || *l == "1"),
        "{err:?}"
    );
    // The views have their axes.
    assert!(
        labels["top"]["h"].as_array().is_some_and(|a| !a.is_empty()),
        "{labels}"
    );
    // Each axis its unit (uPlot draws the labels on its canvas: they are read from the
    // plots' axes).
    let text = c
        .execute(
            "return Object.values(window.auvPlots).flat().flatMap(p => p.axes.map(a => a.label)).join('|')",
            vec![],
        )
        .await
        .unwrap();
    let text = text.as_str().unwrap();
    for unit in [
        "phi [rad]",
        "x [m]",
        "|e| [m]",
        "|e| [rad]",
        "force [N]",
        "moment [N m]",
        "t [s]",
    ] {
        assert!(text.contains(unit), "{unit}: {text}");
    }
    c.close().await.unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}

/// A vehicle run's status on the page: armed, mode, link and state rates, battery, depth
/// source; a disarmed vehicle's box turns red, and a run without a vehicle shows none.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_vehicle_run_shows_what_the_vehicle_says_of_itself() {
    if !browser_present() {
        return;
    }
    use auv_bridge::envelope::{Payload, VehicleView};
    use auv_bridge::zenoh::Wait;
    let (port, http, dir) = (free_port(), free_port(), tmp("dvehicle"));
    std::fs::create_dir_all(&dir).unwrap();
    let v = vehicle("rov-status");
    let peer = page::peer(port);
    let _dash = page::dashboard(http, &["--connect", &endpoint(port)], &dir.join("dash.log"));
    let (_driver, c) = webdriver(&dir.join("chromium")).await;
    c.goto(&format!("http://127.0.0.1:{http}/")).await.unwrap();
    let put = |topic: &str, bytes: Vec<u8>| {
        let _ = peer.put(format!("auv/{v}/{topic}"), bytes).wait();
    };
    let view = |armed: bool, overridden: bool| VehicleView {
        heard: true,
        armed,
        mode: "MANUAL".into(),
        commanded: armed,
        heartbeat_age_ms: Some(12.0),
        state_age_ms: Some(4.0),
        rates_hz: vec![
            ("HEARTBEAT".into(), 50.0),
            ("ATTITUDE".into(), 199.0),
            ("LOCAL_POSITION_NED".into(), 200.0),
        ],
        battery_v: Some(15.87),
        battery_pct: Some(87),
        depth_sensor: true,
        depth_source: "position estimate (LOCAL_POSITION_NED)".into(),
        overridden,
        overridden_events: u64::from(overridden),
        ..VehicleView::default()
    };
    const BOX: &str = "const b = document.getElementById('vehicle'); return b && [b.hidden, b.className, b.textContent];";
    let mut tick = 0;
    let mut seen: serde_json::Value;
    // Flown by auv (green); someone else flying it (red, said); disarmed (red).
    for (armed, overridden, want, first) in [
        (true, false, "good", "ARMED  MANUAL  flown by auv"),
        (
            true,
            true,
            "bad",
            "ARMED  MANUAL  flown by auv  SOMEONE ELSE IS FLYING IT (motor outputs not ours)",
        ),
        (false, false, "bad", "DISARMED  MANUAL  not flown by auv"),
    ] {
        loop {
            tick += 1;
            put("state", page::state(&v, tick));
            put(
                "vehicle",
                page::forged(&v, tick, Payload::Vehicle(view(armed, overridden))),
            );
            seen = c.execute(BOX, vec![]).await.unwrap();
            if seen[0] == false
                && seen[1].as_str().is_some_and(|k| k.ends_with(want))
                && seen[2].as_str().is_some_and(|t| t.contains(first))
            {
                break;
            }
            assert!(
                tick < 600,
                "the page never showed the vehicle {want} with {first:?}: {seen}"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        let text = seen[2].as_str().unwrap_or("");
        for part in [
            "heartbeat 12 ms ago, state 4 ms old",
            "ATTITUDE 199 Hz, LOCAL_POSITION_NED 200 Hz",
            "15.87 V, 87 %",
            "position estimate (LOCAL_POSITION_NED)",
        ] {
            assert!(text.contains(part), "{part:?} not in {text:?}");
        }
    }
    c.close().await.unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}
