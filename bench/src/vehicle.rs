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
}

/// One run of `seconds` of `heavy-current` with the lag-robust PID-FTSMC.
pub fn measure(seconds: f64, vehicle: &str, scratch: &Path) -> Result<serde_json::Value> {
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
