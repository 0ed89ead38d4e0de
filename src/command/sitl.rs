//! `auv sitl`: an ArduSub-compatible simulated BlueROV2 Heavy behind a MAVLink endpoint,
//! for `auv run --vehicle-link` on one machine (see the `auv-sitl` crate).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use auv_shared::runtime::stop::StopFlag;
use auv_vehicle::link::LinkUrl;

use super::common::load_scenario;
use crate::cli::ScenarioArgs;

#[derive(Args, Debug)]
pub struct SitlArgs {
    #[command(flatten)]
    pub common: ScenarioArgs,
    /// Where to listen or connect (MAVProxy's spelling).
    #[arg(long, default_value = "udpin:127.0.0.1:14551")]
    pub link: String,
    /// The vehicle's MAVLink system id (ArduSub's `MAV_SYSID`).
    #[arg(long, default_value = "1")]
    pub sysid: u8,
    /// Simulate a vehicle without a position source (no DVL): no LOCAL_POSITION_NED.
    #[arg(long)]
    pub no_position: bool,
    /// Seconds after the start before the estimate has a position (ArduSub's EKF takes its
    /// GPS 10-20 s after boot): no LOCAL_POSITION_NED, and VFR_HUD.alt 0, before.
    #[arg(long, value_name = "S", default_value = "10")]
    pub ekf_delay: f64,
    /// Write every change of the motor pulses, arming and mode as JSON lines (CLOCK_MONOTONIC ns).
    #[arg(long)]
    pub events: Option<PathBuf>,
    /// ArduSub's `FS_PILOT_TIMEOUT` (s, 0.1 to 3): without pilot input this long, neutral
    /// and disarmed.
    #[arg(long, default_value = "3")]
    pub pilot_timeout: f64,
    /// Start armed in MANUAL, as if a pilot had armed the vehicle.
    #[arg(long)]
    pub armed: bool,
    /// Step one tick per step request of the vehicle service (`auv run --clock lockstep
    /// --vehicle-link`), not on the clock.
    #[arg(long)]
    pub lockstep: bool,
    /// The `FRAME_CONFIG` it answers (2, the Heavy; another tests the vehicle service's
    /// refusal: the simulated vehicle stays a Heavy).
    #[arg(long, default_value = "2")]
    pub frame_config: u32,
    /// Set a parameter at boot, as ArduSub's `--defaults` file would (repeatable):
    /// `RC_OVERRIDE_TIME=0.5`. One it does not have is added (a REAL32).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    pub params: Vec<String>,
    /// Sign with this key and take only frames signed with it, as ArduSub does once
    /// signing is set up (MAVLink 2 signing; 32 bytes, 64 hex digits or base64; mode 600).
    #[arg(long, value_name = "FILE")]
    pub signing_key: Option<PathBuf>,
    /// Answer without this parameter, as another firmware would (repeatable).
    #[arg(long = "no-param", value_name = "NAME")]
    pub no_params: Vec<String>,
}

/// `NAME=VALUE` of `--param`.
fn param_arg(arg: &str) -> anyhow::Result<(String, Option<f32>)> {
    let (name, value) = arg
        .split_once('=')
        .ok_or_else(|| anyhow::anyhow!("--param {arg}: NAME=VALUE (RC_OVERRIDE_TIME=0.5)"))?;
    let v: f32 = value
        .trim()
        .parse()
        .map_err(|_| anyhow::anyhow!("--param {arg}: {value:?} is not a number"))?;
    anyhow::ensure!(v.is_finite(), "--param {arg}: not a finite number");
    anyhow::ensure!(
        auv_sitl::params::valid_name(name),
        "--param {arg}: a parameter's name is 1 to 16 of A-Z, 0-9 and _"
    );
    Ok((name.to_string(), Some(v)))
}

pub fn run(args: SitlArgs) -> anyhow::Result<ExitCode> {
    let scenario = load_scenario(&args.common)?;
    let link = LinkUrl::parse(&args.link)?;
    anyhow::ensure!(
        (1..=254).contains(&args.sysid),
        "--sysid {}: 1 to 254 (255 is the ground station's)",
        args.sysid
    );
    anyhow::ensure!(
        args.pilot_timeout.is_finite() && (0.1..=3.0).contains(&args.pilot_timeout),
        "--pilot-timeout {}: 0.1 to 3 s (ArduSub's FS_PILOT_TIMEOUT range)",
        auv_shared::fmt::num(args.pilot_timeout)
    );
    anyhow::ensure!(
        args.ekf_delay.is_finite() && (0.0..=600.0).contains(&args.ekf_delay),
        "--ekf-delay {}: 0 to 600 s",
        auv_shared::fmt::num(args.ekf_delay)
    );
    let mut params = args
        .params
        .iter()
        .map(|a| param_arg(a))
        .collect::<anyhow::Result<Vec<_>>>()?;
    params.extend(args.no_params.iter().map(|n| (n.clone(), None)));
    let signing_key = args
        .signing_key
        .as_deref()
        .map(auv_vehicle::link::signing::load_key)
        .transpose()?;
    let stop = StopFlag::install()?;
    let opts = auv_sitl::run::Options {
        params,
        signing_key,
        link: link.clone(),
        sysid: args.sysid,
        duration_s: args.common.duration,
        no_position: args.no_position,
        ekf_delay_s: args.ekf_delay,
        events: args.events,
        pilot_timeout_s: args.pilot_timeout,
        armed: args.armed,
        lockstep: args.lockstep,
        frame_config: args.frame_config,
    };
    eprintln!(
        "auv sitl: an ArduSub-compatible BlueROV2 Heavy (system {}, scenario {}) on {link}",
        args.sysid, scenario.name
    );
    let r = auv_sitl::run::run(&scenario, &opts, &stop)?;
    let c = r.counts;
    eprintln!(
        "auv sitl: {:.1} s simulated; {} frames received, {} pilot inputs; ignored {} (bad CRC {}, unknown {}, unsupported {}, flood {}, unsigned {}, bad signature {}, replayed {}, not for us {}: other systems, other targets, messages not emulated), {} garbage bytes",
        r.ticks as f64 * auv_shared::DT,
        c.frames,
        r.pilot_inputs,
        c.ignored() + r.ignored,
        c.bad_crc,
        c.unknown,
        c.unsupported,
        c.flood,
        c.unsigned,
        c.bad_signature,
        c.replayed,
        r.ignored,
        c.garbage_bytes
    );
    if let Some(t) = r.diverged_at_s {
        eprintln!("auv sitl: the simulated vehicle diverged at t = {t:.3} s; it stopped there");
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}
