//! The wire format: a small versioned envelope around one payload, encoded with bincode 2
//! (standard configuration), then a fixed trailer that signs it (see [`crate::auth`]):
//!
//! ```text
//! body = bincode(Envelope)          format_version comes first
//! wire = body || key_id (8 bytes) || Ed25519 signature (64 bytes)
//! ```
//!
//! The format version comes first, so a decoder can tell an old or new sender from garbage;
//! the body's own length tells where the trailer starts, so a body without one (unsigned)
//! is told apart from a signed one without a flag a forger could flip.

use serde::{Deserialize, Serialize};

/// Bump on any change of [`Envelope`], [`Payload`] or the trailer. 2: `run_id`, the
/// signature trailer, roster and info payloads. 4: the vehicle payload. 5: its
/// `overridden` and `overridden_events` (someone else flying the vehicle).
pub const FORMAT_VERSION: u16 = 5;

/// The first bytes of the signer's public key: says which key signed, so a verifier can
/// tell "another key" from "a bad signature". Not a security property in itself.
pub const KEY_ID_LEN: usize = 8;
pub const SIGNATURE_LEN: usize = 64;
pub const TRAILER_LEN: usize = KEY_ID_LEN + SIGNATURE_LEN;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    pub format_version: u16,
    pub vehicle_id: String,
    /// The bridge's start time, ns since the Unix epoch: which run of the bridge sent this
    /// (the epoch of the monitor's replay rule: a later run resets it, an earlier is refused).
    pub run_id: u64,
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
    /// `auv/<id>/roster`: the services alive now (liveliness tokens cannot be signed).
    Roster {
        alive: Vec<String>,
    },
    /// The answer of the `auv/<id>/info` queryable.
    Info(Info),
    /// `auv/<id>/vehicle`, a vehicle run only (10 Hz): what the vehicle says of itself,
    /// as a ground station shows it first.
    Vehicle(VehicleView),
}

/// What ArduSub says of itself on a vehicle run (from `messages::VehicleStatus`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
pub struct VehicleView {
    /// A vehicle has been heard; before, the rest says nothing.
    pub heard: bool,
    pub armed: bool,
    /// ArduSub's mode by name ("" before a heartbeat).
    pub mode: String,
    /// ArduSub's heartbeat says a failsafe is on.
    pub failsafe: bool,
    /// Our commands are flying the vehicle (armed, in the mode we set).
    pub commanded: bool,
    /// We stopped commanding for good: a pilot took the vehicle.
    pub given_up: bool,
    /// The age of ArduSub's last heartbeat and of the state at this tick (ms; none: never).
    pub heartbeat_age_ms: Option<f64>,
    pub state_age_ms: Option<f64>,
    /// The rate of each stream over the last second (Hz), by MAVLink message name.
    pub rates_hz: Vec<(String, f64)>,
    /// `SYS_STATUS`: volts and percent remaining (none: unknown).
    pub battery_v: Option<f64>,
    pub battery_pct: Option<i32>,
    /// The vehicle reports a depth sensor; where the depth flown on comes from.
    pub depth_sensor: bool,
    pub depth_source: String,
    /// `ATTITUDE`s refused as absurd (never flown on).
    pub state_refused: u64,
    /// ArduSub's motor outputs, read back, are not what we command: someone else is
    /// flying the vehicle; and how many times so far.
    pub overridden: bool,
    pub overridden_events: u64,
}

impl VehicleView {
    pub fn of(s: &auv_shared::messages::VehicleStatus) -> Self {
        use auv_shared::messages::{depth_source, vehicle_flags as f, VEHICLE_STREAMS};
        let ms = |us: u64| (us != u64::MAX).then_some(us as f64 / 1e3);
        Self {
            heard: s.flags & f::HEARD != 0,
            armed: s.flags & f::ARMED != 0,
            mode: s.mode_name().to_string(),
            failsafe: s.flags & f::FAILSAFE != 0,
            commanded: s.flags & f::HEARD != 0 && s.flags & f::NOT_COMMANDED == 0,
            given_up: s.flags & f::GIVEN_UP != 0,
            heartbeat_age_ms: ms(s.heartbeat_age_us),
            state_age_ms: ms(s.state_age_us),
            rates_hz: VEHICLE_STREAMS
                .iter()
                .zip(s.rate_hz)
                .map(|(n, r)| (n.to_string(), f64::from(r)))
                .collect(),
            battery_v: (s.battery_mv != 0).then_some(f64::from(s.battery_mv) / 1e3),
            battery_pct: (s.battery_pct >= 0).then_some(s.battery_pct),
            depth_sensor: s.flags & f::DEPTH_SENSOR != 0,
            depth_source: depth_source::name(s.depth_source).to_string(),
            state_refused: s.state_refused,
            overridden: s.flags & f::OVERRIDDEN != 0,
            overridden_events: u64::from(s.overridden_events),
        }
    }
}

/// What the `auv/<id>/info` queryable answers.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Info {
    pub vehicle_id: String,
    pub scenario: String,
    pub software_version: String,
    pub format_version: u16,
    /// Wall-clock time of tick 0, ns since the Unix epoch (null until the run starts).
    pub start_time_unix_ns: Option<u64>,
    pub tick_rate_hz: f64,
    /// The bridge's Ed25519 public key, hex (what `auv keygen` wrote to `<vehicle>.pub`,
    /// or an ephemeral key nobody can trust).
    pub public_key: String,
    /// The run's planned length (s): its progress is `tick / tick_rate_hz / duration_s`.
    pub duration_s: f64,
    /// `[actuator] model`: `box` or `heavy-t200`.
    pub actuator: String,
    /// The box `|tau_i| <= tau_max_i` (N, N m); none for the unlimited model and the Heavy.
    pub tau_max: Option<[f64; 6]>,
    /// The Heavy's thrust limits per thruster, `[forward, reverse]` (N, both positive).
    pub thrust_limits: Option<[f64; 2]>,
}

impl Payload {
    pub fn topic(&self) -> &'static str {
        match self {
            Payload::State { .. } => "state",
            Payload::Command { .. } => "command",
            Payload::Disturbance { .. } => "disturbance",
            Payload::Telemetry { .. } => "telemetry",
            Payload::Health { .. } => "health",
            Payload::Roster { .. } => "roster",
            Payload::Info(_) => "info",
            Payload::Vehicle(_) => "vehicle",
        }
    }
}

#[derive(Debug, Clone, thiserror::Error, PartialEq)]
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

/// The unsigned body (what [`crate::auth::Signer::sign`] appends a trailer to).
pub fn encode(e: &Envelope) -> Vec<u8> {
    bincode::serde::encode_to_vec(e, config()).expect("an envelope always encodes")
}

/// Append the body to `out` (a buffer reused by the caller: no allocation once it is big
/// enough).
pub fn encode_into(e: &Envelope, out: &mut Vec<u8>) {
    bincode::serde::encode_into_std_write(e, out, config()).expect("an envelope always encodes");
}

/// One sample's bytes, split: the envelope, its body, and the trailer if there is one.
#[derive(Debug)]
pub struct Parts<'a> {
    pub env: Envelope,
    pub body: &'a [u8],
    pub trailer: Option<(&'a [u8], &'a [u8])>,
}

/// Decode bytes from the network into their parts: never panics, whatever they are.
pub fn decode_parts(bytes: &[u8]) -> Result<Parts<'_>, DecodeError> {
    let (version, _): (u16, usize) = bincode::decode_from_slice(bytes, config())
        .map_err(|e| DecodeError::Garbage(e.to_string()))?;
    if version != FORMAT_VERSION {
        return Err(DecodeError::Version(version));
    }
    let (env, used): (Envelope, usize) = bincode::serde::decode_from_slice(bytes, config())
        .map_err(|e| DecodeError::Garbage(e.to_string()))?;
    let (body, rest) = bytes.split_at(used);
    let trailer = match rest.len() {
        0 => None,
        TRAILER_LEN => Some(rest.split_at(KEY_ID_LEN)),
        n => return Err(DecodeError::Garbage(format!("{n} trailing bytes"))),
    };
    Ok(Parts { env, body, trailer })
}

/// Decode without verifying (a monitor without `--trust`): signed or not, as long as it
/// is well formed.
pub fn decode(bytes: &[u8]) -> Result<Envelope, DecodeError> {
    decode_parts(bytes).map(|p| p.env)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Envelope {
        Envelope {
            format_version: FORMAT_VERSION,
            vehicle_id: "rov1".into(),
            run_id: 5,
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
        let mut buf = vec![9, 9];
        encode_into(&sample(), &mut buf);
        assert_eq!(&buf[2..], &encode(&sample())[..]);
    }

    #[test]
    fn a_trailer_is_split_off_and_other_lengths_are_garbage() {
        let mut b = encode(&sample());
        let n = b.len();
        assert!(decode_parts(&b).unwrap().trailer.is_none());
        b.extend_from_slice(&[7u8; TRAILER_LEN]);
        let p = decode_parts(&b).unwrap();
        assert_eq!(p.body.len(), n);
        let (id, sig) = p.trailer.unwrap();
        assert_eq!((id.len(), sig.len()), (KEY_ID_LEN, SIGNATURE_LEN));
        b.push(0);
        assert!(matches!(decode_parts(&b), Err(DecodeError::Garbage(_))));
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
