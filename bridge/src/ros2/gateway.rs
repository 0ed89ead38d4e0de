//! The gateway's thread: its own Zenoh session (a client of the ROS 2 router), one ROS node,
//! five publishers, fed by the bridge's iceoryx2 thread over a bounded channel.
//!
//! It never holds up the bridge: the iceoryx2 thread `try_send`s (a full channel is counted
//! and dropped), and the session is opened here, so a router that is not there yet only
//! delays ROS 2 (retried every second, with one warning), never the bridge's READY or its
//! own keys. The publishers are reliable with congestion control `Drop`, as rmw_zenoh's
//! keep-last publishers are: a stalled ROS 2 subscriber loses samples, never blocks us.

use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use auv_shared::messages::{heartbeat_status, input_status, phase, Heartbeat, ServiceKind};
use zenoh::qos::CongestionControl;
use zenoh::Wait;

use super::cdr::Cdr;
use super::frames::{flu, pose_enu};
use super::graph::{self, Node, QOS_DEPTH};
use super::msgs::{self, level, Diagnostics, MsgType, Stamp};
use crate::options::Ros2Options;
use crate::unix_ns;

/// What the iceoryx2 thread hands over (plain data: sending allocates nothing).
#[derive(Clone, Copy, Debug)]
pub enum RosIn {
    /// The Unix time of tick 0 (from the run control).
    Start {
        unix_ns: u64,
    },
    State {
        tick: u64,
        eta: [f64; 6],
        nu: [f64; 6],
        /// Applied over the step that ended at this state.
        tau: [f64; 6],
        input_status: u32,
    },
    Reference {
        tick: u64,
        eta_ref: [f64; 6],
    },
    Health(Heartbeat),
    Alive {
        service: ServiceKind,
        alive: bool,
    },
}

/// The topics, in the order of their entity ids (1..).
pub struct Topics {
    pub odom: String,
    pub pose: String,
    pub reference: String,
    pub wrench: String,
    pub diagnostics: String,
}

impl Topics {
    pub fn new(ros_vehicle: &str) -> Self {
        let t = |s: &str| format!("/auv/{ros_vehicle}/{s}");
        Self {
            odom: t("odom"),
            pose: t("pose"),
            reference: t("reference"),
            wrench: t("wrench"),
            diagnostics: "/diagnostics".into(),
        }
    }

    pub fn all(&self) -> [(&str, MsgType); 5] {
        [
            (&self.odom, msgs::ODOMETRY),
            (&self.pose, msgs::POSE_STAMPED),
            (&self.reference, msgs::POSE_STAMPED),
            (&self.wrench, msgs::WRENCH_STAMPED),
            (&self.diagnostics, msgs::DIAGNOSTIC_ARRAY),
        ]
    }
}

struct Out {
    publisher: zenoh::pubsub::Publisher<'static>,
    gid: [u8; 16],
    sequence: i64,
    _token: zenoh::liveliness::LivelinessToken,
}

impl Out {
    fn put(&mut self, bytes: &[u8]) {
        let att = graph::attachment(self.sequence, unix_ns() as i64, &self.gid);
        self.sequence += 1;
        let _ = self.publisher.put(bytes).attachment(att).wait();
    }
}

/// What /diagnostics says of one service.
#[derive(Default, Clone, Copy)]
struct Seen {
    hb: Option<Heartbeat>,
    at: Option<Instant>,
    rate_hz: f64,
    rate_from: Option<(Instant, u64)>,
    alive: Option<bool>,
}

const SERVICES: [ServiceKind; 5] = [
    ServiceKind::Plant,
    ServiceKind::Controller,
    ServiceKind::Disturbance,
    ServiceKind::Recorder,
    ServiceKind::Bridge,
];

/// Heartbeats come at least every second: three missed and a service is STALE.
const STALE_AFTER: Duration = Duration::from_secs(3);

pub struct Gateway {
    pub opts: Ros2Options,
    pub vehicle: String,
    /// The bridge's own Zenoh session: where the ROS 2 endpoint is the bridge's own
    /// listener (both default to port 7447, the bridge's and rmw_zenohd's), the gateway
    /// connects to it as to a router; that is no ROS 2 router (see [`Gateway::open`]).
    pub bridge_zid: zenoh::session::ZenohId,
}

impl Gateway {
    pub fn run(self, rx: Receiver<RosIn>) {
        let Some(session) = self.open(&rx) else {
            return;
        };
        let ros_vehicle = graph::ros_name(&self.vehicle);
        let node = Node {
            domain: self.opts.domain_id,
            zid: session.zid().to_string(),
            namespace: format!("/auv/{ros_vehicle}"),
            name: "auv_bridge".into(),
        };
        let topics = Topics::new(&ros_vehicle);
        let _node_token = match session
            .liveliness()
            .declare_token(graph::node_token(&node))
            .wait()
        {
            Ok(t) => t,
            Err(e) => {
                tracing::warn!(
                    "ros2: cannot declare the node: {}",
                    crate::without_locations(&e.to_string())
                );
                return;
            }
        };
        let mut outs = Vec::new();
        for (i, (topic, ty)) in topics.all().into_iter().enumerate() {
            let key = graph::data_key(node.domain, topic, &ty);
            let token = graph::publisher_token(&node, i as u32 + 1, topic, &ty, QOS_DEPTH);
            let publisher = session
                .declare_publisher(key)
                .congestion_control(CongestionControl::Drop)
                .wait();
            let tok = session.liveliness().declare_token(token.clone()).wait();
            match (publisher, tok) {
                (Ok(publisher), Ok(t)) => outs.push(Out {
                    publisher,
                    gid: graph::gid(&token),
                    sequence: 1,
                    _token: t,
                }),
                _ => {
                    tracing::warn!("ros2: cannot declare the publisher of {topic}");
                    return;
                }
            }
        }
        tracing::info!(
            "ros2: node {}/{} on domain {}: {}, {}, {}, {}, {}",
            node.namespace,
            node.name,
            node.domain,
            topics.odom,
            topics.pose,
            topics.reference,
            topics.wrench,
            topics.diagnostics
        );
        let odom_frame = format!("{ros_vehicle}/odom");
        let base_frame = format!("{ros_vehicle}/base_link");
        let mut cdr = Cdr::new();
        let mut start_ns: Option<u64> = None;
        let mut seen = [Seen::default(); 5];
        let mut plant_status = 0u32;
        let diag_period = Duration::from_secs_f64(1.0 / self.opts.diagnostics_rate.max(1e-3));
        let mut diag_due = Instant::now() + diag_period;
        let stamp_of = |start: Option<u64>, tick: u64| {
            Stamp::from_unix_ns(start.unwrap_or_else(unix_ns) + tick * 1_000_000)
        };
        loop {
            let wait = diag_due.saturating_duration_since(Instant::now());
            match rx.recv_timeout(wait) {
                Ok(RosIn::Start { unix_ns }) => start_ns = Some(unix_ns),
                Ok(RosIn::State {
                    tick,
                    eta,
                    nu,
                    tau,
                    input_status,
                }) => {
                    plant_status = input_status;
                    let stamp = stamp_of(start_ns, tick);
                    let pose = pose_enu(&eta);
                    let lin = flu([nu[0], nu[1], nu[2]]);
                    let ang = flu([nu[3], nu[4], nu[5]]);
                    msgs::odometry(&mut cdr, stamp, &odom_frame, &base_frame, &pose, lin, ang);
                    outs[0].put(cdr.bytes());
                    msgs::pose_stamped(&mut cdr, stamp, &odom_frame, &pose);
                    outs[1].put(cdr.bytes());
                    // The wrench applied over [t_k-1, t_k), stamped at its start as
                    // the recording's rows are (tau of row k-1); none before tick 1.
                    if tick > 0 {
                        let force = flu([tau[0], tau[1], tau[2]]);
                        let torque = flu([tau[3], tau[4], tau[5]]);
                        let at = stamp_of(start_ns, tick - 1);
                        msgs::wrench_stamped(&mut cdr, at, &base_frame, force, torque);
                        outs[3].put(cdr.bytes());
                    }
                }
                Ok(RosIn::Reference { tick, eta_ref }) => {
                    let pose = pose_enu(&eta_ref);
                    msgs::pose_stamped(&mut cdr, stamp_of(start_ns, tick), &odom_frame, &pose);
                    outs[2].put(cdr.bytes());
                }
                Ok(RosIn::Health(hb)) => {
                    if let Some(s) = SERVICES.iter().position(|k| *k as u32 == hb.service) {
                        let now = Instant::now();
                        let e = &mut seen[s];
                        match e.rate_from {
                            Some((t0, k0))
                                if now.duration_since(t0) >= Duration::from_millis(500) =>
                            {
                                e.rate_hz = hb.ticks.saturating_sub(k0) as f64
                                    / now.duration_since(t0).as_secs_f64();
                                e.rate_from = Some((now, hb.ticks));
                            }
                            None => e.rate_from = Some((now, hb.ticks)),
                            _ => {}
                        }
                        e.hb = Some(hb);
                        e.at = Some(now);
                        if hb.phase == phase::FINAL {
                            e.rate_hz = 0.0;
                        }
                    }
                }
                Ok(RosIn::Alive { service, alive }) => {
                    if let Some(s) = SERVICES.iter().position(|k| *k == service) {
                        seen[s].alive = Some(alive);
                    }
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    diagnostics(&mut cdr, &seen, plant_status, &ros_vehicle, &self.vehicle);
                    outs[4].put(cdr.bytes());
                    break;
                }
            }
            if Instant::now() >= diag_due {
                diag_due += diag_period;
                diagnostics(&mut cdr, &seen, plant_status, &ros_vehicle, &self.vehicle);
                outs[4].put(cdr.bytes());
            }
        }
        drop(outs);
        let _ = session.close().wait();
    }

    /// The session, retried every second until it opens or the bridge ends (then None).
    fn open(&self, rx: &Receiver<RosIn>) -> Option<zenoh::Session> {
        let mut warned = false;
        loop {
            let why = match zenoh::open(self.opts.zenoh.clone()).wait() {
                Ok(s) if self.is_the_bridge(&s) => {
                    let _ = s.close().wait();
                    format!(
                        "{} is this bridge's own Zenoh listener, not a ROS 2 router (rmw_zenohd listens on 7447 too: move the bridge with --zenoh-listen tcp/127.0.0.1:7448, or give --ros2-connect)",
                        self.opts
                            .zenoh
                            .get_json("connect/endpoints")
                            .unwrap_or_else(|_| "its endpoint".into())
                    )
                }
                Ok(s) => {
                    if warned {
                        tracing::info!("ros2: connected to the ROS 2 router");
                    }
                    return Some(s);
                }
                Err(e) => crate::without_locations(&e.to_string()),
            };
            if !warned {
                warned = true;
                tracing::warn!(
                    "ros2: no ROS 2 router ({why}); retrying every second, the bridge goes on without ROS 2 meanwhile"
                );
            }
            let until = Instant::now() + Duration::from_secs(1);
            while let Some(left) = until.checked_duration_since(Instant::now()) {
                match rx.recv_timeout(left) {
                    Ok(_) | Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => return None,
                }
            }
        }
    }
}

impl Gateway {
    /// Whether the session reached the bridge's own session (and nothing else).
    fn is_the_bridge(&self, s: &zenoh::Session) -> bool {
        let info = s.info();
        let mut met = info.routers_zid().wait().chain(info.peers_zid().wait());
        met.any(|z| z == self.bridge_zid)
    }
}

fn phase_name(p: u32) -> &'static str {
    match p {
        phase::READY => "ready",
        phase::RUNNING => "running",
        phase::FINAL => "final",
        _ => "unknown",
    }
}

/// One `DiagnosticStatus` per service heard of: level and message from its liveness, its
/// heartbeat's phase and status and (the plant) the failsafe, then the numbers.
fn diagnostics(
    cdr: &mut Cdr,
    seen: &[Seen; 5],
    plant_status: u32,
    ros_vehicle: &str,
    vehicle: &str,
) {
    let now = Instant::now();
    let n = seen
        .iter()
        .filter(|s| s.hb.is_some() || s.alive.is_some())
        .count();
    let mut d = Diagnostics(cdr);
    d.begin(Stamp::from_unix_ns(unix_ns()), n);
    for (kind, s) in SERVICES.iter().zip(seen) {
        if s.hb.is_none() && s.alive.is_none() {
            continue;
        }
        let hb = s.hb.unwrap_or_default();
        let heard = s.hb.is_some();
        let age = s.at.map(|t| now.duration_since(t)).unwrap_or(Duration::MAX);
        let failsafe = *kind == ServiceKind::Plant && plant_status & input_status::FAILSAFE != 0;
        let finished = heard && hb.phase == phase::FINAL;
        let (lvl, msg): (u8, &str) = if s.alive == Some(false) && !finished {
            (level::ERROR, "down")
        } else if finished {
            (level::OK, "finished")
        } else if !heard || age > STALE_AFTER {
            (level::STALE, "no heartbeat")
        } else if failsafe {
            (level::ERROR, "failsafe: no fresh command, tau = 0")
        } else if hb.status & heartbeat_status::STATE_MISSING != 0 {
            (level::ERROR, "no plant state")
        } else if hb.status & heartbeat_status::RT_DEGRADED != 0 {
            (
                level::WARN,
                "running; the real-time setup asked for was refused",
            )
        } else if hb.phase == phase::READY {
            (level::OK, "ready")
        } else {
            (level::OK, "running")
        };
        d.status(
            lvl,
            format_args!("{ros_vehicle}/{}", kind.name()),
            msg,
            vehicle,
            10,
        );
        d.value(
            "alive",
            format_args!("{}", s.alive.unwrap_or(heard) && !finished),
        );
        d.value("phase", format_args!("{}", phase_name(hb.phase)));
        d.value("tick_rate_hz", format_args!("{:.1}", s.rate_hz));
        d.value("ticks", format_args!("{}", hb.ticks));
        d.value("deadline_misses", format_args!("{}", hb.deadline_misses));
        d.value(
            "lateness_p50_us",
            format_args!("{:.1}", hb.lateness_p50_ns as f64 / 1e3),
        );
        d.value(
            "lateness_p99_us",
            format_args!("{:.1}", hb.lateness_p99_ns as f64 / 1e3),
        );
        d.value(
            "lateness_max_us",
            format_args!("{:.1}", hb.lateness_max_ns as f64 / 1e3),
        );
        d.value("failsafe", format_args!("{failsafe}"));
        d.value("pid", format_args!("{}", hb.pid));
    }
}
