//! The remote side: `auv monitor`. Decodes what the bridge publishes; bad input (bytes that
//! do not decode, a wrong format version, a foreign vehicle id under our key) is counted and
//! skipped with a rate-limited warning, never a panic or a stall.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::time::{Duration, Instant};

use anyhow::Result;
use auv_shared::runtime::clock::now_ns;
use zenoh::sample::{Sample, SampleKind};
use zenoh::Wait;

use crate::envelope::{decode, DecodeError, Envelope, Payload};
use crate::keys;
use crate::service::Info;
use crate::zerr;

/// What arrives, decoded.
pub enum Event {
    Sample { key: String, env: Envelope },
    Alive { service: String, alive: bool },
}

/// A session subscribed to one vehicle, with the bad-input bookkeeping.
pub struct Feed {
    _session: zenoh::Session,
    sub: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<Sample>>,
    alive: Option<zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<Sample>>>,
    vehicle: String,
    pub bad: u64,
    last_warning: Option<Instant>,
    unwarned: u64,
}

impl Feed {
    /// Subscribe to `auv/<vehicle>/<topic>` (`**`: everything) and, if asked, to the
    /// vehicle's liveliness tokens (with history: the tokens alive now arrive first).
    pub fn open(session: zenoh::Session, vehicle: &str, topic: &str, alive: bool) -> Result<Self> {
        let sub = session
            .declare_subscriber(keys::topic(vehicle, topic))
            .wait()
            .map_err(zerr)?;
        let alive = if alive {
            Some(
                session
                    .liveliness()
                    .declare_subscriber(keys::alive(vehicle, "*"))
                    .history(true)
                    .wait()
                    .map_err(zerr)?,
            )
        } else {
            None
        };
        Ok(Self {
            _session: session,
            sub,
            alive,
            vehicle: vehicle.to_string(),
            bad: 0,
            last_warning: None,
            unwarned: 0,
        })
    }

    fn reject(&mut self, key: &str, why: &str) {
        self.bad += 1;
        self.unwarned += 1;
        if self
            .last_warning
            .is_none_or(|t| t.elapsed() >= Duration::from_secs(1))
        {
            tracing::warn!(
                "monitor: skipped {} bad sample(s) ({} in all), latest on {key}: {why}",
                self.unwarned,
                self.bad
            );
            self.last_warning = Some(Instant::now());
            self.unwarned = 0;
        }
    }

    /// The next event, or `None` after `wait`.
    pub fn next(&mut self, wait: Duration) -> Option<Event> {
        let until = Instant::now() + wait;
        loop {
            if let Some(a) = &self.alive {
                if let Ok(Some(s)) = a.try_recv() {
                    let service = keys::last_chunk(s.key_expr().as_str()).to_string();
                    return Some(Event::Alive {
                        service,
                        alive: s.kind() == SampleKind::Put,
                    });
                }
            }
            let slice = until
                .saturating_duration_since(Instant::now())
                .min(Duration::from_millis(10));
            match self.sub.recv_timeout(slice) {
                Ok(Some(s)) => {
                    let key = s.key_expr().as_str().to_string();
                    if s.kind() != SampleKind::Put {
                        continue;
                    }
                    match decode(&s.payload().to_bytes()) {
                        Ok(env)
                            if env.vehicle_id == self.vehicle
                                && keys::vehicle_of(&key) == Some(self.vehicle.as_str()) =>
                        {
                            return Some(Event::Sample { key, env });
                        }
                        Ok(env) => self.reject(
                            &key,
                            &format!(
                                "vehicle id {:?} under the key of {:?}",
                                env.vehicle_id, self.vehicle
                            ),
                        ),
                        Err(DecodeError::Version(v)) => {
                            self.reject(&key, &format!("format version {v}"))
                        }
                        Err(e) => self.reject(&key, &e.to_string()),
                    }
                }
                Ok(None) | Err(_) => {}
            }
            if Instant::now() >= until {
                return None;
            }
        }
    }
}

pub fn open_session(config: zenoh::Config) -> Result<zenoh::Session> {
    zenoh::open(config).wait().map_err(zerr)
}

/// The vehicles whose liveliness tokens can be seen, with their live services and info.
pub fn list_vehicles(
    session: &zenoh::Session,
    wait: Duration,
) -> Result<BTreeMap<String, (BTreeSet<String>, Option<Info>)>> {
    let mut out: BTreeMap<String, (BTreeSet<String>, Option<Info>)> = BTreeMap::new();
    let replies = session
        .liveliness()
        .get("auv/*/alive/*")
        .timeout(wait)
        .wait()
        .map_err(zerr)?;
    while let Ok(r) = replies.recv() {
        if let Ok(s) = r.result() {
            let key = s.key_expr().as_str();
            if let Some(v) = keys::vehicle_of(key) {
                out.entry(v.to_string())
                    .or_default()
                    .0
                    .insert(keys::last_chunk(key).to_string());
            }
        }
    }
    for (v, (_, info)) in out.iter_mut() {
        if let Ok(replies) = session.get(keys::info(v)).timeout(wait).wait() {
            while let Ok(r) = replies.recv() {
                if let Ok(s) = r.result() {
                    *info = serde_json::from_slice(&s.payload().to_bytes()).ok();
                }
            }
        }
    }
    Ok(out)
}

/// `auv monitor --json N`: N decoded samples as JSON lines (and liveliness changes if
/// `alive`), then exit. Returns how many samples were printed.
pub fn json_lines(feed: &mut Feed, n: u64, timeout: Duration, out: &mut impl Write) -> Result<u64> {
    let until = Instant::now() + timeout;
    let mut printed = 0;
    while printed < n && Instant::now() < until {
        match feed.next(until.saturating_duration_since(Instant::now())) {
            Some(Event::Sample { key, env }) => {
                let mut v = serde_json::to_value(&env)?;
                v["key"] = key.into();
                v["topic"] = env.payload.topic().into();
                if let Payload::State { source_ns, .. } = env.payload {
                    // Meaningful when the monitor runs on the vehicle's machine (one clock).
                    v["same_host_latency_us"] =
                        (now_ns().saturating_sub(source_ns) as f64 / 1e3).into();
                }
                writeln!(out, "{v}")?;
                printed += 1;
            }
            Some(Event::Alive { service, alive }) => {
                writeln!(
                    out,
                    "{}",
                    serde_json::json!({ "alive": service, "event": if alive { "put" } else { "delete" } })
                )?;
            }
            None => {}
        }
        out.flush()?;
    }
    Ok(printed)
}
