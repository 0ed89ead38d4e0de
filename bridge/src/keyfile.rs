//! Key files of `auv keygen`: one Ed25519 key pair per vehicle, as two small text files.
//!
//! ```text
//! <dir>/<vehicle>.key   mode 0600   auv-ed25519-secret-key-v1 <vehicle>\n<64 hex digits: the seed>\n
//! <dir>/<vehicle>.pub               auv-ed25519-public-key-v1 <vehicle>\n<64 hex digits: the key>\n
//! ```
//!
//! The header names the format and the vehicle, so a key cannot be used for another
//! vehicle by mistake. A secret key file readable by anyone but its owner is refused, as
//! ssh does.

use std::fs::OpenOptions;
use std::io::Write;
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use ed25519_dalek::{SigningKey, VerifyingKey};

pub const SECRET_HEADER: &str = "auv-ed25519-secret-key-v1";
pub const PUBLIC_HEADER: &str = "auv-ed25519-public-key-v1";
/// Where `auv keygen` writes by default (never the repository: `*.key` is git-ignored).
pub const DEFAULT_DIR: &str = "/etc/auv/keys";

pub fn secret_path(dir: &Path, vehicle: &str) -> PathBuf {
    dir.join(format!("{vehicle}.key"))
}

pub fn public_path(dir: &Path, vehicle: &str) -> PathBuf {
    dir.join(format!("{vehicle}.pub"))
}

/// A vehicle id as elsewhere (`--vehicle`): 1-32 of `[A-Za-z0-9_-]`, so it is one word of
/// the header and one name in a directory.
pub fn check_vehicle(v: &str) -> Result<()> {
    anyhow::ensure!(
        auv_shared::runtime::names::is_vehicle_id(v),
        "vehicle {v:?}: expected 1-32 characters of [A-Za-z0-9_-]"
    );
    Ok(())
}

/// A fresh key from the operating system's generator.
pub fn random_key() -> Result<SigningKey> {
    let mut seed = [0u8; 32];
    getrandom::fill(&mut seed).map_err(|e| anyhow::anyhow!("random seed: {e}"))?;
    let key = SigningKey::from_bytes(&seed);
    seed.fill(0);
    Ok(key)
}

fn text(header: &str, vehicle: &str, bytes: &[u8; 32]) -> String {
    format!("{header} {vehicle}\n{}\n", hex::encode(bytes))
}

fn create(path: &Path, mode: u32, force: bool, body: &str) -> Result<()> {
    if force {
        match std::fs::remove_file(path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(e).with_context(|| format!("remove {}", path.display()))
            }
            _ => {}
        }
    }
    let mut f = OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(mode)
        .open(path)
        .with_context(|| {
            if path.exists() {
                format!("{} exists (--force replaces it)", path.display())
            } else {
                format!("create {}", path.display())
            }
        })?;
    f.write_all(body.as_bytes())
        .and_then(|_| f.sync_all())
        .with_context(|| format!("write {}", path.display()))
}

/// Write a new key pair for `vehicle` into `dir` (created 0700 if missing). Never replaces
/// an existing file unless `force`. Returns the secret and public key paths.
pub fn generate(
    dir: &Path,
    vehicle: &str,
    force: bool,
) -> Result<(PathBuf, PathBuf, VerifyingKey)> {
    check_vehicle(vehicle)?;
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .with_context(|| format!("create {}", dir.display()))?;
    let (sp, pp) = (secret_path(dir, vehicle), public_path(dir, vehicle));
    if !force {
        for p in [&sp, &pp] {
            anyhow::ensure!(!p.exists(), "{} exists (--force replaces it)", p.display());
        }
    }
    let key = random_key()?;
    let public = key.verifying_key();
    create(
        &sp,
        0o600,
        force,
        &text(SECRET_HEADER, vehicle, key.as_bytes()),
    )?;
    create(
        &pp,
        0o644,
        force,
        &text(PUBLIC_HEADER, vehicle, public.as_bytes()),
    )?;
    Ok((sp, pp, public))
}

/// The vehicle and the 32 bytes of a key file's text, or why not (one line).
fn parse(text: &str, header: &str, want: Option<&str>) -> Result<(String, [u8; 32]), String> {
    let mut lines = text.lines();
    let first = lines.next().unwrap_or("");
    let mut words = first.split(' ');
    let (h, vehicle) = (words.next().unwrap_or(""), words.next().unwrap_or(""));
    if h != header || vehicle.is_empty() || words.next().is_some() {
        return Err(format!(
            "not an auv key file of this kind (expected a first line \"{header} <vehicle>\")"
        ));
    }
    if let Some(w) = want {
        if vehicle != w {
            return Err(format!("a key of vehicle {vehicle:?}, not {w:?}"));
        }
    }
    let hex_line = lines.next().unwrap_or("").trim();
    if lines.any(|l| !l.trim().is_empty()) {
        return Err("more than two lines".into());
    }
    let bytes = hex::decode(hex_line).map_err(|e| format!("the key is not hex: {e}"))?;
    let bytes: [u8; 32] = bytes
        .try_into()
        .map_err(|b: Vec<u8>| format!("a key of {} bytes, expected 32", b.len()))?;
    Ok((vehicle.to_string(), bytes))
}

fn read(path: &Path) -> Result<String> {
    // Bounded as it is read (a device says its size is 0): a key is two short lines.
    auv_shared::fs_bounded::read_to_string_bounded(path, 4096)
        .map_err(|e| anyhow::anyhow!("key file {e}"))
}

/// A secret key file, for `want` if given. Refused if group or others may read it.
pub fn load_secret(path: &Path, want: Option<&str>) -> Result<(String, SigningKey)> {
    let text = read(path)?;
    let mode = std::fs::metadata(path)?.permissions().mode() & 0o777;
    if mode & 0o077 != 0 {
        bail!(
            "key file {}: mode {mode:o} lets group or others read it (chmod 600 {})",
            path.display(),
            path.display()
        );
    }
    let (vehicle, seed) = parse(&text, SECRET_HEADER, want)
        .map_err(|e| anyhow::anyhow!("key file {}: {e}", path.display()))?;
    Ok((vehicle, SigningKey::from_bytes(&seed)))
}

/// A public key file, for `want` if given.
pub fn load_public(path: &Path, want: Option<&str>) -> Result<(String, VerifyingKey)> {
    let text = read(path)?;
    let (vehicle, bytes) = parse(&text, PUBLIC_HEADER, want)
        .map_err(|e| anyhow::anyhow!("key file {}: {e}", path.display()))?;
    let key = VerifyingKey::from_bytes(&bytes)
        .map_err(|_| anyhow::anyhow!("key file {}: not an Ed25519 public key", path.display()))?;
    Ok((vehicle, key))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("auv-keyfile-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn generate_then_load_and_never_overwrite() {
        let d = dir("gen");
        let (sp, pp, public) = generate(&d, "rov1", false).unwrap();
        assert_eq!(
            std::fs::metadata(&sp).unwrap().permissions().mode() & 0o777,
            0o600
        );
        let (v, key) = load_secret(&sp, Some("rov1")).unwrap();
        assert_eq!((v.as_str(), key.verifying_key()), ("rov1", public));
        assert_eq!(load_public(&pp, None).unwrap().1, public);
        let before = std::fs::read(&sp).unwrap();
        let e = generate(&d, "rov1", false).unwrap_err().to_string();
        assert!(e.contains("exists"), "{e}");
        assert_eq!(std::fs::read(&sp).unwrap(), before);
        let (_, _, other) = generate(&d, "rov1", true).unwrap();
        assert_ne!(other, public);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn bad_key_files_are_one_line_errors_naming_the_file() {
        let d = dir("bad");
        let (sp, pp, _) = generate(&d, "rov1", false).unwrap();
        let err = |r: Result<()>| {
            let e = format!("{:#}", r.unwrap_err());
            assert!(!e.contains('\n'), "{e}");
            e
        };
        let e = err(load_secret(&sp, Some("rov2")).map(drop));
        assert!(
            e.contains(&sp.display().to_string()) && e.contains("rov2"),
            "{e}"
        );
        std::fs::set_permissions(&pp, std::fs::Permissions::from_mode(0o600)).unwrap();
        let e = err(load_secret(&pp, None).map(drop));
        assert!(e.contains("not an auv key file"), "{e}");
        let short = d.join("short.pub");
        std::fs::write(&short, format!("{PUBLIC_HEADER} rov1\nabcd\n")).unwrap();
        let e = err(load_public(&short, None).map(drop));
        assert!(e.contains("2 bytes") && e.contains("short.pub"), "{e}");
        std::fs::write(&short, format!("{PUBLIC_HEADER} rov1\nzz\n")).unwrap();
        assert!(err(load_public(&short, None).map(drop)).contains("hex"));
        std::fs::set_permissions(&sp, std::fs::Permissions::from_mode(0o640)).unwrap();
        let e = err(load_secret(&sp, None).map(drop));
        assert!(e.contains("640") && e.contains("group or others"), "{e}");
        let e = err(load_public(&d.join("none.pub"), None).map(drop));
        assert!(e.contains("none.pub"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
