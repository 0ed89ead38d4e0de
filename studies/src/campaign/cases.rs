//! The cases of the standard campaign: each service under each fault, and what a case's
//! run ended with (its exit, its entry of `faults.json`, the verdict).

use std::collections::BTreeMap;
use std::process::ExitStatus;

use auv_shared::faults::FaultAction;
use serde::{Deserialize, Serialize};

use auv_supervisor::faults::FaultEntry;

/// The services, in the order the campaign takes them.
pub const SERVICES: [&str; 5] = ["plant", "controller", "disturbance", "recorder", "bridge"];

/// One case of the campaign.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// Its directory under `--out` (`controller-stop-300ms`).
    pub name: String,
    pub service: String,
    pub action: String,
    /// The `--fault` of its run.
    pub spec: String,
}

impl Case {
    pub(crate) fn new(
        service: &str,
        action: FaultAction,
        at_s: f64,
        duration: Option<&str>,
        arg: Option<&str>,
    ) -> Self {
        let mut name = format!("{service}-{}", action.name());
        let mut spec = format!("{service}:{}@{at_s}s", action.name());
        if let Some(d) = duration {
            name.push('-');
            name.push_str(d);
            spec.push('+');
            spec.push_str(d);
        }
        if let Some(a) = arg {
            spec.push(':');
            spec.push_str(a);
        }
        Self {
            name,
            service: service.into(),
            action: action.name().into(),
            spec,
        }
    }

    pub(crate) fn action(&self) -> Option<FaultAction> {
        FaultAction::from_name(&self.action)
    }
}

/// The standard cases, each fault at `at_s` (see the module doc); without the bridge's
/// when `bridge` is false.
pub fn standard(at_s: f64, bridge: bool) -> Vec<Case> {
    use FaultAction::*;
    let mut cases = Vec::new();
    for service in SERVICES.into_iter().filter(|s| bridge || *s != "bridge") {
        cases.push(Case::new(service, Kill, at_s, None, None));
        cases.push(Case::new(service, Stop, at_s, Some("300ms"), None));
        cases.push(Case::new(service, Stop, at_s, Some("3s"), None));
    }
    cases.push(Case::new("controller", Nan, at_s, Some("100ms"), None));
    cases.push(Case::new(
        "controller",
        Late,
        at_s,
        Some("1s"),
        Some("1500us"),
    ));
    cases.push(Case::new("controller", Silent, at_s, Some("300ms"), None));
    cases.push(Case::new("controller", Stuck, at_s, Some("300ms"), None));
    cases.push(Case::new("controller", Reset, at_s, None, None));
    cases
}

/// How a case's run ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Exit {
    /// The exit status; None: killed by a signal, timed out or never started.
    pub code: Option<i32>,
    /// `0`, `3`, `signal 9`, `timed out after 60 s`, `did not start: ...`.
    pub text: String,
}

impl Exit {
    pub fn of(status: ExitStatus) -> Self {
        use std::os::unix::process::ExitStatusExt;
        match (status.code(), status.signal()) {
            (Some(c), _) => Self {
                code: Some(c),
                text: c.to_string(),
            },
            (None, Some(s)) => Self {
                code: None,
                text: format!("signal {s}"),
            },
            (None, None) => Self {
                code: None,
                text: "unknown".into(),
            },
        }
    }

    pub(crate) fn failed(text: String) -> Self {
        Self { code: None, text }
    }
}

/// The result of one case (an element of `faults.json`'s `cases`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    #[serde(flatten)]
    pub case: Case,
    pub exit: Exit,
    pub wall_s: f64,
    /// The planned fault's entry of the run's `faults.json`.
    pub entry: Option<FaultEntry>,
    /// The other entries (unplanned deaths), if any.
    pub others: Vec<FaultEntry>,
    pub restarts: BTreeMap<String, u32>,
    pub pass: bool,
    /// Why not (empty when it passed).
    pub reasons: Vec<String>,
}

/// The whole campaign (`DIR/faults.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Campaign {
    pub scenario: String,
    pub clock: String,
    pub duration_s: f64,
    pub at_s: f64,
    pub command_timeout_ms: f64,
    pub passed: usize,
    pub failed: usize,
    pub wall_s: f64,
    pub cases: Vec<CaseResult>,
}
