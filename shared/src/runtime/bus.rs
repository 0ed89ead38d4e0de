//! The iceoryx2 side: one node per process, and every topic opened with the same settings
//! by every process (iceoryx2 refuses an opener that asks for more than the creator set).

use anyhow::{Context, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use super::names::{self, Topics};

pub use iceoryx2::prelude::ZeroCopySend;

pub type Svc = ipc::Service;
pub type Pub<T> = Publisher<Svc, T, ()>;
pub type Sub<T> = Subscriber<Svc, T, ()>;
pub type Notify = Notifier<Svc>;

/// The settings of one topic; the same for every process that opens it.
#[derive(Clone, Copy, Debug)]
pub struct TopicSpec {
    pub history: usize,
    pub max_buffer: usize,
    pub max_publishers: usize,
    pub max_subscribers: usize,
}

/// Data topics at 1 kHz: room for a recorder that never drops a sample (4 s of buffer),
/// safe overflow so that a slow subscriber never blocks a publisher, and one publisher
/// only: no second process can speak for the plant or the controller. The last
/// [`HISTORY`] samples (4 s) go to a subscriber that connects late: a restarted recorder
/// receives what it missed, a restarted controller the state it must answer.
pub const DATA: TopicSpec = TopicSpec {
    history: HISTORY,
    max_buffer: 4096,
    max_publishers: 1,
    max_subscribers: 8,
};
/// Samples a data publisher keeps for subscribers that connect late: 4 s at 1 kHz, more
/// than the 2 s heartbeat timeout and a restart (within the topic's 4096 of buffer).
pub const HISTORY: usize = 4000;
/// The supervisor's [`crate::messages::Resume`] for restarted services.
pub const RESUME: TopicSpec = TopicSpec {
    history: 8,
    max_buffer: 8,
    max_publishers: 1,
    max_subscribers: 16,
};
pub const HEARTBEAT: TopicSpec = TopicSpec {
    history: 0,
    max_buffer: 256,
    max_publishers: 8,
    max_subscribers: 8,
};
pub const CONTROL: TopicSpec = TopicSpec {
    history: 1,
    max_buffer: 2,
    max_publishers: 2,
    max_subscribers: 16,
};
pub const PROGRESS: TopicSpec = TopicSpec {
    history: 0,
    max_buffer: 64,
    max_publishers: 2,
    max_subscribers: 16,
};

pub fn spec_of(topic: &str) -> TopicSpec {
    match topic {
        names::HEARTBEAT => HEARTBEAT,
        names::CONTROL => CONTROL,
        names::PROGRESS => PROGRESS,
        names::RESUME => RESUME,
        _ => DATA,
    }
}

pub struct Bus {
    pub node: Node<Svc>,
    pub topics: Topics,
    pub vehicle_id: String,
}

impl Bus {
    /// A node named `auv-<vehicle>-<service>`, with iceoryx2's own signal handling off (the
    /// services handle SIGTERM/SIGINT themselves). Creating a node also cleans up the
    /// resources of dead nodes.
    pub fn new(vehicle_id: &str, service: &str) -> Result<Self> {
        set_log_level(LogLevel::Error);
        let name = Topics::node_name(vehicle_id, service);
        // This user's own iceoryx2 (see `ipc_root`): another user's never stops ours.
        super::ipc_root::ensure()?;
        let node = NodeBuilder::new()
            .config(super::ipc_root::config())
            .name(&NodeName::new(&name).map_err(|e| anyhow::anyhow!("node name {name}: {e:?}"))?)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| {
                anyhow::anyhow!(
                    "cannot create the iceoryx2 node {name} (in {}): {e}",
                    super::ipc_root::config().global.root_path()
                )
            })?;
        Ok(Self {
            node,
            topics: Topics::new(vehicle_id),
            vehicle_id: vehicle_id.to_string(),
        })
    }

    fn pubsub<T: std::fmt::Debug + ZeroCopySend>(
        &self,
        topic: &str,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>> {
        let spec = spec_of(topic);
        let name = self.topics.topic(topic);
        let service_name =
            ServiceName::new(&name).map_err(|e| anyhow::anyhow!("service name {name}: {e:?}"))?;
        // open_or_create can report SystemInFlux while another process creates it: retry.
        retry(&name, || {
            self.node
                .service_builder(&service_name)
                .publish_subscribe::<T>()
                .history_size(spec.history)
                .subscriber_max_buffer_size(spec.max_buffer)
                .max_publishers(spec.max_publishers)
                .max_subscribers(spec.max_subscribers)
                .max_nodes(32)
                .enable_safe_overflow(true)
                .open_or_create()
        })
    }

    pub fn publisher<T: std::fmt::Debug + ZeroCopySend>(&self, topic: &str) -> Result<Pub<T>> {
        let p = self
            .pubsub::<T>(topic)?
            .publisher_builder()
            .max_loaned_samples(2)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| anyhow::anyhow!("publisher on {topic}: {e}"))?;
        Ok(p)
    }

    /// A subscriber holding up to `buffer` samples (at most the topic's `max_buffer`).
    pub fn subscriber<T: std::fmt::Debug + ZeroCopySend>(
        &self,
        topic: &str,
        buffer: usize,
    ) -> Result<Sub<T>> {
        let spec = spec_of(topic);
        self.pubsub::<T>(topic)?
            .subscriber_builder()
            .buffer_size(buffer.min(spec.max_buffer))
            .create()
            .map_err(|e| anyhow::anyhow!("subscriber on {topic}: {e}"))
    }

    fn event(
        &self,
        topic: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Svc>> {
        let name = self.topics.event(topic);
        let service_name =
            ServiceName::new(&name).map_err(|e| anyhow::anyhow!("service name {name}: {e:?}"))?;
        retry(&name, || {
            self.node
                .service_builder(&service_name)
                .event()
                .max_notifiers(4)
                .max_listeners(16)
                .max_nodes(32)
                .open_or_create()
        })
    }

    pub fn notifier(&self, topic: &str) -> Result<Notifier<Svc>> {
        self.event(topic)?
            .notifier_builder()
            .create()
            .with_context(|| format!("notifier on {topic}"))
    }

    pub fn listener(&self, topic: &str) -> Result<Listener<Svc>> {
        self.event(topic)?
            .listener_builder()
            .create()
            .with_context(|| format!("listener on {topic}"))
    }
}

/// Open or create, retrying for half a second while another process is creating it.
fn retry<F, E: std::fmt::Debug>(name: &str, mut open: impl FnMut() -> Result<F, E>) -> Result<F> {
    let mut last = None;
    for _ in 0..50 {
        match open() {
            Ok(f) => return Ok(f),
            Err(e) => last = Some(e),
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    Err(anyhow::anyhow!(
        "cannot open the iceoryx2 service {name}: {:?}",
        last.expect("tried")
    ))
}

/// Write `value` into a loaned sample and send it: the zero copy. Errors are counted by the
/// caller, never panicked on.
#[inline]
pub fn publish<T: std::fmt::Debug + ZeroCopySend + Copy>(p: &Pub<T>, value: T) -> bool {
    match p.loan_uninit() {
        Ok(s) => s.write_payload(value).send().is_ok(),
        Err(_) => false,
    }
}

/// Connect the subscribers that came since the last send and hand them the history
/// (iceoryx2 does this on a send; a publisher that does not send must call this).
pub fn refresh<T: std::fmt::Debug + ZeroCopySend>(p: &Pub<T>) {
    use iceoryx2::port::update_connections::UpdateConnections;
    let _ = p.update_connections();
}

/// Remove what dead processes of any vehicle left behind. Returns how many were cleaned.
pub fn cleanup_dead_nodes() -> usize {
    set_log_level(LogLevel::Error);
    let mut cleaned = 0;
    let _ = Node::<Svc>::list(super::ipc_root::config(), |state| {
        if let NodeState::Dead(view) = state {
            if view.try_remove_stale_resources().is_ok() {
                cleaned += 1;
            }
        }
        CallbackProgression::Continue
    });
    cleaned
}

/// Live nodes whose name starts with `prefix`, with their pids.
pub fn live_nodes(prefix: &str) -> Vec<(String, u32)> {
    use iceoryx2::node::NodeView;
    let mut out = Vec::new();
    let _ = Node::<Svc>::list(super::ipc_root::config(), |state| {
        if let NodeState::Alive(view) = &state {
            if let Some(d) = view.details() {
                let name = d.name().as_str().to_string();
                if name.starts_with(prefix) {
                    out.push((name, d.process_id().value() as u32));
                }
            }
        }
        CallbackProgression::Continue
    });
    out
}

/// Services whose name starts with `prefix` (for the no-leftovers check).
pub fn services_with_prefix(prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    let _ = Svc::list(super::ipc_root::config(), |d| {
        let name = d.static_details.name().as_str().to_string();
        if name.starts_with(prefix) {
            out.push(name);
        }
        CallbackProgression::Continue
    });
    out
}
