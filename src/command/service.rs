//! `auv service <name>`: one service process. It opens its ports, says READY, waits for
//! the supervisor's epoch, ticks, and exits 0 at the end of the run or on SIGTERM/SIGINT.

use std::path::PathBuf;

use anyhow::Result;
use auv_shared::reference::AnyReference;
use auv_shared::rundir::RunDir;
use auv_shared::runtime::handshake::StoppedBeforeStart;
use auv_shared::runtime::instance::InstanceLock;
use auv_shared::runtime::stop::StopFlag;
use auv_shared::scenario::Scenario;

use std::process::ExitCode;

use clap::Args;

use auv_shared::runtime::rejoin::Join;

use super::common::{load_scenario, with_faults, with_vehicle};
use crate::cli::{FaultArgs, ScenarioArgs, ServiceName, ZenohArgs};

/// The `auv service` command.
pub fn run(args: ServiceArgs) -> anyhow::Result<ExitCode> {
    let scenario = with_vehicle(load_scenario(&args.common)?, &args.vehicle)?;
    let mut scenario = with_faults(scenario, &args.faults.faults)?;
    if let Some(w) = args.wait_start {
        anyhow::ensure!(
            w.is_finite() && (0.0..=1e6).contains(&w),
            "--wait-start: 0 to 1e6 seconds"
        );
        scenario.runtime.start_timeout_s = w;
    }
    super::sim::apply_record(&mut scenario, &args.record)?;
    // --rt, else strict for a vehicle service that arms (as `auv run` has it), else the
    // scenario's.
    let rt = match (args.rt, &args.name) {
        (Some(r), _) => Some(r.into()),
        (None, ServiceName::Vehicle) if args.arm => {
            Some(auv_shared::runtime::rt_setup::RtPolicy::Strict)
        }
        _ => None,
    };
    if let Some(r) = rt {
        auv_shared::runtime::rt_setup::RtPolicy::applied_to(r, &mut scenario.runtime);
    }
    // One instance per service per vehicle: taken before anything else is opened. The
    // vehicle service holds the plant's (it takes the plant's place).
    let lock_name = match args.name {
        ServiceName::Vehicle => "plant",
        n => n.as_str(),
    };
    let _instance = InstanceLock::service(&scenario.runtime.vehicle_id, lock_name)?;
    let vehicle = match (&args.name, &args.vehicle_link) {
        (ServiceName::Vehicle, Some(url)) => Some(auv_vehicle::service::Options {
            link: auv_vehicle::link::LinkUrl::parse(url)?,
            arm: args.arm,
            out: args.common.out.clone(),
            position_wait_s: args.position_wait,
            clock: args.clock.map(auv_shared::runtime::clock::ClockMode::from),
            preflight: !args.skip_preflight,
            signing: super::common::link_signing(
                args.vehicle_link_key.as_deref(),
                args.setup_signing,
            )?,
        }),
        (ServiceName::Vehicle, None) => anyhow::bail!(
            "the vehicle service needs --vehicle-link URL (udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT, serial:DEVICE:BAUD)"
        ),
        (_, Some(_)) => anyhow::bail!("--vehicle-link is for `auv service vehicle`"),
        (_, None) if args.skip_preflight => {
            anyhow::bail!("--skip-preflight is for `auv service vehicle`")
        }
        (_, None) if args.clock.is_some() => {
            anyhow::bail!("--clock is for `auv service vehicle` (the others learn it from the run)")
        }
        (_, None) => None,
    };
    let result = start(
        args.name,
        &scenario,
        args.common.out.clone(),
        args.common.overwrite,
        &args.zenoh,
        vehicle.as_ref(),
        if args.rejoin {
            Join::Rejoin
        } else {
            Join::Start
        },
    );
    // What a dead supervisor (SIGKILL) left in shared memory goes with the last of us.
    auv_shared::runtime::bus::cleanup_dead_nodes();
    match result {
        Ok(()) => Ok(ExitCode::SUCCESS),
        // Called off before the start (a supervisor whose run did not start): not an error.
        Err(e) if e.downcast_ref::<StoppedBeforeStart>().is_some() => Ok(ExitCode::SUCCESS),
        // --rt strict and not granted: what it lacked, in one line; nothing was armed.
        Err(e)
            if e.downcast_ref::<auv_shared::runtime::core::RtRefused>()
                .is_some() =>
        {
            eprintln!("auv: {} service: {e}", args.name.as_str());
            Ok(ExitCode::from(auv_shared::runtime::core::EXIT_RT_REFUSED))
        }
        // The preflight failed: its table and line were said; nothing was armed.
        Err(e)
            if e.downcast_ref::<auv_vehicle::service::PreflightFailed>()
                .is_some() =>
        {
            eprintln!("auv: vehicle service: {e}");
            Ok(ExitCode::from(auv_vehicle::preflight::EXIT_PREFLIGHT))
        }
        Err(e) => Err(e.context(format!("{} service", args.name.as_str()))),
    }
}

#[derive(Args, Debug)]
pub struct ServiceArgs {
    pub name: ServiceName,
    #[command(flatten)]
    pub common: ScenarioArgs,
    /// Override the scenario's vehicle id.
    #[arg(long)]
    pub vehicle: Option<String>,
    /// Seconds to wait for `auv run` or `auv start` to start the run (0: forever, as under
    /// systemd). Default: the scenario's runtime.start_timeout_s (30).
    #[arg(long)]
    pub wait_start: Option<f64>,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Recorder: the formats besides the CSV files (`mcap`: recording.mcap as a ROS 2 bag, `mcap-json`: with JSON channels), over the
    /// scenario's `[recording] formats`.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub record: Option<Vec<super::sim::RecordFormat>>,
    #[command(flatten)]
    pub faults: FaultArgs,
    /// The vehicle service: ArduSub's MAVLink endpoint (`udpin:0.0.0.0:14550`,
    /// `udpout:HOST:PORT`, `tcp:HOST:PORT`, `serial:/dev/ttyACM0:115200`).
    #[arg(long, value_name = "URL")]
    pub vehicle_link: Option<String>,
    /// The vehicle service: enter MANUAL and arm at the start (otherwise it never arms).
    #[arg(long)]
    pub arm: bool,
    /// The vehicle service: how long to wait for ArduSub's position estimate before
    /// flying without one (depth and attitude only; s).
    #[arg(long, value_name = "S", default_value_t = auv_vehicle::service::POSITION_WAIT_S)]
    pub position_wait: f64,
    /// The vehicle service: the run's clock, if known before the start (what `auv run`
    /// passes): a vehicle that does not step in a lockstep run, or steps in a realtime
    /// one, is refused before anything is armed. Without it, when the run starts.
    #[arg(long, value_enum)]
    pub clock: Option<crate::cli::ClockArg>,
    /// Real time: `strict` (SCHED_FIFO, mlockall and the scenario's CPU required, or the
    /// service does not start, exit 6), `warn` (what the scenario asks; a refusal is a
    /// warning), `off` (none). Default: strict for `vehicle --arm`, else the scenario's
    /// (`warn`).
    #[arg(long, value_enum, env = "AUV_RT")]
    pub rt: Option<crate::cli::RtArg>,
    /// The vehicle service: sign every MAVLink frame with this key (MAVLink 2 signing: 32
    /// bytes, or 64 hex digits, or base64; mode 600, not a link) and take only frames
    /// signed with it.
    #[arg(long, value_name = "FILE", env = "AUV_VEHICLE_LINK_KEY")]
    pub vehicle_link_key: Option<PathBuf>,
    /// The vehicle service: give the vehicle the key first (SETUP_SIGNING; it changes the
    /// vehicle: it signs with it, and refuses unsigned frames but on its USB channel).
    #[arg(long)]
    pub setup_signing: bool,
    /// The vehicle service: fly without checking the vehicle's parameters first (see
    /// `auv preflight`); `preflight.json` says it was skipped.
    #[arg(long)]
    pub skip_preflight: bool,
    /// Join a run that is going on (what `auv run` passes to a service it restarts): the
    /// run control and where the run was come from the supervisor.
    #[arg(long)]
    pub rejoin: bool,
}

fn start(
    name: ServiceName,
    scenario: &Scenario,
    out: Option<PathBuf>,
    overwrite: bool,
    zenoh: &ZenohArgs,
    vehicle: Option<&auv_vehicle::service::Options>,
    join: Join,
) -> Result<()> {
    let stop = StopFlag::install()?;
    match name {
        ServiceName::Plant => auv_plant::service::run(scenario, &stop, join),
        ServiceName::Vehicle => match vehicle {
            Some(opts) => auv_vehicle::service::run(scenario, &stop, join, opts),
            None => anyhow::bail!("the vehicle service needs --vehicle-link"),
        },
        ServiceName::Controller => auv_controller::service::run(
            scenario,
            AnyReference::from_scenario(scenario),
            &stop,
            join,
        ),
        ServiceName::Disturbance => auv_disturbance::service::run(scenario, &stop),
        ServiceName::Recorder => {
            let out = out.unwrap_or_else(|| crate::output::default_run_dir(&scenario.name));
            let dir = match join {
                Join::Start => RunDir::claim(&out, overwrite)?,
                // The files are this run's: go on with them.
                Join::Rejoin => RunDir::reopen(&out)?,
            };
            auv_recorder::service::run(scenario, &dir, &stop, join)
        }
        ServiceName::Bridge => {
            let opts = auv_bridge::options::resolve(scenario, &zenoh.overrides())?;
            auv_bridge::service::run(opts, &stop)
        }
    }
}
