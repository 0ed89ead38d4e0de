//! Who has the vehicle, and what the sender may do with it: the rules of arming, mode and
//! giving up, as a pure state machine fed at 400 Hz with what ArduSub last said.
//!
//! - With `--arm` the service enters MANUAL and arms at its start. It arms again only
//!   after its own watchdog disarmed, when fresh commands come back; never after a pilot
//!   or ArduSub's failsafe disarmed (a disarm it did not send).
//! - Overrides go out only in MANUAL: in any other mode ArduSub reads them as a pilot's
//!   sticks. Once the vehicle was in MANUAL, a mode the service did not set means a pilot
//!   took it: the service releases its overrides and gives up for good.
//! - Without a heartbeat for [`HEARTBEAT_LOST_NS`] nothing is sent (ArduSub's own
//!   failsafes act on the silence); without a state for [`STATE_LOST_NS`] a vehicle the
//!   service armed is disarmed, and the service is blind for the rest of the run: it never
//!   arms or commands again (its controller's integrators and filters are from before the
//!   silence); when the vehicle is back, neutral, then released to the pilot.
//! - A disarm of ours goes out again every cycle the sender lets it (it rate-limits them)
//!   until ArduSub says disarmed, with neutral meanwhile: one datagram can be lost (a
//!   stopped vehicle's full socket buffer); [`DISARM_UNHEARD`] cycles of a vehicle that
//!   answers and stays armed are said loudly.

use super::super::ardusub::mode;
use crate::watchdog::Verdict;

/// No heartbeat this long: the vehicle is gone for us (ns).
pub const HEARTBEAT_LOST_NS: u64 = 3_000_000_000;
/// No state this long: we fly blind (ns).
pub const STATE_LOST_NS: u64 = 1_000_000_000;
/// After a disarm the service did not send: neutral this many cycles (0.5 s at 400 Hz),
/// then the channels released, then nothing. A pilot who re-arms gets centred sticks,
/// never our last command (ArduSub also refuses to arm with roll, pitch or yaw off
/// centre).
pub const NEUTRAL_BEFORE_RELEASE: u32 = 200;
/// Cycles (2 s at 400 Hz) of a vehicle heard armed after our disarm before it is said.
pub const DISARM_UNHEARD: u32 = 800;

/// What the sender knows this cycle.
#[derive(Clone, Copy, Debug)]
pub struct Seen {
    pub armed: bool,
    pub mode: u32,
    pub verdict: Verdict,
    /// ArduSub's state is fresh (younger than the estimate's stale limit).
    pub state_fresh: bool,
    /// No state for [`STATE_LOST_NS`] (or never, past the start).
    pub state_lost: bool,
    /// No heartbeat for [`HEARTBEAT_LOST_NS`].
    pub heartbeat_lost: bool,
    /// ArduSub reports a failsafe (its heartbeat's `MAV_STATE_CRITICAL`).
    pub failsafe: bool,
}

/// What goes out as pilot input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Send {
    /// Nothing at all.
    Nothing,
    /// The command (the newest, or the held one).
    Command,
    /// Every axis centred.
    Neutral,
    /// Channels released (0): the pilot's input counts again.
    Release,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Decision {
    pub send: Send,
    pub arm: bool,
    pub disarm: bool,
    pub set_manual: bool,
    /// A line to say, once, when something changed hands.
    pub say: Option<&'static str>,
}

impl Decision {
    fn send(send: Send) -> Self {
        Self {
            send,
            arm: false,
            disarm: false,
            set_manual: false,
            say: None,
        }
    }
}

#[derive(Clone, Debug, Default)]
pub struct Authority {
    /// `--arm`.
    arm: bool,
    pub armed_by_us: bool,
    watchdog_disarmed: bool,
    pub disarmed_by_other: bool,
    seen_manual: bool,
    pub given_up: bool,
    last_armed: Option<bool>,
    arm_pending: bool,
    disarm_pending: bool,
    /// Cycles of neutral still to send before the release, after someone else's disarm.
    neutral_left: u32,
    /// The state was lost once (no `ATTITUDE` for [`STATE_LOST_NS`]): never armed or
    /// commanded again in this run.
    pub blind: bool,
    /// Cycles a disarm of ours has been pending while the vehicle answered armed.
    disarm_unheard: u32,
}

impl Authority {
    pub fn new(arm: bool) -> Self {
        Self {
            arm,
            ..Self::default()
        }
    }

    /// Whether our commands fly the vehicle now.
    pub fn commanding(&self, s: &Seen) -> bool {
        !self.given_up
            && !self.disarmed_by_other
            && !s.heartbeat_lost
            && s.armed
            && s.mode == mode::MANUAL
    }

    pub fn decide(&mut self, s: &Seen) -> Decision {
        let mut say = None;
        // Arming changes, and whose they were.
        if self.last_armed == Some(true) && !s.armed {
            // Ours only if we asked and ArduSub is not in a failsafe: a failsafe that
            // disarmed just before our own disarm arrived is not undone by it.
            let ours = std::mem::take(&mut self.disarm_pending) && !s.failsafe;
            if !ours && !self.disarmed_by_other {
                self.disarmed_by_other = true;
                self.neutral_left = NEUTRAL_BEFORE_RELEASE;
                say = Some("ArduSub was disarmed by someone else (a pilot, or its failsafe): this service sends neutral, releases its input, and will not arm it again");
            }
            self.armed_by_us = false;
        }
        if s.armed && self.arm_pending {
            self.arm_pending = false;
            self.armed_by_us = true;
            self.watchdog_disarmed = false;
        }
        self.last_armed = Some(s.armed);
        if self.given_up {
            return Decision {
                say,
                ..Decision::send(Send::Nothing)
            };
        }
        if s.heartbeat_lost {
            return Decision {
                say,
                ..Decision::send(Send::Nothing)
            };
        }
        if self.disarmed_by_other {
            // Neutral, then released once, then nothing: never a command again.
            let send = match self.neutral_left {
                0 => {
                    self.given_up = true;
                    Send::Release
                }
                _ => {
                    self.neutral_left -= 1;
                    Send::Neutral
                }
            };
            return Decision {
                say,
                ..Decision::send(send)
            };
        }
        if s.mode == mode::MANUAL {
            self.seen_manual = true;
        } else if self.seen_manual {
            self.given_up = true;
            return Decision {
                say: Some("ArduSub left MANUAL for a mode this service did not set: it releases its input and stops commanding the vehicle"),
                ..Decision::send(Send::Release)
            };
        } else {
            // Not in MANUAL yet: ours to set only with --arm.
            let set_manual = self.arm && !self.disarmed_by_other && !s.state_lost && !self.blind;
            return Decision {
                set_manual,
                say,
                ..Decision::send(Send::Nothing)
            };
        }
        if s.state_lost {
            let disarm = s.armed && (self.armed_by_us || self.disarm_pending);
            if s.armed && self.armed_by_us {
                self.disarm_pending = true;
                self.armed_by_us = false;
                self.blind = true;
                say = Some("no state from ArduSub for 1 s: disarming; this run will not arm or command the vehicle again (its controller's integrators and filters are from before the silence): start a new run");
            }
            return Decision {
                disarm,
                say,
                ..Decision::send(Send::Nothing)
            };
        }
        // A disarm of ours not taken yet: again (the sender paces it), and neutral.
        if self.disarm_pending && s.armed {
            self.disarm_unheard += 1;
            if self.disarm_unheard == DISARM_UNHEARD {
                say = Some("ArduSub still says armed 2 s after our disarms: disarm it from the ground station");
            }
            return Decision {
                disarm: true,
                say,
                ..Decision::send(Send::Neutral)
            };
        }
        self.disarm_unheard = 0;
        if self.blind {
            // Back after the silence, disarmed: neutral, then released, then nothing.
            if self.neutral_left == 0 && !self.given_up {
                self.neutral_left = NEUTRAL_BEFORE_RELEASE;
            }
            self.neutral_left -= 1;
            let send = if self.neutral_left == 0 || s.armed {
                // Armed again by someone else: theirs.
                self.given_up = true;
                Send::Release
            } else {
                Send::Neutral
            };
            return Decision {
                say,
                ..Decision::send(send)
            };
        }
        let mut d = Decision {
            say,
            ..Decision::send(match s.verdict {
                Verdict::Fresh | Verdict::Hold if s.state_fresh => Send::Command,
                _ => Send::Neutral,
            })
        };
        if s.verdict == Verdict::Disarm && s.armed && self.armed_by_us {
            d.disarm = true;
            self.disarm_pending = true;
            self.armed_by_us = false;
            self.watchdog_disarmed = true;
            d.say = Some("no command for 250 ms: disarming");
        }
        let want_armed = self.arm
            && !self.disarmed_by_other
            && s.state_fresh
            && (!self.watchdog_disarmed || s.verdict == Verdict::Fresh);
        if want_armed && !s.armed && !d.disarm {
            d.arm = true;
            self.arm_pending = true;
        }
        // Armed on centred sticks (ArduSub refuses otherwise: "Arm: Roll (RC2) is not
        // neutral"), and commanded only once armed.
        if !s.armed {
            d.send = Send::Neutral;
        }
        // Armed already when we came, with --arm: ours (the operator asked).
        if s.armed
            && self.arm
            && !self.armed_by_us
            && !self.disarm_pending
            && !self.watchdog_disarmed
        {
            self.armed_by_us = true;
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seen(armed: bool, mode: u32, verdict: Verdict) -> Seen {
        Seen {
            armed,
            mode,
            verdict,
            state_fresh: true,
            state_lost: false,
            heartbeat_lost: false,
            failsafe: false,
        }
    }

    const M: u32 = mode::MANUAL;

    #[test]
    fn with_arm_it_arms_flies_and_after_its_own_watchdog_arms_again() {
        let mut a = Authority::new(true);
        let d = a.decide(&seen(false, M, Verdict::Neutral));
        assert!(d.arm);
        let d = a.decide(&seen(true, M, Verdict::Fresh));
        assert_eq!(d.send, Send::Command);
        assert!(a.armed_by_us);
        let d = a.decide(&seen(true, M, Verdict::Disarm));
        assert!(d.disarm && d.send == Send::Neutral);
        // Our disarm seen: not someone else's.
        let d = a.decide(&seen(false, M, Verdict::Disarm));
        assert!(!d.arm && !a.disarmed_by_other);
        // Commands back: armed again.
        assert!(a.decide(&seen(false, M, Verdict::Fresh)).arm);
        a.decide(&seen(true, M, Verdict::Fresh));
        assert!(a.armed_by_us);
    }

    #[test]
    fn a_disarm_it_did_not_send_is_never_undone() {
        let mut a = Authority::new(true);
        a.decide(&seen(false, M, Verdict::Fresh));
        a.decide(&seen(true, M, Verdict::Fresh));
        let d = a.decide(&seen(false, M, Verdict::Fresh));
        assert!(d.say.is_some() && a.disarmed_by_other);
        assert_eq!(d.send, Send::Neutral);
        for _ in 0..10 {
            assert!(!a.decide(&seen(false, M, Verdict::Fresh)).arm);
        }
        // A heartbeat from before our watchdog's disarm does not make it ours again.
        let mut a = Authority::new(true);
        a.decide(&seen(false, M, Verdict::Fresh));
        a.decide(&seen(true, M, Verdict::Fresh));
        a.decide(&seen(true, M, Verdict::Disarm));
        let d = a.decide(&seen(true, M, Verdict::Disarm));
        assert!(!d.arm && !a.armed_by_us, "{d:?}");
    }

    /// ArduSub's failsafe disarms while our watchdog's disarm is on its way: the disarm
    /// is the failsafe's, and is not undone when commands come back.
    #[test]
    fn a_failsafe_disarm_crossing_our_own_is_the_failsafes() {
        let mut a = Authority::new(true);
        a.decide(&seen(false, M, Verdict::Fresh));
        a.decide(&seen(true, M, Verdict::Fresh));
        assert!(a.decide(&seen(true, M, Verdict::Disarm)).disarm);
        let mut s = seen(false, M, Verdict::Disarm);
        s.failsafe = true;
        a.decide(&s);
        assert!(a.disarmed_by_other);
        assert!(!a.decide(&seen(false, M, Verdict::Fresh)).arm);
    }

    /// After a disarm it did not send (a second ground station's), fresh commands go on
    /// coming: it sends neutral, then releases, then nothing, and never a command, even
    /// when a pilot re-arms.
    #[test]
    fn after_someone_elses_disarm_neutral_then_released_and_never_a_command() {
        for arm in [true, false] {
            let mut a = Authority::new(arm);
            a.decide(&seen(true, M, Verdict::Fresh));
            let mut sent = Vec::new();
            for k in 0..1000 {
                // Re-armed by the pilot after 1.5 s.
                let d = a.decide(&seen(k >= 600, M, Verdict::Fresh));
                assert!(!d.arm, "arm {arm}: armed again at {k}");
                sent.push(d.send);
            }
            let n = NEUTRAL_BEFORE_RELEASE as usize;
            assert!(
                sent[..n].iter().all(|s| *s == Send::Neutral),
                "{:?}",
                &sent[..n]
            );
            assert_eq!(sent[n], Send::Release);
            assert!(sent[n + 1..].iter().all(|s| *s == Send::Nothing));
            assert!(!a.commanding(&seen(true, M, Verdict::Fresh)));
        }
    }

    /// It arms on centred sticks: while it is not armed nothing but neutral goes out.
    #[test]
    fn it_arms_on_neutral_and_commands_once_armed() {
        let mut a = Authority::new(true);
        let d = a.decide(&seen(false, M, Verdict::Fresh));
        assert!(d.arm);
        assert_eq!(d.send, Send::Neutral);
        assert_eq!(a.decide(&seen(true, M, Verdict::Fresh)).send, Send::Command);
    }

    #[test]
    fn without_arm_it_never_arms_and_flies_only_an_armed_manual_vehicle() {
        let mut a = Authority::new(false);
        let d = a.decide(&seen(false, M, Verdict::Fresh));
        assert!(!d.arm && !d.set_manual);
        // A vehicle in STABILIZE from the start: nothing sent, the mode left alone.
        let mut b = Authority::new(false);
        let d = b.decide(&seen(false, mode::STABILIZE, Verdict::Fresh));
        assert_eq!(d.send, Send::Nothing);
        assert!(!d.set_manual && !d.arm);
        assert!(!a.commanding(&seen(false, M, Verdict::Fresh)));
        assert!(a.commanding(&seen(true, M, Verdict::Fresh)));
    }

    #[test]
    fn a_mode_it_did_not_set_releases_and_gives_up_for_good() {
        let mut a = Authority::new(true);
        a.decide(&seen(true, M, Verdict::Fresh));
        let d = a.decide(&seen(true, mode::ALT_HOLD, Verdict::Fresh));
        assert_eq!(d.send, Send::Release);
        assert!(a.given_up);
        for m in [M, mode::ALT_HOLD] {
            let d = a.decide(&seen(true, m, Verdict::Fresh));
            assert_eq!(d.send, Send::Nothing);
            assert!(!d.arm && !d.disarm && !d.set_manual);
        }
        // The same after our watchdog disarmed: the pilot's mode is not overridden.
        let mut a = Authority::new(true);
        a.decide(&seen(true, M, Verdict::Fresh));
        a.decide(&seen(true, M, Verdict::Disarm));
        a.decide(&seen(false, M, Verdict::Disarm));
        let d = a.decide(&seen(false, mode::ALT_HOLD, Verdict::Fresh));
        assert_eq!(d.send, Send::Release);
        assert!(!d.set_manual && !d.arm);
    }

    #[test]
    fn silence_sends_nothing_and_blindness_disarms_what_it_armed() {
        let mut a = Authority::new(true);
        a.decide(&seen(false, M, Verdict::Fresh));
        a.decide(&seen(true, M, Verdict::Fresh));
        let mut s = seen(true, M, Verdict::Fresh);
        s.heartbeat_lost = true;
        assert_eq!(a.decide(&s).send, Send::Nothing);
        let mut s = seen(true, M, Verdict::Fresh);
        s.state_lost = true;
        s.state_fresh = false;
        let d = a.decide(&s);
        assert!(d.disarm && d.send == Send::Nothing);
        let mut s = seen(true, M, Verdict::Fresh);
        s.state_fresh = false;
        assert_eq!(a.decide(&s).send, Send::Neutral);
    }

    /// The vehicle stops answering for more than a second (its disarm lost in its full
    /// socket buffer), then comes back armed, with fresh state and fresh commands: the
    /// disarm goes out again with neutral, never a command; once disarmed it is never
    /// armed again, neutral then released.
    #[test]
    fn after_a_lost_state_a_disarm_is_repeated_and_nothing_is_flown_again() {
        let mut a = Authority::new(true);
        a.decide(&seen(false, M, Verdict::Fresh));
        a.decide(&seen(true, M, Verdict::Fresh));
        let mut lost = seen(true, M, Verdict::Fresh);
        lost.state_lost = true;
        lost.state_fresh = false;
        let d = a.decide(&lost);
        assert!(d.disarm && d.say.is_some() && a.blind);
        // Still silent: the disarm again, nothing else.
        assert!(a.decide(&lost).disarm);
        // Back, still armed (our disarm was lost): disarm, neutral; never a command.
        for _ in 0..DISARM_UNHEARD + 5 {
            let d = a.decide(&seen(true, M, Verdict::Fresh));
            assert!(d.disarm && d.send == Send::Neutral && !d.arm, "{d:?}");
        }
        // Disarmed (ours): neutral, then released, never armed again.
        let mut sent = Vec::new();
        for _ in 0..NEUTRAL_BEFORE_RELEASE + 10 {
            let d = a.decide(&seen(false, M, Verdict::Fresh));
            assert!(!d.arm && !d.disarm, "{d:?}");
            sent.push(d.send);
        }
        assert!(!a.disarmed_by_other);
        assert!(sent[..NEUTRAL_BEFORE_RELEASE as usize - 1]
            .iter()
            .all(|s| *s == Send::Neutral));
        assert!(sent.contains(&Send::Release) && *sent.last().unwrap() == Send::Nothing);
    }

    /// Our watchdog's disarm lost: repeated until ArduSub says disarmed, neutral meanwhile;
    /// then armed again when commands come back (the controller, not the vehicle, was gone).
    #[test]
    fn a_watchdog_disarm_is_repeated_until_taken() {
        let mut a = Authority::new(true);
        a.decide(&seen(false, M, Verdict::Fresh));
        a.decide(&seen(true, M, Verdict::Fresh));
        assert!(a.decide(&seen(true, M, Verdict::Disarm)).disarm);
        let d = a.decide(&seen(true, M, Verdict::Fresh));
        assert!(d.disarm && d.send == Send::Neutral, "{d:?}");
        a.decide(&seen(false, M, Verdict::Fresh));
        assert!(!a.disarmed_by_other);
        assert!(a.decide(&seen(false, M, Verdict::Fresh)).arm);
    }
}
