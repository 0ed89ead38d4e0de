//! The remote side: `auv monitor`. Decodes what the bridge publishes; bad input (bytes that
//! do not decode, a wrong format version, a foreign vehicle id under our key) is counted and
//! skipped with a rate-limited warning, never a panic or a stall.
//!
//! With a trusted key (`--trust`), every sample, roster and `info` reply must carry a good
//! signature of that key over its key expression and pass the replay rule
//! ([`crate::auth`]); aliveness is then taken from the signed roster only, since anyone can
//! declare a liveliness token. Nothing is shown until the vehicle has answered our
//! challenge, and only samples of the run it proved live while it keeps answering
//! ([`crate::fresh`]): a recording played back is never shown, and a vehicle that stops
//! answering turns stale ([`Event::Fresh`]).

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime};

use anyhow::Result;
use auv_shared::runtime::clock::now_ns;
use ed25519_dalek::VerifyingKey;
use zenoh::handlers::FifoChannelHandler;
use zenoh::key_expr::KeyExpr;
use zenoh::query::{ConsolidationMode, QueryTarget, Reply};
use zenoh::sample::{Sample, SampleKind};
use zenoh::Wait;

use crate::auth::{Rejection, Verifier};
use crate::challenge::Challenger;
use crate::envelope::{decode, DecodeError, Envelope, Info, Payload};
use crate::keys;
use crate::zerr;

/// What arrives, decoded.
pub enum Event {
    Sample {
        key: String,
        env: Envelope,
    },
    Alive {
        vehicle: String,
        service: String,
        alive: bool,
    },
    /// A verified feed's vehicle proved live (answered our challenge) or turned stale
    /// (stopped answering): with aliveness wanted only.
    Fresh {
        vehicle: String,
        fresh: bool,
    },
}

/// The vehicle of [`Feed::open`] that means every vehicle (`auv/*/...`; without a verifier
/// only: a key is per vehicle).
pub const EVERY_VEHICLE: &str = "*";

/// The public keys of `--trust` (one file per vehicle, from `auv keygen`).
#[derive(Default)]
pub struct Trust {
    keys: BTreeMap<String, VerifyingKey>,
}

impl Trust {
    pub fn load(files: &[PathBuf]) -> Result<Self> {
        let mut keys = BTreeMap::new();
        for f in files {
            let (v, k) = crate::keyfile::load_public(f, None)?;
            anyhow::ensure!(
                keys.insert(v.clone(), k).is_none(),
                "--trust {}: a second key for vehicle {v:?}",
                f.display()
            );
        }
        Ok(Self { keys })
    }

    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// The vehicles that have a trusted key.
    pub fn vehicles(&self) -> impl Iterator<Item = &str> {
        self.keys.keys().map(String::as_str)
    }

    /// The verifier of `vehicle`, or an error if no trusted key is for it.
    pub fn verifier(&self, vehicle: &str) -> Result<Verifier> {
        match self.keys.get(vehicle) {
            Some(k) => Ok(Verifier::new(vehicle, *k)),
            None => anyhow::bail!(
                "--trust: no key for vehicle {vehicle:?} (the keys given are for: {})",
                self.keys.keys().cloned().collect::<Vec<_>>().join(", ")
            ),
        }
    }
}

type Sub = zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>;

/// A session subscribed to one vehicle, with the bad-input bookkeeping.
pub struct Feed {
    _session: zenoh::Session,
    sub: Sub,
    /// Liveliness tokens (without a verifier only).
    alive: Option<Sub>,
    /// The signed roster, when aliveness is wanted and `sub` does not already carry it.
    roster: Option<Sub>,
    /// The challenges of a verified feed, and whether it was last said to be fresh.
    challenger: Option<Challenger>,
    said_fresh: bool,
    /// The latest info delivered (a verified feed's answers repeat it every second).
    last_info: Option<Info>,
    /// With [`Feed::with_info`]: the `info` queries made when a vehicle's service came
    /// alive, per vehicle, and whether their replies are events.
    info_queries: Vec<(String, FifoChannelHandler<Reply>)>,
    emit_info: bool,
    session: zenoh::Session,
    vehicle: String,
    verifier: Option<Verifier>,
    want_alive: bool,
    roster_alive: BTreeSet<String>,
    pending: VecDeque<Event>,
    pub bad: u64,
    /// Refused samples per kind of [`Rejection`] (and "undecodable", "wrong vehicle").
    pub rejected: BTreeMap<&'static str, u64>,
    last_warning: Option<Instant>,
    unwarned: u64,
    opened: Instant,
}

impl Feed {
    /// Subscribe to `auv/<vehicle>/<topic>` (`**`: everything) and, if asked, to the
    /// vehicle's aliveness: its liveliness tokens (with history: the tokens alive now arrive
    /// first), or with a verifier its signed roster (within a second).
    pub fn open(
        session: zenoh::Session,
        vehicle: &str,
        topic: &str,
        alive: bool,
        verifier: Option<Verifier>,
    ) -> Result<Self> {
        anyhow::ensure!(
            vehicle != EVERY_VEHICLE || verifier.is_none(),
            "a verified feed is of one vehicle"
        );
        let topic_key = keys::topic(vehicle, topic);
        let sub = session
            .declare_subscriber(topic_key.clone())
            .wait()
            .map_err(zerr)?;
        let roster_key = keys::topic(vehicle, "roster");
        let covers_roster = KeyExpr::try_from(topic_key.as_str())
            .map_err(zerr)?
            .intersects(&KeyExpr::try_from(roster_key.as_str()).map_err(zerr)?);
        let (mut alive_sub, mut roster, mut challenger) = (None, None, None);
        if verifier.is_some() {
            if alive && !covers_roster {
                roster = Some(
                    session
                        .declare_subscriber(roster_key)
                        .wait()
                        .map_err(zerr)?,
                );
            }
            challenger = Some(Challenger::new(session.clone(), keys::info(vehicle)));
        } else if alive {
            alive_sub = Some(
                session
                    .liveliness()
                    .declare_subscriber(keys::alive(vehicle, "*"))
                    .history(true)
                    .wait()
                    .map_err(zerr)?,
            );
        }
        Ok(Self {
            session: session.clone(),
            _session: session,
            sub,
            alive: alive_sub,
            roster,
            challenger,
            said_fresh: false,
            last_info: None,
            info_queries: Vec::new(),
            emit_info: false,
            vehicle: vehicle.to_string(),
            verifier,
            want_alive: alive,
            roster_alive: BTreeSet::new(),
            pending: VecDeque::new(),
            bad: 0,
            rejected: BTreeMap::new(),
            last_warning: None,
            unwarned: 0,
            opened: Instant::now(),
        })
    }

    /// Also deliver the vehicle's `info` replies as samples (verified like the rest with a
    /// verifier), asked for again whenever one of its services comes alive: a dashboard
    /// that starts before the vehicle still learns its scenario and start time.
    pub fn with_info(mut self) -> Self {
        self.emit_info = true;
        self
    }

    fn ask_info(&mut self, vehicle: &str) {
        // A verified feed has its info from the answers to its challenges.
        if !self.emit_info
            || self.verifier.is_some()
            || self.info_queries.iter().any(|(v, _)| v == vehicle)
        {
            return;
        }
        if let Ok(r) = self
            .session
            .get(keys::info(vehicle))
            .target(QueryTarget::All)
            .consolidation(ConsolidationMode::None)
            .timeout(Duration::from_secs(5))
            .wait()
        {
            self.info_queries.push((vehicle.to_string(), r));
        }
    }

    /// Whether samples are checked against a trusted key.
    pub fn verifying(&self) -> bool {
        self.verifier.is_some()
    }

    fn reject(&mut self, key: &str, kind: &'static str, why: &str) {
        self.bad += 1;
        *self.rejected.entry(kind).or_default() += 1;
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

    /// One line: how many samples were refused, by kind.
    pub fn rejection_summary(&self) -> String {
        let kinds: Vec<String> = self
            .rejected
            .iter()
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
        format!("{} bad samples skipped ({})", self.bad, kinds.join(", "))
    }

    /// A signed roster: the services that came or went since the last one, as events.
    fn roster(&mut self, alive: Vec<String>) {
        let now: BTreeSet<String> = alive.into_iter().collect();
        for gone in self.roster_alive.difference(&now) {
            self.pending.push_back(Event::Alive {
                vehicle: self.vehicle.clone(),
                service: gone.clone(),
                alive: false,
            });
        }
        let came: Vec<String> = now.difference(&self.roster_alive).cloned().collect();
        for service in came {
            self.pending.push_back(Event::Alive {
                vehicle: self.vehicle.clone(),
                service,
                alive: true,
            });
        }
        if now.difference(&self.roster_alive).next().is_some() {
            let v = self.vehicle.clone();
            self.ask_info(&v);
        }
        self.roster_alive = now;
    }

    /// A sample, checked; `Some` if it is to be shown.
    fn admit(&mut self, s: &Sample) -> Option<Event> {
        let key = s.key_expr().as_str().to_string();
        if s.kind() != SampleKind::Put {
            return None;
        }
        let bytes = s.payload().to_bytes();
        let result = match &mut self.verifier {
            Some(v) => v.verify(&key, &bytes),
            None => match decode(&bytes) {
                Ok(env)
                    if (self.vehicle == EVERY_VEHICLE || env.vehicle_id == self.vehicle)
                        && keys::vehicle_of(&key) == Some(env.vehicle_id.as_str()) =>
                {
                    Ok(env)
                }
                Ok(env) => Err(Rejection::WrongVehicle(env.vehicle_id)),
                Err(e) => Err(Rejection::Decode(e)),
            },
        };
        match result {
            Ok(env) => {
                if let (true, true, Payload::Roster { alive }) =
                    (self.verifying(), self.want_alive, &env.payload)
                {
                    self.roster(alive.clone());
                }
                Some(Event::Sample { key, env })
            }
            // Before the first answer to our challenge could have come back: not shown, and
            // not bad either (the vehicle's samples simply came first).
            Err(Rejection::Unproven(_))
                if !self.said_fresh && self.opened.elapsed() < crate::fresh::ANSWER_WITHIN =>
            {
                None
            }
            Err(r) => {
                let why = match &r {
                    Rejection::Decode(DecodeError::Version(v)) => format!("format version {v}"),
                    r => r.to_string(),
                };
                self.reject(&key, r.kind(), &why);
                None
            }
        }
    }

    fn poll_side_channels(&mut self) {
        let tokens: Vec<Sample> = match &self.alive {
            Some(a) => std::iter::from_fn(|| a.try_recv().ok().flatten()).collect(),
            None => Vec::new(),
        };
        for s in tokens {
            let key = s.key_expr().as_str();
            let Some(vehicle) = keys::vehicle_of(key).map(str::to_string) else {
                continue;
            };
            let alive = s.kind() == SampleKind::Put;
            if alive {
                self.ask_info(&vehicle);
            }
            self.pending.push_back(Event::Alive {
                vehicle,
                service: keys::last_chunk(key).to_string(),
                alive,
            });
        }
        let rosters: Vec<Sample> = match &self.roster {
            Some(r) => std::iter::from_fn(|| r.try_recv().ok().flatten()).collect(),
            None => Vec::new(),
        };
        for s in rosters {
            let _ = self.admit(&s);
        }
        self.poll_challenges();
        let mut replies = Vec::new();
        let mut i = 0;
        while i < self.info_queries.len() {
            loop {
                match self.info_queries[i].1.try_recv() {
                    Ok(Some(r)) => replies.push(r),
                    Ok(None) => {
                        i += 1;
                        break;
                    }
                    Err(_) => {
                        self.info_queries.swap_remove(i);
                        break;
                    }
                }
            }
        }
        for r in replies {
            let Ok(s) = r.result() else { continue };
            let key = s.key_expr().as_str().to_string();
            let bytes = s.payload().to_bytes();
            let checked = match decode(&bytes) {
                Ok(env) if keys::vehicle_of(&key) == Some(env.vehicle_id.as_str()) => Ok(env),
                Ok(env) => Err(Rejection::WrongVehicle(env.vehicle_id)),
                Err(e) => Err(Rejection::Decode(e)),
            };
            match checked {
                Ok(env) if self.emit_info && matches!(env.payload, Payload::Info(_)) => {
                    self.pending.push_back(Event::Sample { key, env })
                }
                Ok(_) => {}
                Err(e) => self.reject(&key, e.kind(), &format!("info reply: {e}")),
            }
        }
    }

    /// A verified feed: renew the challenge, check its answers, say when the vehicle
    /// proved live or turned stale, and deliver its info when it changed.
    fn poll_challenges(&mut self) {
        let (Some(c), Some(_)) = (&mut self.challenger, &self.verifier) else {
            return;
        };
        let answers = c.poll(Instant::now());
        for a in answers {
            let Some(v) = &mut self.verifier else { return };
            match v.verify_answer(&a.key, &a.nonce, a.sent_at, &a.bytes) {
                Ok(env) => {
                    if let Payload::Info(i) = &env.payload {
                        if self.emit_info && self.last_info.as_ref() != Some(i) {
                            self.last_info = Some(i.clone());
                            self.pending.push_back(Event::Sample { key: a.key, env });
                        }
                    }
                }
                Err(e) => self.reject(&a.key, e.kind(), &format!("answer to our challenge: {e}")),
            }
        }
        let fresh = self.verifier.as_ref().is_some_and(Verifier::is_fresh);
        if fresh != self.said_fresh {
            self.said_fresh = fresh;
            if !fresh {
                tracing::warn!(
                    "monitor: {} has not answered our challenge for {} s: stale, nothing shown until it does",
                    self.vehicle,
                    crate::fresh::FRESH_FOR.as_secs()
                );
            }
            if self.want_alive {
                self.pending.push_back(Event::Fresh {
                    vehicle: self.vehicle.clone(),
                    fresh,
                });
            }
        }
    }

    /// Whether a verified feed's vehicle is proven live now (always false unverified).
    pub fn fresh(&self) -> bool {
        self.said_fresh
    }

    /// The next event, or `None` after `wait`.
    pub fn next(&mut self, wait: Duration) -> Option<Event> {
        let until = Instant::now() + wait;
        loop {
            self.poll_side_channels();
            if let Some(e) = self.pending.pop_front() {
                return Some(e);
            }
            let slice = until
                .saturating_duration_since(Instant::now())
                .min(Duration::from_millis(10));
            if let Ok(Some(s)) = self.sub.recv_timeout(slice) {
                if let Some(e) = self.admit(&s) {
                    // A roster seen on the main subscription may have queued alive events:
                    // they come first, the sample after.
                    if self.pending.is_empty() {
                        return Some(e);
                    }
                    self.pending.push_back(e);
                    return self.pending.pop_front();
                }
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

/// A vehicle as a listing sees it.
#[derive(Default, Debug)]
pub struct Seen {
    pub alive: BTreeSet<String>,
    pub info: Option<Info>,
}

fn info_of(env: Envelope) -> Option<Info> {
    match env.payload {
        Payload::Info(i) => Some(i),
        _ => None,
    }
}

/// How far a roster's signing time may be from this machine's clock for a listing to take
/// it as "alive now" (10 s: the bridge signs one a second; the clocks must agree to a few
/// seconds, as NTP keeps them).
const ROSTER_FRESH_NS: u64 = 10_000_000_000;

/// The vehicles that can be seen, with their live services and info. Without a trust
/// store: every vehicle with a liveliness token, as it says. With one: only vehicles that
/// answer our challenge (an info reply signed over our nonce) with a trusted key, their
/// services from a signed roster of the run that answered (the rest counted in `ignored`).
pub fn list_vehicles(
    session: &zenoh::Session,
    wait: Duration,
    trust: Option<&Trust>,
    ignored: &mut u64,
) -> Result<BTreeMap<String, Seen>> {
    let mut out: BTreeMap<String, Seen> = BTreeMap::new();
    let Some(trust) = trust else {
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
                        .alive
                        .insert(keys::last_chunk(key).to_string());
                }
            }
        }
        for (v, seen) in out.iter_mut() {
            if let Ok(replies) = session
                .get(keys::info(v))
                .target(QueryTarget::All)
                .consolidation(ConsolidationMode::None)
                .timeout(wait)
                .wait()
            {
                while let Ok(r) = replies.recv() {
                    if let Ok(s) = r.result() {
                        seen.info = decode(&s.payload().to_bytes()).ok().and_then(info_of);
                    }
                }
            }
        }
        return Ok(out);
    };
    let until = Instant::now() + wait;
    let rosters = session
        .declare_subscriber("auv/*/roster")
        .wait()
        .map_err(zerr)?;
    // Every reply, not one per key: a forger's reply must not displace the vehicle's. With
    // our nonce, so only a live vehicle can answer (crate::fresh).
    let nonce = crate::fresh::nonce();
    let asked = Instant::now();
    let replies = session
        .get(crate::fresh::selector("auv/*/info", &nonce))
        .target(QueryTarget::All)
        .consolidation(ConsolidationMode::None)
        .timeout(wait)
        .wait()
        .map_err(zerr)?;
    let mut verifiers: BTreeMap<String, Verifier> = BTreeMap::new();
    let mut check = |key: &str, bytes: &[u8], answer: bool| -> Option<(String, Envelope)> {
        let v = keys::vehicle_of(key)?.to_string();
        if !verifiers.contains_key(&v) {
            verifiers.insert(v.clone(), trust.verifier(&v).ok()?);
        }
        let verifier = verifiers.get_mut(&v)?;
        let env = match answer {
            true => verifier.verify_answer(key, &nonce, asked, bytes),
            false => verifier.authentic(key, bytes),
        };
        Some((v, env.ok()?))
    };
    // Per vehicle the run that answered our nonce (the newest if two did).
    let mut newest: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    while let Ok(r) = replies.recv() {
        let Ok(s) = r.result() else { continue };
        match check(s.key_expr().as_str(), &s.payload().to_bytes(), true) {
            Some((v, env)) => {
                let at = (env.run_id, env.timestamp_ns);
                if newest.get(&v).is_none_or(|n| at > *n) {
                    newest.insert(v.clone(), at);
                    out.entry(v).or_default().info = info_of(env);
                }
            }
            None => *ignored += 1,
        }
    }
    // A roster says who is alive now only if it is fresh: the bridge signs one a second,
    // so one older than ROSTER_FRESH_NS (by the wall clocks of the vehicle and this
    // machine) is a replay of a vehicle that may be gone.
    let now_ns = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    while let Ok(Some(s)) = rosters.recv_timeout(until.saturating_duration_since(Instant::now())) {
        match check(s.key_expr().as_str(), &s.payload().to_bytes(), false) {
            Some((
                v,
                Envelope {
                    payload: Payload::Roster { alive },
                    run_id,
                    timestamp_ns,
                    ..
                },
            )) if now_ns.abs_diff(timestamp_ns) <= ROSTER_FRESH_NS
                && newest.get(&v).is_some_and(|(r, _)| run_id == *r) =>
            {
                out.entry(v).or_default().alive = alive.into_iter().collect()
            }
            _ => *ignored += 1,
        }
        if Instant::now() >= until {
            break;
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
            Some(Event::Alive { service, alive, .. }) => {
                writeln!(
                    out,
                    "{}",
                    serde_json::json!({ "alive": service, "event": if alive { "put" } else { "delete" } })
                )?;
            }
            Some(Event::Fresh { vehicle, fresh }) => {
                writeln!(
                    out,
                    "{}",
                    serde_json::json!({ "fresh": fresh, "vehicle": vehicle })
                )?;
            }
            None => {}
        }
        out.flush()?;
    }
    Ok(printed)
}
