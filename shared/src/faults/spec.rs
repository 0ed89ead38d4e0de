//! One scheduled fault: `SERVICE:ACTION@TIME[+DURATION][:ARG]` on the command line
//! (`--fault controller:kill@3s`, `plant:stop@2s+300ms`, `controller:late@4s+1s:1500us`),
//! or a `[[fault]]` table in a scenario with the same fields.
//!
//! Who carries a fault out ([`FaultAction::by_supervisor`]):
//! - the supervisor, to the process: `kill` (SIGKILL), `term` (SIGTERM), `stop` (SIGSTOP,
//!   then SIGCONT after the duration);
//! - the service's own tick loop, at exactly the scheduled tick: `hang`, `silent`, `late`,
//!   `nan`, `stuck`, `reset` (see [`super::inject`]).

use serde::{Deserialize, Serialize};

use crate::fmt::num;
use crate::messages::ServiceKind;
use crate::DT;

/// What a fault does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FaultAction {
    /// SIGKILL.
    Kill,
    /// SIGTERM.
    Term,
    /// SIGSTOP for the duration, then SIGCONT.
    Stop,
    /// The tick loop stops (heartbeats too); the process lives.
    Hang,
    /// Nothing published (heartbeats go on).
    Silent,
    /// Each tick takes ARG longer.
    Late,
    /// Non-finite values published.
    Nan,
    /// The last value re-published with fresh ticks.
    Stuck,
    /// The controller's integrator states go to zero.
    Reset,
}

impl FaultAction {
    pub const ALL: [FaultAction; 9] = [
        Self::Kill,
        Self::Term,
        Self::Stop,
        Self::Hang,
        Self::Silent,
        Self::Late,
        Self::Nan,
        Self::Stuck,
        Self::Reset,
    ];

    pub fn name(&self) -> &'static str {
        match self {
            Self::Kill => "kill",
            Self::Term => "term",
            Self::Stop => "stop",
            Self::Hang => "hang",
            Self::Silent => "silent",
            Self::Late => "late",
            Self::Nan => "nan",
            Self::Stuck => "stuck",
            Self::Reset => "reset",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.name() == s)
    }

    /// Done by the supervisor to the process (a signal); the others act inside the tick loop.
    pub fn by_supervisor(&self) -> bool {
        matches!(self, Self::Kill | Self::Term | Self::Stop)
    }

    /// The services this action applies to.
    pub fn services(&self) -> &'static [ServiceKind] {
        use ServiceKind::*;
        match self {
            Self::Kill | Self::Term | Self::Stop => {
                &[Plant, Controller, Disturbance, Recorder, Bridge]
            }
            Self::Hang | Self::Late => &[Plant, Controller, Disturbance, Recorder],
            Self::Silent | Self::Stuck | Self::Nan => &[Controller, Disturbance],
            Self::Reset => &[Controller],
        }
    }

    /// Whether a duration is required (`Some(true)`), optional (`Some(false)`: none lasts to
    /// the end of the run) or meaningless (`None`).
    fn duration_rule(&self) -> Option<bool> {
        match self {
            Self::Kill | Self::Term | Self::Reset => None,
            Self::Stop => Some(true),
            Self::Hang | Self::Silent | Self::Late | Self::Nan | Self::Stuck => Some(false),
        }
    }
}

/// A fault as written (`[[fault]]` or `--fault`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// plant, controller, disturbance, recorder or bridge.
    pub service: String,
    pub action: FaultAction,
    /// When, from the epoch (s).
    pub at_s: f64,
    /// How long (s), for the actions that last.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// `late`: the extra time per tick (s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub late_s: Option<f64>,
}

/// A fault checked against a run: its service and its tick window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fault {
    pub service: ServiceKind,
    pub action: FaultAction,
    /// The first tick it acts on.
    pub at_tick: u64,
    /// The first tick it no longer acts on (`u64::MAX`: to the end).
    pub until_tick: u64,
    /// `late`: ns added to each tick.
    pub late_ns: u64,
    pub at_s: f64,
    pub duration_s: Option<f64>,
}

/// A time with its unit: `3s`, `300ms`, `1500us`, `2.5` (seconds).
pub fn parse_time(s: &str) -> Result<f64, String> {
    let s = s.trim();
    let (num, scale) = if let Some(n) = s.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = s.strip_suffix("us") {
        (n, 1e-6)
    } else if let Some(n) = s.strip_suffix('s') {
        (n, 1.0)
    } else {
        (s, 1.0)
    };
    match num.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v * scale),
        _ => Err(format!(
            "`{s}` is not a time (a number >= 0 with s, ms or us)"
        )),
    }
}

impl std::str::FromStr for FaultSpec {
    type Err = String;

    /// `SERVICE:ACTION@TIME[+DURATION][:ARG]`; [`FaultSpec::check`] says whether it fits a
    /// run.
    fn from_str(spec: &str) -> Result<Self, String> {
        let err = |why: String| {
            format!("--fault {spec}: {why} (SERVICE:ACTION@TIME[+DURATION][:ARG], e.g. controller:kill@3s)")
        };
        let (service, rest) = spec
            .split_once(':')
            .ok_or_else(|| err("no `:` after the service".into()))?;
        let (action, rest) = rest
            .split_once('@')
            .ok_or_else(|| err("no `@TIME`".into()))?;
        let action = FaultAction::from_name(action).ok_or_else(|| {
            err(format!(
                "unknown action `{action}` (one of {})",
                FaultAction::ALL.map(|a| a.name()).join(", ")
            ))
        })?;
        let (times, arg) = match rest.split_once(':') {
            Some((t, a)) => (t, Some(a)),
            None => (rest, None),
        };
        let (at, duration) = match times.split_once('+') {
            Some((a, d)) => (a, Some(d)),
            None => (times, None),
        };
        let f = FaultSpec {
            service: service.to_string(),
            action,
            at_s: parse_time(at).map_err(err)?,
            duration_s: duration.map(parse_time).transpose().map_err(err)?,
            late_s: arg.map(parse_time).transpose().map_err(err)?,
        };
        f.check_shape().map_err(err)?;
        Ok(f)
    }
}

impl std::fmt::Display for FaultSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Numbers in the shortest form that reads back (`1e300s`, not 301 digits): this is
        // how a fault is named in every message.
        let at = num(self.at_s);
        write!(f, "{}:{}@{at}s", self.service, self.action.name())?;
        match self.duration_s {
            // In ms, 1e300 s would not even be finite.
            Some(d) if d >= 1e9 => write!(f, "+{}s", num(d))?,
            Some(d) => write!(f, "+{}ms", num((d * 1e3 * 1e6).round() / 1e6))?,
            None => {}
        }
        if let Some(l) = self.late_s {
            write!(f, ":{}us", num((l * 1e6 * 1e3).round() / 1e3))?;
        }
        Ok(())
    }
}

impl FaultSpec {
    /// What does not depend on the run: the service, the action for it, the duration and
    /// the argument the action takes.
    pub fn check_shape(&self) -> Result<(), String> {
        let a = self.action;
        let Some(service) = ServiceKind::from_name(&self.service) else {
            return Err(format!(
                "unknown service `{}` (plant, controller, disturbance, recorder or bridge)",
                self.service
            ));
        };
        if !a.services().contains(&service) {
            return Err(format!(
                "`{}` does not apply to the {} (only to: {})",
                a.name(),
                self.service,
                a.services()
                    .iter()
                    .map(|s| s.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        if !self.at_s.is_finite() || self.at_s < 0.0 {
            return Err(format!(
                "the time {} s is not a time from the start",
                num(self.at_s)
            ));
        }
        match (a.duration_rule(), self.duration_s) {
            (None, Some(_)) => return Err(format!("`{}` takes no duration (+DURATION)", a.name())),
            (Some(true), None) => {
                return Err(format!("`{}` needs a duration (+DURATION)", a.name()))
            }
            (_, Some(d)) if !(d.is_finite() && d >= DT) => {
                return Err(format!(
                    "the duration {} s is shorter than one tick",
                    num(d)
                ))
            }
            _ => {}
        }
        match (a, self.late_s) {
            (FaultAction::Late, None) => {
                return Err("`late` needs the extra time per tick (:ARG, e.g. :1500us)".into())
            }
            (FaultAction::Late, Some(l)) if !(l.is_finite() && l > 0.0 && l <= 1.0) => {
                return Err(format!(
                    "the extra time {} s per tick: expected 0 < ARG <= 1 s",
                    num(l)
                ))
            }
            (FaultAction::Late, _) => {}
            (_, Some(_)) => return Err(format!("`{}` takes no argument (:ARG)", a.name())),
            _ => {}
        }
        Ok(())
    }

    /// Checked against a run of `duration_s`: the fault as ticks.
    pub fn resolve(&self, duration_s: f64) -> Result<Fault, String> {
        self.check_shape()?;
        let ticks = (duration_s / DT).round() as u64;
        let at_tick = (self.at_s / DT).round() as u64;
        if at_tick >= ticks {
            return Err(format!(
                "at {} s, past the end of the run ({} s)",
                num(self.at_s),
                num(duration_s)
            ));
        }
        // A duration past the end of the run lasts to the end (`+1e300s` is that, not a
        // number to wrap tick arithmetic around).
        let (until_tick, duration_s) = match self.duration_s {
            Some(d) => {
                let until = at_tick
                    .saturating_add(((d / DT).round() as u64).max(1))
                    .min(ticks);
                (until, Some(d.min((until - at_tick) as f64 * DT)))
            }
            None if self.action.duration_rule().is_some() => (u64::MAX, None),
            None => (at_tick + 1, None),
        };
        Ok(Fault {
            service: ServiceKind::from_name(&self.service).expect("checked"),
            action: self.action,
            at_tick,
            until_tick,
            late_ns: self.late_s.map_or(0, |l| (l * 1e9).round() as u64),
            at_s: self.at_s,
            duration_s,
        })
    }
}

/// Every fault of a run, checked: the first one that does not fit is the error.
pub fn resolve_all(specs: &[FaultSpec], duration_s: f64) -> Result<Vec<Fault>, String> {
    let faults = specs
        .iter()
        .map(|s| s.resolve(duration_s).map_err(|e| format!("fault {s}: {e}")))
        .collect::<Result<Vec<_>, _>>()?;
    refuse_overlaps(specs, &faults)?;
    Ok(faults)
}

/// Two lasting faults of one action on one service that overlap cannot both be honoured
/// (the first `stop`'s SIGCONT would end the second; one `hang` or `late` hides the
/// other): refused, naming both.
fn refuse_overlaps(specs: &[FaultSpec], faults: &[Fault]) -> Result<(), String> {
    for (i, a) in faults.iter().enumerate() {
        if a.action.duration_rule().is_none() {
            continue;
        }
        for (j, b) in faults.iter().enumerate().skip(i + 1) {
            if a.service == b.service
                && a.action == b.action
                && a.at_tick < b.until_tick
                && b.at_tick < a.until_tick
            {
                return Err(format!(
                    "faults {} and {} overlap: two `{}` faults of the {} at once cannot both be \
                     honoured (end the first before the second starts)",
                    specs[i],
                    specs[j],
                    a.action.name(),
                    a.service.name()
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> Result<FaultSpec, String> {
        s.parse()
    }

    #[test]
    fn the_examples_of_the_issue_parse() {
        let k = p("controller:kill@3s").unwrap();
        assert_eq!(
            (k.action, k.at_s, k.duration_s),
            (FaultAction::Kill, 3.0, None)
        );
        let s = p("plant:stop@2s+300ms").unwrap();
        assert_eq!(s.duration_s, Some(0.3));
        let n = p("controller:nan@5s+100ms").unwrap();
        let f = n.resolve(10.0).unwrap();
        assert_eq!((f.at_tick, f.until_tick), (5000, 5100));
        let l = p("controller:late@4s+1s:1500us")
            .unwrap()
            .resolve(10.0)
            .unwrap();
        assert_eq!(
            (l.at_tick, l.until_tick, l.late_ns),
            (4000, 5000, 1_500_000)
        );
        let r = p("controller:reset@3s").unwrap().resolve(10.0).unwrap();
        assert_eq!((r.at_tick, r.until_tick), (3000, 3001));
        let h = p("recorder:hang@1s").unwrap().resolve(10.0).unwrap();
        assert_eq!(h.until_tick, u64::MAX);
    }

    #[test]
    fn bad_specs_are_one_line_errors_naming_the_spec() {
        for (spec, part) in [
            ("pump:kill@3s", "unknown service"),
            ("controller:explode@3s", "unknown action"),
            ("controller:kill@3s+1s", "takes no duration"),
            ("plant:stop@2s", "needs a duration"),
            ("controller:late@4s", "needs the extra time"),
            ("controller:nan@4s:3us", "takes no argument"),
            ("plant:nan@1s", "does not apply"),
            ("bridge:hang@1s", "does not apply"),
            ("controller:kill", "no `@TIME`"),
            ("controller:kill@soon", "not a time"),
            ("controller:kill@-1s", "not a time"),
            ("controller:stop@1s+0us", "shorter than one tick"),
        ] {
            let e = p(spec).unwrap_err();
            assert!(e.contains(spec) && e.contains(part), "{spec}: {e}");
            assert!(!e.contains('\n'));
        }
        let e = p("controller:kill@30s").unwrap().resolve(20.0).unwrap_err();
        assert!(e.contains("past the end"), "{e}");
    }

    #[test]
    fn a_duration_past_the_end_lasts_to_the_end() {
        let f = p("controller:stop@1s+1e300s")
            .unwrap()
            .resolve(5.0)
            .unwrap();
        assert_eq!((f.at_tick, f.until_tick), (1000, 5000));
        assert_eq!(f.duration_s, Some(4.0));
        let f = p("controller:silent@1s+2s").unwrap().resolve(5.0).unwrap();
        assert_eq!((f.until_tick, f.duration_s), (3000, Some(2.0)));
    }

    #[test]
    fn overlapping_faults_of_one_action_and_service_are_refused() {
        let specs = |v: &[&str]| v.iter().map(|s| p(s).unwrap()).collect::<Vec<_>>();
        let e =
            resolve_all(&specs(&["plant:stop@1s+500ms", "plant:stop@1.2s+1s"]), 5.0).unwrap_err();
        assert!(
            e.contains("overlap") && e.contains("plant:stop@1.2s"),
            "{e}"
        );
        // One after the other, on two services, or two actions: fine.
        for ok in [
            &["plant:stop@1s+200ms", "plant:stop@1.2s+1s"][..],
            &["plant:stop@1s+500ms", "controller:stop@1.2s+1s"],
            &["controller:nan@1s+500ms", "controller:stuck@1.2s+1s"],
            &["controller:kill@1s", "controller:kill@1s"],
        ] {
            assert!(resolve_all(&specs(ok), 5.0).is_ok(), "{ok:?}");
        }
        assert!(resolve_all(&specs(&["recorder:hang@1s", "recorder:hang@2s"]), 5.0).is_err());
    }

    #[test]
    fn a_spec_prints_as_it_parses() {
        for s in [
            "controller:late@4s+1s:1500us",
            "plant:stop@2.5s+300ms",
            "controller:kill@3s",
            "controller:stop@1s+1e300s",
        ] {
            let f = p(s).unwrap();
            assert!(f.to_string().len() < 40, "{f}");
            assert_eq!(p(&f.to_string()).unwrap(), f, "{s} -> {f}");
        }
    }
}
