//! The bridge process: iceoryx2 in, Zenoh out.
//!
//! Two threads. The iceoryx2 thread drains the topics (its subscribers overflow on their
//! own if it falls behind: a publisher never waits for it), applies the rates, encodes, and
//! hands the bytes over a bounded channel (full: counted and dropped). The Zenoh thread
//! signs them (see [`crate::auth`]) and puts them with `CongestionControl::Block`: a
//! network stall blocks only that thread. Liveliness tokens follow the iceoryx2 node list
//! (a dead process's node is reported dead at once), and final heartbeats; the same set is
//! published signed as `auv/<id>/roster`, on every change and at 1 Hz. The `info`
//! queryable answers a monitor's challenge (a nonce) signed over it ([`crate::fresh`]).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use auv_shared::messages::{
    phase, Command, DisturbanceWrench, Heartbeat, PlantState, RunControl, ServiceKind, Telemetry,
    VehicleStatus,
};
use auv_shared::runtime::bus::{self, publish, Bus};
use auv_shared::runtime::clock::now_ns;
use auv_shared::runtime::names::{self, Topics};
use auv_shared::runtime::stats::TickStats;
use auv_shared::runtime::stop::StopFlag;
use auv_shared::runtime::wait::wait_any;
use zenoh::qos::CongestionControl;
use zenoh::Wait;

use crate::auth::Signer;
use crate::envelope::{encode_into, Envelope, Payload, VehicleView, FORMAT_VERSION, TRAILER_LEN};
use crate::keys;
use crate::rate::forward;
use crate::ros2::{Gateway, RosIn};
use crate::{unix_ns, zerr};
use auv_shared::scenario::ActuatorModel;

pub use crate::envelope::Info;
pub use crate::options::BridgeOptions;

/// What the iceoryx2 thread asks of the Zenoh thread. `bytes` are envelope bodies with
/// room for the signature trailer.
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

/// How often the bridge lists iceoryx2's nodes (liveliness).
const NODE_LIST_EVERY: Duration = Duration::from_millis(200);

const TOPICS: [&str; 5] = ["state", "command", "disturbance", "telemetry", "vehicle"];

/// The vehicle's key, or an ephemeral one with the one warning that says what that means.
fn signer(opts: &mut BridgeOptions) -> Result<Signer> {
    Ok(Signer::new(match opts.signing_key.take() {
        Some(k) => k,
        None => {
            tracing::warn!(
                "bridge: no signing key (--signing-key FILE or [bridge] signing_key): signing with an ephemeral key, so no monitor can verify {v}; make a key with `auv keygen --vehicle {v}`",
                v = opts.vehicle
            );
            crate::keyfile::random_key()?
        }
    }))
}

pub fn run(mut opts: BridgeOptions, stop: &StopFlag) -> Result<()> {
    let v = opts.vehicle.clone();
    let run_id = unix_ns();
    // Before READY: a listen port held by another process ends the bridge here, with one
    // line, and the supervisor never counts it as started.
    let session = zenoh::open(opts.zenoh.clone())
        .wait()
        .map_err(zerr)
        .context("cannot open the Zenoh session")?;
    let signer = signer(&mut opts)?;
    let bus = Bus::new(&v, "bridge")?;
    let state_sub = bus.subscriber::<PlantState>(names::STATE, 2048)?;
    // Forwarding at high rates wakes on every state. At 100 Hz and below (the default is
    // 50) a 10 ms poll is enough (the subscribers buffer 2 s): the bridge then has no
    // listener on the state, so the plant does not notify it on every tick, and it wakes
    // 100 times a second, not 1000.
    let ros_rate = opts.ros2.as_ref().map_or(0.0, |r| r.rate);
    let event_driven = [
        opts.rates.state,
        opts.rates.command,
        opts.rates.disturbance,
        opts.rates.telemetry,
        ros_rate,
    ]
    .iter()
    .any(|r| *r > 100.0);
    let state_ev = if event_driven {
        Some(bus.listener(names::STATE)?)
    } else {
        None
    };
    let cmd_sub = bus.subscriber::<Command>(names::COMMAND, 2048)?;
    let dist_sub = bus.subscriber::<DisturbanceWrench>(names::DISTURBANCE, 2048)?;
    let tel_sub = bus.subscriber::<Telemetry>(names::TELEMETRY, 2048)?;
    let hb_sub = bus.subscriber::<Heartbeat>(names::HEARTBEAT, 256)?;
    // A vehicle run's status (10 Hz, every sample forwarded); nobody publishes it otherwise.
    let vehicle_sub = bus.subscriber::<VehicleStatus>(names::VEHICLE, 64)?;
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
        public_key: hex::encode(signer.public().as_bytes()),
        duration_s: opts.duration_s,
        actuator: opts.actuator.model.as_str().to_string(),
        tau_max: match opts.actuator.model {
            ActuatorModel::Box => opts.actuator.limits().tau_max,
            ActuatorModel::HeavyT200 => None,
        },
        thrust_limits: (opts.actuator.model == ActuatorModel::HeavyT200)
            .then_some([opts.actuator.forward_max_n, opts.actuator.reverse_max_n]),
    }));
    let tick = Arc::new(AtomicU64::new(0));
    // The ROS 2 gateway, where on: its own thread and Zenoh session (crate::ros2).
    let (ros_tx, ros_thread) = match opts.ros2.take() {
        Some(r) => {
            let (tx, rx) = sync_channel::<RosIn>(4096);
            let g = Gateway {
                opts: r,
                vehicle: v.clone(),
                bridge_zid: session.zid(),
            };
            let h = std::thread::Builder::new()
                .name("ros2".into())
                .spawn(move || g.run(rx))?;
            (Some(tx), Some(h))
        }
        None => (None, None),
    };
    let ros_dropped = std::cell::Cell::new(0u64);
    let to_ros = |m: RosIn| {
        if let Some(tx) = &ros_tx {
            if let Err(TrySendError::Full(_)) = tx.try_send(m) {
                ros_dropped.set(ros_dropped.get() + 1);
            }
        }
    };
    let (tx, rx) = sync_channel::<Out>(8192);
    let side = ZenohSide {
        session,
        vehicle: v.clone(),
        run_id,
        info: info.clone(),
        tick: tick.clone(),
        signer,
    };
    let zenoh_thread = std::thread::Builder::new()
        .name("zenoh-out".into())
        .spawn(move || side.run(rx))?;

    let dropped = std::cell::Cell::new(0u64);
    let send = |tx: &SyncSender<Out>, out: Out| match tx.try_send(out) {
        Ok(()) => true,
        Err(TrySendError::Full(_)) => {
            dropped.set(dropped.get() + 1);
            false
        }
        Err(TrySendError::Disconnected(_)) => false,
    };
    // Encoded into a reused buffer, then copied into one of exactly the size the Zenoh
    // thread needs once it has appended the signature: one allocation per sample.
    let scratch = std::cell::RefCell::new(Vec::with_capacity(1024));
    let env = |tick: u64, payload: Payload| {
        let mut b = scratch.borrow_mut();
        b.clear();
        encode_into(
            &Envelope {
                format_version: FORMAT_VERSION,
                vehicle_id: v.clone(),
                run_id,
                tick,
                timestamp_ns: unix_ns(),
                payload,
            },
            &mut b,
        );
        let mut out = Vec::with_capacity(b.len() + TRAILER_LEN);
        out.extend_from_slice(&b);
        out
    };
    let node_prefix = Topics::node_name(&v, "");
    let mut alive: BTreeMap<&'static str, bool> = BTreeMap::new();
    let mut finished: std::collections::BTreeSet<&'static str> = std::collections::BTreeSet::new();
    let mut last_health: BTreeMap<u32, (Instant, u64, Instant)> = BTreeMap::new();
    let mut last_nodes = Instant::now() - Duration::from_secs(1);
    let mut last_beat = Instant::now();
    while !stop.is_set() {
        match &state_ev {
            Some(ev) => {
                wait_any(&[ev], now_ns() + 10_000_000);
            }
            None => std::thread::sleep(Duration::from_millis(10)),
        }
        while let Ok(Some(s)) = control_sub.receive() {
            let c = *s.payload();
            let offset = now_ns() as i128 - c.epoch_ns as i128;
            let start = (unix_ns() as i128 - offset).max(0) as u64;
            info.lock().expect("info lock").start_time_unix_ns = Some(start);
            to_ros(RosIn::Start { unix_ns: start });
        }
        while let Ok(Some(s)) = state_sub.receive() {
            let x = s.payload();
            // A restarted plant publishes again the state it resumes from: sent once.
            let again = stats.ticks > 0 && x.tick <= stats.tick;
            if again && x.status & auv_shared::messages::plant_status::FINAL == 0 {
                continue;
            }
            stats.ticks += 1;
            stats.tick = x.tick;
            tick.store(x.tick, Ordering::Relaxed);
            if ros_tx.is_some() && forward(x.tick, ros_rate) {
                to_ros(RosIn::State {
                    tick: x.tick,
                    eta: x.eta,
                    nu: x.nu,
                    tau: x.tau_applied,
                    input_status: x.input_status,
                });
            }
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
            if ros_tx.is_some() && forward(t.tick, ros_rate) {
                to_ros(RosIn::Reference {
                    tick: t.tick,
                    eta_ref: t.eta_ref,
                });
            }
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
        while let Ok(Some(s)) = vehicle_sub.receive() {
            let x = s.payload();
            send(
                &tx,
                Out::Put {
                    topic: 4,
                    bytes: env(x.tick, Payload::Vehicle(VehicleView::of(x))),
                },
            );
        }
        while let Ok(Some(s)) = hb_sub.receive() {
            let hb = *s.payload();
            let Some(kind) = ServiceKind::from_u32(hb.service) else {
                continue;
            };
            to_ros(RosIn::Health(hb));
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
            // A rate needs two heartbeats: the first of a service is only the baseline
            // (sent with the next), never a "0 Hz" nobody measured.
            let first = !last_health.contains_key(&hb.service);
            let due = opts.rates.health > 0.0
                && now.duration_since(sent_at).as_secs_f64() >= 1.0 / opts.rates.health;
            if (due && !first) || hb.phase == phase::FINAL {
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
            } else if first {
                last_health.insert(hb.service, (sent_at, hb.ticks, now));
            }
            if hb.phase == phase::FINAL {
                finished.insert(kind.name());
            }
        }
        // Liveliness from iceoryx2: a node is alive while its process is; a final
        // heartbeat withdraws the token at once.
        // Every 200 ms: listing iceoryx2's nodes reads and parses a file per node of every
        // vehicle on the machine; at 20 Hz it was half of the bridge's CPU.
        if last_nodes.elapsed() >= NODE_LIST_EVERY {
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
                    to_ros(RosIn::Alive {
                        service: kind,
                        alive: up,
                    });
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
    drop(ros_tx);
    if let Some(h) = ros_thread {
        let _ = h.join();
    }
    if ros_dropped.get() > 0 {
        tracing::warn!(
            "bridge: {} samples not handed to the ROS 2 gateway (it fell behind)",
            ros_dropped.get()
        );
    }
    if dropped.get() > 0 {
        tracing::warn!(
            "bridge: {} samples dropped (the Zenoh side fell behind)",
            dropped.get()
        );
    }
    Ok(())
}

/// The Zenoh thread: everything that touches the network, and the signing.
struct ZenohSide {
    session: zenoh::Session,
    vehicle: String,
    run_id: u64,
    info: Arc<Mutex<Info>>,
    tick: Arc<AtomicU64>,
    signer: Signer,
}

impl ZenohSide {
    fn envelope(&self, payload: Payload) -> Envelope {
        Envelope {
            format_version: FORMAT_VERSION,
            vehicle_id: self.vehicle.clone(),
            run_id: self.run_id,
            tick: self.tick.load(Ordering::Relaxed),
            timestamp_ns: unix_ns(),
            payload,
        }
    }

    fn run(mut self, rx: Receiver<Out>) -> Result<()> {
        let session = self.session.clone();
        let vehicle = self.vehicle.clone();
        let mut publishers = Vec::new();
        let mut topic_keys = Vec::new();
        for t in TOPICS {
            let key = keys::topic(&vehicle, t);
            publishers.push(
                session
                    .declare_publisher(key.clone())
                    .congestion_control(CongestionControl::Block)
                    .wait()
                    .map_err(zerr)?,
            );
            topic_keys.push(key);
        }
        let roster_key = keys::topic(&vehicle, "roster");
        let roster_pub = session
            .declare_publisher(roster_key.clone())
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(zerr)?;
        let _own_token = session
            .liveliness()
            .declare_token(keys::alive(&vehicle, "bridge"))
            .wait()
            .map_err(zerr)?;
        let info_key = keys::info(&vehicle);
        let reply_side = Mutex::new((
            self.signer.clone(),
            self.vehicle.clone(),
            self.run_id,
            self.info.clone(),
            self.tick.clone(),
        ));
        let _queryable = session
            .declare_queryable(info_key.clone())
            .callback(move |q| {
                let mut g = reply_side.lock().expect("reply lock");
                let (signer, vehicle, run_id, info, tick) = &mut *g;
                let payload = Payload::Info(info.lock().expect("info lock").clone());
                let env = Envelope {
                    format_version: FORMAT_VERSION,
                    vehicle_id: vehicle.clone(),
                    run_id: *run_id,
                    tick: tick.load(Ordering::Relaxed),
                    timestamp_ns: unix_ns(),
                    payload,
                };
                // A monitor's challenge: the answer is signed over its nonce too, which
                // proves this run live to it (crate::fresh).
                let nonce = q
                    .parameters()
                    .get(crate::fresh::NONCE_PARAM)
                    .and_then(crate::fresh::parse_nonce);
                let body = match nonce {
                    Some(n) => signer.seal_challenge(&info_key, &n, &env),
                    None => signer.seal(&info_key, &env),
                };
                let _ = q.reply(info_key.clone(), body).wait();
            })
            .wait()
            .map_err(zerr)?;
        let mut health_keys: BTreeMap<&'static str, String> = BTreeMap::new();
        let mut tokens: BTreeMap<&'static str, zenoh::liveliness::LivelinessToken> =
            BTreeMap::new();
        let mut roster_due = Instant::now();
        loop {
            let wait = roster_due.saturating_duration_since(Instant::now());
            let out = match rx.recv_timeout(wait) {
                Ok(o) => Some(o),
                Err(RecvTimeoutError::Timeout) => None,
                Err(RecvTimeoutError::Disconnected) => break,
            };
            let mut roster_changed = false;
            match out {
                Some(Out::Put { topic, mut bytes }) => {
                    self.signer.sign(&topic_keys[topic], &mut bytes);
                    let _ = publishers[topic].put(bytes).wait();
                }
                Some(Out::Health { service, mut bytes }) => {
                    let key = health_keys
                        .entry(service)
                        .or_insert_with(|| keys::health(&vehicle, service));
                    self.signer.sign(key, &mut bytes);
                    let _ = session
                        .put(key.as_str(), bytes)
                        .congestion_control(CongestionControl::Block)
                        .wait();
                }
                Some(Out::Alive {
                    service,
                    alive: true,
                }) => {
                    if let Ok(t) = session
                        .liveliness()
                        .declare_token(keys::alive(&vehicle, service))
                        .wait()
                    {
                        tokens.insert(service, t);
                    }
                    roster_changed = true;
                }
                Some(Out::Alive {
                    service,
                    alive: false,
                }) => {
                    if let Some(t) = tokens.remove(service) {
                        let _ = t.undeclare().wait();
                    }
                    roster_changed = true;
                }
                None => {}
            }
            if roster_changed || Instant::now() >= roster_due {
                roster_due = Instant::now() + Duration::from_secs(1);
                let mut alive: Vec<String> = tokens.keys().map(|s| s.to_string()).collect();
                alive.push("bridge".into());
                let env = self.envelope(Payload::Roster { alive });
                let bytes = self.signer.seal(&roster_key, &env);
                let _ = roster_pub.put(bytes).wait();
            }
        }
        // The last roster: only the bridge, which is about to go.
        let env = self.envelope(Payload::Roster { alive: Vec::new() });
        let bytes = self.signer.seal(&roster_key, &env);
        let _ = roster_pub.put(bytes).wait();
        drop(tokens);
        let _ = session.close().wait();
        Ok(())
    }
}
