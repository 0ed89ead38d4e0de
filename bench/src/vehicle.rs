//! The vehicle path in `auv bench`: `auv run --vehicle-link` against `auv sitl` over UDP
//! loopback, the floor probed right before it; the vehicle service's own measures
//! (`vehicle-link.json`): the command's age at the datagram and the state's age at its
//! publish.

use std::path::Path;
use std::process::Stdio;

use anyhow::{Context, Result};
use serde::Serialize;

use super::runs::{auv, run_auv};
use crate::host::probe::VariantResult;

#[derive(Clone, Debug, Serialize)]
pub struct VehicleResult {
    pub floor: VariantResult,
    /// `ok`, or why the run failed.
    pub status: String,
    /// `vehicle-link.json` of the run.
    pub link: Option<serde_json::Value>,
    /// The same run on a signed link (MAVLink 2 signing both ways), right after.
    #[serde(default)]
    pub signed: Option<serde_json::Value>,
}

/// A signing key for the signed run, in `scratch` (mode 600, as a key file must be).
pub fn key_file(scratch: &Path) -> Result<std::path::PathBuf> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let path = scratch.join("bench-signing.key");
    let _ = std::fs::remove_file(&path);
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&path)?;
    // A throwaway key for a measurement on loopback: its secrecy is not measured.
    let seed = std::process::id().to_le_bytes();
    let key: [u8; 32] = std::array::from_fn(|i| (i as u8).wrapping_mul(97) ^ seed[i % 4]);
    f.write_all(&key)?;
    Ok(path)
}

/// One run of `seconds` of `heavy-current` with the lag-robust PID-FTSMC (on a link
/// signed with `key`, if given).
pub fn measure(
    seconds: f64,
    vehicle: &str,
    scratch: &Path,
    key: Option<&Path>,
) -> Result<serde_json::Value> {
    let port = std::net::UdpSocket::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let mut sitl = auv()?
        // The estimate ready at once: the link is measured here, not the EKF's start.
        .args([
            "sitl",
            "--scenario",
            "heavy-current",
            "--ekf-delay",
            "0",
            "--link",
        ])
        .arg(format!("udpin:127.0.0.1:{port}"))
        .args(
            key.map(|k| vec!["--signing-key".into(), k.as_os_str().to_owned()])
                .unwrap_or_default(),
        )
        .stderr(Stdio::null())
        .spawn()
        .context("cannot start auv sitl")?;
    std::thread::sleep(std::time::Duration::from_millis(300));
    let dir = scratch.join("vehicle");
    let args: Vec<String> = [
        "run",
        "--clock",
        "realtime",
        "--no-bridge",
        "--scenario",
        "heavy-current",
        "--controller",
        "pid-ftsmc-robust",
        "--arm",
        "--vehicle-link",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([
        format!("udpout:127.0.0.1:{port}"),
        "--duration".into(),
        seconds.to_string(),
        "--vehicle".into(),
        vehicle.to_string(),
    ])
    .chain(
        key.iter()
            .flat_map(|k| ["--vehicle-link-key".to_string(), k.display().to_string()]),
    )
    .collect();
    let result = run_auv(&args, &dir);
    // SAFETY: kill(2) of the child this function started.
    unsafe { libc::kill(sitl.id() as i32, libc::SIGINT) };
    let _ = sitl.wait();
    result?;
    let text = std::fs::read_to_string(dir.join("vehicle-link.json"))
        .context("the vehicle service wrote no vehicle-link.json")?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(serde_json::from_str(&text)?)
}
