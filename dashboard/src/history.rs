//! Each vehicle's run as the plots draw it, kept by the dashboard so that a page opened
//! (or reloaded) mid-run or after the run starts from the whole run, not from the moment
//! it connected.
//!
//! What is kept is what the plots take: per state its `eta` and the reference then
//! (`eta_ref` of the latest telemetry, as the page pairs them), per telemetry its `e`, per
//! command its `tau`, each with its tick. The values are those the page was sent (the
//! 50 Hz of [`crate::decimate`]), stored as `f32` (a centimetre in 100 km; the plots
//! draw pixels).
//!
//! Two tiers per series, so memory is bounded for a run of any length:
//! - **recent**: every value sent, for the last [`RECENT_S`] of the run (50 Hz: 30 000
//!   values), the window shortened when more than [`FULL_VEHICLES`] vehicles are kept;
//! - **whole run**: one value per [`WHOLE_EVERY_S`] (2 Hz) from tick 0; past
//!   [`WHOLE_MAX`] values every other one is dropped and the spacing doubles (2 h at 2 Hz,
//!   then 4 h at 1 Hz, ...).
//!
//! A page gets the whole tier up to where the recent one starts, then the recent one.
//! Bound: [`FULL_VEHICLES`] vehicles of 10 minutes at 50 Hz is about 50 MB, and each of the
//! fleet's [`crate::fleet::MAX_VEHICLES`] at most about 1 MB more of its whole run.
//!
//! A new run of a vehicle (a state whose tick goes back, from another bridge run) starts
//! its history afresh; a repeated or older tick of the same bridge run is not kept twice.

use std::collections::{BTreeMap, VecDeque};

use auv_bridge::envelope::{Envelope, Payload};
use serde::Serialize;

/// The recent tier's span (s of run time).
pub const RECENT_S: f64 = 600.0;
/// Vehicles kept with the whole [`RECENT_S`]; with more, each one's recent window is
/// `RECENT_S * FULL_VEHICLES / vehicles`.
pub const FULL_VEHICLES: usize = 8;
/// The whole-run tier's spacing at first (s of run time).
pub const WHOLE_EVERY_S: f64 = 0.5;
/// The whole-run tier's most values per series before it is thinned.
pub const WHOLE_MAX: usize = 14_400;

#[derive(Clone, Copy, Debug, PartialEq)]
struct Point<const N: usize> {
    tick: u64,
    v: [f32; N],
}

#[derive(Clone, Debug)]
struct Series<const N: usize> {
    recent: VecDeque<Point<N>>,
    whole: Vec<Point<N>>,
    /// The whole tier's spacing now (ticks).
    every: u64,
}

impl<const N: usize> Series<N> {
    fn new(every: u64) -> Self {
        Self {
            recent: VecDeque::new(),
            whole: Vec::new(),
            every: every.max(1),
        }
    }

    fn last_tick(&self) -> Option<u64> {
        self.recent.back().map(|p| p.tick)
    }

    /// Keep a value; false if its tick is not after the last one kept.
    fn push(&mut self, p: Point<N>, window_ticks: u64) -> bool {
        if self.last_tick().is_some_and(|t| p.tick <= t) {
            return false;
        }
        if self
            .whole
            .last()
            .is_none_or(|w| p.tick >= w.tick.saturating_add(self.every))
        {
            self.whole.push(p);
            if self.whole.len() > WHOLE_MAX {
                self.every = self.every.saturating_mul(2);
                let every = self.every;
                let mut last: Option<u64> = None;
                self.whole.retain(|w| {
                    let keep = last.is_none_or(|l| w.tick >= l.saturating_add(every));
                    if keep {
                        last = Some(w.tick);
                    }
                    keep
                });
            }
        }
        self.recent.push_back(p);
        self.trim(window_ticks);
        true
    }

    fn trim(&mut self, window_ticks: u64) {
        let Some(newest) = self.last_tick() else {
            return;
        };
        while self
            .recent
            .front()
            .is_some_and(|f| newest - f.tick > window_ticks)
        {
            self.recent.pop_front();
        }
    }

    /// The whole tier before the recent one, then the recent one.
    fn view(&self) -> SeriesView<N> {
        let start = self.recent.front().map_or(u64::MAX, |p| p.tick);
        let mut out = SeriesView {
            tick: Vec::new(),
            v: std::array::from_fn(|_| Vec::new()),
        };
        let early = self.whole.iter().take_while(|p| p.tick < start);
        for p in early.chain(self.recent.iter()) {
            out.tick.push(p.tick);
            for (col, x) in out.v.iter_mut().zip(p.v) {
                col.push(x);
            }
        }
        out
    }

    fn len(&self) -> usize {
        self.recent.len() + self.whole.len()
    }
}

/// One series as a page gets it: the ticks, and one column per value.
#[derive(Serialize, Debug, PartialEq)]
pub struct SeriesView<const N: usize> {
    pub tick: Vec<u64>,
    #[serde(with = "columns")]
    pub v: [Vec<f32>; N],
}

mod columns {
    use serde::ser::{SerializeSeq, Serializer};
    pub fn serialize<S: Serializer, const N: usize>(
        v: &[Vec<f32>; N],
        s: S,
    ) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(N))?;
        for c in v {
            seq.serialize_element(c)?;
        }
        seq.end()
    }
}

#[derive(Clone, Debug)]
struct Run {
    run_id: u64,
    tick_rate_hz: f64,
    /// `eta` (0..6) and the reference then (6..12).
    state: Series<12>,
    e: Series<6>,
    tau: Series<6>,
    eta_ref: Option<[f32; 6]>,
}

impl Run {
    fn new(run_id: u64, tick_rate_hz: f64) -> Self {
        let every = (WHOLE_EVERY_S * tick_rate_hz).round() as u64;
        Self {
            run_id,
            tick_rate_hz,
            state: Series::new(every),
            e: Series::new(every),
            tau: Series::new(every),
            eta_ref: None,
        }
    }
}

/// What a page is sent of one vehicle's run (a `history` frame).
#[derive(Serialize, Debug)]
pub struct View {
    pub run_id: u64,
    pub tick_rate_hz: f64,
    /// `v`: `eta` x, y, z, phi, theta, psi, then the six of the reference (NaN, `null`,
    /// before the first telemetry).
    pub state: SeriesView<12>,
    pub e: SeriesView<6>,
    pub tau: SeriesView<6>,
}

#[derive(Default, Debug)]
pub struct History {
    runs: BTreeMap<String, Run>,
}

fn f32s<const N: usize>(a: &[f64; N]) -> [f32; N] {
    a.map(|x| x as f32)
}

impl History {
    /// Keep a sample that went out to the pages. `tick_rate_hz`: the vehicle's (its info's,
    /// else 1 kHz). Returns whether it was kept.
    pub fn record(&mut self, env: &Envelope, tick_rate_hz: f64) -> bool {
        let rate = if tick_rate_hz.is_finite() && tick_rate_hz > 0.0 {
            tick_rate_hz
        } else {
            1000.0
        };
        let id = &env.vehicle_id;
        let new_vehicle = !self.runs.contains_key(id);
        let n = self.runs.len() + usize::from(new_vehicle);
        let window = (RECENT_S * FULL_VEHICLES as f64 / n.max(FULL_VEHICLES) as f64 * rate) as u64;
        let run = self
            .runs
            .entry(id.clone())
            .or_insert_with(|| Run::new(env.run_id, rate));
        // The bridge's run id is its start time: an older one's late sample is not kept; a
        // newer one is a new run if the tick goes back, else a restarted bridge of the
        // same run, which goes on.
        if env.run_id < run.run_id {
            return false;
        }
        if env.run_id > run.run_id {
            let last = match env.payload {
                Payload::State { .. } => run.state.last_tick(),
                Payload::Telemetry { .. } => run.e.last_tick(),
                Payload::Command { .. } => run.tau.last_tick(),
                _ => None,
            };
            if last.is_some_and(|t| env.tick < t) {
                *run = Run::new(env.run_id, rate);
            } else {
                run.run_id = env.run_id;
            }
        }
        let kept = match &env.payload {
            Payload::State { eta, .. } => {
                let mut v = [f32::NAN; 12];
                v[..6].copy_from_slice(&f32s(eta));
                if let Some(r) = run.eta_ref {
                    v[6..].copy_from_slice(&r);
                }
                run.state.push(Point { tick: env.tick, v }, window)
            }
            Payload::Telemetry { eta_ref, e, .. } => {
                run.eta_ref = Some(f32s(eta_ref));
                run.e.push(
                    Point {
                        tick: env.tick,
                        v: f32s(e),
                    },
                    window,
                )
            }
            Payload::Command { tau, .. } => run.tau.push(
                Point {
                    tick: env.tick,
                    v: f32s(tau),
                },
                window,
            ),
            _ => false,
        };
        // One more vehicle past FULL_VEHICLES shortens every window (each series trims
        // itself to the window of the moment as it is pushed).
        if new_vehicle && n > FULL_VEHICLES {
            for r in self.runs.values_mut() {
                r.state.trim(window);
                r.e.trim(window);
                r.tau.trim(window);
            }
        }
        kept
    }

    /// Forget a vehicle (evicted from the fleet).
    pub fn forget(&mut self, vehicle: &str) {
        self.runs.remove(vehicle);
    }

    /// Each vehicle's run, as a page starts from it.
    pub fn views(&self) -> Vec<(String, View)> {
        self.runs
            .iter()
            .map(|(id, r)| {
                (
                    id.clone(),
                    View {
                        run_id: r.run_id,
                        tick_rate_hz: r.tick_rate_hz,
                        state: r.state.view(),
                        e: r.e.view(),
                        tau: r.tau.view(),
                    },
                )
            })
            .collect()
    }

    /// Values kept, in all (what the memory bound is about).
    pub fn len(&self) -> usize {
        self.runs
            .values()
            .map(|r| r.state.len() + r.e.len() + r.tau.len())
            .sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_bridge::envelope::FORMAT_VERSION;

    fn env(vehicle: &str, run: u64, tick: u64, payload: Payload) -> Envelope {
        Envelope {
            format_version: FORMAT_VERSION,
            vehicle_id: vehicle.into(),
            run_id: run,
            tick,
            timestamp_ns: 1,
            payload,
        }
    }

    fn state(x: f64) -> Payload {
        Payload::State {
            eta: [x, 0.0, 0.0, 0.0, 0.0, 0.0],
            nu: [0.0; 6],
            status: 0,
            input_status: 0,
            source_ns: 0,
        }
    }

    fn telemetry(r: f64) -> Payload {
        Payload::Telemetry {
            eta_ref: [r; 6],
            e: [0.5; 6],
            s: [0.0; 6],
            s_pid: [0.0; 6],
            u_r: [0.0; 6],
            saturated: false,
        }
    }

    #[test]
    fn a_page_gets_the_run_from_tick_0_with_the_reference_of_its_time() {
        let mut h = History::default();
        for k in 0..100u64 {
            // 50 Hz of a 1 kHz run, telemetry first.
            h.record(&env("a", 1, k * 20, telemetry(k as f64)), 1000.0);
            h.record(&env("a", 1, k * 20, state(k as f64 / 10.0)), 1000.0);
        }
        let v = &h.views()[0].1;
        assert_eq!(v.state.tick.len(), 100);
        assert_eq!(v.state.tick[0], 0);
        assert_eq!(v.state.v[0][10], 1.0);
        assert_eq!(v.state.v[6][10], 10.0, "the reference of tick 200");
        assert_eq!(v.e.tick.len(), 100);
        assert!(v.tau.tick.is_empty());
        let json = serde_json::to_value(v).unwrap();
        assert_eq!(json["state"]["v"].as_array().unwrap().len(), 12);
    }

    #[test]
    fn repeats_are_kept_once_and_a_new_run_starts_afresh() {
        let mut h = History::default();
        assert!(h.record(&env("a", 1, 20, state(1.0)), 1000.0));
        assert!(!h.record(&env("a", 1, 20, state(1.0)), 1000.0), "a repeat");
        assert!(!h.record(&env("a", 1, 10, state(1.0)), 1000.0), "older");
        // A restarted bridge in the same run goes on.
        assert!(h.record(&env("a", 2, 40, state(2.0)), 1000.0));
        assert_eq!(h.views()[0].1.state.tick, vec![20, 40]);
        // A new run: back to tick 0, from another bridge run.
        assert!(h.record(&env("a", 3, 0, state(3.0)), 1000.0));
        let v = &h.views()[0].1;
        assert_eq!((v.run_id, v.state.tick.clone()), (3, vec![0]));
        // A late sample of the old bridge run is not taken for the new run.
        assert!(!h.record(&env("a", 2, 60, state(2.0)), 1000.0));
    }

    /// What anyone on an unverified network can send: an absurd tick rate and ticks at
    /// the top of u64. Nothing wraps (the whole tier's spacing saturates), nothing panics.
    #[test]
    fn absurd_rates_and_ticks_wrap_nothing() {
        let mut h = History::default();
        for k in 5..1005u64 {
            h.record(&env("a", 1, k, state(0.0)), 1e300);
        }
        for k in 0..3u64 {
            h.record(&env("a", 1, u64::MAX - 2 + k, state(0.0)), 1e300);
        }
        let v = &h.views()[0].1;
        // The whole tier, a saturated u64::MAX ticks apart: tick 5 and u64::MAX (wrapping,
        // every value passed as "far enough" from the last: 1003).
        assert_eq!(h.runs["a"].state.whole.len(), 2);
        assert_eq!(*v.state.tick.last().unwrap(), u64::MAX);
        assert!(v.state.tick.windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn a_long_run_is_bounded_and_still_starts_at_tick_0() {
        let mut h = History::default();
        // 6 hours at 50 Hz of a 1 kHz run.
        let n = 6 * 3600 * 50u64;
        for k in 0..n {
            h.record(&env("a", 1, k * 20, state(k as f64)), 1000.0);
        }
        let v = &h.views()[0].1;
        let recent = (RECENT_S * 50.0) as usize;
        assert!(h.len() <= recent + 1 + WHOLE_MAX, "{}", h.len());
        assert_eq!(v.state.tick[0], 0, "the whole run from its start");
        assert_eq!(*v.state.tick.last().unwrap(), (n - 1) * 20);
        // The last 10 minutes whole, at 50 Hz.
        let tail = &v.state.tick[v.state.tick.len() - recent..];
        assert!(tail.windows(2).all(|w| w[1] - w[0] == 20));
        assert!(v.state.tick.windows(2).all(|w| w[1] > w[0]), "in order");
    }

    /// What a page's connect costs with one vehicle's full history (10 minutes at 50 Hz of
    /// each series and its whole run): `cargo test --release -p auv-dashboard --lib
    /// history -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn measure_a_full_history() {
        let mut h = History::default();
        for k in 0..(RECENT_S * 50.0) as u64 * 2 {
            h.record(&env("a", 1, k * 20, telemetry(k as f64 * 1e-3)), 1000.0);
            h.record(&env("a", 1, k * 20, state(k as f64 * 1e-3)), 1000.0);
            let tau = Payload::Command {
                tau: [12.345; 6],
                status: 0,
            };
            h.record(&env("a", 1, k * 20, tau), 1000.0);
        }
        let t0 = std::time::Instant::now();
        let views = h.views();
        let copied = t0.elapsed();
        let text = serde_json::to_string(&views[0].1).unwrap();
        let total = t0.elapsed();
        println!(
            "{} values kept; copy {:?}, copy + JSON {:?}, {} bytes",
            h.len(),
            copied,
            total,
            text.len()
        );
    }

    #[test]
    fn many_vehicles_share_the_recent_window() {
        let mut h = History::default();
        let vehicles = 4 * FULL_VEHICLES;
        for k in 0..(RECENT_S * 50.0) as u64 {
            for i in 0..vehicles {
                h.record(&env(&format!("v{i}"), 1, k * 20, state(0.0)), 1000.0);
            }
        }
        let per = (RECENT_S * 50.0) as usize * FULL_VEHICLES / vehicles;
        // Each: its recent window, and its whole tier at 2 Hz (25x fewer).
        let bound = vehicles * (per + 2 + (RECENT_S * 2.0) as usize + 1);
        assert!(h.len() <= bound, "{} > {bound}", h.len());
        h.forget("v0");
        assert_eq!(h.views().len(), vehicles - 1);
    }
}
