//! The network side of the stack, read-only by construction.
//!
//! - [`envelope`]: the versioned wire format (serde + bincode 2, signature trailer).
//! - [`auth`]: Ed25519 signing (bridge) and verification with the replay rule (monitor).
//! - [`keyfile`]: the key files of `auv keygen`.
//! - [`options`]: the bridge's options, checked before anything starts.
//! - [`keys`]: the Zenoh key expressions, `auv/<vehicle_id>/...`.
//! - [`rate`]: per-topic forwarding rates.
//! - [`zconfig`]: Zenoh configuration from `deploy/zenoh/*.json5` with command-line overrides.
//! - [`service`]: the bridge process (iceoryx2 in, Zenoh out, liveliness, info queryable).
//! - [`monitor`]: the remote side (`auv monitor`).
//!
//! Nothing that arrives over Zenoh can change what the vehicle does: the bridge declares no
//! subscriber, and its one queryable only answers with static run information.

pub mod auth;
pub mod dashboard;
pub mod envelope;
pub mod keyfile;
pub mod keys;
pub mod monitor;
pub mod options;
pub mod rate;
pub mod service;
pub mod zconfig;

/// Re-exported for tools and tests that speak to the bridge.
pub use zenoh;

/// `zenoh::Error` is a boxed error that `?` cannot convert into anyhow.
pub(crate) fn zerr(e: zenoh::Error) -> anyhow::Error {
    anyhow::anyhow!("zenoh: {e}")
}
