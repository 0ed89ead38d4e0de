//! The real Docker engine for the extension's tests: the image built once per test binary
//! (`deploy/blueos/build-image.sh` on the local base, `deploy/blueos/local-base.sh`), its
//! labels read back from the engine, the `permissions` label translated to `docker run`
//! flags, and containers removed when dropped.
//!
//! Skipped (said) where no engine can be had, unless `AUV_REQUIRE_DOCKER=1` (`.ci/run`).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;

use serde_json::Value;

pub const IMAGE: &str = "auv-blueos:test";
/// The most a container of these tests runs (a 20 s flight takes about 30 s).
pub const WAIT: std::time::Duration = std::time::Duration::from_secs(120);
/// Where BlueOS binds the extension's folder (host side and container side alike).
pub const BLUEOS_DIR: &str = "/usr/blueos/extensions/auv";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn required() -> bool {
    std::env::var("AUV_REQUIRE_DOCKER").as_deref() == Ok("1")
}

pub fn docker(args: &[&str]) -> Output {
    Command::new("docker")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("the docker command")
}

fn say(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// What the image is built as: its name, and the flags this engine adds to the label's
/// (said once, with why).
pub struct Built {
    pub extra: Vec<String>,
    pub drop_ulimits: bool,
}

/// The image, built once; `None` where there is no engine (a failure under
/// `AUV_REQUIRE_DOCKER=1`).
pub fn image() -> Option<&'static Built> {
    static BUILT: OnceLock<Option<Built>> = OnceLock::new();
    BUILT.get_or_init(build).as_ref()
}

fn build() -> Option<Built> {
    let engine = Command::new(root().join("deploy/blueos/engine.sh")).output();
    match engine {
        Ok(o) if o.status.success() => {}
        Ok(o) => {
            assert!(
                !required(),
                "AUV_REQUIRE_DOCKER=1 and no engine: {}",
                say(&o)
            );
            eprintln!("SKIPPED: no Docker engine: {}", say(&o).trim());
            return None;
        }
        Err(e) => {
            assert!(!required(), "AUV_REQUIRE_DOCKER=1 and no engine: {e}");
            eprintln!("SKIPPED: no Docker engine ({e})");
            return None;
        }
    }
    let base = Command::new(root().join("deploy/blueos/local-base.sh"))
        .output()
        .unwrap();
    assert!(base.status.success(), "local-base.sh: {}", say(&base));
    let out = Command::new(root().join("deploy/blueos/build-image.sh"))
        .args([
            "--base",
            "auv-base:local",
            "--bin",
            env!("CARGO_BIN_EXE_auv"),
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "build-image.sh: {}", say(&out));
    // A kernel with RT group scheduling (cgroup v1 cpu.rt_runtime_us) gives a container no
    // real-time budget unless it is given one: a vehicle computer with such a kernel needs
    // HostConfig.CpuRealtimeRuntime too (the book says so; not in the label, which a kernel
    // without it refuses).
    let mut extra = Vec::new();
    if Path::new("/sys/fs/cgroup/cpu/cpu.rt_runtime_us").exists() {
        eprintln!("note: this kernel has RT group scheduling: --cpu-rt-runtime=950000 beside the label's permissions");
        extra.push("--cpu-rt-runtime=950000".to_string());
    }
    // An engine without CAP_SYS_RESOURCE (a sandbox) cannot raise the rtprio and memlock
    // limits the label asks for; as root with SYS_NICE and IPC_LOCK they are not needed.
    let probe = docker(&[
        "run",
        "--rm",
        "--ulimit",
        "rtprio=99:99",
        "--ulimit",
        "memlock=-1:-1",
        "--entrypoint",
        "/usr/bin/auv",
        IMAGE,
        "--version",
    ]);
    let drop_ulimits = !probe.status.success() && say(&probe).contains("rlimit");
    if drop_ulimits {
        eprintln!("note: this engine cannot raise rlimits (no CAP_SYS_RESOURCE): the label's Ulimits are left out here");
    }
    Some(Built {
        extra,
        drop_ulimits,
    })
}

/// The image's labels, as the engine has them.
pub fn labels() -> serde_json::Map<String, Value> {
    let out = docker(&["image", "inspect", "-f", "{{json .Config.Labels}}", IMAGE]);
    assert!(out.status.success(), "{}", say(&out));
    match serde_json::from_slice(&out.stdout).unwrap() {
        Value::Object(m) => m,
        v => panic!("labels: {v}"),
    }
}

/// `docker run` flags for a ContainerCreate payload, as BlueOS passes it. The host side of
/// a bind to the extension's folder is `dir` (a test's own); any key this does not know
/// is a failure, so the label and the test cannot drift apart.
pub fn flags(permissions: &Value, dir: &Path, drop_ulimits: bool) -> Vec<String> {
    let mut f = Vec::new();
    for (k, v) in permissions.as_object().unwrap() {
        match k.as_str() {
            "ExposedPorts" => {
                for p in v.as_object().unwrap().keys() {
                    f.extend(["--expose".to_string(), p.clone()]);
                }
            }
            "HostConfig" => {
                for (hk, hv) in hv_obj(v) {
                    match hk.as_str() {
                        "NetworkMode" => {
                            f.extend(["--network".into(), hv.as_str().unwrap().into()])
                        }
                        "ShmSize" => {
                            f.extend(["--shm-size".into(), hv.as_u64().unwrap().to_string()])
                        }
                        "CapAdd" => {
                            for c in hv.as_array().unwrap() {
                                f.extend(["--cap-add".into(), c.as_str().unwrap().into()]);
                            }
                        }
                        "Ulimits" if drop_ulimits => {}
                        "Ulimits" => {
                            for u in hv.as_array().unwrap() {
                                f.extend([
                                    "--ulimit".into(),
                                    format!(
                                        "{}={}:{}",
                                        u["Name"].as_str().unwrap(),
                                        u["Soft"],
                                        u["Hard"]
                                    ),
                                ]);
                            }
                        }
                        "Binds" => {
                            for b in hv.as_array().unwrap() {
                                let (host, inside) = b.as_str().unwrap().split_once(':').unwrap();
                                assert_eq!(host, BLUEOS_DIR, "a bind of another folder: {b}");
                                f.extend(["-v".into(), format!("{}:{inside}", dir.display())]);
                            }
                        }
                        "Privileged" if hv == &Value::Bool(false) => {}
                        other => {
                            panic!("HostConfig.{other}: not translated by tests/common/docker.rs")
                        }
                    }
                }
            }
            other => panic!("permissions.{other}: not translated by tests/common/docker.rs"),
        }
    }
    f
}

fn hv_obj(v: &Value) -> &serde_json::Map<String, Value> {
    v.as_object().unwrap()
}

/// A container started detached, removed (killed) when dropped.
pub struct Container(pub String);

impl Container {
    /// `docker run -d --name <name> <flags> <image> <args>`.
    pub fn run(name: &str, flags: &[String], args: &[&str]) -> Container {
        let _ = docker(&["rm", "-f", name]);
        let mut a: Vec<&str> = vec!["run", "-d", "--name", name];
        a.extend(flags.iter().map(String::as_str));
        a.push(IMAGE);
        a.extend(args);
        let out = docker(&a);
        assert!(out.status.success(), "docker run: {}", say(&out));
        Container(name.to_string())
    }

    /// Its exit status, waiting for it at most `WAIT` (then killed: a failure).
    pub fn wait(&self) -> i32 {
        let until = std::time::Instant::now() + WAIT;
        while self.running() {
            if std::time::Instant::now() > until {
                let logs = self.logs();
                let _ = docker(&["kill", &self.0]);
                panic!("{}: still running after {WAIT:?}: {logs}", self.0);
            }
            std::thread::sleep(std::time::Duration::from_millis(200));
        }
        let out = docker(&["inspect", "-f", "{{.State.ExitCode}}", &self.0]);
        String::from_utf8_lossy(&out.stdout).trim().parse().unwrap()
    }

    pub fn running(&self) -> bool {
        let out = docker(&["inspect", "-f", "{{.State.Running}}", &self.0]);
        String::from_utf8_lossy(&out.stdout).trim() == "true"
    }

    pub fn logs(&self) -> String {
        say(&docker(&["logs", &self.0]))
    }
}

impl Drop for Container {
    fn drop(&mut self) {
        let _ = docker(&["rm", "-f", &self.0]);
    }
}

/// A scratch folder for the container's bind, empty.
pub fn folder(name: &str) -> PathBuf {
    let d = super::tmp(&format!("blueos-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
