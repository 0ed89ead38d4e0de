//! The BlueOS extension: its entry (`auv blueos`) on this host, then its image on the real
//! Docker engine, started with the permissions its label gives and scanned as BlueOS
//! scans (`GET /`, `GET /register_service`), flying `heavy-current` from inside against
//! `auv sitl` and against ArduSub's own SITL on the host.
//!
//! The Docker tests are skipped (said) without an engine, unless `AUV_REQUIRE_DOCKER=1`
//! (`.ci/run`); the ArduSub one without its binary, unless `AUV_REQUIRE_ARDUSUB=1`.

#[path = "common/ardusub.rs"]
mod ardusub;
mod common;
#[path = "common/docker.rs"]
mod docker;
#[path = "common/http.rs"]
mod http;

use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use common::sitl::Sitl;
use common::*;
use docker::{Container, BLUEOS_DIR};

/// `auv blueos --dir <dir> --port <port>`, its stderr in `log`.
fn entry(dir: &Path, port: u16, log: &Path, extra: &[&str]) -> Child {
    auv()
        .arg("blueos")
        .arg("--dir")
        .arg(dir)
        .args(["--port", &port.to_string()])
        .args(["--zenoh-listen", &endpoint(free_port())])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .unwrap()
}

/// What BlueOS's scanner does to a port: `/` must answer 200, `/register_service` JSON
/// with the fields it lists an extension by.
fn blueos_scan(port: u16) -> serde_json::Value {
    let (status, _) = http::get(port, "/", Duration::from_secs(20)).expect("GET /");
    assert_eq!(status, 200, "GET /");
    let (status, body) =
        http::get(port, "/register_service", Duration::from_secs(5)).expect("register_service");
    assert_eq!(status, 200, "GET /register_service");
    let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
    for k in [
        "name",
        "description",
        "icon",
        "company",
        "version",
        "webpage",
        "api",
    ] {
        assert!(v[k].is_string(), "register_service without {k}: {v}");
    }
    v
}

/// A child killed when dropped (a failing test leaves nothing behind).
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn running(c: &mut Child) -> bool {
    matches!(c.try_wait(), Ok(None))
}

/// A malformed auv.env: one line that names the file, the line and the key, then the
/// entry waits (the page up, nothing started); once the file is right it starts the run,
/// and SIGTERM stops both children.
#[test]
fn a_bad_auv_env_is_named_and_waited_on_and_a_right_one_starts_the_run() {
    let dir = docker::folder("entry-env");
    std::fs::write(
        dir.join("auv.env"),
        "AUV_VEHICLE_LINK=udpout:127.0.0.1:9\nAUV_ARMED=--arm\n",
    )
    .unwrap();
    let port = free_port();
    let log = tmp("blueos-entry-env.log");
    let mut e = entry(&dir, port, &log, &[]);
    assert!(
        wait_for_text(
            &log,
            "auv.env:2: key AUV_ARMED: unknown",
            Duration::from_secs(10)
        ),
        "{}",
        std::fs::read_to_string(&log).unwrap()
    );
    let reg = blueos_scan(port);
    assert_eq!(reg["name"], "auv");
    // The dashboard killed: started again (at most every 5 s), the page back.
    let kids = std::fs::read_to_string(format!("/proc/{0}/task/{0}/children", e.id())).unwrap();
    let dashboard: i32 = kids.split_whitespace().next().unwrap().parse().unwrap();
    signal(dashboard, libc::SIGKILL);
    assert!(
        wait_for_text(&log, "the dashboard ended", Duration::from_secs(10)),
        "{}",
        std::fs::read_to_string(&log).unwrap()
    );
    blueos_scan(port);
    std::thread::sleep(Duration::from_secs(3));
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(running(&mut e), "{text}");
    assert_eq!(text.matches("AUV_ARMED").count(), 1, "said once: {text}");
    assert!(!text.contains("starting: auv run"), "{text}");
    assert!(dir.join("auv.env.example").is_file());
    // Right now (a vehicle that is not there: the run waits for its heartbeat).
    std::fs::write(dir.join("auv.env"), "AUV_VEHICLE_LINK=udpout:127.0.0.1:9\n").unwrap();
    assert!(
        wait_for_text(
            &log,
            "starting: auv run --scenario first-dive --vehicle-link udpout:127.0.0.1:9 (not armed)",
            Duration::from_secs(10)
        ),
        "{}",
        std::fs::read_to_string(&log).unwrap()
    );
    signal(e.id() as i32, libc::SIGTERM);
    let until = Instant::now() + Duration::from_secs(30);
    while running(&mut e) {
        assert!(Instant::now() < until, "still running 30 s after SIGTERM");
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(
        http::get(port, "/", Duration::from_millis(500)).is_none(),
        "the dashboard outlived the entry"
    );
}

/// A port already taken: one line, exit 1, nothing started.
#[test]
fn a_taken_port_is_one_line_and_exit_1() {
    let held = std::net::TcpListener::bind("0.0.0.0:0").unwrap();
    let port = held.local_addr().unwrap().port();
    let dir = docker::folder("entry-port");
    let out = auv()
        .arg("blueos")
        .arg("--dir")
        .arg(&dir)
        .args(["--port", &port.to_string()])
        .output()
        .unwrap();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains(&format!("port {port} is taken")), "{err}");
    assert!(!dir.join("runs").exists(), "something was started");
}

/// The runs page: each run directory as a tarball of its files (a link inside stays a
/// link), and nothing outside the folder, however the name is spelt.
#[test]
fn the_runs_page_serves_each_run_as_a_tarball_and_nothing_outside() {
    let dir = docker::folder("runs-page");
    let run = dir.join("paper-20261225T000000Z");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join("summary.json"), b"{\"complete\":true}").unwrap();
    std::os::unix::fs::symlink("/etc", dir.join("etc-link")).unwrap();
    std::fs::write(dir.join("loose.txt"), b"x").unwrap();
    let port = free_port();
    let log = tmp("blueos-runs-page.log");
    let _d = Killed(
        auv()
            .arg("dashboard")
            .args(["--listen", &format!("127.0.0.1:{port}"), "--runs"])
            .arg(&dir)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap(),
    );
    let (status, page) = http::get(port, "/runs", Duration::from_secs(20)).unwrap();
    let page = String::from_utf8(page).unwrap();
    assert_eq!(status, 200);
    assert!(page.contains("runs/paper-20261225T000000Z.tar"), "{page}");
    assert!(
        !page.contains("etc-link") && !page.contains("loose"),
        "{page}"
    );
    let (status, tar) = http::get(
        port,
        "/runs/paper-20261225T000000Z.tar",
        Duration::from_secs(5),
    )
    .unwrap();
    assert_eq!(status, 200);
    let listing = std::process::Command::new("tar")
        .arg("-t")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .and_then(|mut c| {
            use std::io::Write;
            c.stdin.take().unwrap().write_all(&tar)?;
            c.wait_with_output()
        })
        .unwrap();
    let names = String::from_utf8_lossy(&listing.stdout);
    assert!(
        names.contains("paper-20261225T000000Z/summary.json"),
        "{names}"
    );
    for bad in [
        "/runs/etc-link.tar",
        "/runs/..%2F..%2Fetc.tar",
        "/runs/../../etc/passwd",
        "/runs/.tar",
        "/runs/loose.txt.tar",
        "/runs/paper-20261225T000000Z",
    ] {
        let (status, _) = http::get(port, bad, Duration::from_secs(5)).unwrap();
        assert_eq!(status, 404, "{bad}");
    }
}

/// The label, read back from the built image: each JSON label parses, `permissions` asks
/// for what the stack needs (host network, a /dev/shm for its segments, SYS_NICE and
/// IPC_LOCK, the extension's folder) and nothing else; the image is at most 60 MB.
#[test]
fn the_image_labels_are_what_blueos_reads_and_the_image_is_small() {
    let Some(_) = docker::image() else {
        return;
    };
    let labels = docker::labels();
    for k in [
        "version",
        "permissions",
        "authors",
        "company",
        "type",
        "tags",
        "readme",
        "links",
        "requirements",
    ] {
        assert!(labels.contains_key(k), "no {k} label: {labels:?}");
    }
    for k in ["permissions", "authors", "company", "tags", "links"] {
        let text = labels[k].as_str().unwrap();
        assert!(
            serde_json::from_str::<serde_json::Value>(text).is_ok(),
            "{k}: not JSON: {text}"
        );
    }
    let p: serde_json::Value =
        serde_json::from_str(labels["permissions"].as_str().unwrap()).unwrap();
    let hc = &p["HostConfig"];
    assert_eq!(hc["NetworkMode"], "host");
    assert_eq!(hc["CapAdd"], serde_json::json!(["SYS_NICE", "IPC_LOCK"]));
    assert!(
        hc.get("Privileged").is_none(),
        "privileged: more than it needs"
    );
    assert!(hc["ShmSize"].as_u64().unwrap() >= 128 << 20);
    assert_eq!(
        hc["Binds"],
        serde_json::json!([format!("{BLUEOS_DIR}:{BLUEOS_DIR}")])
    );
    assert!(p["ExposedPorts"]["8765/tcp"].is_object());
    let size: u64 = String::from_utf8_lossy(
        &docker::docker(&["image", "inspect", "-f", "{{.Size}}", docker::IMAGE]).stdout,
    )
    .trim()
    .parse()
    .unwrap();
    eprintln!("image size: {:.1} MB", size as f64 / 1e6);
    assert!(size <= 60_000_000, "{size} bytes");
}

/// The extension's run, from inside the container started with its label's permissions:
/// BlueOS's scan answered while it flies, exit 0, the run directory on the bound folder,
/// every 1 kHz service granted SCHED_FIFO inside, and the vehicle's own record (`auv
/// sitl --events`) armed, flown and disarmed.
#[test]
fn the_extension_flies_heavy_current_from_inside_against_auv_sitl() {
    let Some(built) = docker::image() else {
        return;
    };
    let _g = serial();
    let sitl = Sitl::start("blueos-sitl", &[]);
    let dir = docker::folder("sitl");
    std::fs::write(
        dir.join("auv.env"),
        format!(
            "AUV_VEHICLE_LINK={}\nAUV_ARM=--arm\nAUV_SCENARIO=heavy-current\nAUV_DURATION=20\nAUV_VEHICLE={}\n",
            sitl.link(),
            vehicle("bd-sitl")
        ),
    )
    .unwrap();
    let (code, logs, reg) = fly(built, "auv-test-sitl", &dir);
    assert_eq!(code, 0, "{logs}");
    assert!(
        logs.contains("real time here: SCHED_FIFO and mlockall permitted"),
        "{logs}"
    );
    assert_eq!(reg["name"], "auv");
    let run = the_run(&dir);
    let s = summary(&run);
    assert_eq!(s["complete"], true, "{logs}");
    for name in ["plant", "controller", "disturbance", "recorder"] {
        assert_eq!(
            s["services"][name]["real_time"], "granted",
            "{name}: {logs}"
        );
    }
    assert!(
        logs.contains("real time: SCHED_FIFO and mlockall granted to controller, disturbance, plant, recorder"),
        "{logs}"
    );
    let (events, _) = sitl.stop();
    assert!(events.iter().any(|e| e.armed && !e.neutral), "never flown");
    assert!(!events.last().unwrap().armed, "left armed");
}

/// The same from inside, against ArduSub itself: ArduSub's own heartbeats (a second link)
/// say it was armed during the run and disarmed after it.
#[test]
fn the_extension_flies_ardusub_itself_from_inside() {
    let Some(built) = docker::image() else {
        return;
    };
    let Some(bin) = ardusub::binary() else {
        return;
    };
    let sub = ardusub::ArduSub::start(&bin, "blueos", 43, &strs(&shipped_parameters()));
    let witness = ardusub::Witness::start(&sub);
    witness.wait_ready(true, Duration::from_secs(60));
    let _g = serial();
    let dir = docker::folder("ardusub");
    std::fs::write(
        dir.join("auv.env"),
        format!(
            "AUV_VEHICLE_LINK=tcp:127.0.0.1:{}\nAUV_ARM=--arm\nAUV_SCENARIO=heavy-current\nAUV_DURATION=20\nAUV_VEHICLE={}\n",
            sub.port(0),
            vehicle("bd-ardu")
        ),
    )
    .unwrap();
    let (code, logs, _) = fly(built, "auv-test-ardusub", &dir);
    assert_eq!(code, 0, "{logs}");
    let s = summary(&the_run(&dir));
    assert_eq!(s["services"]["plant"]["real_time"], "granted", "{logs}");
    assert!(
        witness.heartbeats().iter().any(|h| h.1),
        "ArduSub never said it was armed"
    );
    assert!(
        witness.disarmed_within(Duration::from_secs(3)),
        "ArduSub left armed"
    );
}

/// Started without the capabilities: the container runs and its first lines say SCHED_FIFO
/// is refused here; with no auv.env it says which key is missing and waits; `auv doctor`
/// inside says SCHED_FIFO is refused; an armed run refuses to start (exit 5) and the
/// vehicle is never armed.
#[test]
fn without_its_capabilities_it_runs_says_real_time_is_refused_and_never_arms() {
    let Some(_) = docker::image() else {
        return;
    };
    let dir = docker::folder("nocaps");
    let port = free_port();
    let bind = vec![
        "--network".to_string(),
        "host".into(),
        "-v".into(),
        format!("{}:{BLUEOS_DIR}", dir.display()),
    ];
    let c = Container::run(
        "auv-test-nocaps-wait",
        &bind,
        &[
            "--port",
            &port.to_string(),
            "--zenoh-listen",
            &endpoint(free_port()),
        ],
    );
    let until = Instant::now() + Duration::from_secs(20);
    while !c.logs().contains("auv.env: key AUV_VEHICLE_LINK") {
        assert!(Instant::now() < until, "{}", c.logs());
        std::thread::sleep(Duration::from_millis(200));
    }
    blueos_scan(port);
    assert!(c.running(), "{}", c.logs());
    assert!(
        c.logs().contains("real time here: SCHED_FIFO refused"),
        "{}",
        c.logs()
    );
    drop(c);
    let doctor = docker::docker(&[
        "run",
        "--rm",
        "--entrypoint",
        "/usr/bin/auv",
        docker::IMAGE,
        "doctor",
        "--no-probe",
    ]);
    let text = String::from_utf8_lossy(&doctor.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("sched_fifo"))
        .unwrap_or("");
    assert!(line.contains("refused"), "{text}");
    let _g = serial();
    let sitl = Sitl::start("blueos-nocaps", &[]);
    std::fs::write(
        dir.join("auv.env"),
        format!(
            "AUV_VEHICLE_LINK={}\nAUV_ARM=--arm\nAUV_SCENARIO=heavy-current\nAUV_DURATION=5\nAUV_VEHICLE={}\n",
            sitl.link(),
            vehicle("bd-nocaps")
        ),
    )
    .unwrap();
    let c = Container::run(
        "auv-test-nocaps-arm",
        &bind,
        &[
            "--port",
            &port.to_string(),
            "--zenoh-listen",
            &endpoint(free_port()),
            "--exit-after-run",
        ],
    );
    let code = c.wait();
    let logs = c.logs();
    assert_eq!(code, 5, "{logs}");
    assert!(logs.contains("not granted its real time"), "{logs}");
    let (events, _) = sitl.stop();
    assert!(events.iter().all(|e| !e.armed), "armed without real time");
}

/// Stopped mid-flight (BlueOS's stop: SIGTERM to the entry), the run ends as `auv run`
/// ends: we disarm the vehicle (not its failsafe), and the summary says the run did not
/// complete. Killed mid-flight (SIGKILL: nothing of ours is left to say anything), the
/// vehicle's own pilot-input failsafe disarms it. Judged by the vehicle's record.
#[test]
fn stopped_mid_flight_it_disarms_and_killed_the_vehicles_failsafe_does() {
    let Some(built) = docker::image() else {
        return;
    };
    let labels = docker::labels();
    let p: serde_json::Value =
        serde_json::from_str(labels["permissions"].as_str().unwrap()).unwrap();
    for (how, signal) in [("stop", "SIGTERM"), ("kill", "SIGKILL")] {
        let _g = serial();
        let sitl = Sitl::start(&format!("blueos-{how}"), &["--pilot-timeout", "0.3"]);
        let dir = docker::folder(how);
        std::fs::write(
            dir.join("auv.env"),
            format!(
                "AUV_VEHICLE_LINK={}\nAUV_ARM=--arm\nAUV_SCENARIO=heavy-current\nAUV_DURATION=30\nAUV_VEHICLE={}\n",
                sitl.link(),
                vehicle(&format!("bd-{how}"))
            ),
        )
        .unwrap();
        let mut flags = docker::flags(&p, &dir, built.drop_ulimits);
        flags.extend(built.extra.iter().cloned());
        let port = free_port();
        let c = Container::run(
            &format!("auv-test-{how}"),
            &flags,
            &[
                "--port",
                &port.to_string(),
                "--zenoh-listen",
                &endpoint(free_port()),
            ],
        );
        let until = Instant::now() + Duration::from_secs(30);
        while !sitl.flown() {
            assert!(Instant::now() < until, "never flown: {}", c.logs());
            std::thread::sleep(Duration::from_millis(100));
        }
        std::thread::sleep(Duration::from_secs(2));
        let sent = mono_ns();
        let out = docker::docker(&["kill", "-s", signal, &c.0]);
        assert!(out.status.success(), "{out:?}");
        let _ = c.wait();
        std::thread::sleep(Duration::from_millis(800));
        let logs = c.logs();
        let (events, _) = sitl.stop();
        let disarmed = events
            .iter()
            .find(|e| e.t_ns > sent && !e.armed)
            .unwrap_or_else(|| panic!("{how}: left armed: {logs}"));
        let ms = (disarmed.t_ns - sent) as f64 / 1e6;
        eprintln!(
            "{how}: disarmed {ms:.0} ms after {signal} (failsafe: {})",
            disarmed.failsafe
        );
        match how {
            "stop" => {
                assert!(!disarmed.failsafe, "stop: the failsafe, not us: {logs}");
                let s = summary(&the_run(&dir));
                assert_eq!(s["complete"], false, "a stopped run said complete: {logs}");
            }
            _ => {
                assert!(disarmed.failsafe, "kill: {disarmed:?}");
                assert!(ms < 1500.0, "kill: the failsafe after {ms} ms");
            }
        }
    }
}

/// Run the extension detached with the label's flags and `--exit-after-run`, scan it as
/// BlueOS does while it flies, and wait: (exit code, its logs, register_service).
fn fly(built: &docker::Built, name: &str, dir: &Path) -> (i32, String, serde_json::Value) {
    let labels = docker::labels();
    let p: serde_json::Value =
        serde_json::from_str(labels["permissions"].as_str().unwrap()).unwrap();
    let mut flags = docker::flags(&p, dir, built.drop_ulimits);
    flags.extend(built.extra.iter().cloned());
    let port = free_port();
    let c = Container::run(
        name,
        &flags,
        &[
            "--port",
            &port.to_string(),
            "--zenoh-listen",
            &endpoint(free_port()),
            "--exit-after-run",
        ],
    );
    let reg = blueos_scan(port);
    let code = c.wait();
    (code, c.logs(), reg)
}

/// The one run directory under the folder's runs/.
fn the_run(dir: &Path) -> std::path::PathBuf {
    let runs: Vec<_> = std::fs::read_dir(dir.join("runs"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    runs[0].clone()
}
