//! The bridge process: iceoryx2 in, Zenoh out.
//!
//! Two threads. The iceoryx2 thread drains the topics (its subscribers overflow on their
//! own if it falls behind: a publisher never waits for it), applies the rates, encodes, and
//! hands the bytes over a bounded channel (full: counted and dropped). The Zenoh thread
//! puts them with `CongestionControl::Block`: a network stall blocks only that thread.
//! Liveliness tokens follow the iceoryx2 node list (a dead process's node is reported dead
//! at once), and final heartbeats.

use std::collections::BTreeMap;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::Result;
use auv_shared::messages::{
    phase, Command, DisturbanceWrench, Heartbeat, PlantState, RunControl, ServiceKind, Telemetry,
};
use auv_shared::runtime::bus::{self, publish, Bus};
use auv_shared::runtime::clock::now_ns;
use auv_shared::runtime::names::{self, Topics};
use auv_shared::runtime::stats::TickStats;
use auv_shared::runtime::stop::StopFlag;
use auv_shared::runtime::wait::wait_any;
use zenoh::qos::CongestionControl;
use zenoh::Wait;

use crate::envelope::{encode, Envelope, Payload, FORMAT_VERSION};
use crate::keys;
use crate::rate::{forward, Rates};
use crate::zerr;

pub struct BridgeOptions {
    pub vehicle: String,
    pub scenario: String,
    pub rates: Rates,
    pub zenoh: zenoh::Config,
}

/// What the iceoryx2 thread asks of the Zenoh thread.
enum Out {
    Put {
        topic: usize,
        bytes: Vec<u8>,
    },
    Health {
        service: &'static str,
        bytes: Vec<u8>,
    },
    Alive {
        service: &'static str,
        alive: bool,
    },
}

const TOPICS: [&str; 4] = ["state", "command", "disturbance", "telemetry"];

/// Answer of the `auv/<id>/info` queryable.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct Info {
    pub vehicle_id: String,
    pub scenario: String,
    pub software_version: String,
    pub format_version: u16,
    /// Wall-clock time of tick 0, ns since the Unix epoch (null until the run starts).
    pub start_time_unix_ns: Option<u64>,
    pub tick_rate_hz: f64,
}

fn unix_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

pub fn run(opts: BridgeOptions, stop: &StopFlag) -> Result<()> {
    let v = opts.vehicle.clone();
    let bus = Bus::new(&v, "bridge")?;
    let state_sub = bus.subscriber::<PlantState>(names::STATE, 2048)?;
    let state_ev = bus.listener(names::STATE)?;
    let cmd_sub = bus.subscriber::<Command>(names::COMMAND, 2048)?;
    let dist_sub = bus.subscriber::<DisturbanceWrench>(names::DISTURBANCE, 2048)?;
    let tel_sub = bus.subscriber::<Telemetry>(names::TELEMETRY, 2048)?;
    let hb_sub = bus.subscriber::<Heartbeat>(names::HEARTBEAT, 256)?;
    let control_sub = bus.subscriber::<RunControl>(names::CONTROL, 2)?;
    let hb_pub = bus.publisher::<Heartbeat>(names::HEARTBEAT)?;
    let mut stats = TickStats::new();
    let beat = |stats: &TickStats, ph: u32| {
        publish(&hb_pub, stats.heartbeat(ServiceKind::Bridge as u32, ph, 0))
    };
    beat(&stats, phase::READY);

    let info = Arc::new(Mutex::new(Info {
        vehicle_id: v.clone(),
        scenario: opts.scenario.clone(),
        software_version: env!("CARGO_PKG_VERSION").to_string(),
        format_version: FORMAT_VERSION,
        start_time_unix_ns: None,
        tick_rate_hz: 1000.0,
    }));
    let (tx, rx) = sync_channel::<Out>(8192);
    let zinfo = info.clone();
    let zv = v.clone();
    let zenoh_thread = std::thread::Builder::new()
        .name("zenoh-out".into())
        .spawn(move || zenoh_side(opts.zenoh, &zv, zinfo, rx))?;

    let dropped = std::cell::Cell::new(0u64);
    let send = |tx: &SyncSender<Out>, out: Out| match tx.try_send(out) {
        Ok(()) => true,
        Err(TrySendError::Full(_)) => {
            dropped.set(dropped.get() + 1);
            false
        }
        Err(TrySendError::Disconnected(_)) => false,
    };
    let env = |tick: u64, payload: Payload| {
        encode(&Envelope {
            format_version: FORMAT_VERSION,
            vehicle_id: v.clone(),
            tick,
            timestamp_ns: unix_ns(),
            payload,
        })
    };
    let node_prefix = Topics::node_name(&v, "");
    let mut alive: BTreeMap<&'static str, bool> = BTreeMap::new();
    let mut finished: std::collections::BTreeSet<&'static str> = std::collections::BTreeSet::new();
    let mut last_health: BTreeMap<u32, (Instant, u64, Instant)> = BTreeMap::new();
    let mut last_nodes = Instant::now() - Duration::from_secs(1);
    let mut last_beat = Instant::now();
    // Forwarding at high rates wakes on every state; at the default 50 Hz a 5 ms poll is
    // enough (the subscribers buffer 2 s) and costs far less CPU.
    let event_driven = [
        opts.rates.state,
        opts.rates.command,
        opts.rates.disturbance,
        opts.rates.telemetry,
    ]
    .iter()
    .any(|r| *r > 100.0);
    while !stop.is_set() {
        if event_driven {
            wait_any(&[&state_ev], now_ns() + 10_000_000);
        } else {
            std::thread::sleep(Duration::from_millis(5));
        }
        while let Ok(Some(s)) = control_sub.receive() {
            let c = *s.payload();
            let offset = now_ns() as i128 - c.epoch_ns as i128;
            info.lock().expect("info lock").start_time_unix_ns =
                Some((unix_ns() as i128 - offset).max(0) as u64);
        }
        while let Ok(Some(s)) = state_sub.receive() {
            let x = s.payload();
            stats.ticks += 1;
            stats.tick = x.tick;
            if forward(x.tick, opts.rates.state) {
                let p = Payload::State {
                    eta: x.eta,
                    nu: x.nu,
                    status: x.status,
                    input_status: x.input_status,
                    source_ns: x.publish_ns,
                };
                send(
                    &tx,
                    Out::Put {
                        topic: 0,
                        bytes: env(x.tick, p),
                    },
                );
            }
        }
        while let Ok(Some(s)) = cmd_sub.receive() {
            let c = s.payload();
            if forward(c.tick, opts.rates.command) {
                send(
                    &tx,
                    Out::Put {
                        topic: 1,
                        bytes: env(
                            c.tick,
                            Payload::Command {
                                tau: c.tau,
                                status: c.status,
                            },
                        ),
                    },
                );
            }
        }
        while let Ok(Some(s)) = dist_sub.receive() {
            let d = s.payload();
            if forward(d.tick, opts.rates.disturbance) {
                send(
                    &tx,
                    Out::Put {
                        topic: 2,
                        bytes: env(d.tick, Payload::Disturbance { wrench: d.wrench }),
                    },
                );
            }
        }
        while let Ok(Some(s)) = tel_sub.receive() {
            let t = s.payload();
            if forward(t.tick, opts.rates.telemetry) {
                let p = Payload::Telemetry {
                    eta_ref: t.eta_ref,
                    e: t.e,
                    s: t.s,
                    s_pid: t.s_pid,
                    u_r: t.u_r,
                    saturated: t.saturated != 0,
                };
                send(
                    &tx,
                    Out::Put {
                        topic: 3,
                        bytes: env(t.tick, p),
                    },
                );
            }
        }
        while let Ok(Some(s)) = hb_sub.receive() {
            let hb = *s.payload();
            let Some(kind) = ServiceKind::from_u32(hb.service) else {
                continue;
            };
            let now = Instant::now();
            let (sent_at, prev_ticks, prev_at) = last_health.get(&hb.service).copied().unwrap_or((
                now - Duration::from_secs(3600),
                hb.ticks,
                now,
            ));
            let rate = if now > prev_at {
                (hb.ticks.saturating_sub(prev_ticks)) as f64 / (now - prev_at).as_secs_f64()
            } else {
                0.0
            };
            let due = opts.rates.health > 0.0
                && now.duration_since(sent_at).as_secs_f64() >= 1.0 / opts.rates.health;
            if due || hb.phase == phase::FINAL {
                let p = Payload::Health {
                    service: kind.name().to_string(),
                    phase: hb.phase,
                    status: hb.status,
                    ticks: hb.ticks,
                    deadline_misses: hb.deadline_misses,
                    lateness_p50_us: hb.lateness_p50_ns as f64 / 1e3,
                    lateness_p99_us: hb.lateness_p99_ns as f64 / 1e3,
                    lateness_max_us: hb.lateness_max_ns as f64 / 1e3,
                    tick_rate_hz: rate,
                };
                send(
                    &tx,
                    Out::Health {
                        service: kind.name(),
                        bytes: env(hb.tick, p),
                    },
                );
                last_health.insert(hb.service, (now, hb.ticks, now));
            } else if !last_health.contains_key(&hb.service) {
                last_health.insert(hb.service, (sent_at, hb.ticks, now));
            }
            if hb.phase == phase::FINAL {
                finished.insert(kind.name());
            }
        }
        // Liveliness from iceoryx2: a node is alive while its process is; a final
        // heartbeat withdraws the token at once.
        if last_nodes.elapsed() >= Duration::from_millis(50) {
            last_nodes = Instant::now();
            let nodes = bus::live_nodes(&node_prefix);
            for kind in ServiceKind::TICKING {
                let name = kind.name();
                let node_up = nodes.iter().any(|(n, _)| n == &Topics::node_name(&v, name));
                if !node_up {
                    finished.remove(name);
                }
                let up = node_up && !finished.contains(name);
                if up != alive.get(name).copied().unwrap_or(false) {
                    alive.insert(name, up);
                    send(
                        &tx,
                        Out::Alive {
                            service: name,
                            alive: up,
                        },
                    );
                }
            }
        }
        if last_beat.elapsed() >= Duration::from_secs(1) {
            last_beat = Instant::now();
            stats.rejected = dropped.get();
            beat(&stats, phase::RUNNING);
        }
    }
    beat(&stats, phase::FINAL);
    drop(tx);
    let _ = zenoh_thread.join();
    if dropped.get() > 0 {
        tracing::warn!(
            "bridge: {} samples dropped (the Zenoh side fell behind)",
            dropped.get()
        );
    }
    Ok(())
}

fn zenoh_side(
    config: zenoh::Config,
    vehicle: &str,
    info: Arc<Mutex<Info>>,
    rx: Receiver<Out>,
) -> Result<()> {
    let session = zenoh::open(config).wait().map_err(zerr)?;
    let mut publishers = Vec::new();
    for t in TOPICS {
        publishers.push(
            session
                .declare_publisher(keys::topic(vehicle, t))
                .congestion_control(CongestionControl::Block)
                .wait()
                .map_err(zerr)?,
        );
    }
    let _own_token = session
        .liveliness()
        .declare_token(keys::alive(vehicle, "bridge"))
        .wait()
        .map_err(zerr)?;
    let info_key = keys::info(vehicle);
    let _queryable = session
        .declare_queryable(info_key.clone())
        .callback(move |q| {
            let body = serde_json::to_vec(&*info.lock().expect("info lock")).unwrap_or_default();
            let _ = q.reply(info_key.clone(), body).wait();
        })
        .wait()
        .map_err(zerr)?;
    let mut tokens: BTreeMap<&'static str, zenoh::liveliness::LivelinessToken> = BTreeMap::new();
    for out in rx {
        match out {
            Out::Put { topic, bytes } => {
                let _ = publishers[topic].put(bytes).wait();
            }
            Out::Health { service, bytes } => {
                let _ = session
                    .put(keys::health(vehicle, service), bytes)
                    .congestion_control(CongestionControl::Block)
                    .wait();
            }
            Out::Alive {
                service,
                alive: true,
            } => {
                if let Ok(t) = session
                    .liveliness()
                    .declare_token(keys::alive(vehicle, service))
                    .wait()
                {
                    tokens.insert(service, t);
                }
            }
            Out::Alive {
                service,
                alive: false,
            } => {
                if let Some(t) = tokens.remove(service) {
                    let _ = t.undeclare().wait();
                }
            }
        }
    }
    drop(tokens);
    let _ = session.close().wait();
    Ok(())
}
