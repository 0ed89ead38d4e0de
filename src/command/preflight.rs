//! `auv preflight`: before a dive, the vehicle's own parameters and state against what a
//! flight by `auv` needs (see `auv_vehicle::preflight`): a table, and exit 0 when
//! nothing fails, 5 when something does. Nothing on the vehicle is changed.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use auv_vehicle::link::LinkUrl;
use auv_vehicle::preflight::{self, Check, Outcome, Verdict};

#[derive(Args, Debug)]
pub struct PreflightArgs {
    /// ArduSub's MAVLink endpoint (`udpout:HOST:PORT`, `tcp:HOST:PORT`, `serial:DEVICE:BAUD`).
    #[arg(long, value_name = "URL")]
    pub vehicle_link: String,
    /// The scenario to be flown (a built-in name or a file): it must be a Heavy's.
    #[arg(long)]
    pub scenario: Option<String>,
    /// Write preflight.json into this directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A signed link (MAVLink 2 signing): sign with this key, take only frames signed
    /// with it.
    #[arg(long, value_name = "FILE", env = "AUV_VEHICLE_LINK_KEY")]
    pub vehicle_link_key: Option<PathBuf>,
    /// Print preflight.json on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: PreflightArgs) -> anyhow::Result<ExitCode> {
    let url = LinkUrl::parse(&args.vehicle_link)?;
    let scenario = args
        .scenario
        .as_deref()
        .map(auv_shared::scenario::load)
        .transpose()?;
    let signing = super::common::link_signing(args.vehicle_link_key.as_deref(), false)?;
    let mut report = preflight::run(&url, signing.map(|s| s.key).as_ref())?;
    if let Some(s) = &scenario {
        let heavy = s.actuator.actuator().heavy().is_some();
        report.checks.insert(
            0,
            Check {
                name: "scenario".into(),
                value: Some(s.name.clone()),
                needed: "a Heavy's ([actuator] model = \"heavy\")".into(),
                verdict: if heavy { Verdict::Pass } else { Verdict::Fail },
                fix: if heavy {
                    String::new()
                } else {
                    "the vehicle service flies the Heavy's 8-thruster mixer: heavy, heavy-current, first-dive, depth-hold".into()
                },
                critical: true,
            },
        );
        report = preflight::Report::of(&url, report.checks, report.answers.unwrap_or_default());
    }
    if let Some(dir) = &args.out {
        report.write(dir)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.table());
    }
    eprintln!("auv preflight: {url}: {}", report.line());
    Ok(match report.outcome {
        Outcome::Failed => ExitCode::from(preflight::EXIT_PREFLIGHT),
        _ => ExitCode::SUCCESS,
    })
}
