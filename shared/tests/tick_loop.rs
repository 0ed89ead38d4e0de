//! The one tick loop with scripted tickers: which ticks run under each trigger, when the
//! loop ends, and what it counts. No timing is asserted.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU32, Ordering};

use auv_shared::messages::ServiceKind;
use auv_shared::runtime::bus::Bus;
use auv_shared::runtime::clock::{now_ns, ClockMode};
use auv_shared::runtime::handshake::Start;
use auv_shared::runtime::heart::Heart;
use auv_shared::runtime::stats::TickStats;
use auv_shared::runtime::stop::StopFlag;
use auv_shared::runtime::tick_loop::{Flow, Poll, TickContext, TickLoop, Ticker, Trigger};
use auv_shared::runtime::wait::Woke;

/// Polls from a script (then `default`), records the ticks it ran and what it saw.
struct Script {
    polls: VecDeque<Poll>,
    default: Poll,
    ran: Vec<u64>,
    woke_at_tick: Vec<Option<Woke>>,
    waits: std::cell::Cell<usize>,
    stop_at: Option<u64>,
}

impl Script {
    fn new(polls: &[Poll], default: Poll) -> Self {
        Self {
            polls: polls.iter().copied().collect(),
            default,
            ran: Vec::new(),
            woke_at_tick: Vec::new(),
            waits: std::cell::Cell::new(0),
            stop_at: None,
        }
    }
}

impl Ticker for Script {
    fn poll(&mut self, ctx: &mut TickContext) -> Poll {
        match self.polls.pop_front().unwrap_or(self.default) {
            // `Ready(u64::MAX)` in a script: the tick the loop is at.
            Poll::Ready(u64::MAX) => Poll::Ready(ctx.tick),
            p => p,
        }
    }
    fn wait(&self, _deadline_ns: u64) -> Woke {
        self.waits.set(self.waits.get() + 1);
        Woke::Event
    }
    fn tick(&mut self, ctx: &mut TickContext, tick: u64) -> Flow {
        self.ran.push(tick);
        self.woke_at_tick.push(ctx.woke);
        if self.stop_at == Some(tick) {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }
}

/// A heart on a vehicle of its own (the tests run in parallel).
fn heart() -> (Bus, Heart) {
    static N: AtomicU32 = AtomicU32::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    let bus = Bus::new(&format!("loop{}x{n}", std::process::id()), "test").unwrap();
    let heart = Heart::new(&bus, ServiceKind::Plant).unwrap();
    (bus, heart)
}

fn run(trigger: Trigger, start: Start, stop: &StopFlag, s: &mut Script) -> TickStats {
    let (_bus, heart) = heart();
    let mut stats = TickStats::new();
    TickLoop::new(trigger, start, stop, &mut stats, &heart).run(s);
    stats
}

const READY_HERE: Poll = Poll::Ready(u64::MAX);

#[test]
fn lockstep_clock_runs_every_tick_from_first_to_last_waiting_when_told() {
    let start = Start {
        epoch_ns: now_ns(),
        ticks: 5,
        mode: ClockMode::Lockstep,
    };
    let trigger = Trigger::Clock {
        phase_ns: 0,
        first_tick: 1,
        last_tick: Some(5),
    };
    // Tick 1 at once; tick 2 after two waits; then every tick at once.
    let mut s = Script::new(&[READY_HERE, Poll::Wait, Poll::Wait], READY_HERE);
    let stats = run(trigger, start, &StopFlag::new_unregistered(), &mut s);
    assert_eq!(s.ran, [1, 2, 3, 4, 5]);
    assert_eq!(
        s.waits.get(),
        2,
        "one wait per Poll::Wait, none for a ready input"
    );
    assert_eq!(
        s.woke_at_tick,
        [None, Some(Woke::Event), None, None, None],
        "a tick sees the wait before it, and only that"
    );
    assert_eq!((stats.ticks, stats.tick, stats.deadline_misses), (5, 5, 0));
}

#[test]
fn a_tick_that_says_stop_is_the_last_and_so_is_end() {
    let start = Start {
        epoch_ns: now_ns(),
        ticks: 100,
        mode: ClockMode::Lockstep,
    };
    let trigger = Trigger::Clock {
        phase_ns: 0,
        first_tick: 0,
        last_tick: None,
    };
    let mut s = Script::new(&[], READY_HERE);
    s.stop_at = Some(3);
    run(trigger, start, &StopFlag::new_unregistered(), &mut s);
    assert_eq!(s.ran, [0, 1, 2, 3]);

    let mut s = Script::new(&[READY_HERE, READY_HERE, Poll::End], READY_HERE);
    run(trigger, start, &StopFlag::new_unregistered(), &mut s);
    assert_eq!(s.ran, [0, 1]);
}

#[test]
fn a_wait_with_the_stop_flag_set_ends_the_loop() {
    let start = Start {
        epoch_ns: now_ns(),
        ticks: 100,
        mode: ClockMode::Lockstep,
    };
    let stop = StopFlag::new_unregistered();
    stop.set();
    let mut s = Script::new(&[], Poll::Wait);
    let stats = run(
        Trigger::Event {
            input_timeout_ns: 0,
        },
        start,
        &stop,
        &mut s,
    );
    assert!(s.ran.is_empty());
    assert_eq!(stats.ticks, 0);
}

#[test]
fn realtime_events_count_the_ticks_that_never_came_as_misses() {
    // The epoch is far ahead, so no input is late and no timeout can happen.
    let start = Start {
        epoch_ns: now_ns() + 3_600_000_000_000,
        ticks: 100,
        mode: ClockMode::Realtime,
    };
    let mut s = Script::new(
        &[Poll::Ready(0), Poll::Ready(1), Poll::Ready(4), Poll::End],
        Poll::End,
    );
    let stats = run(
        Trigger::Event {
            input_timeout_ns: u64::MAX,
        },
        start,
        &StopFlag::new_unregistered(),
        &mut s,
    );
    assert_eq!(s.ran, [0, 1, 4]);
    assert_eq!(stats.deadline_misses, 2, "ticks 2 and 3");
    assert_eq!((stats.ticks, stats.tick), (3, 4));

    // The same in lockstep: no deadlines, no misses.
    let start = Start {
        mode: ClockMode::Lockstep,
        ..start
    };
    let mut s = Script::new(&[Poll::Ready(0), Poll::Ready(4), Poll::End], Poll::End);
    let stats = run(
        Trigger::Event {
            input_timeout_ns: 0,
        },
        start,
        &StopFlag::new_unregistered(),
        &mut s,
    );
    assert_eq!(s.ran, [0, 4]);
    assert_eq!(stats.deadline_misses, 0);
}

#[test]
fn a_follower_that_joins_a_running_epoch_misses_none_of_the_ticks_before_it() {
    // The epoch 3.3 s ago (a controller restarted then): its first state is tick 3300.
    let start = Start {
        epoch_ns: now_ns() - 3_300_000_000,
        ticks: 10_000,
        mode: ClockMode::Realtime,
    };
    let mut s = Script::new(
        &[Poll::Ready(3300), Poll::Ready(3301), Poll::End],
        Poll::End,
    );
    let stats = run(
        Trigger::Event {
            input_timeout_ns: u64::MAX,
        },
        start,
        &StopFlag::new_unregistered(),
        &mut s,
    );
    assert_eq!(s.ran, [3300, 3301]);
    // Before: 3300, every tick of the run before this process existed.
    assert!(stats.deadline_misses <= 1, "{}", stats.deadline_misses);
}

#[test]
fn realtime_clock_runs_each_tick_once_in_order() {
    let start = Start {
        epoch_ns: now_ns(),
        ticks: 5,
        mode: ClockMode::Realtime,
    };
    let trigger = Trigger::Clock {
        phase_ns: 200_000,
        first_tick: 1,
        last_tick: Some(5),
    };
    let mut s = Script::new(&[], READY_HERE);
    let stats = run(trigger, start, &StopFlag::new_unregistered(), &mut s);
    assert_eq!(s.ran, [1, 2, 3, 4, 5]);
    assert_eq!(
        s.woke_at_tick, [None; 5],
        "the clock does not wait on events"
    );
    assert_eq!(stats.ticks, 5);
}
