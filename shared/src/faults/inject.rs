//! The in-service faults of one service, as its tick loop applies them: at tick k,
//! [`Injector::at`] says what is active (no allocation: a scan of a few entries), and
//! [`Faultable`] says what `silent`, `nan` and `stuck` do to a message.
//!
//! - `hang`: the loop stops (no tick, no heartbeat) until the fault's last tick is due
//!   (realtime) or for its duration of wall time (lockstep); without a duration, until
//!   the process is stopped.
//! - `late`: each tick sleeps ARG before it runs (deadline overruns; no change of numbers).
//! - `silent`: nothing published. In lockstep a sample flagged `WITHHELD` goes out instead,
//!   which the plant's gate treats as no sample at all but which lets the lockstep go on
//!   (a lockstep plant would otherwise wait for it for ever).
//! - `nan`: the payload is replaced by NaN (the plant refuses it).
//! - `stuck`: the last value published before the fault, again, with each new tick.
//! - `reset`: the controller's integrator states go to zero at that tick.

use crate::messages::{
    command_status, Command, DisturbanceWrench, PlantState, Progress, ServiceKind, Telemetry,
};

use super::spec::{Fault, FaultAction};

/// What is active at one tick.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Active {
    /// `hang`: the tick at which the loop goes on (`u64::MAX`: never).
    pub hang_until: Option<u64>,
    /// `hang`: its duration as wall time (ns), for lockstep.
    pub hang_ns: u64,
    pub silent: bool,
    pub late_ns: u64,
    pub nan: bool,
    pub stuck: bool,
    /// `reset` at this tick.
    pub reset: bool,
}

impl Active {
    pub fn any(&self) -> bool {
        *self != Active::default()
    }
}

/// The in-service faults of one service.
#[derive(Clone, Debug, Default)]
pub struct Injector {
    faults: Vec<Fault>,
    /// Hangs already served (a hang acts once).
    hung: u64,
    /// The first tick this process ran: a hang scheduled before it happened to the
    /// process this one replaces (a restart does not hang again).
    first: Option<u64>,
}

impl Injector {
    /// The faults of `all` that `kind`'s own loop carries out.
    pub fn for_service(all: &[Fault], kind: ServiceKind) -> Self {
        Self {
            faults: all
                .iter()
                .filter(|f| f.service == kind && !f.action.by_supervisor())
                .copied()
                .take(64)
                .collect(),
            hung: 0,
            first: None,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    /// This process joined the run at tick `tick` (realtime: the clock's tick when its
    /// loop started): hangs scheduled before it happened to its predecessor.
    pub fn joined_at(mut self, tick: u64) -> Self {
        if tick > 1 {
            self.first = Some(tick);
        }
        self
    }

    /// What acts on tick `k`. A hang is reported once, on the first tick it covers.
    #[inline]
    pub fn at(&mut self, k: u64) -> Active {
        let mut a = Active::default();
        let first = *self.first.get_or_insert(k);
        for (i, f) in self.faults.iter().enumerate() {
            if k < f.at_tick || k >= f.until_tick {
                continue;
            }
            match f.action {
                FaultAction::Hang => {
                    if self.hung & (1 << i) == 0 && (f.at_tick >= first || first <= 1) {
                        self.hung |= 1 << i;
                        a.hang_until = Some(f.until_tick);
                        a.hang_ns = f.duration_s.map_or(u64::MAX, |d| (d * 1e9) as u64);
                    }
                }
                FaultAction::Silent => a.silent = true,
                FaultAction::Late => a.late_ns = a.late_ns.max(f.late_ns),
                FaultAction::Nan => a.nan = true,
                FaultAction::Stuck => a.stuck = true,
                FaultAction::Reset => a.reset = k == f.at_tick,
                FaultAction::Kill | FaultAction::Term | FaultAction::Stop => {}
            }
        }
        a
    }
}

/// What the data faults do to a message.
pub trait Faultable: Copy {
    /// The same payload for another tick (`stuck`).
    fn with_tick(self, tick: u64) -> Self;
    /// The payload replaced by NaN (`nan`).
    fn poisoned(self) -> Self;
    /// A sample that says "nothing this tick" (`silent` in lockstep).
    fn withheld(self) -> Self;
    /// The tick it belongs to.
    fn tick_of(&self) -> u64;
}

/// The data messages: `payload` is what `nan` poisons and `silent` (lockstep) empties.
macro_rules! data_faults {
    ($($t:ty => $payload:ident),* $(,)?) => {$(
        impl Faultable for $t {
            fn with_tick(self, tick: u64) -> Self {
                Self { tick, ..self }
            }
            fn poisoned(self) -> Self {
                Self { $payload: [f64::NAN; 6], ..self }
            }
            fn withheld(self) -> Self {
                Self {
                    status: self.status | command_status::WITHHELD,
                    $payload: [0.0; 6],
                    ..self
                }
            }
            fn tick_of(&self) -> u64 {
                self.tick
            }
        }
    )*};
}

data_faults!(Command => tau, DisturbanceWrench => wrench, Telemetry => tau);

/// The plant's state and the recorder's progress take no data faults (only `hang` and
/// `late`): these leave them as they are.
macro_rules! no_data_faults {
    ($($t:ty),*) => {$(
        impl Faultable for $t {
            fn with_tick(self, _tick: u64) -> Self {
                self
            }
            fn poisoned(self) -> Self {
                self
            }
            fn withheld(self) -> Self {
                self
            }
            fn tick_of(&self) -> u64 {
                self.tick
            }
        }
    )*};
}

no_data_faults!(PlantState, Progress);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::faults::FaultSpec;

    fn inj(specs: &[&str], kind: ServiceKind) -> Injector {
        let f: Vec<Fault> = specs
            .iter()
            .map(|s| s.parse::<FaultSpec>().unwrap().resolve(10.0).unwrap())
            .collect();
        Injector::for_service(&f, kind)
    }

    #[test]
    fn faults_act_on_exactly_their_ticks() {
        let mut i = inj(
            &[
                "controller:nan@1s+2ms",
                "controller:reset@3s",
                "plant:late@1s:1ms",
                "controller:kill@1s",
            ],
            ServiceKind::Controller,
        );
        assert!(!i.at(999).any());
        assert!(i.at(1000).nan && i.at(1001).nan && !i.at(1002).nan);
        assert!(!i.at(2999).reset && i.at(3000).reset && !i.at(3001).reset);
        assert_eq!(i.at(1000).late_ns, 0, "another service's fault");
    }

    #[test]
    fn a_hang_acts_once() {
        let mut i = inj(&["plant:hang@1s+500ms"], ServiceKind::Plant);
        assert_eq!(i.at(1), Active::default());
        assert_eq!(i.at(1000).hang_until, Some(1500));
        assert_eq!(i.at(1001).hang_until, None);
        // A process restarted after the hang began does not hang again.
        let mut restarted = inj(&["plant:hang@1s"], ServiceKind::Plant);
        assert_eq!(restarted.at(2500).hang_until, None);
        // Other faults go on in a restarted process: they belong to the run.
        let mut nan = inj(&["controller:nan@1s+2s"], ServiceKind::Controller);
        assert!(nan.at(2500).nan);
    }
}

#[cfg(test)]
mod rejoin_tests {
    use super::*;
    use crate::faults::FaultSpec;

    #[test]
    fn a_process_that_joined_after_a_hang_does_not_hang_again_even_catching_up_from_0() {
        let f = ["recorder:hang@1s"]
            .iter()
            .map(|s| s.parse::<FaultSpec>().unwrap().resolve(10.0).unwrap())
            .collect::<Vec<_>>();
        // Restarted at 2.94 s; its loop catches the rows up from tick 0.
        let mut joined = Injector::for_service(&f, ServiceKind::Recorder).joined_at(2941);
        assert!((0..5000).all(|k| joined.at(k).hang_until.is_none()));
        // A fresh start (joined at 0) hangs at its tick.
        let mut fresh = Injector::for_service(&f, ServiceKind::Recorder).joined_at(0);
        assert!(fresh.at(0).hang_until.is_none());
        assert_eq!(fresh.at(1000).hang_until, Some(u64::MAX));
        // A later hang still acts on the process that joined before it.
        let g = ["recorder:hang@4s+1s"]
            .iter()
            .map(|s| s.parse::<FaultSpec>().unwrap().resolve(10.0).unwrap())
            .collect::<Vec<_>>();
        let mut early = Injector::for_service(&g, ServiceKind::Recorder).joined_at(2941);
        assert_eq!(early.at(4000).hang_until, Some(5000));
    }
}
