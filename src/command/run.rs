//! `auv run`: the scenario on the multi-process stack, supervised (the work is in
//! `auv_supervisor`).

use std::process::ExitCode;

use auv_shared::runtime::clock::ClockMode;
use clap::Args;

use super::common::{load_scenario, with_vehicle};
use crate::cli::{ClockArg, ScenarioArgs, ZenohArgs};
use crate::output;
use auv_supervisor as supervisor;

#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub common: ScenarioArgs,
    /// `realtime`: a hard 1 kHz tick on CLOCK_MONOTONIC; `lockstep`: each service waits for
    /// its inputs, deterministic and as fast as the machine goes.
    #[arg(long, value_enum, default_value = "realtime")]
    pub clock: ClockArg,
    /// Override the scenario's vehicle id (part of every shared-memory name).
    #[arg(long)]
    pub vehicle: Option<String>,
    /// Seconds a service gets to stop after SIGINT (the end of the run) before SIGKILL.
    #[arg(long, default_value = "3")]
    pub grace: f64,
    /// Do not start the Zenoh bridge.
    #[arg(long)]
    pub no_bridge: bool,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Exit with status 4 when the plant went without an admitted command (failsafe or
    /// refused) on more than this fraction of the ticks (default: the scenario's
    /// `supervision.max_no_command`, 0.01).
    #[arg(long)]
    pub max_no_command: Option<f64>,
    /// `mcap` adds recording.mcap (a ROS 2 bag; `mcap-json`: the JSON channels) to the CSV files, which `auv run` always writes (its
    /// report and the salvage of a cut-short run read them). Default: the scenario's
    /// `[recording] formats` (both).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub record: Option<Vec<super::sim::RecordFormat>>,
    #[command(flatten)]
    pub faults: crate::cli::FaultArgs,
    /// Restart policy for every service, over the scenario's `[supervision]`: `never`
    /// (a death ends the run, exit 3), `on-failure` (the default), `always`.
    #[arg(long, value_enum)]
    pub restart: Option<RestartArg>,
    /// Lockstep: do not hold PM QoS (`/dev/cpu_dma_latency` at 0, or the scenario's
    /// `runtime.cpu_dma_latency_us`) while the run lasts.
    #[arg(long)]
    pub no_pm_qos: bool,
    /// Fly a real vehicle: the vehicle service takes the plant's place and talks to ArduSub
    /// at this MAVLink URL (`udpout:127.0.0.1:14551` reaches `auv sitl`; on a BlueROV2,
    /// BlueOS's endpoint). Realtime only; the scenario must be a Heavy one.
    #[arg(long, value_name = "URL")]
    pub vehicle_link: Option<String>,
    /// With --vehicle-link: enter MANUAL and arm at the start (otherwise nothing is armed
    /// and the commands only move an armed vehicle someone else armed).
    #[arg(long, requires = "vehicle_link")]
    pub arm: bool,
    /// With --vehicle-link: how long to wait for ArduSub's position estimate (its EKF
    /// takes a GPS or DVL 10-20 s after boot) before flying without one: depth and
    /// attitude controlled, x and y not, and the run degraded (s).
    #[arg(long, value_name = "S", requires = "vehicle_link", default_value_t = auv_vehicle::service::POSITION_WAIT_S)]
    pub position_wait: f64,
    /// Real time of the 1 kHz services: `strict` (SCHED_FIFO at the scenario's priority,
    /// mlockall and its CPU required: a service not granted them does not start, nothing
    /// is armed, exit 5), `warn` (what the scenario asks; a refusal is a warning), `off`.
    /// Default: strict with --vehicle-link --arm on the realtime clock, warn otherwise.
    #[arg(long, value_enum, env = "AUV_RT")]
    pub rt: Option<crate::cli::RtArg>,
    /// With --vehicle-link: sign every MAVLink frame with this key and take only frames
    /// signed with it (MAVLink 2 signing; 32 bytes, 64 hex digits or base64; mode 600).
    #[arg(long, value_name = "FILE", requires = "vehicle_link")]
    pub vehicle_link_key: Option<std::path::PathBuf>,
    /// With --vehicle-link-key: give the vehicle the key first (SETUP_SIGNING: it changes
    /// the vehicle).
    #[arg(long, requires = "vehicle_link_key")]
    pub setup_signing: bool,
    /// With --vehicle-link: fly without checking the vehicle's parameters first (`auv
    /// preflight`); `preflight.json` and the summary say it was skipped.
    #[arg(long, requires = "vehicle_link")]
    pub skip_preflight: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum RestartArg {
    Never,
    OnFailure,
    Always,
}

impl From<RestartArg> for auv_shared::scenario::Restart {
    fn from(r: RestartArg) -> Self {
        match r {
            RestartArg::Never => Self::Never,
            RestartArg::OnFailure => Self::OnFailure,
            RestartArg::Always => Self::Always,
        }
    }
}

/// The ramp into the reference of a vehicle run whose scenario has none (s).
pub const VEHICLE_RAMP_S: f64 = 10.0;

pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    let scenario = with_vehicle(load_scenario(&args.common)?, &args.vehicle)?;
    let mut scenario = super::common::with_faults(scenario, &args.faults.faults)?;
    super::sim::apply_record(&mut scenario, &args.record)?;
    if !scenario.recording.wants("csv") {
        eprintln!("auv: note: auv run writes trajectory.csv and status.csv whatever the formats");
    }
    anyhow::ensure!(
        args.grace.is_finite() && args.grace >= 0.0 && args.grace <= 600.0,
        "--grace: 0 to 600 s"
    );
    let max_no_command = args
        .max_no_command
        .unwrap_or(scenario.supervision.max_no_command);
    anyhow::ensure!(
        max_no_command.is_finite() && (0.0..=1.0).contains(&max_no_command),
        "--max-no-command {}: a fraction from 0 to 1",
        auv_shared::fmt::num(max_no_command)
    );
    if let Some(url) = &args.vehicle_link {
        auv_vehicle::link::LinkUrl::parse(url)?;
        // A bad key file is refused before anything starts.
        super::common::link_signing(args.vehicle_link_key.as_deref(), args.setup_signing)?;
        anyhow::ensure!(
            args.position_wait.is_finite() && (0.0..=600.0).contains(&args.position_wait),
            "--position-wait {}: 0 to 600 s",
            auv_shared::fmt::num(args.position_wait)
        );
        anyhow::ensure!(
            scenario.actuator.actuator().heavy().is_some(),
            "--vehicle-link: scenario {} is not a BlueROV2 Heavy ([actuator] model = \"heavy-t200\"); the vehicle service flies ArduSub's 8-thruster frame",
            scenario.name
        );
    }
    // The paper's PID-FTSMC loses the Heavy's attitude on its lagging thrusters
    // (docs/src/heavy.md): a vehicle run flies the lag-robust law unless told otherwise,
    // and is never armed with the paper's.
    use auv_shared::scenario::ControllerKind;
    let mut controller_override = args
        .common
        .controller
        .map(|c| c.kind().as_str().to_string());
    if args.vehicle_link.is_some() && scenario.controller.kind == ControllerKind::PidFtsmc {
        if args.common.controller.is_some() {
            anyhow::ensure!(
                !args.arm,
                "--vehicle-link --arm --controller pid-ftsmc: the paper's PID-FTSMC loses the Heavy's attitude on its lagging thrusters (docs/src/heavy.md); nothing is armed with it (--controller pid-ftsmc-robust flies them)"
            );
        } else if scenario.controller.pid_ftsmc_robust.is_some() {
            super::common::with_controller(
                &mut scenario,
                crate::cli::ControllerArg::PidFtsmcRobust,
            )?;
            controller_override = Some(ControllerKind::PidFtsmcRobust.as_str().to_string());
            eprintln!(
                "auv: a vehicle run of {}: flown with pid-ftsmc-robust, not the scenario's pid-ftsmc (the paper's law loses the Heavy's attitude; --controller to choose)",
                scenario.name
            );
        } else {
            anyhow::ensure!(
                !args.arm,
                "--vehicle-link --arm: scenario {} flies the paper's PID-FTSMC, which loses the Heavy's attitude on its lagging thrusters (docs/src/heavy.md), and has no [controller.pid_ftsmc_robust] gains: nothing is armed",
                scenario.name
            );
        }
    }
    // A vehicle run ramps into its reference from where the vehicle is (its pose at the
    // start is the scenario's `[initial] eta`): no sprint to the reference's start.
    let ramp_override = match (&args.vehicle_link, args.common.ramp) {
        (Some(_), None) if scenario.reference.ramp_s == 0.0 => {
            super::common::with_ramp(&mut scenario, VEHICLE_RAMP_S)?;
            eprintln!(
                "auv: a vehicle run: the reference is ramped into over {VEHICLE_RAMP_S} s from where the vehicle starts (--ramp to change it)"
            );
            Some(VEHICLE_RAMP_S)
        }
        (_, r) => r,
    };
    let out = output::OutDir::resolve(args.common.out.clone(), &scenario.name);
    let plan = supervisor::RunPlan {
        scenario_arg: args.common.scenario.clone(),
        duration_override: args.common.duration,
        ramp_override,
        controller_override,
        clock: ClockMode::from(args.clock),
        out: out.path.clone(),
        grace: std::time::Duration::from_secs_f64(args.grace),
        bridge: (scenario.bridge.enabled && !args.no_bridge).then(|| args.zenoh.overrides()),
        overwrite: args.common.overwrite,
        max_no_command,
        restart: args.restart.map(Into::into),
        cli_faults: args.faults.faults.clone(),
        pm_qos: !args.no_pm_qos,
        rt: match args.rt {
            Some(r) => r.into(),
            None if args.arm && matches!(args.clock, crate::cli::ClockArg::Realtime) => {
                auv_shared::runtime::rt_setup::RtPolicy::Strict
            }
            None => auv_shared::runtime::rt_setup::RtPolicy::Warn,
        },
        vehicle_link: args
            .vehicle_link
            .clone()
            .map(|url| supervisor::VehicleLink {
                url,
                arm: args.arm,
                position_wait_s: args.position_wait,
                preflight: !args.skip_preflight,
                key: args.vehicle_link_key.clone(),
                setup_signing: args.setup_signing,
            }),
        scenario,
    };
    supervisor::run(plan)
}
