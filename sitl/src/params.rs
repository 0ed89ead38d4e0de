//! The parameters `auv sitl` answers for, as ArduSub's own SITL has them on
//! `sub-6dof.parm` (4.7.0-dev): their names, their types (`MAV_PARAM_TYPE` as ArduSub
//! reports each), their defaults and their order. `PARAM_REQUEST_LIST` streams them with
//! their index and count, `PARAM_REQUEST_READ` reads one by name or by index, and
//! `PARAM_SET` answers with the value it has after the set. `--param NAME=VALUE` sets one
//! at boot (or adds one), `--no-param NAME` takes one away (another firmware's table).

use mavlink::dialects::ardupilotmega::{MavMessage, MavParamType, PARAM_VALUE_DATA};

use auv_vehicle::ardusub::{GCS_SYSID, PILOT_TIMEOUT_S};

use MavParamType::{
    MAV_PARAM_TYPE_INT16 as I16, MAV_PARAM_TYPE_INT32 as I32, MAV_PARAM_TYPE_INT8 as I8,
    MAV_PARAM_TYPE_REAL32 as F32,
};

/// `RC_OVERRIDE_TIME`: an override not renewed for this long lapses (s; 0 disables
/// overrides, -1 never lapses).
pub const OVERRIDE_TIME_S: f64 = 3.0;
/// `JS_GAIN_DEFAULT`: the joystick gain at boot.
pub const JS_GAIN_DEFAULT: f64 = 0.5;
/// ArduSub's loop rate (`SCHED_LOOP_RATE`, Hz).
pub const LOOP_RATE_HZ: f64 = 400.0;

/// The table at boot, in ArduSub's order (measured on its SITL with `sub-6dof.parm`).
pub fn defaults() -> Vec<(String, f32, MavParamType)> {
    [
        ("FS_GCS_ENABLE", 2.0, I8),
        ("FS_GCS_TIMEOUT", 5.0, F32),
        ("FS_PILOT_INPUT", 2.0, I8),
        ("FS_PILOT_TIMEOUT", PILOT_TIMEOUT_S as f32, F32),
        ("JS_GAIN_DEFAULT", JS_GAIN_DEFAULT as f32, F32),
        ("FRAME_CONFIG", 2.0, I8),
        ("AHRS_EKF_TYPE", 3.0, I8),
        ("ARMING_CHECK", 448.0, I32),
        ("GPS1_TYPE", 1.0, I8),
        ("SCHED_LOOP_RATE", LOOP_RATE_HZ as f32, I16),
        ("MOT_SPOOL_TIME", 0.5, F32),
        ("EK3_SRC1_POSXY", 3.0, I8),
        ("EK3_SRC1_POSZ", 1.0, I8),
        ("RC_OVERRIDE_TIME", OVERRIDE_TIME_S as f32, F32),
        ("RC_PROTOCOLS", 1.0, I32),
        ("MAV_SYSID", 1.0, I16),
        ("MAV_GCS_SYSID", f32::from(GCS_SYSID), I16),
        ("MAV1_RAW_SENS", 2.0, I16),
        ("MAV1_EXT_STAT", 2.0, I16),
        ("MAV1_RC_CHAN", 2.0, I16),
        ("MAV1_POSITION", 3.0, I16),
        ("MAV1_EXTRA1", 10.0, I16),
        ("MAV1_EXTRA2", 10.0, I16),
        ("MAV1_EXTRA3", 3.0, I16),
    ]
    .into_iter()
    .map(|(n, v, t)| (n.to_string(), v, t))
    .collect()
}

/// A parameter's name as ArduSub spells them: 1 to 16 of `A-Z`, `0-9`, `_`.
pub fn valid_name(name: &str) -> bool {
    (1..=16).contains(&name.len())
        && name
            .bytes()
            .all(|b| b.is_ascii_uppercase() || b.is_ascii_digit() || b == b'_')
}

#[derive(Clone, Debug)]
pub struct Params {
    table: Vec<(String, f32, MavParamType)>,
    /// `PARAM_REQUEST_LIST` in progress: the next index to send.
    listing: Option<usize>,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            table: defaults(),
            listing: None,
        }
    }
}

impl Params {
    pub fn get(&self, name: &str) -> Option<f32> {
        self.table.iter().find(|p| p.0 == name).map(|p| p.1)
    }

    fn index(&self, name: &str) -> Option<usize> {
        self.table.iter().position(|p| p.0 == name)
    }

    /// Set one it has (a whole-number type takes whole numbers only, in its range).
    pub fn set(&mut self, name: &str, value: f32) -> bool {
        let Some(i) = self.index(name) else {
            return false;
        };
        let (lo, hi) = match self.table[i].2 {
            I8 => (-128.0, 127.0),
            I16 => (-32768.0, 32767.0),
            I32 => (-2.147_483_6e9, 2.147_483_6e9),
            _ => (f32::MIN, f32::MAX),
        };
        let whole = self.table[i].2 != F32;
        if !value.is_finite() || value < lo || value > hi || (whole && value.fract() != 0.0) {
            return false;
        }
        self.table[i].1 = value;
        true
    }

    /// Set one, or add it as a `REAL32` (`--param`).
    pub fn set_or_add(&mut self, name: &str, value: f32) -> bool {
        if self.index(name).is_some() {
            return self.set(name, value);
        }
        if !valid_name(name) || !value.is_finite() {
            return false;
        }
        self.table.push((name.to_string(), value, F32));
        true
    }

    /// Take one away (`--no-param`): the vehicle does not have it.
    pub fn remove(&mut self, name: &str) -> bool {
        let before = self.table.len();
        self.table.retain(|p| p.0 != name);
        self.table.len() < before
    }

    fn value(&self, i: usize) -> Option<MavMessage> {
        let (name, value, kind) = self.table.get(i)?;
        Some(MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: *value,
            param_count: self.table.len() as u16,
            param_index: i as u16,
            param_id: name.as_str().into(),
            param_type: *kind,
        }))
    }

    /// `PARAM_REQUEST_READ`: by name, or by index when the index is not -1 (ArduSub's
    /// rule); nothing for a name or an index it does not have.
    pub fn read(&self, name: &str, index: i16) -> Option<MavMessage> {
        if index >= 0 {
            return self.value(index as usize);
        }
        self.value(self.index(name)?)
    }

    pub fn by_name(&self, name: &str) -> Option<MavMessage> {
        self.value(self.index(name)?)
    }

    /// `PARAM_REQUEST_LIST`: the stream starts (again) at index 0.
    pub fn start_list(&mut self) {
        self.listing = Some(0);
    }

    /// The next `PARAM_VALUE` of a list in progress.
    pub fn next_listed(&mut self) -> Option<MavMessage> {
        let i = self.listing?;
        let m = self.value(i);
        self.listing = m.as_ref().map(|_| i + 1);
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_list_streams_every_parameter_once_with_its_index_and_count() {
        let mut p = Params::default();
        p.start_list();
        let mut got = Vec::new();
        while let Some(MavMessage::PARAM_VALUE(v)) = p.next_listed() {
            got.push((v.param_index, v.param_count));
        }
        let n = defaults().len() as u16;
        assert_eq!(got.len(), usize::from(n));
        assert!(got.iter().enumerate().all(|(i, g)| *g == (i as u16, n)));
        assert!(p.next_listed().is_none());
    }

    #[test]
    fn sets_keep_to_the_type_and_unknown_names_are_not_answered() {
        let mut p = Params::default();
        assert!(!p.set("FRAME_CONFIG", 2.5));
        assert!(!p.set("FRAME_CONFIG", 300.0));
        assert!(p.set("FRAME_CONFIG", 1.0));
        assert!(p.set("RC_OVERRIDE_TIME", 0.5));
        assert!(!p.set("RC_OVERRIDE_TIME", f32::NAN));
        assert!(p.read("NOPE", -1).is_none());
        assert!(p.read("", 10_000).is_none());
        assert!(p.remove("RC_OVERRIDE_TIME"));
        assert!(p.get("RC_OVERRIDE_TIME").is_none());
        assert!(!p.set_or_add("lower", 1.0));
        assert!(p.set_or_add("NEW_ONE", 1.0));
        assert!(
            matches!(p.read("", 0), Some(MavMessage::PARAM_VALUE(v)) if v.param_id.to_str().unwrap().starts_with("FS_GCS_ENABLE"))
        );
    }
}
