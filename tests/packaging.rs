//! The ways `auv` reaches a vehicle computer besides cargo: the `.deb`
//! (`deploy/deb/build-deb.sh`), installed with `dpkg -i` and its units checked by
//! `systemd-analyze verify`, and the release workflow (`.github/workflows/release.yml`),
//! which cannot run here: its shape is checked instead, against the scripts and the
//! Dockerfile it uses.
//!
//! The install changes this machine (/usr/bin, /etc/auv, an auv user): it runs only with
//! `AUV_REQUIRE_DEB=1` (`.ci/run`, a machine of its own), and is skipped (said) otherwise.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn sh(cmd: &mut Command) -> (bool, String) {
    let out = cmd.output().unwrap();
    (
        out.status.success(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    )
}

/// build-deb.sh on the binary the tests use: the package, or `None` without dpkg-deb.
fn deb() -> Option<PathBuf> {
    static DEB: std::sync::OnceLock<Option<PathBuf>> = std::sync::OnceLock::new();
    DEB.get_or_init(|| {
        if !Path::new("/usr/bin/dpkg-deb").exists() {
            assert!(
                std::env::var("AUV_REQUIRE_DEB").as_deref() != Ok("1"),
                "AUV_REQUIRE_DEB=1 and no dpkg-deb"
            );
            eprintln!("SKIPPED: no dpkg-deb");
            return None;
        }
        let (ok, out) = sh(Command::new(root().join("deploy/deb/build-deb.sh"))
            .args(["--bin", env!("CARGO_BIN_EXE_auv")]));
        assert!(ok, "build-deb.sh: {out}");
        Some(root().join(out.trim().lines().last().unwrap()))
    })
    .clone()
}

/// What the package holds: the binary, every unit with the package's path to it, the two
/// conffiles, the maintainer scripts.
#[test]
fn the_deb_holds_the_binary_the_units_and_the_conffiles() {
    let Some(deb) = deb() else {
        return;
    };
    let (ok, list) = sh(Command::new("dpkg-deb").arg("-c").arg(&deb));
    assert!(ok, "{list}");
    let units: Vec<String> = std::fs::read_dir(root().join("deploy/systemd"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".service") || n.ends_with(".target"))
        .collect();
    assert!(units.len() >= 9, "{units:?}");
    for path in [
        "./usr/bin/auv",
        "./etc/auv/auv.env",
        "./etc/auv/zenoh.json5",
        "./usr/share/auv/setup.sh",
    ] {
        assert!(
            list.lines().any(|l| l.ends_with(path)),
            "{path} not in the package:\n{list}"
        );
    }
    for u in &units {
        let p = format!("./lib/systemd/system/{u}");
        assert!(
            list.lines().any(|l| l.ends_with(&p)),
            "{u} not in the package"
        );
    }
    let (_, conffiles) = sh(Command::new("dpkg-deb")
        .arg("-I")
        .arg(&deb)
        .arg("conffiles"));
    assert_eq!(conffiles.trim(), "/etc/auv/auv.env\n/etc/auv/zenoh.json5");
    let (_, control) = sh(Command::new("dpkg-deb")
        .arg("-f")
        .arg(&deb)
        .arg("Package")
        .arg("Architecture"));
    assert!(control.contains("Package: auv"), "{control}");
    // Every unit's binary is the package's.
    let dir = common::tmp("deb-extract");
    let (ok, out) = sh(Command::new("dpkg-deb").arg("-x").arg(&deb).arg(&dir));
    assert!(ok, "{out}");
    for u in &units {
        let text = std::fs::read_to_string(dir.join("lib/systemd/system").join(u)).unwrap();
        assert!(!text.contains("/usr/local/bin"), "{u}: {text}");
        if text.contains("ExecStart=") {
            assert!(text.contains("ExecStart=/usr/bin/auv "), "{u}: {text}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `dpkg -i`: the auv user, its runs folder and key are made, `systemd-analyze verify`
/// takes every installed unit (it checks each ExecStart binary exists); a second install
/// keeps an edited auv.env and the key; `dpkg --purge` takes the binary, the units and the
/// keys and leaves the runs.
#[test]
fn dpkg_installs_it_the_units_verify_and_purge_takes_it_away() {
    if std::env::var("AUV_REQUIRE_DEB").as_deref() != Ok("1") {
        eprintln!(
            "SKIPPED: installs into this machine's /usr and /etc (AUV_REQUIRE_DEB=1 to run it)"
        );
        return;
    }
    assert!(
        Path::new("/usr/bin/systemd-analyze").exists(),
        "AUV_REQUIRE_DEB=1 and no systemd-analyze (Debian: apt-get install systemd)"
    );
    let deb = deb().unwrap();
    let (ok, out) = sh(Command::new("dpkg").arg("-i").arg(&deb));
    assert!(ok, "dpkg -i: {out}");
    assert!(Path::new("/usr/bin/auv").is_file());
    let (ok, id) = sh(Command::new("id").arg("auv"));
    assert!(ok, "{id}");
    let key = Path::new("/etc/auv/keys/rov1.key");
    assert!(key.is_file(), "no key: {out}");
    let key_bytes = std::fs::read(key).unwrap();
    assert!(Path::new("/var/lib/auv/runs").is_dir());
    let units: Vec<PathBuf> = std::fs::read_dir("/lib/systemd/system")
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with("auv"))
        .collect();
    assert!(units.len() >= 9, "{units:?}");
    let (ok, out) = sh(Command::new("systemd-analyze").arg("verify").args(&units));
    assert!(ok, "systemd-analyze verify: {out}");
    let (ok, v) = sh(Command::new("/usr/bin/auv").arg("--version"));
    assert!(ok && v.starts_with("auv "), "{v}");
    // An operator's edit survives an upgrade (a conffile), and so does the key.
    let env = std::fs::read_to_string("/etc/auv/auv.env").unwrap();
    std::fs::write(
        "/etc/auv/auv.env",
        env.replace("AUV_VEHICLE=rov1", "AUV_VEHICLE=rov1\n# edited"),
    )
    .unwrap();
    let (ok, out) = sh(Command::new("dpkg")
        .args(["-i", "--force-confold"])
        .arg(&deb));
    assert!(ok, "reinstall: {out}");
    assert!(std::fs::read_to_string("/etc/auv/auv.env")
        .unwrap()
        .contains("# edited"));
    assert_eq!(
        std::fs::read(key).unwrap(),
        key_bytes,
        "the key was replaced"
    );
    let (ok, out) = sh(Command::new("dpkg").args(["--purge", "auv"]));
    assert!(ok, "purge: {out}");
    assert!(!Path::new("/usr/bin/auv").exists());
    assert!(!Path::new("/lib/systemd/system/auv-plant.service").exists());
    assert!(!Path::new("/etc/auv/keys").exists());
    assert!(
        Path::new("/var/lib/auv/runs").is_dir(),
        "the runs were taken"
    );
}

/// The release workflow: valid YAML; the three platforms BlueOS runs on; every action
/// pinned to a major version; the scripts it runs exist here and parse (`bash -n`); the
/// image built from this Dockerfile with the release base; each architecture staged where
/// the Dockerfile looks (`dist/<dpkg arch>/auv`).
#[test]
fn the_release_workflow_builds_three_platforms_with_the_scripts_here() {
    let text = std::fs::read_to_string(root().join(".github/workflows/release.yml")).unwrap();
    let y: serde_yaml::Value = serde_yaml::from_str(&text).unwrap();
    let jobs = y["jobs"].as_mapping().unwrap();
    for j in ["binaries", "image", "debs"] {
        assert!(jobs.contains_key(j), "no job {j}");
    }
    let matrix = y["jobs"]["binaries"]["strategy"]["matrix"]["include"]
        .as_sequence()
        .unwrap();
    let arches: Vec<&str> = matrix.iter().map(|m| m["arch"].as_str().unwrap()).collect();
    assert_eq!(arches, ["amd64", "arm64", "armhf"]);
    let mut runs = Vec::new();
    let mut build_push = None;
    for (_, job) in jobs {
        for step in job["steps"].as_sequence().unwrap() {
            if let Some(u) = step["uses"].as_str() {
                let (_, version) = u.split_once('@').unwrap_or((u, ""));
                let v = version.strip_prefix('v').unwrap_or(version);
                assert!(
                    !v.is_empty() && v.chars().all(|c| c.is_ascii_digit() || c == '.'),
                    "{u}: not pinned to a version"
                );
                if u.starts_with("docker/build-push-action") {
                    build_push = Some(step["with"].clone());
                }
            }
            if let Some(r) = step["run"].as_str() {
                runs.push(r.to_string());
            }
        }
    }
    let with = build_push.expect("no docker/build-push-action step");
    assert_eq!(
        with["platforms"].as_str().unwrap(),
        "linux/amd64,linux/arm64/v8,linux/arm/v7"
    );
    assert_eq!(with["file"].as_str().unwrap(), "deploy/blueos/Dockerfile");
    assert!(root().join(with["file"].as_str().unwrap()).is_file());
    assert!(with["build-args"]
        .as_str()
        .unwrap()
        .contains("BASE=debian:bookworm-slim"));
    let dockerfile = std::fs::read_to_string(root().join("deploy/blueos/Dockerfile")).unwrap();
    assert!(
        dockerfile.contains("cp \"/dist/$arch/auv\""),
        "the Dockerfile no longer takes dist/<arch>/auv"
    );
    let all = runs.join("\n");
    for arch in ["amd64", "arm64", "armhf"] {
        assert!(
            all.contains("target/blueos/context/dist/$arch")
                || all.contains(&format!("dist/{arch}")),
            "{arch} not staged"
        );
    }
    // Each script it runs is here, executable, and parses.
    let mut scripts = 0;
    for word in all.split_whitespace() {
        if word.starts_with("deploy/") && word.ends_with(".sh") {
            let p = root().join(word);
            assert!(p.is_file(), "{word}: not in the repository");
            let (ok, out) = sh(Command::new("bash").arg("-n").arg(&p));
            assert!(ok, "{word}: {out}");
            scripts += 1;
        }
    }
    assert!(scripts >= 1, "the workflow runs none of deploy/'s scripts");
    // And every run block parses as bash (the expressions replaced by a word).
    for r in &runs {
        let plain = regexless_expressions(r);
        let (ok, out) = sh(Command::new("bash").args(["-n", "-c", &plain]));
        assert!(ok, "{r}: {out}");
    }
}

/// `${{ ... }}` replaced by `X` (what GitHub substitutes before bash sees the script).
fn regexless_expressions(s: &str) -> String {
    let mut out = String::new();
    let mut rest = s;
    while let Some(i) = rest.find("${{") {
        out.push_str(&rest[..i]);
        out.push('X');
        rest = rest[i..].find("}}").map_or("", |j| &rest[i + j + 2..]);
    }
    out.push_str(rest);
    out
}

/// The Dockerfile's JSON labels parse as written (no engine needed for this one).
#[test]
fn the_dockerfiles_json_labels_parse() {
    let text = std::fs::read_to_string(root().join("deploy/blueos/Dockerfile")).unwrap();
    let joined = text.replace("\\\n", "");
    let mut seen = Vec::new();
    for line in joined.lines().filter(|l| l.starts_with("LABEL ")) {
        let body = &line["LABEL ".len()..];
        let (key, value) = body.split_once('=').unwrap();
        if let Some(json) = value.strip_prefix('\'').and_then(|v| v.strip_suffix('\'')) {
            let v: Result<serde_json::Value, _> = serde_json::from_str(json);
            assert!(v.is_ok(), "LABEL {key}: {json}: {v:?}");
            seen.push(key.to_string());
        }
    }
    assert_eq!(seen, ["permissions", "authors", "company", "tags", "links"]);
}
