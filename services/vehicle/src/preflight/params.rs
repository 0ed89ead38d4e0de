//! The vehicle's parameters as `PARAM_VALUE`s come in, in any order, some lost: which
//! arrived, and which of the `param_count` are still missing.

use mavlink::dialects::ardupilotmega::PARAM_VALUE_DATA;

use super::checks::{Param, Params};

/// The most parameters kept: ArduSub has about 1 400; a forged count cannot make more.
pub const MAX_PARAMS: usize = 8192;

#[derive(Default)]
pub struct Collect {
    pub params: Params,
    /// `param_count` as the vehicle said it (the first time).
    pub count: Option<u16>,
    seen: Vec<bool>,
    pub received: u64,
}

/// A parameter's name as sent: up to 16 bytes, NUL-padded; `None` if it is not a name.
pub fn name_of(p: &PARAM_VALUE_DATA) -> Option<String> {
    let raw = p.param_id.to_str().ok()?.trim_end_matches('\0');
    let ok = !raw.is_empty()
        && raw
            .bytes()
            .all(|b| b.is_ascii_uppercase() || b.is_ascii_digit() || b == b'_');
    ok.then(|| raw.to_string())
}

impl Collect {
    pub fn take(&mut self, p: &PARAM_VALUE_DATA) {
        self.received += 1;
        let Some(name) = name_of(p) else { return };
        if self.count.is_none() && p.param_count > 0 {
            self.count = Some(p.param_count);
            self.seen = vec![false; usize::from(p.param_count).min(MAX_PARAMS)];
        }
        // 65535 is a value sent unasked (after a PARAM_SET): no place in the list.
        if let Some(s) = self.seen.get_mut(usize::from(p.param_index)) {
            *s = true;
        }
        if self.params.len() < MAX_PARAMS || self.params.contains_key(&name) {
            self.params.insert(
                name,
                Param {
                    value: p.param_value,
                    kind: p.param_type as u8,
                },
            );
        }
    }

    /// Indices of the list not received yet.
    pub fn missing(&self) -> impl Iterator<Item = u16> + '_ {
        self.seen
            .iter()
            .enumerate()
            .filter(|(_, s)| !**s)
            .map(|(i, _)| i as u16)
    }

    /// How many of the `param_count` have not come (those past [`MAX_PARAMS`] never do).
    pub fn missing_count(&self) -> usize {
        let have = self.seen.iter().filter(|s| **s).count();
        self.count.map_or(0, |n| usize::from(n) - have)
    }

    pub fn complete(&self) -> bool {
        self.count.is_some() && self.missing_count() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::MavParamType;

    fn value(name: &str, index: u16, count: u16) -> PARAM_VALUE_DATA {
        PARAM_VALUE_DATA {
            param_value: 1.0,
            param_count: count,
            param_index: index,
            param_id: name.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        }
    }

    #[test]
    fn a_list_with_holes_names_them_and_junk_names_are_not_kept() {
        let mut c = Collect::default();
        c.take(&value("A", 0, 4));
        c.take(&value("C", 2, 4));
        c.take(&value("bad name", 3, 4));
        c.take(&value("A", 65535, 4));
        assert_eq!(c.missing().collect::<Vec<_>>(), [1, 3]);
        assert!(!c.complete());
        c.take(&value("B", 1, 4));
        c.take(&value("D", 3, 4));
        assert!(c.complete());
        assert_eq!(c.params.len(), 4);
    }

    #[test]
    fn a_forged_count_keeps_memory_bounded() {
        let mut c = Collect::default();
        for i in 0..20_000u16 {
            c.take(&value(&format!("P{i}"), i, u16::MAX));
        }
        assert!(c.params.len() <= MAX_PARAMS);
        assert!(!c.complete());
    }
}
