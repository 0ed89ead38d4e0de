//! Bad input of every kind (issue 21, "Files and inputs"): a device or a huge file where a
//! scenario or a key belongs, a command-line override the file would refuse, a number of
//! 309 digits in an error, a recording of a live run given to `auv recover`, shards of two
//! sweeps merged, a grid of millions of runs, SIGINT on a study, a truncated run plotted.
//! Each is a clear error or a clear warning, and nothing is lost.

mod common;

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use common::{assert_ok, auv, output_in, stderr_of, tmp};

const PAPER: &str = include_str!("../deploy/scenarios/paper.toml");

/// `auv ARGS` with its address space capped at 4 GiB (so that an unbounded read fails
/// here instead of taking the machine's memory): its exit code, stderr and peak RSS (KiB).
fn run_capped(args: &[&str], dir: &Path) -> (Option<i32>, String, i64) {
    std::fs::create_dir_all(dir).unwrap();
    let err_path = dir.join("stderr.txt");
    let mut cmd = auv();
    cmd.args(args)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&err_path).unwrap());
    // SAFETY: setrlimit only, between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: 4 << 30,
                rlim_max: 4 << 30,
            };
            libc::setrlimit(libc::RLIMIT_AS, &lim);
            Ok(())
        });
    }
    let child = cmd.spawn().unwrap();
    let mut status = 0;
    // SAFETY: a zeroed rusage is valid; wait4 on our own child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = child.id() as i32;
    assert_eq!(unsafe { libc::wait4(pid, &mut status, 0, &mut usage) }, pid);
    let code = libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status));
    (
        code,
        std::fs::read_to_string(&err_path).unwrap(),
        usage.ru_maxrss,
    )
}

#[test]
fn a_device_or_a_huge_file_as_a_scenario_or_a_key_is_a_clear_error_in_small_memory() {
    let d = tmp("inputs-unbounded");
    std::fs::create_dir_all(&d).unwrap();
    let zero = d.join("zero.toml");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    let big = d.join("big.toml");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(10 << 30)
        .unwrap();
    let zero = zero.to_str().unwrap();
    let big = big.to_str().unwrap();
    let cases: [(&str, Vec<&str>); 4] = [
        (zero, vec!["sim", "--scenario", zero, "--duration", "0.01"]),
        (big, vec!["sim", "--scenario", big, "--duration", "0.01"]),
        (
            "/dev/zero",
            vec![
                "monitor",
                "--trust",
                "/dev/zero",
                "--json",
                "1",
                "--timeout",
                "1",
            ],
        ),
        (
            big,
            vec!["monitor", "--trust", big, "--json", "1", "--timeout", "1"],
        ),
    ];
    for (i, (path, args)) in cases.iter().enumerate() {
        let (code, err, rss_kib) = run_capped(args, &d.join(format!("case{i}")));
        assert_eq!(code, Some(1), "{args:?}: {err}");
        assert!(
            err.contains(path) && (err.contains("larger than") || err.contains("too large")),
            "{args:?}: the error names the file and its limit: {err}"
        );
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(rss_kib < 200_000, "{args:?}: peak RSS {rss_kib} KiB");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_command_line_override_is_validated_as_the_file_would_be() {
    let d = tmp("inputs-override");
    let o = output_in(
        &d,
        &[
            "sim",
            "--scenario",
            "heavy",
            "--evaluation",
            "stage",
            "--duration",
            "0.01",
        ],
    );
    let err = stderr_of(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--evaluation stage") && err.contains("actuator.model"),
        "the error names the flag and the key: {err}"
    );
    assert!(!d.join("summary.json").exists(), "nothing written");
    // The same choice made in a file is refused by the loader.
    let f = tmp("inputs-override-file");
    std::fs::create_dir_all(&f).unwrap();
    let text = include_str!("../deploy/scenarios/heavy.toml")
        .replace("evaluation = \"tick\"", "evaluation = \"stage\"");
    std::fs::write(f.join("s.toml"), text).unwrap();
    let o = output_in(
        &f.join("out"),
        &["sim", "--scenario", f.join("s.toml").to_str().unwrap()],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr_of(&o));
}

#[test]
fn a_huge_number_in_an_error_is_printed_short() {
    let d = tmp("inputs-bignum");
    std::fs::create_dir_all(&d).unwrap();
    let f = d.join("s.toml");
    std::fs::write(&f, PAPER.replace("duration_s = 60.0", "duration_s = 1e308")).unwrap();
    let cases = [
        vec!["sim", "--scenario", f.to_str().unwrap()],
        vec!["sim", "--duration", "1e308"],
        vec![
            "sim",
            "--duration",
            "2",
            "--fault",
            "controller:stop@1e300s+1s",
        ],
        vec![
            "sim",
            "--duration",
            "2",
            "--fault",
            "controller:stop@1s+1e-300s",
        ],
    ];
    for args in cases {
        let o = output_in(&d.join("out"), &args);
        let err = stderr_of(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("1e308") || err.contains("1e300") || err.contains("1e-300"),
            "{args:?}: {err}"
        );
        assert!(err.len() < 300, "{args:?}: {} bytes: {err}", err.len());
    }
}

/// A complete recording of a short `auv sim` run, and a copy of it cut short (as a killed
/// recorder leaves it).
fn recordings(d: &Path) -> (PathBuf, Vec<u8>, Vec<u8>) {
    let run = d.join("run");
    assert_ok(&output_in(&run, &["sim", "--duration", "0.5"]));
    let path = run.join("recording.mcap");
    let whole = std::fs::read(&path).unwrap();
    let cut = whole[..whole.len() * 2 / 3].to_vec();
    (run, whole, cut)
}

#[test]
fn recover_refuses_a_live_runs_recording_and_a_symlink_and_leaves_a_complete_file_alone() {
    let d = tmp("inputs-recover");
    let (run, whole, cut) = recordings(&d);
    let path = run.join("recording.mcap");

    // Complete: left as it is.
    let o = auv().arg("recover").arg(&path).output().unwrap();
    assert_ok(&o);
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("already complete"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert_eq!(
        std::fs::read(&path).unwrap(),
        whole,
        "a complete file is untouched"
    );

    // Live: the run directory is claimed (as a recorder claims it while it writes).
    std::fs::write(&path, &cut).unwrap();
    let live = auv_shared::rundir::RunDir::reopen(&run).unwrap();
    let o = auv().arg("recover").arg(&path).output().unwrap();
    let err = stderr_of(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("live run") && err.contains(&std::process::id().to_string()),
        "{err}"
    );
    assert_eq!(
        std::fs::read(&path).unwrap(),
        cut,
        "a live run's file is untouched"
    );
    drop(live);

    // A symlink is refused: the link and its target stay as they are.
    let link = d.join("link.mcap");
    std::os::unix::fs::symlink(&path, &link).unwrap();
    let o = auv().arg("recover").arg(&link).output().unwrap();
    let err = stderr_of(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("symbolic link"), "{err}");
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(std::fs::read(&path).unwrap(), cut);

    // Once the run is over, the cut file is recovered.
    let o = auv().arg("recover").arg(&path).output().unwrap();
    assert_ok(&o);
    let bytes = std::fs::read(&path).unwrap();
    assert!(matches!(mcap::read::Summary::read(&bytes), Ok(Some(_))));
}

/// Two scenario files of one name, `kp` edited between them.
fn two_sweeps(d: &Path) -> (PathBuf, PathBuf) {
    std::fs::create_dir_all(d).unwrap();
    let a = d.join("a.toml");
    let b = d.join("b.toml");
    std::fs::write(&a, PAPER).unwrap();
    std::fs::write(
        &b,
        PAPER.replacen(
            "kp = [275.0, 275.0, 275.0, 25.0, 25.0, 25.0]",
            "kp = [300.0, 300.0, 300.0, 25.0, 25.0, 25.0]",
            1,
        ),
    )
    .unwrap();
    assert_ne!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    (a, b)
}

#[test]
fn shards_of_two_different_sweeps_are_not_merged() {
    let d = tmp("inputs-merge");
    let (a, b) = two_sweeps(&d);
    let shard = |file: &Path, i: &str, out: &str| {
        let o = output_in(
            &d.join(out),
            &[
                "sweep",
                "--scenario",
                file.to_str().unwrap(),
                "--duration",
                "0.2",
                "--vary",
                "vehicle.m=10..12:2",
                "--shard",
                i,
                "--jobs",
                "1",
            ],
        );
        assert_ok(&o);
    };
    let merge = |one: &str, two: &str, out: &str| {
        auv()
            .args(["sweep", "merge"])
            .arg(d.join(one))
            .arg(d.join(two))
            .arg("--out")
            .arg(d.join(out))
            .output()
            .unwrap()
    };
    shard(&a, "1/2", "a1");
    shard(&b, "2/2", "b2");
    let o = merge("a1", "b2", "merged");
    let err = stderr_of(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("a1") && err.contains("b2") && err.contains("digest"),
        "the error names both parts and their digests: {err}"
    );
    assert!(!d.join("merged").join("report.md").exists());
    // The same file's shards still merge.
    shard(&a, "2/2", "a2");
    assert_ok(&merge("a1", "a2", "merged-ok"));
}

#[test]
fn a_huge_grid_states_its_size_and_time_and_needs_yes() {
    let d = tmp("inputs-grid");
    let mut child = auv()
        .args([
            "sweep",
            "--duration",
            "1",
            "--vary",
            "vehicle.m=10..12:3000",
            "--vary",
            "vehicle.W=100..120:3000",
            "--out",
        ])
        .arg(&d)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A safety net, not a timing assertion: a grid that starts would run for days.
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("a 9-million-run grid started without --yes");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let o = child.wait_with_output().unwrap();
    let err = stderr_of(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("9000000 runs") && err.contains("estimated") && err.contains("--yes"),
        "{err}"
    );
    assert!(!d.join("part.json").exists());
    // A small sweep says its size and time too, and runs.
    let o = output_in(
        &d.join("small"),
        &["sweep", "--duration", "0.2", "--vary", "vehicle.m=10..12:2"],
    );
    assert_ok(&o);
    let err = stderr_of(&o);
    assert!(err.contains("2 runs") && err.contains("estimated"), "{err}");
}

/// Start `auv ARGS --out DIR`, SIGINT it once it has worked a while, and wait.
fn interrupted(args: &[&str], dir: &Path) -> (Option<i32>, String) {
    std::fs::create_dir_all(dir.parent().unwrap()).unwrap();
    let err_path = dir.with_extension("stderr");
    let child = auv()
        .args(args)
        .arg("--out")
        .arg(dir)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    common::signal(child.id() as i32, libc::SIGINT);
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        std::fs::read_to_string(&err_path).unwrap(),
    )
}

#[test]
fn sigint_on_a_sweep_writes_the_runs_done_marked_partial() {
    let d = tmp("inputs-sigint-sweep");
    let out = d.join("sweep");
    let (code, err) = interrupted(
        &[
            "sweep",
            "--duration",
            "5",
            "--vary",
            "vehicle.m=10..12:2000",
            "--jobs",
            "1",
        ],
        &out,
    );
    assert_eq!(code, Some(130), "{err}");
    assert!(
        err.contains("interrupted") && err.contains(out.to_str().unwrap()),
        "stderr says where the partial result is: {err}"
    );
    let part: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("part.json")).unwrap()).unwrap();
    assert_eq!(part["partial"], true);
    let done = part["done"].as_u64().unwrap();
    assert_eq!(part["total"], 2000);
    assert!(done >= 1 && done < 2000, "{done}");
    assert_eq!(part["records"].as_array().unwrap().len() as u64, done);
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(runs.lines().count() as u64, done + 1);
    // A partial part is never merged as if it were whole.
    let o = auv()
        .args(["sweep", "merge"])
        .arg(&out)
        .arg("--out")
        .arg(d.join("merged"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr_of(&o).contains("partial"), "{}", stderr_of(&o));
}

#[test]
fn sigint_on_tune_writes_the_best_so_far_marked_partial() {
    let d = tmp("inputs-sigint-tune");
    let out = d.join("tune");
    let (code, err) = interrupted(
        &["tune", "--duration", "5", "--budget", "5000", "--jobs", "1"],
        &out,
    );
    assert_eq!(code, Some(130), "{err}");
    assert!(
        err.contains("interrupted") && err.contains(out.to_str().unwrap()),
        "{err}"
    );
    let toml = std::fs::read_to_string(out.join("tuned.toml")).unwrap();
    assert!(toml.contains("PARTIAL: interrupted after"), "{toml}");
    let history = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert!(history.lines().count() >= 2, "{history}");
}

#[test]
fn a_truncated_or_incomplete_run_is_plotted_with_a_warning_and_a_title_that_says_so() {
    let d = tmp("inputs-plot");
    let run = d.join("run");
    assert_ok(&output_in(&run, &["sim", "--duration", "5"]));
    let csv = run.join("trajectory.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let cut: Vec<&str> = text.lines().take(2001).collect();
    std::fs::write(&csv, cut.join("\n") + "\n").unwrap();
    let plot = |png: &str| {
        let o = auv()
            .arg("plot")
            .arg(&run)
            .arg("--out")
            .arg(d.join(png))
            .output()
            .unwrap();
        assert_ok(&o);
        stderr_of(&o)
    };
    let err = plot("png");
    assert!(err.contains("INCOMPLETE: 2.0 of 5.0 s"), "{err}");
    // Every figure's title says it.
    let r = auv_plot::PlotRun::load(&run).unwrap();
    let title = auv_plot::run::titled(std::slice::from_ref(&r), "Pose eta");
    assert_eq!(title, "Pose eta  --  INCOMPLETE: 2.0 of 5.0 s");
    // Whole rows, but summary.json says the run was not complete.
    std::fs::write(&csv, &text).unwrap();
    let s = std::fs::read_to_string(run.join("summary.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&s).unwrap();
    v["complete"] = serde_json::Value::Bool(false);
    std::fs::write(run.join("summary.json"), v.to_string()).unwrap();
    let err = plot("png2");
    assert!(
        err.contains("INCOMPLETE: 5.0 of 5.0 s (summary.json: complete: false)"),
        "{err}"
    );
}

/// Run as root only (it adds a user): after root ran a vehicle, another local user runs
/// one too. iceoryx2's shared root (`/tmp/iceoryx2/`, root's, mode 0750) used to make
/// every node creation of that user fail (`NodeCreationFailure::InternalError`).
#[test]
fn another_user_runs_a_vehicle_after_root_did() {
    // SAFETY: geteuid cannot fail.
    if unsafe { libc::geteuid() } != 0 || !Path::new("/usr/sbin/runuser").exists() {
        eprintln!("skipped: needs root and runuser");
        return;
    }
    let user = "auvtest";
    let _ = std::process::Command::new("useradd")
        .args([
            "--system",
            "--no-create-home",
            "--shell",
            "/usr/sbin/nologin",
            user,
        ])
        .output();
    let d = tmp("inputs-multiuser");
    std::fs::create_dir_all(&d).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o777)).unwrap();
    let run = |who: Option<&str>, out: &str| {
        let bin = env!("CARGO_BIN_EXE_auv");
        let v = common::vehicle(out);
        let args = [
            "run",
            "--clock",
            "lockstep",
            "--no-bridge",
            "--no-pm-qos",
            "--duration",
            "0.5",
            "--vehicle",
            &v,
            "--out",
        ];
        let mut c = match who {
            Some(u) => {
                let mut c = std::process::Command::new("runuser");
                c.args(["-u", u, "--", bin]);
                c
            }
            None => std::process::Command::new(bin),
        };
        c.args(args).arg(d.join(out)).env("AUV_LOG", "warn");
        c.output().unwrap()
    };
    assert_ok(&run(None, "root"));
    let o = run(Some(user), "user");
    assert_ok(&o);
    assert!(d.join("user").join("summary.json").exists());
}
