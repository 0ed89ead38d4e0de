//! What decides whether a dive flown by this service ends well, checked against the
//! vehicle's own parameters and state. Pure: the facts in, a verdict per check out.
//!
//! What each parameter means is ArduSub's (`ArduSub/Parameters.cpp`,
//! `libraries/RC_Channel/RC_Channels.cpp`, `libraries/GCS_MAVLink/GCS_Common.cpp`); what
//! each value does to a flight of ours is in the book (Vehicle, Safe to arm).

use std::collections::BTreeMap;

use serde::Serialize;

use super::firmware::{names, stream_names, Firmware};
use crate::ardusub::GCS_SYSID;
use crate::service::{MIN_ATTITUDE_HZ, MIN_POSITION_HZ};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Pass,
    /// Flies, but something a pilot should know and would usually change.
    Warn,
    /// Not flown: the service would not fly what it is asked to, or the vehicle would
    /// not stop safely without it.
    Fail,
    /// The vehicle does not have the parameter (another firmware): never a pass.
    Unknown,
}

impl Verdict {
    pub fn word(self) -> &'static str {
        match self {
            Verdict::Pass => "pass",
            Verdict::Warn => "WARN",
            Verdict::Fail => "FAIL",
            Verdict::Unknown => "UNKNOWN",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    /// The parameter (by the name the vehicle has it under), or what was observed.
    pub name: String,
    /// As the vehicle has it; `None`: it does not have it.
    pub value: Option<String>,
    pub needed: String,
    pub verdict: Verdict,
    /// What it means and how to change it, in one line (empty on a pass).
    pub fix: String,
    /// Without this check passing, nothing is flown (its unknown is a failure too).
    pub critical: bool,
}

impl Check {
    /// Whether this check keeps the service from flying.
    pub fn blocks(&self) -> bool {
        self.verdict == Verdict::Fail || (self.verdict == Verdict::Unknown && self.critical)
    }
}

/// A parameter as the vehicle reported it (`PARAM_VALUE`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Param {
    pub value: f32,
    /// `MAV_PARAM_TYPE`: 2 int8, 4 int16, 6 int32, 9 real32.
    pub kind: u8,
}

pub type Params = BTreeMap<String, Param>;

/// What the checks are made of.
#[derive(Clone, Debug, Default)]
pub struct Facts {
    pub firmware: Option<Firmware>,
    pub params: Params,
    /// A position estimate came (`LOCAL_POSITION_NED`).
    pub position: bool,
    /// The EKF has an origin (`GPS_GLOBAL_ORIGIN`).
    pub origin: bool,
}

/// A value as a person writes it: whole numbers without a point.
pub fn show(v: f32) -> String {
    if v.is_finite() && v.fract() == 0.0 && v.abs() < 1e9 {
        format!("{}", v as i64)
    } else {
        auv_shared::fmt::num(f64::from(v))
    }
}

fn set(name: &str, value: &str) -> String {
    format!("`param set {name} {value}` (BlueOS: Autopilot Parameters)")
}

struct Found {
    name: String,
    value: Option<f32>,
}

fn find(f: &Facts, names: &[String]) -> Found {
    for n in names {
        if let Some(p) = f.params.get(n) {
            return Found {
                name: n.clone(),
                value: Some(p.value),
            };
        }
    }
    Found {
        name: names[0].clone(),
        value: None,
    }
}

/// One parameter's check: `judge` gives the verdict and the fix of a value.
fn param(
    f: &Facts,
    names: &[String],
    needed: &str,
    critical: bool,
    judge: impl Fn(f32, &str) -> (Verdict, String),
) -> Check {
    let found = find(f, names);
    let (value, verdict, fix) = match found.value {
        Some(v) if !v.is_finite() => (
            Some(show(v)),
            Verdict::Fail,
            format!("not a number: {}", set(&found.name, "...")),
        ),
        Some(v) => {
            let (verdict, fix) = judge(v, &found.name);
            (Some(show(v)), verdict, fix)
        }
        None => (
            None,
            Verdict::Unknown,
            format!(
                "the vehicle has no {} (another firmware?): check by hand what it calls it{}",
                names.join(" nor "),
                if critical {
                    "; nothing is flown until it is known (--skip-preflight flies anyway)"
                } else {
                    ""
                }
            ),
        ),
    };
    Check {
        name: found.name,
        value,
        needed: needed.to_string(),
        verdict,
        fix: if verdict == Verdict::Pass {
            String::new()
        } else {
            fix
        },
        critical,
    }
}

fn pass() -> (Verdict, String) {
    (Verdict::Pass, String::new())
}

/// Every check, in the order a person reads them.
pub fn all(f: &Facts) -> Vec<Check> {
    let fw = f.firmware.as_ref();
    let mut out = vec![Check {
        name: "firmware".into(),
        value: fw.map(Firmware::text),
        needed: "ArduSub 4.1 or later".into(),
        verdict: match fw {
            None => Verdict::Unknown,
            Some(v) if (v.major, v.minor) < (4, 1) => Verdict::Warn,
            Some(_) => Verdict::Pass,
        },
        fix: match fw {
            None => "no AUTOPILOT_VERSION: the parameter names were taken as 4.7's, or the older ones where those are missing".into(),
            Some(v) if (v.major, v.minor) < (4, 1) => "older than anything this service was checked against: update ArduSub (BlueOS: Autopilot Firmware)".into(),
            Some(_) => String::new(),
        },
        critical: false,
    }];
    let gcs = GCS_SYSID.to_string();
    out.push(param(
        f,
        &names(fw, "MAV_GCS_SYSID", "SYSID_MYGCS"),
        &format!("{gcs} (ours)"),
        true,
        |v, name| {
            if v == f32::from(GCS_SYSID) {
                pass()
            } else {
                (
                    Verdict::Fail,
                    format!(
                        "ArduSub takes pilot input only from this system, and ours is {gcs}: every command would be ignored; {}",
                        set(name, &gcs)
                    ),
                )
            }
        },
    ));
    out.push(param(
        f,
        &["FRAME_CONFIG".into()],
        "2 (BlueROV2 Heavy)",
        true,
        |v, name| {
            if v == 2.0 {
                pass()
            } else {
                (
                    Verdict::Fail,
                    format!(
                        "the mixer's inverse is the Heavy's, the only frame flown: BlueOS Vehicle Setup, frame BlueROV2 Heavy, or {}",
                        set(name, "2")
                    ),
                )
            }
        },
    ));
    out.push(param(
        f,
        &["RC_OVERRIDE_TIME".into()],
        "0 < s <= 1",
        true,
        |v, name| {
            if v == 0.0 {
                (
                    Verdict::Fail,
                    format!("0 disables RC overrides: nothing we send would move a thruster; {}", set(name, "0.5")),
                )
            } else if v < 0.0 {
                (
                    Verdict::Fail,
                    format!("an override never lapses: if auv dies, its last thrust stays on until the pilot-input failsafe; {}", set(name, "0.5")),
                )
            } else if v > 1.0 {
                (
                    Verdict::Warn,
                    format!("a dead link leaves the last thrust on for {} s; {}", show(v), set(name, "0.5")),
                )
            } else {
                pass()
            }
        },
    ));
    let gcs_failsafe = find(f, &["FS_GCS_ENABLE".into()]).value;
    out.push(param(
        f,
        &["FS_PILOT_INPUT".into()],
        "2 (disarm)",
        true,
        |v, name| {
            if v == 2.0 {
                return pass();
            }
            // Without it, the GCS failsafe is the last line when auv is gone.
            let gcs_acts = gcs_failsafe.is_some_and(|g| (2.0..=5.0).contains(&g));
            let what = if v == 1.0 { "only warns" } else { "is off" };
            if gcs_acts {
                (
                    Verdict::Warn,
                    format!("the pilot-input failsafe {what}: only the GCS failsafe (FS_GCS_TIMEOUT) acts when auv is gone; {}", set(name, "2")),
                )
            } else {
                (
                    Verdict::Fail,
                    format!("the pilot-input failsafe {what} and FS_GCS_ENABLE does not act: nothing disarms the vehicle when auv is gone; {}", set(name, "2")),
                )
            }
        },
    ));
    out.push(param(
        f,
        &["FS_PILOT_TIMEOUT".into()],
        "0.1 to 1 s",
        false,
        |v, name| {
            if (0.1..=1.0).contains(&v) {
                pass()
            } else if (1.0..=3.0).contains(&v) {
                (
                    Verdict::Warn,
                    format!("{} s without pilot input before the failsafe disarms: the last line when auv dies; {}", show(v), set(name, "0.5")),
                )
            } else {
                (
                    Verdict::Fail,
                    format!("outside ArduSub's range (0.1 to 3 s); {}", set(name, "0.5")),
                )
            }
        },
    ));
    out.push(param(
        f,
        &["FS_GCS_ENABLE".into()],
        "2 to 5 (acts)",
        false,
        |v, name| {
            if (2.0..=5.0).contains(&v) {
                pass()
            } else {
                (
                    Verdict::Warn,
                    format!("the GCS failsafe does not act on our lost heartbeats (0 off, 1 warns only); {}", set(name, "2")),
                )
            }
        },
    ));
    out.push(param(
        f,
        &["ARMING_CHECK".into()],
        "not 0",
        false,
        |v, name| {
            if v != 0.0 {
                pass()
            } else {
                (
                    Verdict::Warn,
                    format!("every ArduSub arming check is off; {}", set(name, "1")),
                )
            }
        },
    ));
    for (stream, what, min) in [
        ("EXTRA1", "ATTITUDE", MIN_ATTITUDE_HZ),
        ("POSITION", "LOCAL_POSITION_NED", MIN_POSITION_HZ),
    ] {
        let needed = format!(">= {} Hz ({what})", show(min as f32));
        out.push(param(f, &stream_names(fw, stream), &needed, false, |v, name| {
            if f64::from(v) >= min {
                pass()
            } else {
                (
                    Verdict::Warn,
                    format!(
                        "{} Hz by default: flown only on the intervals this service asks (200 Hz); an autopilot that reboots falls back to this until asked again; {}",
                        show(v),
                        set(name, &show(min as f32 + 10.0))
                    ),
                )
            }
        }));
    }
    out.push(position_source(f));
    out.push(Check {
        name: "position estimate".into(),
        value: Some(if f.position { "yes" } else { "not yet" }.into()),
        needed: "LOCAL_POSITION_NED".into(),
        verdict: if f.position { Verdict::Pass } else { Verdict::Warn },
        fix: if f.position {
            String::new()
        } else {
            "no position yet (the EKF takes a GPS or a DVL 10-20 s after boot): the run waits --position-wait for it, then flies depth and attitude only, degraded".into()
        },
        critical: false,
    });
    out.push(Check {
        name: "EKF origin".into(),
        value: Some(if f.origin { "set" } else { "not yet" }.into()),
        needed: "GPS_GLOBAL_ORIGIN".into(),
        verdict: if f.origin { Verdict::Pass } else { Verdict::Warn },
        fix: if f.origin {
            String::new()
        } else {
            "no origin: VFR_HUD.alt is 0 and there is no position in x and y until one is set (a GPS fix, or BlueOS's map: set the origin)".into()
        },
        critical: false,
    });
    out
}

/// A source for the horizontal position: EKF3's (`EK3_SRC1_POSXY`: 0 none, 3 GPS, 4
/// beacon, 6 external navigation) and, for a GPS, a GPS.
fn position_source(f: &Facts) -> Check {
    let gps = find(f, &["GPS1_TYPE".into(), "GPS_TYPE".into()]);
    param(
        f,
        &["EK3_SRC1_POSXY".into()],
        "a source (3 GPS, 4 beacon, 6 external nav)",
        false,
        |v, name| {
            if v == 0.0 {
                (
                    Verdict::Warn,
                    format!("no horizontal position source: x and y are not controlled, and the run is degraded; a DVL's or a GPS's, {}", set(name, "6")),
                )
            } else if v == 3.0 && gps.value == Some(0.0) {
                (
                    Verdict::Warn,
                    format!("the position source is a GPS, and {} is 0 (none): x and y are not controlled; set the GPS, or a DVL's source", gps.name),
                )
            } else {
                pass()
            }
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ArduSub's SITL on `sub-6dof.parm`, as it answered (4.7.0-dev), with a position.
    pub fn ardusub_defaults() -> Facts {
        let p = |v: f32, kind: u8| Param { value: v, kind };
        let params: Params = [
            ("MAV_GCS_SYSID", p(255.0, 4)),
            ("FRAME_CONFIG", p(2.0, 2)),
            ("RC_OVERRIDE_TIME", p(3.0, 9)),
            ("FS_PILOT_INPUT", p(2.0, 2)),
            ("FS_PILOT_TIMEOUT", p(3.0, 9)),
            ("FS_GCS_ENABLE", p(2.0, 2)),
            ("ARMING_CHECK", p(448.0, 6)),
            ("MAV1_EXTRA1", p(10.0, 4)),
            ("MAV1_POSITION", p(3.0, 4)),
            ("EK3_SRC1_POSXY", p(3.0, 2)),
            ("GPS1_TYPE", p(1.0, 2)),
        ]
        .into_iter()
        .map(|(n, v)| (n.to_string(), v))
        .collect();
        Facts {
            firmware: Some(Firmware::from_autopilot_version(0x0407_0000, b"90700977")),
            params,
            position: true,
            origin: true,
        }
    }

    fn verdict(f: &Facts, name: &str) -> Verdict {
        all(f)
            .into_iter()
            .find(|c| c.name == name)
            .unwrap_or_else(|| panic!("no check {name}"))
            .verdict
    }

    fn with(name: &str, v: f32) -> Facts {
        let mut f = ardusub_defaults();
        f.params.insert(name.into(), Param { value: v, kind: 9 });
        f
    }

    #[test]
    fn ardusubs_defaults_fly_with_the_override_time_and_stream_rates_named() {
        let checks = all(&ardusub_defaults());
        assert!(checks.iter().all(|c| !c.blocks()), "{checks:#?}");
        let warned: Vec<&str> = checks
            .iter()
            .filter(|c| c.verdict == Verdict::Warn)
            .map(|c| c.name.as_str())
            .collect();
        assert_eq!(
            warned,
            [
                "RC_OVERRIDE_TIME",
                "FS_PILOT_TIMEOUT",
                "MAV1_EXTRA1",
                "MAV1_POSITION"
            ]
        );
        for c in checks.iter().filter(|c| c.verdict != Verdict::Pass) {
            assert!(c.fix.contains("param set"), "{c:?}");
        }
    }

    #[test]
    fn each_critical_value_fails_on_its_own() {
        for (name, v) in [
            ("MAV_GCS_SYSID", 254.0),
            ("FRAME_CONFIG", 1.0),
            ("RC_OVERRIDE_TIME", 0.0),
            ("RC_OVERRIDE_TIME", -1.0),
            ("FS_PILOT_TIMEOUT", 0.0),
            ("MAV_GCS_SYSID", f32::NAN),
        ] {
            let f = with(name, v);
            assert_eq!(verdict(&f, name), Verdict::Fail, "{name} = {v}");
            let blocking: Vec<String> = all(&f)
                .into_iter()
                .filter(Check::blocks)
                .map(|c| c.name)
                .collect();
            assert_eq!(blocking, [name], "{name} = {v}");
        }
        // The pilot-input failsafe off fails only when the GCS failsafe does not act.
        assert_eq!(
            verdict(&with("FS_PILOT_INPUT", 0.0), "FS_PILOT_INPUT"),
            Verdict::Warn
        );
        let mut f = with("FS_PILOT_INPUT", 0.0);
        f.params.insert(
            "FS_GCS_ENABLE".into(),
            Param {
                value: 0.0,
                kind: 2,
            },
        );
        assert_eq!(verdict(&f, "FS_PILOT_INPUT"), Verdict::Fail);
    }

    #[test]
    fn good_values_pass_and_warnings_do_not_block() {
        let mut f = ardusub_defaults();
        for (n, v) in [
            ("RC_OVERRIDE_TIME", 0.5),
            ("FS_PILOT_TIMEOUT", 0.5),
            ("MAV1_EXTRA1", 50.0),
            ("MAV1_POSITION", 50.0),
        ] {
            f.params.insert(n.into(), Param { value: v, kind: 9 });
        }
        let checks = all(&f);
        assert!(
            checks.iter().all(|c| c.verdict == Verdict::Pass),
            "{checks:#?}"
        );
        f.position = false;
        f.origin = false;
        f.params.insert(
            "EK3_SRC1_POSXY".into(),
            Param {
                value: 0.0,
                kind: 2,
            },
        );
        f.params.insert(
            "ARMING_CHECK".into(),
            Param {
                value: 0.0,
                kind: 6,
            },
        );
        let checks = all(&f);
        assert!(checks.iter().all(|c| !c.blocks()));
        assert_eq!(
            checks.iter().filter(|c| c.verdict == Verdict::Warn).count(),
            4
        );
    }

    #[test]
    fn a_parameter_the_vehicle_does_not_have_is_unknown_never_a_pass() {
        let mut f = ardusub_defaults();
        f.params.remove("RC_OVERRIDE_TIME");
        f.params.remove("ARMING_CHECK");
        let checks = all(&f);
        let c = checks
            .iter()
            .find(|c| c.name == "RC_OVERRIDE_TIME")
            .unwrap();
        assert_eq!((c.verdict, c.value.clone()), (Verdict::Unknown, None));
        assert!(c.blocks(), "a critical unknown flies nothing");
        let c = checks.iter().find(|c| c.name == "ARMING_CHECK").unwrap();
        assert_eq!(c.verdict, Verdict::Unknown);
        assert!(!c.blocks());
    }

    #[test]
    fn before_4_7_the_old_names_are_read() {
        let mut f = ardusub_defaults();
        f.firmware = Some(Firmware::from_autopilot_version(
            0x0405_06ff,
            b"\0\0\0\0\0\0\0\0",
        ));
        let gcs = f.params.remove("MAV_GCS_SYSID").unwrap();
        f.params
            .insert("SYSID_MYGCS".into(), Param { value: 1.0, ..gcs });
        let e = f.params.remove("MAV1_EXTRA1").unwrap();
        f.params
            .insert("SR0_EXTRA1".into(), Param { value: 50.0, ..e });
        assert_eq!(verdict(&f, "SYSID_MYGCS"), Verdict::Fail);
        assert_eq!(verdict(&f, "SR0_EXTRA1"), Verdict::Pass);
        // A 4.7 name on an old firmware is still found (a parameter file from elsewhere).
        assert_eq!(verdict(&f, "MAV1_POSITION"), Verdict::Warn);
    }
}
