//! What ArduSub applied against what we commanded: the motor pulses it reports
//! (`SERVO_OUTPUT_RAW`) against the pulses its mixer makes of the overrides we sent.
//!
//! ArduSub takes pilot input from every sender on its ground station's system id (255):
//! a second ground station (QGroundControl beside us, a joystick through BlueOS) drives
//! the same thrusters, and its last frame wins until our next. Nothing in the link says
//! so: the read-back does. A pulse read back is compared with the pulses of each override
//! sent in the [`LAG_NS`] before it (ArduSub's loop, its stream's schedule and the link
//! are between them), and the closest counts; it differs when some thruster's thrust is
//! more than [`DIFFER_N`] off that. A difference is an event once it is sustained
//! ([`SUSTAINED_NS`]: a blip of a loop is not someone else flying); the event ends when
//! the pulses have been ours again for [`GAP_NS`].
//!
//! Compared only while the comparison means something: ArduSub armed (for the spool-up,
//! [`crate::ardusub::SPOOL_TIME_S`], and a little more), in MANUAL (the one mode whose
//! mixer input is the override itself), and our overrides going out (neutral or a
//! command; released, the pilot's pulses are the pilot's).
//!
//! Pure: the sender feeds it the time, what it sent and what came back. Fixed size, no
//! allocation.

use auv_shared::actuator::N_THRUSTERS;
use serde::Serialize;

use crate::ardusub::input::axes_of_channels;
use crate::ardusub::mixer::{pwms, thrusts, DIRECTION_DEFAULT};

/// Overrides older than this before a read-back are not what it shows (ns).
pub const LAG_NS: u64 = 120_000_000;
/// A thruster this far off (N) is not our command.
pub const DIFFER_N: f64 = 10.0;
/// A difference this long (ns) is an event.
pub const SUSTAINED_NS: u64 = 300_000_000;
/// Ours again for this long (ns): the event is over.
pub const GAP_NS: u64 = 200_000_000;
/// After ArduSub says armed, its motors spool up at 1500 us: not compared until then (ns).
pub const SETTLE_NS: u64 = (crate::ardusub::SPOOL_TIME_S * 1e9) as u64 + 300_000_000;

/// The overrides kept: 400 Hz over [`LAG_NS`] is 48.
const RING: usize = 64;

/// What the run's read-back found, for `vehicle-link.json`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ReadbackReport {
    /// Read-backs compared, and those that differed.
    pub compared: u64,
    pub differing: u64,
    /// Sustained differences: someone else flew the vehicle.
    pub events: u64,
    /// Their total and longest length (s), and the worst thruster's difference (N).
    pub seconds: f64,
    pub longest_s: f64,
    pub worst_n: f64,
}

/// What a read-back changed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Change {
    /// A difference became an event: since `for_s`, thruster `thruster` (0-7) read
    /// `read_n` against `ours_n` commanded.
    Started {
        for_s: f64,
        thruster: usize,
        read_n: f64,
        ours_n: f64,
    },
    /// The event is over after `lasted_s`.
    Ended { lasted_s: f64 },
}

#[derive(Clone, Copy, Debug)]
struct Episode {
    from_ns: u64,
    last_differ_ns: u64,
    /// Declared an event (sustained).
    event: bool,
}

pub struct Readback {
    sent: [(u64, [u16; N_THRUSTERS]); RING],
    head: usize,
    len: usize,
    armed_since: Option<u64>,
    episode: Option<Episode>,
    pub report: ReadbackReport,
}

impl Default for Readback {
    fn default() -> Self {
        Self {
            sent: [(0, [0; N_THRUSTERS]); RING],
            head: 0,
            len: 0,
            armed_since: None,
            episode: None,
            report: ReadbackReport::default(),
        }
    }
}

/// The pulses ArduSub's mixer makes of override channels 1-6.
pub fn pulses_of(channels: &[u16; 6]) -> [u16; N_THRUSTERS] {
    pwms(&axes_of_channels(channels), &DIRECTION_DEFAULT)
}

impl Readback {
    /// Whether a comparison means something now (armed in MANUAL, and our overrides
    /// going out); when it does not, what was sent is forgotten and an event ends.
    pub fn comparable(&mut self, now: u64, on: bool) -> Option<Change> {
        if on {
            self.armed_since.get_or_insert(now);
            return None;
        }
        self.armed_since = None;
        self.len = 0;
        self.end()
    }

    /// An override went out at `now`, with these channels 1-6.
    pub fn sent(&mut self, now: u64, channels: &[u16; 6]) {
        self.sent[self.head] = (now, pulses_of(channels));
        self.head = (self.head + 1) % RING;
        self.len = (self.len + 1).min(RING);
    }

    /// Whether the event is on (a sustained difference, not over yet).
    pub fn on(&self) -> bool {
        self.episode.is_some_and(|e| e.event)
    }

    /// A read-back of the eight pulses, received at `at`.
    pub fn servo(&mut self, at: u64, pulses: &[u16; N_THRUSTERS]) -> Option<Change> {
        let since = self.armed_since?;
        if at.saturating_sub(since) < SETTLE_NS {
            return None;
        }
        let read = thrusts(pulses);
        // The closest of the overrides sent in the lag before it, and the one in force
        // when that window opened.
        let mut best: Option<(f64, usize, f64)> = None;
        let mut older_seen = false;
        for j in 0..self.len {
            let (t, p) = self.sent[(self.head + RING - 1 - j) % RING];
            if t > at {
                continue;
            }
            if at - t > LAG_NS {
                if older_seen {
                    break;
                }
                older_seen = true;
            }
            let ours = thrusts(&p);
            let (i, d) = (0..N_THRUSTERS)
                .map(|i| (i, (read[i] - ours[i]).abs()))
                .fold((0, 0.0), |m, x| if x.1 > m.1 { x } else { m });
            if best.is_none_or(|b| d < b.0) {
                best = Some((d, i, ours[i]));
            }
        }
        let (d, i, ours_n) = best?;
        self.report.compared += 1;
        if d <= DIFFER_N {
            return match self.episode {
                Some(e) if at.saturating_sub(e.last_differ_ns) >= GAP_NS => self.end(),
                _ => None,
            };
        }
        self.report.differing += 1;
        let e = self.episode.get_or_insert(Episode {
            from_ns: at,
            last_differ_ns: at,
            event: false,
        });
        e.last_differ_ns = at;
        if e.event {
            self.report.worst_n = self.report.worst_n.max(d);
            return None;
        }
        if at - e.from_ns < SUSTAINED_NS {
            return None;
        }
        e.event = true;
        self.report.events += 1;
        self.report.worst_n = self.report.worst_n.max(d);
        Some(Change::Started {
            for_s: (at - e.from_ns) as f64 / 1e9,
            thruster: i,
            read_n: read[i],
            ours_n,
        })
    }

    /// The episode ends; an event's length (its first differing read-back to its last)
    /// is counted.
    fn end(&mut self) -> Option<Change> {
        let e = self.episode.take()?;
        if !e.event {
            return None;
        }
        let lasted_s = (e.last_differ_ns - e.from_ns) as f64 / 1e9;
        self.report.seconds += lasted_s;
        self.report.longest_s = self.report.longest_s.max(lasted_s);
        Some(Change::Ended { lasted_s })
    }

    /// The run is over: an event still on is counted to its last differing read-back.
    pub fn finish(&mut self) {
        self.end();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    /// Our override at 400 Hz and ArduSub's read-back at 100 Hz, 6 ms behind, over
    /// `[from, to)` ms; `theirs(t_ms)` is what ArduSub applied instead, if anyone did.
    fn fly(
        r: &mut Readback,
        from: u64,
        to: u64,
        ours: impl Fn(u64) -> [u16; 6],
        theirs: impl Fn(u64) -> Option<[u16; 6]>,
    ) -> Vec<(u64, Change)> {
        let mut changes = Vec::new();
        let mut t = from * MS;
        while t < to * MS {
            let ms = t / MS;
            if t % (2_500_000) == 0 {
                r.comparable(t, true);
                r.sent(t, &ours(ms));
            }
            if t % (10 * MS) == 0 && t >= 6 * MS {
                // ArduSub applies the last override it had 6 ms before.
                let sent_ms = (t - 6 * MS) / 2_500_000 * 2_500_000 / MS;
                let applied = theirs(sent_ms).unwrap_or_else(|| ours(sent_ms));
                if let Some(c) = r.servo(t, &pulses_of(&applied)) {
                    changes.push((ms, c));
                }
            }
            t += 500_000;
        }
        changes
    }

    /// A command that swings fast (the robust law's limit cycle, 2 Hz at full stick)
    /// read back late is still ours: never an event.
    #[test]
    fn our_own_command_read_back_late_is_never_an_event() {
        let mut r = Readback::default();
        let swing = |ms: u64| {
            let a = (ms as f64 * 2.0 * std::f64::consts::PI * 2.0 / 1e3).sin();
            let c = (1500.0 + 400.0 * a) as u16;
            [c, 3000 - c, 1500, c, c, 1500]
        };
        let changes = fly(&mut r, 0, 20_000, swing, |_| None);
        assert!(changes.is_empty(), "{changes:?}");
        assert!(r.report.compared > 1900, "{:?}", r.report);
        assert_eq!(r.report.differing, 0, "{:?}", r.report);
    }

    /// A second pilot's full reverse on the forward channel for 2 s: one event, begun
    /// 0.3 s in, over within the gap after, about 2 s long.
    #[test]
    fn another_pilots_sustained_input_is_one_event_of_its_length() {
        let mut r = Readback::default();
        let ours = |_| [1500, 1500, 1550, 1500, 1560, 1500];
        let theirs = |ms: u64| {
            (5_000..7_000)
                .contains(&ms)
                .then_some([1500, 1500, 1550, 1500, 1100, 1500])
        };
        let changes = fly(&mut r, 0, 10_000, ours, theirs);
        assert_eq!(changes.len(), 2, "{changes:?}");
        match changes[0] {
            (
                ms,
                Change::Started {
                    for_s,
                    read_n,
                    ours_n,
                    ..
                },
            ) => {
                assert!((5_300..5_330).contains(&ms), "{ms}");
                assert!(for_s >= 0.3 && for_s < 0.32, "{for_s}");
                assert!((read_n - ours_n).abs() > 30.0, "{read_n} {ours_n}");
            }
            c => panic!("{c:?}"),
        }
        assert!(matches!(changes[1], (ms, Change::Ended { .. }) if (7_200..7_230).contains(&ms)));
        assert_eq!(r.report.events, 1);
        assert!((r.report.seconds - 2.0).abs() < 0.03, "{:?}", r.report);
        assert!(r.report.worst_n > 30.0);
    }

    /// A blip (100 ms of someone else's) is not an event; an input that wins every
    /// other read-back is one (its matching samples between do not end it).
    #[test]
    fn a_blip_is_not_an_event_and_an_interleaved_pilot_is() {
        let ours = |_| [1500; 6];
        let mut r = Readback::default();
        let blip = |ms: u64| {
            (3_000..3_100)
                .contains(&ms)
                .then_some([1500, 1500, 1500, 1900, 1500, 1500])
        };
        assert!(fly(&mut r, 0, 6_000, ours, blip).is_empty());
        assert!(
            r.report.differing > 0 && r.report.events == 0,
            "{:?}",
            r.report
        );
        let mut r = Readback::default();
        let every_other = |ms: u64| {
            ((2_000..4_000).contains(&ms) && (ms / 10) % 2 == 0)
                .then_some([1500, 1500, 1500, 1900, 1500, 1500])
        };
        let changes = fly(&mut r, 0, 6_000, ours, every_other);
        assert_eq!(r.report.events, 1, "{changes:?}");
    }

    /// Spooling up after the arm (1500 us read back while we command) and released
    /// stretches are not compared.
    #[test]
    fn the_spool_up_and_released_stretches_are_not_compared() {
        let mut r = Readback::default();
        let ours = |_| [1500, 1500, 1500, 1900, 1500, 1500];
        let spool = |ms: u64| (ms < 500).then_some([1500; 6]);
        assert!(
            fly(&mut r, 0, 3_000, ours, spool).is_empty(),
            "{:?}",
            r.report
        );
        r.comparable(3_000 * MS, false);
        assert_eq!(r.servo(3_010 * MS, &[1500; 8]), None);
        assert_eq!(r.report.differing, 0);
    }

    /// An event still on when the run ends is counted to the end.
    #[test]
    fn an_event_at_the_end_is_counted() {
        let mut r = Readback::default();
        let ours = |_| [1500; 6];
        let theirs = |ms: u64| (ms >= 1_000).then_some([1500, 1500, 1500, 1500, 1900, 1500]);
        fly(&mut r, 0, 3_000, ours, theirs);
        assert!(r.on());
        r.finish();
        assert_eq!(r.report.events, 1);
        assert!((r.report.seconds - 2.0).abs() < 0.03, "{:?}", r.report);
    }
}
