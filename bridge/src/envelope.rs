//! The wire format: a small versioned envelope around one payload, encoded with bincode 2
//! (standard configuration). The format version comes first, so a decoder can tell an
//! old or new sender from garbage.

use serde::{Deserialize, Serialize};

/// Bump on any change of [`Envelope`] or [`Payload`].
pub const FORMAT_VERSION: u16 = 1;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    pub format_version: u16,
    pub vehicle_id: String,
    pub tick: u64,
    /// Wall-clock time of the bridging, ns since the Unix epoch.
    pub timestamp_ns: u64,
    pub payload: Payload,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
/// Externally tagged (bincode cannot read internally tagged enums): in JSON,
/// `{"state": {...}}`.
#[serde(rename_all = "snake_case")]
pub enum Payload {
    State {
        eta: [f64; 6],
        nu: [f64; 6],
        status: u32,
        input_status: u32,
        /// CLOCK_MONOTONIC time of the plant's iceoryx2 publish (ns): latency on one host.
        source_ns: u64,
    },
    Command {
        tau: [f64; 6],
        status: u32,
    },
    Disturbance {
        wrench: [f64; 6],
    },
    Telemetry {
        eta_ref: [f64; 6],
        e: [f64; 6],
        s: [f64; 6],
        s_pid: [f64; 6],
        u_r: [f64; 6],
        saturated: bool,
    },
    Health {
        service: String,
        phase: u32,
        status: u32,
        ticks: u64,
        deadline_misses: u64,
        lateness_p50_us: f64,
        lateness_p99_us: f64,
        lateness_max_us: f64,
        /// Ticks per second over the last heartbeat interval.
        tick_rate_hz: f64,
    },
}

impl Payload {
    pub fn topic(&self) -> &'static str {
        match self {
            Payload::State { .. } => "state",
            Payload::Command { .. } => "command",
            Payload::Disturbance { .. } => "disturbance",
            Payload::Telemetry { .. } => "telemetry",
            Payload::Health { .. } => "health",
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DecodeError {
    #[error("payload does not decode: {0}")]
    Garbage(String),
    #[error("format version {0}, this build reads {FORMAT_VERSION}")]
    Version(u16),
}

/// The largest envelope decoded. Without a limit, a length prefix from the network could
/// make the decoder try to allocate gigabytes before it reads a byte of data.
pub const MAX_ENVELOPE_BYTES: usize = 64 * 1024;

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_ENVELOPE_BYTES>()
}

pub fn encode(e: &Envelope) -> Vec<u8> {
    bincode::serde::encode_to_vec(e, config()).expect("an envelope always encodes")
}

/// Decode bytes from the network: never panics, whatever they are.
pub fn decode(bytes: &[u8]) -> Result<Envelope, DecodeError> {
    let (version, _): (u16, usize) = bincode::decode_from_slice(bytes, config())
        .map_err(|e| DecodeError::Garbage(e.to_string()))?;
    if version != FORMAT_VERSION {
        return Err(DecodeError::Version(version));
    }
    let (env, used): (Envelope, usize) = bincode::serde::decode_from_slice(bytes, config())
        .map_err(|e| DecodeError::Garbage(e.to_string()))?;
    if used != bytes.len() {
        return Err(DecodeError::Garbage(format!(
            "{} trailing bytes",
            bytes.len() - used
        )));
    }
    Ok(env)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Envelope {
        Envelope {
            format_version: FORMAT_VERSION,
            vehicle_id: "rov1".into(),
            tick: 42,
            timestamp_ns: 1,
            payload: Payload::State {
                eta: [1.0; 6],
                nu: [2.0; 6],
                status: 0,
                input_status: 0,
                source_ns: 3,
            },
        }
    }

    #[test]
    fn round_trip() {
        assert_eq!(decode(&encode(&sample())).unwrap(), sample());
    }

    #[test]
    fn garbage_wrong_versions_and_truncation_are_errors() {
        let mut e = sample();
        e.format_version = 7;
        assert_eq!(decode(&encode(&e)), Err(DecodeError::Version(7)));
        let good = encode(&sample());
        assert!(matches!(
            decode(&good[..good.len() - 3]),
            Err(DecodeError::Garbage(_))
        ));
        assert!(matches!(decode(b""), Err(DecodeError::Garbage(_))));
        let mut trailing = good.clone();
        trailing.push(0);
        assert!(decode(&trailing).is_err());
        // A length prefix claiming 2^60 bytes for vehicle_id: refused, not allocated.
        let mut huge = vec![FORMAT_VERSION as u8, 0xfd];
        huge.extend_from_slice(&(1u64 << 60).to_le_bytes());
        assert!(matches!(decode(&huge), Err(DecodeError::Garbage(_))));
        let mut huge = vec![FORMAT_VERSION as u8, 0xfc];
        huge.extend_from_slice(&(1u32 << 30).to_le_bytes());
        huge.extend_from_slice(&[0u8; 64]);
        assert!(matches!(decode(&huge), Err(DecodeError::Garbage(_))));
        // Any byte string: an error or an envelope, never a panic.
        let mut x: u64 = 0x9e3779b97f4a7c15;
        for len in 0..400 {
            let bytes: Vec<u8> = (0..len)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    x as u8
                })
                .collect();
            let _ = decode(&bytes);
        }
    }
}
