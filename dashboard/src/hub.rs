//! The Zenoh side, on a thread of its own: the feeds (one for every vehicle, or one
//! verified feed per trusted vehicle), the fleet model, the 50 Hz decimation, and the
//! frames, serialized once and broadcast. A broadcast send never waits for a receiver: a
//! page that falls behind loses the oldest frames (it is told how many), never the Zenoh
//! subscriber's time.
//!
//! Frames (JSON text):
//! - `{"type":"sample","key":K,"env":ENVELOPE}`: a sample, as `auv monitor --json` has it;
//! - `{"type":"alive","vehicle":V,"service":S,"alive":B}`;
//! - `{"type":"fresh","vehicle":V,"fresh":B}`: a verified vehicle answers our challenge, or
//!   turned stale ([`auv_bridge::fresh`]);
//! - `{"type":"status","zenoh":B,"bad":N,"rejected":{KIND:N}}` every 500 ms (and
//!   `"non_finite":N`, the samples forwarded with a NaN or infinity as `null`);
//! - `{"type":"evicted","vehicle":V}`: a silent vehicle forgotten to make room
//!   ([`crate::fleet::EVICT_AFTER_NS`]);
//! - `{"type":"snapshot","fleet":FLEET,...status}` ([`crate::fleet`]) on connect and after
//!   a page lost frames;
//! - `{"type":"history","vehicle":V,"run":RUN}` ([`crate::history::View`]) per vehicle,
//!   after the snapshot on connect: the run so far, as the plots draw it;
//! - `{"type":"client","drops":N,"frames":N}` (added per page by [`crate::server`]).

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime};

use anyhow::Result;
use auv_bridge::envelope::Envelope;
use auv_bridge::monitor::{Event, Feed, Trust, EVERY_VEHICLE};
use auv_bridge::zenoh::{self, Wait};
use axum::extract::ws::Utf8Bytes;
use serde_json::json;
use tokio::sync::{broadcast, watch};

use crate::decimate::{Decimator, RATE_HZ};
use crate::finite::has_non_finite;
use crate::fleet::{Applied, Fleet};
use crate::history::History;

/// Frames a page may fall behind by before it loses the oldest (about 2 s of a vehicle's
/// default 50 Hz topics, more for fewer).
pub const QUEUE: usize = 1024;
const STATUS_EVERY: Duration = Duration::from_millis(500);
const SNAPSHOT_EVERY: Duration = Duration::from_millis(250);

#[derive(Clone)]
pub struct Hub {
    pub frames: broadcast::Sender<Utf8Bytes>,
    pub snapshot: watch::Receiver<Utf8Bytes>,
    /// Each vehicle's run so far. Locked by the Zenoh thread per sample sent (50 Hz per
    /// series) and by a page's task on connect, only to copy it out ([`History::views`]).
    pub history: Arc<Mutex<History>>,
}

fn unix_ns() -> u64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

fn text(v: &serde_json::Value) -> Utf8Bytes {
    Utf8Bytes::from(v.to_string())
}

/// Open the feeds and start the thread.
pub fn spawn(session: zenoh::Session, trust: Option<Trust>) -> Result<Hub> {
    let mut feeds = Vec::new();
    match &trust {
        Some(t) => {
            for v in t.vehicles() {
                feeds.push(
                    Feed::open(session.clone(), v, "**", true, Some(t.verifier(v)?))?.with_info(),
                );
            }
        }
        None => {
            feeds.push(Feed::open(session.clone(), EVERY_VEHICLE, "**", true, None)?.with_info())
        }
    }
    let (frames, _) = broadcast::channel(QUEUE);
    let first = snapshot_of(&Fleet::default(), &feeds, connected(&session));
    let (snap_tx, snapshot) = watch::channel(first);
    let tx = frames.clone();
    let history = Arc::new(Mutex::new(History::default()));
    let kept = history.clone();
    std::thread::Builder::new()
        .name("zenoh-feed".into())
        .spawn(move || pump(session, feeds, tx, snap_tx, kept))?;
    Ok(Hub {
        frames,
        snapshot,
        history,
    })
}

fn connected(session: &zenoh::Session) -> bool {
    let info = session.info();
    info.routers_zid().wait().next().is_some() || info.peers_zid().wait().next().is_some()
}

fn pump(
    session: zenoh::Session,
    mut feeds: Vec<Feed>,
    tx: broadcast::Sender<Utf8Bytes>,
    snap: watch::Sender<Utf8Bytes>,
    history: Arc<Mutex<History>>,
) {
    let mut fleet = Fleet::default();
    let mut dec: Decimator<(String, Envelope)> = Decimator::new(RATE_HZ);
    let (mut last_status, mut last_snap) = (Instant::now() - STATUS_EVERY, Instant::now());
    let mut dirty = true;
    let mut zenoh_up = connected(&session);
    let mut non_finite = 0u64;
    let wait = Duration::from_millis(if feeds.len() == 1 { 10 } else { 2 });
    let send = |v: serde_json::Value| {
        // No receiver (no page open) is not an error.
        let _ = tx.send(text(&v));
    };
    // Kept before it goes out: a page that copies the history after subscribing has each
    // sample in one or the other (or both: it keeps a tick once).
    let sample = |fleet: &Fleet, (key, env): (String, Envelope)| {
        let rate = fleet
            .vehicles
            .get(&env.vehicle_id)
            .and_then(|v| v.info.as_ref())
            .map_or(1000.0, |i| i.tick_rate_hz);
        if let Ok(mut h) = history.lock() {
            h.record(&env, rate);
        }
        json!({"type": "sample", "key": key, "env": env})
    };
    loop {
        for i in 0..feeds.len() {
            let mut n = 0;
            // Wait for an event, but not past the next held value's due time.
            let first = dec.next_due().map_or(wait, |d| {
                d.saturating_duration_since(Instant::now()).min(wait)
            });
            while let Some(ev) = feeds[i].next(if n == 0 { first } else { Duration::ZERO }) {
                n += 1;
                match fleet.apply(&ev, unix_ns()) {
                    // Before the frame: a page that subscribes after the snapshot is made
                    // gets the frame too; one that subscribed before has the frame.
                    Applied::Changed => {
                        snap.send_replace(snapshot_of(&fleet, &feeds, zenoh_up));
                        last_snap = Instant::now();
                    }
                    Applied::Updated => dirty = true,
                    Applied::Kept => {}
                    Applied::OverLimit => continue,
                }
                for gone in fleet.take_evicted() {
                    if let Ok(mut h) = history.lock() {
                        h.forget(&gone);
                    }
                    send(json!({"type": "evicted", "vehicle": gone}));
                }
                match ev {
                    Event::Alive {
                        vehicle,
                        service,
                        alive,
                    } => send(
                        json!({"type": "alive", "vehicle": vehicle, "service": service, "alive": alive}),
                    ),
                    Event::Fresh { vehicle, fresh } => {
                        send(json!({"type": "fresh", "vehicle": vehicle, "fresh": fresh}))
                    }
                    Event::Sample { key, env } => {
                        if matches!(env.payload, auv_bridge::envelope::Payload::Roster { .. }) {
                            continue;
                        }
                        non_finite += u64::from(has_non_finite(&env.payload));
                        if let Some(s) = dec.offer(&key, Instant::now(), (key.clone(), env)) {
                            send(sample(&fleet, s));
                        }
                    }
                }
                if n >= 2000 {
                    break;
                }
            }
        }
        for s in dec.due(Instant::now()) {
            send(sample(&fleet, s));
        }
        if last_status.elapsed() >= STATUS_EVERY {
            last_status = Instant::now();
            let up = connected(&session);
            dirty |= up != zenoh_up;
            zenoh_up = up;
            let mut s = status(&feeds, zenoh_up, fleet.over_limit);
            if non_finite > 0 {
                s["non_finite"] = non_finite.into();
            }
            s["type"] = "status".into();
            send(s);
        }
        if dirty && last_snap.elapsed() >= SNAPSHOT_EVERY {
            last_snap = Instant::now();
            dirty = false;
            snap.send_replace(snapshot_of(&fleet, &feeds, zenoh_up));
        }
    }
}

fn snapshot_of(fleet: &Fleet, feeds: &[Feed], zenoh_up: bool) -> Utf8Bytes {
    let mut s = status(feeds, zenoh_up, fleet.over_limit);
    s["type"] = "snapshot".into();
    s["fleet"] = serde_json::to_value(fleet).unwrap_or_default();
    text(&s)
}

/// Whether Zenoh is connected, and the bad samples skipped (in all and by kind).
fn status(feeds: &[Feed], zenoh_up: bool, over_limit: u64) -> serde_json::Value {
    let mut rejected: BTreeMap<&'static str, u64> = BTreeMap::new();
    for f in feeds {
        for (k, n) in &f.rejected {
            *rejected.entry(*k).or_default() += n;
        }
    }
    if over_limit > 0 {
        rejected.insert("over the vehicle or service limit", over_limit);
    }
    let bad: u64 = feeds.iter().map(|f| f.bad).sum::<u64>() + over_limit;
    json!({"zenoh": zenoh_up, "bad": bad, "rejected": rejected})
}
