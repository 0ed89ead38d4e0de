//! Each service's process started with its arguments (the plan's overrides, the vehicle
//! service in the plant's place, the recorder's formats, the bridge's options).

use std::time::Duration;

use anyhow::{Context, Result};
use auv_shared::runtime::clock::ClockMode;

use crate::children::Child;
use crate::plan::{ready_within, RunPlan};

pub(crate) fn spawn_all(plan: &RunPlan) -> Result<Vec<Child>> {
    let exe = std::env::current_exe().context("cannot find the auv executable")?;
    let mut kids = Vec::new();
    for name in ["plant", "controller", "disturbance", "recorder"] {
        let mut args = vec![
            "service".to_string(),
            name.to_string(),
            "--scenario".to_string(),
            plan.scenario_arg.clone(),
            "--vehicle".to_string(),
            plan.scenario.runtime.vehicle_id.clone(),
        ];
        args.extend(["--rt".to_string(), plan.rt.name().to_string()]);
        if let Some(d) = plan.duration_override {
            args.extend(["--duration".to_string(), d.to_string()]);
        }
        if let Some(r) = plan.ramp_override {
            args.extend(["--ramp".to_string(), r.to_string()]);
        }
        if plan.vehicle_link.is_some() {
            // The vehicle service may wait for ArduSub's estimate before it is ready:
            // the others wait for the run as long as the supervisor does.
            args.extend([
                "--wait-start".to_string(),
                ready_within(plan).as_secs_f64().to_string(),
            ]);
        }
        if let Some(c) = &plan.controller_override {
            args.extend(["--controller".to_string(), c.clone()]);
        }
        for f in &plan.cli_faults {
            args.extend(["--fault".to_string(), f.clone()]);
        }
        if let (Some(v), "plant") = (&plan.vehicle_link, name) {
            // The plant's role, the vehicle service's process.
            args[1] = "vehicle".to_string();
            args.extend(["--vehicle-link".to_string(), v.url.clone()]);
            if v.arm {
                args.push("--arm".to_string());
            }
            if !v.preflight {
                args.push("--skip-preflight".to_string());
            }
            if let Some(k) = &v.key {
                args.extend(["--vehicle-link-key".to_string(), k.display().to_string()]);
            }
            if v.setup_signing {
                args.push("--setup-signing".to_string());
            }
            args.extend(["--position-wait".to_string(), v.position_wait_s.to_string()]);
            // Whether the vehicle steps is checked against the clock before it is armed.
            let clock = match plan.clock {
                ClockMode::Realtime => "realtime",
                ClockMode::Lockstep => "lockstep",
            };
            args.extend(["--clock".to_string(), clock.to_string()]);
            // Where its `vehicle-link.json` goes.
            args.extend(["--out".to_string(), plan.out.display().to_string()]);
        }
        if name == "recorder" {
            args.extend(["--out".to_string(), plan.out.display().to_string()]);
            // The formats as `auv run` resolved them (its `--record` over the scenario's).
            args.extend([
                "--record".to_string(),
                plan.scenario.recording.formats.join(","),
            ]);
            if plan.overwrite {
                args.push("--overwrite".to_string());
            }
        }
        match Child::spawn(name, &exe, &args) {
            Ok(c) => kids.push(c),
            Err(e) => {
                for k in kids.iter_mut() {
                    k.stop(Duration::from_secs(1));
                }
                return Err(e);
            }
        }
    }
    if let Some(z) = &plan.bridge {
        let mut args = vec![
            "service".to_string(),
            "bridge".to_string(),
            "--scenario".to_string(),
            plan.scenario_arg.clone(),
            "--vehicle".to_string(),
            plan.scenario.runtime.vehicle_id.clone(),
        ];
        // What `auv/<id>/info` tells of the run: its length as run.
        if let Some(d) = plan.duration_override {
            args.extend(["--duration".to_string(), d.to_string()]);
        }
        if let Some(f) = &z.zenoh_config {
            args.extend(["--zenoh-config".to_string(), f.display().to_string()]);
        }
        if let Some(l) = &z.zenoh_listen {
            args.extend(["--zenoh-listen".to_string(), l.clone()]);
        }
        if let Some(r) = z.bridge_rate {
            args.extend(["--bridge-rate".to_string(), r.to_string()]);
        }
        if let Some(k) = &z.signing_key {
            args.extend(["--signing-key".to_string(), k.display().to_string()]);
        }
        if z.ros2 {
            args.push("--ros2".to_string());
        }
        if let Some(d) = z.ros2_domain {
            args.extend(["--ros2-domain".to_string(), d.to_string()]);
        }
        if let Some(c) = &z.ros2_connect {
            args.extend(["--ros2-connect".to_string(), c.clone()]);
        }
        if let Some(f) = &z.ros2_config {
            args.extend(["--ros2-config".to_string(), f.display().to_string()]);
        }
        match Child::spawn("bridge", &exe, &args) {
            Ok(c) => kids.push(c),
            Err(e) => {
                tracing::warn!("the Zenoh bridge did not start ({e:#}); the stack runs without it")
            }
        }
    }
    Ok(kids)
}
