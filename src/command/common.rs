//! Helpers several commands share: the scenario as the command line amends it.

use anyhow::Result;
use auv_shared::runtime::clock::ClockMode;
use auv_shared::scenario::{self, ControllerKind, Scenario};

use crate::cli::{ClockArg, ScenarioArgs};

/// Load `--scenario` and apply `--duration`, `--ramp` and `--controller`.
pub fn load_scenario(args: &ScenarioArgs) -> Result<Scenario> {
    let mut s = scenario::load(&args.scenario)?;
    if let Some(d) = args.duration {
        with_duration(&mut s, d)?;
    }
    if let Some(r) = args.ramp {
        with_ramp(&mut s, r)?;
    }
    if let Some(c) = args.controller {
        with_controller(&mut s, c)?;
    }
    Ok(s)
}

/// The scenario as the command line changed it, checked as the loader checks a file: an
/// override cannot make what the file may not say (`--evaluation stage` on the Heavy's
/// thrusters, a `--duration` that ends before a `[[fault]]`). The error names the flag.
pub fn revalidated(s: &Scenario, flag: &str) -> Result<()> {
    scenario::revalidate(s).map_err(|(key, why)| anyhow::anyhow!("{flag}: key {key}: {why}"))
}

/// Apply `--duration`.
pub fn with_duration(s: &mut Scenario, d: f64) -> Result<()> {
    let flag = format!("--duration {}", auv_shared::fmt::num(d));
    if let Err(why) = scenario::check_duration(d) {
        anyhow::bail!("{flag}: key duration_s: {why}");
    }
    s.duration_s = d;
    revalidated(s, &flag)
}

/// Apply `--ramp`.
pub fn with_ramp(s: &mut Scenario, ramp_s: f64) -> Result<()> {
    s.reference.ramp_s = ramp_s;
    revalidated(s, &format!("--ramp {}", auv_shared::fmt::num(ramp_s)))
}

/// Apply `--controller`: its gains section must be in the scenario.
pub fn with_controller(s: &mut Scenario, c: crate::cli::ControllerArg) -> Result<()> {
    {
        let kind = c.kind();
        let present = match kind {
            ControllerKind::PidFtsmc => s.controller.pid_ftsmc.is_some(),
            ControllerKind::PidFtsmcRobust => s.controller.pid_ftsmc_robust.is_some(),
            ControllerKind::Ctc => s.controller.ctc.is_some(),
            ControllerKind::Smc => s.controller.smc.is_some(),
        };
        anyhow::ensure!(
            present,
            "--controller {}: scenario {:?} has no [controller.{}] gains",
            kind.as_str(),
            s.name,
            kind.as_str().replace('-', "_")
        );
        s.controller.kind = kind;
    }
    revalidated(s, &format!("--controller {}", c.kind().as_str()))
}

/// Add `--fault` specs to the scenario's `[[fault]]` entries and check them all against
/// the run's duration (after `--duration`): a bad one is a one-line error naming it.
pub fn with_faults(mut s: Scenario, specs: &[String]) -> Result<Scenario> {
    for spec in specs {
        let f: auv_shared::faults::FaultSpec = spec.parse().map_err(anyhow::Error::msg)?;
        s.faults.push(f);
    }
    auv_shared::faults::resolve_all(&s.faults, s.duration_s).map_err(anyhow::Error::msg)?;
    Ok(s)
}

/// Apply `--vehicle`.
pub fn with_vehicle(mut s: Scenario, vehicle: &Option<String>) -> Result<Scenario> {
    if let Some(v) = vehicle {
        anyhow::ensure!(
            auv_shared::runtime::names::is_vehicle_id(v),
            "--vehicle {v:?}: expected 1-32 characters of [A-Za-z0-9_-]"
        );
        s.runtime.vehicle_id = v.clone();
        revalidated(&s, &format!("--vehicle {v}"))?;
    }
    Ok(s)
}

impl From<ClockArg> for ClockMode {
    fn from(c: ClockArg) -> Self {
        match c {
            ClockArg::Realtime => ClockMode::Realtime,
            ClockArg::Lockstep => ClockMode::Lockstep,
        }
    }
}

/// `--vehicle-link-key FILE` (and `--setup-signing`): the key, read and checked (bounded,
/// not a link, not readable by others), its timestamps kept beside it (`FILE.timestamp`).
pub fn link_signing(
    key: Option<&std::path::Path>,
    setup: bool,
) -> Result<Option<auv_vehicle::service::Signing>> {
    let Some(path) = key else {
        anyhow::ensure!(!setup, "--setup-signing needs --vehicle-link-key FILE");
        return Ok(None);
    };
    let key = auv_vehicle::link::signing::load_key(path)?;
    let mut store = path.as_os_str().to_owned();
    store.push(".timestamp");
    Ok(Some(auv_vehicle::service::Signing {
        key,
        store: Some(store.into()),
        setup,
    }))
}
