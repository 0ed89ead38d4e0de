//! The network side of the stack, read-only by construction.
//!
//! - [`envelope`]: the versioned wire format (serde + bincode 2, signature trailer).
//! - [`auth`]: Ed25519 signing (bridge) and verification with the replay rule (monitor).
//! - [`fresh`]: the monitor's challenge, which proves a vehicle live (not a recording);
//!   [`challenge`]: its queries.
//! - [`keyfile`]: the key files of `auv keygen`.
//! - [`options`]: the bridge's options, checked before anything starts.
//! - [`keys`]: the Zenoh key expressions, `auv/<vehicle_id>/...`.
//! - [`rate`]: per-topic forwarding rates.
//! - [`zconfig`]: Zenoh configuration from `deploy/zenoh/*.json5` with command-line overrides.
//! - [`service`]: the bridge process (iceoryx2 in, Zenoh out, liveliness, info queryable).
//! - [`monitor`]: the remote side (`auv monitor`, and the feed of `auv dashboard`).
//! - [`tui`]: `auv monitor`'s terminal dashboard (the browser one is the `auv-dashboard` crate).
//! - [`ros2`]: the ROS 2 gateway (rmw_zenoh), a mode of the bridge.
//!
//! Nothing that arrives over Zenoh can change what the vehicle does: the bridge declares no
//! subscriber, and its one queryable only answers with static run information.

pub mod auth;
pub mod challenge;
pub mod envelope;
pub mod fresh;
pub mod keyfile;
pub mod keys;
pub mod monitor;
pub mod options;
pub mod rate;
pub mod rejection;
pub mod ros2;
pub mod service;
pub mod tui;
pub mod zconfig;

/// Re-exported for tools and tests that speak to the bridge.
pub use zenoh;

/// The wall clock in Unix nanoseconds (what envelopes, stamps and attachments carry).
pub(crate) fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// `zenoh::Error` is a boxed error that `?` cannot convert into anyhow. Its message names
/// the source lines it came from (" at /.../file.rs:61."): cut, so a user reads one line.
pub(crate) fn zerr(e: zenoh::Error) -> anyhow::Error {
    anyhow::anyhow!("zenoh: {}", without_locations(&e.to_string()))
}

pub(crate) fn without_locations(msg: &str) -> String {
    let mut out = String::new();
    let mut rest = msg;
    while let Some(i) = rest.find(" at /") {
        out.push_str(&rest[..i]);
        let tail = &rest[i..];
        // Up to the end of ".rs:<line>" and a following '.'.
        match tail.find(".rs:") {
            Some(j) => {
                let after = &tail[j + 4..];
                let digits = after.chars().take_while(char::is_ascii_digit).count();
                let mut k = j + 4 + digits;
                if tail[k..].starts_with('.') {
                    k += 1;
                }
                rest = &tail[k..];
            }
            None => {
                rest = tail;
                break;
            }
        }
    }
    out.push_str(rest);
    out.trim_end().to_string()
}

#[cfg(test)]
mod tests {
    #[test]
    fn zenoh_messages_lose_their_source_locations() {
        let m = "Can not bind tcp/127.0.0.1:1: [127.0.0.1:1: Address already in use (os error 98) at /r/zenoh-link-commons/src/tcp.rs:61.] at /r/unicast.rs:338.";
        assert_eq!(
            super::without_locations(m),
            "Can not bind tcp/127.0.0.1:1: [127.0.0.1:1: Address already in use (os error 98)]"
        );
        assert_eq!(super::without_locations("plain"), "plain");
    }
}
