//! How often, and when, the plant could not apply a fresh admitted command: the plant's
//! input status of every tick (`status.csv`) folded into episodes per kind, for the
//! warnings at the end of a run and its exit status.

use std::collections::BTreeMap;

use crate::messages::input_status;

/// The kinds, as `(name in summary.json, input_status bits, what it means)`; a tick is of a
/// kind if any of its bits is set. `no_command` is the union of `failsafe` and `refused`:
/// the ticks on which no fresh admitted command was applied because of the controller
/// (what the exit rule of a run measures).
pub const KINDS: [(&str, u32, &str); 10] = [
    (
        "no_command",
        input_status::FAILSAFE
            | input_status::COMMAND_REJECTED
            | input_status::VEHICLE_NOT_COMMANDED,
        "no admitted command (failsafe or refused, or a vehicle our commands did not fly)",
    ),
    (
        "failsafe",
        input_status::FAILSAFE,
        "failsafe (no fresh command for command_timeout, or on a vehicle run no fresh state from the vehicle: tau = 0, neutral sent)",
    ),
    (
        "refused",
        input_status::COMMAND_REJECTED,
        "commands refused (non-finite or flagged faulty)",
    ),
    (
        "stale_command",
        input_status::STALE_COMMAND,
        "stale command (none fresh at the tick: the last one held)",
    ),
    (
        "stale_disturbance",
        input_status::STALE_DISTURBANCE,
        "stale disturbance (the last one held)",
    ),
    (
        "disturbance_timeout",
        input_status::DISTURBANCE_TIMEOUT,
        "disturbance timeout (zero applied)",
    ),
    (
        "vehicle_stale",
        input_status::VEHICLE_STALE,
        "vehicle state stale (ArduSub's estimate older than 100 ms: neutral sent)",
    ),
    (
        "vehicle_no_position",
        input_status::VEHICLE_NO_POSITION,
        "vehicle without a position source (x, y, u, v held, not measured)",
    ),
    (
        "vehicle_not_commanded",
        input_status::VEHICLE_NOT_COMMANDED,
        "vehicle not flown by our commands (disarmed, or in a mode we did not set)",
    ),
    (
        "vehicle_overridden",
        input_status::VEHICLE_OVERRIDDEN,
        "vehicle flown by someone else (ArduSub's motor outputs, read back, not what we commanded for 0.3 s or more)",
    ),
];

/// One kind over a run: ticks flagged, in how many runs of consecutive ticks, from when
/// to when.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Episodes {
    pub ticks: u64,
    pub episodes: u64,
    /// Time of the first and the last flagged tick (s).
    pub first_s: Option<f64>,
    pub last_s: Option<f64>,
    /// The longest episode (s).
    pub longest_s: f64,
}

/// Folds the input status of each tick, in order, into [`Episodes`] per kind. Fixed size,
/// no allocation per tick.
#[derive(Clone, Debug, Default)]
pub struct InputFaults {
    kinds: [Episodes; KINDS.len()],
    /// Start tick of the episode in progress, per kind.
    open: [Option<u64>; KINDS.len()],
    ticks: u64,
}

impl InputFaults {
    pub fn push(&mut self, tick: u64, status: u32, dt: f64) {
        self.ticks += 1;
        for (i, (_, bit, _)) in KINDS.iter().enumerate() {
            let e = &mut self.kinds[i];
            if status & bit != 0 {
                let t = tick as f64 * dt;
                e.ticks += 1;
                e.first_s.get_or_insert(t);
                e.last_s = Some(t);
                let start = *self.open[i].get_or_insert_with(|| {
                    e.episodes += 1;
                    tick
                });
                e.longest_s = e.longest_s.max((tick + 1 - start) as f64 * dt);
            } else {
                self.open[i] = None;
            }
        }
    }

    /// The kinds that happened at all, by name.
    pub fn finish(&self) -> BTreeMap<String, Episodes> {
        KINDS
            .iter()
            .zip(self.kinds.iter())
            .filter(|(_, e)| e.ticks > 0)
            .map(|((name, _, _), e)| (name.to_string(), *e))
            .collect()
    }
}

/// What [`KINDS`] says a name means.
pub fn describe(name: &str) -> &'static str {
    KINDS
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|(_, _, d)| *d)
        .unwrap_or("input faults")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episodes_are_runs_of_consecutive_flagged_ticks() {
        let mut f = InputFaults::default();
        let fs = input_status::FAILSAFE;
        for (k, s) in [0, fs, fs, 0, fs, 0, 0].into_iter().enumerate() {
            f.push(k as u64, s, 0.001);
        }
        let m = f.finish();
        let e = m["failsafe"];
        assert_eq!((e.ticks, e.episodes), (3, 2));
        assert_eq!((e.first_s, e.last_s), (Some(0.001), Some(0.004)));
        assert!((e.longest_s - 0.002).abs() < 1e-12);
        assert_eq!(m["no_command"], e, "failsafe is part of no_command");
        assert_eq!(m.len(), 2, "kinds that never happened are left out");
    }
}
