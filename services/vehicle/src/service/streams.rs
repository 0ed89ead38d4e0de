//! The streams asked of ArduSub, and what it grants: a pure state machine the sender
//! feeds with the time and the answers to its `MAV_CMD_SET_MESSAGE_INTERVAL`s.
//!
//! ArduSub refuses an interval shorter than 80 % of its loop period allows
//! (`GCS_Common.cpp`, "Requested rate for message ID 30 too fast. Increase
//! SCHED_LOOP_RATE": under 3125 us at its 400 Hz `SCHED_LOOP_RATE`) and keeps its default
//! stream (`ATTITUDE` 10 Hz in `MAVn_EXTRA1`, `LOCAL_POSITION_NED` and
//! `GLOBAL_POSITION_INT` 3 Hz in `MAVn_POSITION`). So each stream is asked once at a time
//! (an ack names the command, not the message), and a refusal is asked again at half the
//! rate, down to the slowest the service can use: the answer is what ArduSub grants,
//! never a request it refuses, repeated.
//!
//! The state streams are asked at 200 Hz (5000 us): ArduSub's loop grants it, and the
//! 1 kHz tick holds the newest estimate between two.

/// One stream: the message id, the interval first asked (us), the slowest worth asking
/// (us), its name and the `MAVn_*` stream parameter whose rate it has by default (`SRn_*`
/// before ArduSub 4.7).
#[derive(Clone, Copy, Debug)]
pub struct Want {
    pub id: u32,
    pub us: f32,
    pub slowest_us: f32,
    pub name: &'static str,
    pub param: &'static str,
}

pub const HEARTBEAT: usize = 0;
pub const ATTITUDE: usize = 1;
pub const LOCAL_POSITION_NED: usize = 2;
pub const GLOBAL_POSITION_INT: usize = 3;
pub const SERVO_OUTPUT_RAW: usize = 4;
pub const SCALED_PRESSURE2: usize = 5;
pub const SYS_STATUS: usize = 6;

pub const WANTED: [Want; 7] = [
    // HEARTBEAT at 50 Hz, not 1: a disarm or a mode a pilot sets is seen within 20 ms (in
    // any other mode ArduSub reads our overrides as a pilot's sticks; a disarmed vehicle
    // must get no command).
    Want {
        id: 0,
        us: 20_000.0,
        slowest_us: 1_000_000.0,
        name: "HEARTBEAT",
        param: "-",
    },
    Want {
        id: 30,
        us: 5_000.0,
        slowest_us: 100_000.0,
        name: "ATTITUDE",
        param: "EXTRA1",
    },
    Want {
        id: 32,
        us: 5_000.0,
        slowest_us: 100_000.0,
        name: "LOCAL_POSITION_NED",
        param: "POSITION",
    },
    // The depth sensor's depth without a position source (`relative_alt`): `VFR_HUD.alt`
    // is the EKF origin's altitude plus the height above it, 0 without an origin.
    Want {
        id: 33,
        us: 5_000.0,
        slowest_us: 100_000.0,
        name: "GLOBAL_POSITION_INT",
        param: "POSITION",
    },
    Want {
        id: 36,
        us: 10_000.0,
        slowest_us: 1_000_000.0,
        name: "SERVO_OUTPUT_RAW",
        param: "RC_CHAN",
    },
    // The depth sensor itself (the Bar30 is ArduSub's second barometer): that there is one.
    Want {
        id: 137,
        us: 200_000.0,
        slowest_us: 1_000_000.0,
        name: "SCALED_PRESSURE2",
        param: "EXTRA3",
    },
    // The battery, for the operator.
    Want {
        id: 1,
        us: 500_000.0,
        slowest_us: 2_000_000.0,
        name: "SYS_STATUS",
        param: "EXTENDED_STATUS",
    },
];

/// An ack not come in this long: the request is sent again (ns).
pub const ACK_WAIT_NS: u64 = 300_000_000;
/// Requests of one interval without an answer before it is given up.
pub const TRIES: u8 = 4;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Ask {
    /// To be asked at `us`.
    Todo,
    /// Asked at `at` (ns), the `tries`-th time.
    Sent { at: u64, tries: u8 },
    /// ArduSub accepted the interval.
    Granted,
    /// Refused down to the slowest worth asking (or unsupported): its default stream.
    Refused,
    /// Never answered.
    Unanswered,
}

/// The answer to one request.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Answer {
    Accepted,
    /// `MAV_RESULT_DENIED` or `FAILED`: too fast.
    Denied,
    /// `UNSUPPORTED`: no such message.
    Unsupported,
}

#[derive(Clone, Debug)]
pub struct Streams {
    /// Per wanted stream: the interval asked now (us) and where its request is.
    pub asks: [(f32, Ask); WANTED.len()],
    /// Refusals seen (each a DENIED on the wire).
    pub denied: u32,
}

impl Default for Streams {
    fn default() -> Self {
        Self {
            asks: WANTED.map(|w| (w.us, Ask::Todo)),
            denied: 0,
        }
    }
}

impl Streams {
    fn pending(&self) -> Option<usize> {
        self.asks
            .iter()
            .position(|(_, a)| matches!(a, Ask::Sent { .. }))
    }

    /// The request to send now, if any: `(message id, interval us)`. One at a time.
    pub fn next(&mut self, now: u64) -> Option<(u32, f32)> {
        if let Some(i) = self.pending() {
            let (us, Ask::Sent { at, tries }) = self.asks[i] else {
                unreachable!()
            };
            if now.saturating_sub(at) < ACK_WAIT_NS {
                return None;
            }
            if tries >= TRIES {
                self.asks[i].1 = Ask::Unanswered;
            } else {
                self.asks[i].1 = Ask::Sent {
                    at: now,
                    tries: tries + 1,
                };
                return Some((WANTED[i].id, us));
            }
        }
        let i = self.asks.iter().position(|(_, a)| *a == Ask::Todo)?;
        self.asks[i].1 = Ask::Sent { at: now, tries: 1 };
        Some((WANTED[i].id, self.asks[i].0))
    }

    /// ArduSub's answer to the request outstanding (an ack of another, already answered,
    /// is ignored).
    pub fn answer(&mut self, a: Answer) {
        let Some(i) = self.pending() else { return };
        let (us, _) = self.asks[i];
        self.asks[i] = match a {
            Answer::Accepted => (us, Ask::Granted),
            Answer::Unsupported => (us, Ask::Refused),
            Answer::Denied => {
                self.denied += 1;
                let slower = us * 2.0;
                if slower > WANTED[i].slowest_us {
                    (us, Ask::Refused)
                } else {
                    (slower, Ask::Todo)
                }
            }
        };
    }

    /// Every stream answered for (granted, refused or given up).
    pub fn settled(&self) -> bool {
        self.asks
            .iter()
            .all(|(_, a)| !matches!(a, Ask::Todo | Ask::Sent { .. }))
    }

    /// Ask for a granted stream again, at the rate it was granted (the vehicle rebooted
    /// and forgot it).
    pub fn renew(&mut self, i: usize) {
        if self.asks[i].1 == Ask::Granted {
            self.asks[i].1 = Ask::Todo;
        }
    }

    /// The rate granted (Hz), if it was.
    pub fn granted_hz(&self, i: usize) -> Option<f64> {
        (self.asks[i].1 == Ask::Granted).then(|| 1e6 / f64::from(self.asks[i].0))
    }
}

/// What a stream's rate says before arming: `None` if it is enough.
pub fn too_slow(i: usize, measured_hz: f64, min_hz: f64, s: &Streams) -> Option<String> {
    if measured_hz >= min_hz {
        return None;
    }
    let w = WANTED[i];
    let how = match s.asks[i].1 {
        Ask::Granted => format!("granted {:.0} Hz", 1e6 / f64::from(s.asks[i].0)),
        Ask::Refused => format!(
            "asked {:.0} Hz down to {:.0} Hz, refused",
            1e6 / f64::from(w.us),
            1e6 / f64::from(w.slowest_us)
        ),
        _ => "the interval requests went unanswered".to_string(),
    };
    Some(format!(
        "ArduSub sends {} at {measured_hz:.1} Hz ({how}); flying needs {min_hz:.0} Hz: set MAVn_{} to 200 (n: this link's MAVLink port, MAV1 on SERIAL0; SRn_{} before ArduSub 4.7) and reboot ArduSub, or raise SCHED_LOOP_RATE",
        w.name, w.param, w.param
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    /// The operator's status names the rates in the order of the streams asked.
    #[test]
    fn the_status_names_the_streams_asked() {
        let names = WANTED.map(|w| w.name);
        assert_eq!(names, auv_shared::messages::VEHICLE_STREAMS);
    }

    #[test]
    fn one_request_at_a_time_and_a_refusal_is_asked_at_half_the_rate() {
        let mut s = Streams::default();
        assert_eq!(s.next(0), Some((0, 20_000.0)));
        assert_eq!(s.next(MS), None, "one outstanding at a time");
        s.answer(Answer::Accepted);
        assert_eq!(s.next(2 * MS), Some((30, 5_000.0)));
        s.answer(Answer::Denied);
        assert_eq!(s.next(3 * MS), Some((30, 10_000.0)));
        s.answer(Answer::Accepted);
        assert_eq!(s.granted_hz(ATTITUDE), Some(100.0));
        assert_eq!(s.denied, 1);
    }

    #[test]
    fn refused_down_to_the_slowest_it_stops_asking() {
        let mut s = Streams::default();
        s.next(0);
        s.answer(Answer::Accepted);
        let mut asked = Vec::new();
        let mut after = None;
        for k in 0..20 {
            match s.next(k * MS) {
                Some((30, us)) => {
                    asked.push(us);
                    s.answer(Answer::Denied);
                }
                other => {
                    after = other;
                    break;
                }
            }
        }
        assert_eq!(asked, [5_000.0, 10_000.0, 20_000.0, 40_000.0, 80_000.0]);
        assert_eq!(s.asks[ATTITUDE].1, Ask::Refused);
        // The next stream is asked, never ATTITUDE again.
        assert_eq!(after.map(|r| r.0), Some(32));
    }

    #[test]
    fn a_lost_ack_is_asked_again_then_given_up() {
        let mut s = Streams::default();
        let mut sent = 0;
        let mut t = 0;
        while s.asks[HEARTBEAT].1 != Ask::Unanswered {
            if let Some((0, _)) = s.next(t) {
                sent += 1;
            }
            t += 50 * MS;
        }
        assert_eq!(sent, TRIES);
        for i in 1..WANTED.len() {
            s.next(t + i as u64 * MS);
            s.answer(Answer::Accepted);
        }
        assert!(s.settled());
        s.renew(ATTITUDE);
        assert!(!s.settled());
        assert_eq!(s.next(t + 100 * MS), Some((30, 5_000.0)));
    }

    #[test]
    fn a_slow_stream_names_the_parameter_that_fixes_it() {
        let mut s = Streams::default();
        s.asks[ATTITUDE].1 = Ask::Refused;
        let why = too_slow(ATTITUDE, 10.0, 40.0, &s).unwrap();
        assert!(
            why.contains("MAVn_EXTRA1") && why.contains("SRn_EXTRA1"),
            "{why}"
        );
        assert!(why.contains("refused"), "{why}");
        assert_eq!(too_slow(ATTITUDE, 200.0, 40.0, &s), None);
    }
}
