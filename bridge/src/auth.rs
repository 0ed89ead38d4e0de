//! Authenticity of what the bridge publishes: an Ed25519 signature over the Zenoh key
//! expression and the envelope body, checked by a monitor that trusts the vehicle's public
//! key, and a replay rule.
//!
//! Signed message: `"auv-envelope-v2\0" || key expression || "\0" || body`. The key
//! expression is in it so a sample cannot be moved to another key (a `command` sample
//! replayed as `state`, or one vehicle's sample under another's key); key expressions
//! cannot hold a NUL, so the split is unambiguous.
//!
//! Replay rule (per monitor, per key expression): within one run of the bridge (`run_id`,
//! its start time) `(tick, timestamp_ns)` must increase strictly; a sample of an earlier
//! run than the latest seen (in a sample or a signed `info` reply) is refused; a later run
//! starts afresh. A copy of a real sample is therefore refused, and so is any older one.

use std::collections::HashMap;

use ed25519_dalek::{Signature, Signer as _};
/// Re-exported for tools and tests that sign or verify.
pub use ed25519_dalek::{SigningKey, VerifyingKey};

use crate::envelope::{decode_parts, DecodeError, Envelope, KEY_ID_LEN, TRAILER_LEN};

const CONTEXT: &[u8] = b"auv-envelope-v2\0";

pub fn key_id(key: &VerifyingKey) -> [u8; KEY_ID_LEN] {
    let mut id = [0u8; KEY_ID_LEN];
    id.copy_from_slice(&key.as_bytes()[..KEY_ID_LEN]);
    id
}

pub fn key_id_hex(key: &VerifyingKey) -> String {
    hex::encode(key_id(key))
}

/// The signed message in `scratch` (reused: no allocation once it is big enough).
fn message<'a>(scratch: &'a mut Vec<u8>, key_expr: &str, body: &[u8]) -> &'a [u8] {
    scratch.clear();
    scratch.extend_from_slice(CONTEXT);
    scratch.extend_from_slice(key_expr.as_bytes());
    scratch.push(0);
    scratch.extend_from_slice(body);
    scratch
}

/// The bridge's side: appends key id and signature to encoded bodies.
#[derive(Clone)]
pub struct Signer {
    key: SigningKey,
    id: [u8; KEY_ID_LEN],
    scratch: Vec<u8>,
}

impl Signer {
    pub fn new(key: SigningKey) -> Self {
        let id = key_id(&key.verifying_key());
        Self {
            key,
            id,
            scratch: Vec::with_capacity(1024),
        }
    }

    pub fn public(&self) -> VerifyingKey {
        self.key.verifying_key()
    }

    /// Sign `bytes` (one envelope body) as published under `key_expr`: appends the
    /// trailer. No allocation if `bytes` has room for [`TRAILER_LEN`] more.
    pub fn sign(&mut self, key_expr: &str, bytes: &mut Vec<u8>) {
        let sig = self.key.sign(message(&mut self.scratch, key_expr, bytes));
        bytes.extend_from_slice(&self.id);
        bytes.extend_from_slice(&sig.to_bytes());
    }

    /// Encode and sign one envelope into a new buffer of exactly the right size.
    pub fn seal(&mut self, key_expr: &str, env: &Envelope) -> Vec<u8> {
        let mut body = Vec::new();
        crate::envelope::encode_into(env, &mut body);
        let mut out = Vec::with_capacity(body.len() + TRAILER_LEN);
        out.extend_from_slice(&body);
        self.sign(key_expr, &mut out);
        out
    }
}

/// Why a sample was refused. [`Rejection::kind`] names the class for counting.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    #[error("{0}")]
    Decode(DecodeError),
    #[error("unsigned")]
    Unsigned,
    #[error("signed by another key (key id {0})")]
    WrongKey(String),
    #[error("bad signature")]
    BadSignature,
    #[error("vehicle id {0:?} under the key of another vehicle")]
    WrongVehicle(String),
    #[error("replayed or out of order: {0}")]
    Replayed(String),
}

impl Rejection {
    pub fn kind(&self) -> &'static str {
        match self {
            Rejection::Decode(_) => "undecodable",
            Rejection::Unsigned => "unsigned",
            Rejection::WrongKey(_) => "wrong key",
            Rejection::BadSignature => "bad signature",
            Rejection::WrongVehicle(_) => "wrong vehicle",
            Rejection::Replayed(_) => "replayed",
        }
    }
}

/// The monitor's side for one vehicle: signature and key, then the replay rule.
pub struct Verifier {
    vehicle: String,
    key: VerifyingKey,
    id: [u8; KEY_ID_LEN],
    scratch: Vec<u8>,
    fresh: Freshness,
}

impl Verifier {
    pub fn new(vehicle: &str, key: VerifyingKey) -> Self {
        Self {
            vehicle: vehicle.to_string(),
            id: key_id(&key),
            key,
            scratch: Vec::with_capacity(1024),
            fresh: Freshness::default(),
        }
    }

    pub fn vehicle(&self) -> &str {
        &self.vehicle
    }

    /// Signature, key and vehicle only (no replay rule): what `info` replies and a
    /// listing need.
    pub fn authentic(&mut self, key_expr: &str, bytes: &[u8]) -> Result<Envelope, Rejection> {
        let p = decode_parts(bytes).map_err(Rejection::Decode)?;
        let Some((id, sig)) = p.trailer else {
            return Err(Rejection::Unsigned);
        };
        if id != self.id {
            return Err(Rejection::WrongKey(hex::encode(id)));
        }
        let sig = Signature::from_slice(sig).map_err(|_| Rejection::BadSignature)?;
        self.key
            .verify_strict(message(&mut self.scratch, key_expr, p.body), &sig)
            .map_err(|_| Rejection::BadSignature)?;
        if p.env.vehicle_id != self.vehicle
            || crate::keys::vehicle_of(key_expr) != Some(self.vehicle.as_str())
        {
            return Err(Rejection::WrongVehicle(p.env.vehicle_id));
        }
        Ok(p.env)
    }

    /// A sample: authentic and fresh.
    pub fn verify(&mut self, key_expr: &str, bytes: &[u8]) -> Result<Envelope, Rejection> {
        let env = self.authentic(key_expr, bytes)?;
        self.fresh.check(key_expr, &env)?;
        Ok(env)
    }

    /// A signed `info` reply: authentic, of this run or a later one (it moves the run on).
    pub fn verify_info(&mut self, key_expr: &str, bytes: &[u8]) -> Result<Envelope, Rejection> {
        let env = self.authentic(key_expr, bytes)?;
        self.fresh.run(env.run_id)?;
        Ok(env)
    }
}

/// The replay rule's memory (see the module doc).
#[derive(Default)]
pub struct Freshness {
    run: u64,
    last: HashMap<String, (u64, u64)>,
}

impl Freshness {
    fn run(&mut self, run: u64) -> Result<(), Rejection> {
        if run < self.run {
            return Err(Rejection::Replayed(format!(
                "run {run}, earlier than the run {} seen",
                self.run
            )));
        }
        if run > self.run {
            self.run = run;
            self.last.clear();
        }
        Ok(())
    }

    pub fn check(&mut self, key_expr: &str, env: &Envelope) -> Result<(), Rejection> {
        self.run(env.run_id)?;
        let now = (env.tick, env.timestamp_ns);
        match self.last.get_mut(key_expr) {
            Some(last) if now <= *last => Err(Rejection::Replayed(format!(
                "tick {} at {} ns after tick {} at {} ns",
                now.0, now.1, last.0, last.1
            ))),
            Some(last) => {
                *last = now;
                Ok(())
            }
            None => {
                self.last.insert(key_expr.to_string(), now);
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::{encode, Payload, FORMAT_VERSION};

    fn key(seed: u8) -> SigningKey {
        SigningKey::from_bytes(&[seed; 32])
    }

    fn env(tick: u64, ts: u64, run: u64) -> Envelope {
        Envelope {
            format_version: FORMAT_VERSION,
            vehicle_id: "rov1".into(),
            run_id: run,
            tick,
            timestamp_ns: ts,
            payload: Payload::State {
                eta: [0.5; 6],
                nu: [0.0; 6],
                status: 0,
                input_status: 0,
                source_ns: 0,
            },
        }
    }

    const STATE: &str = "auv/rov1/state";

    #[test]
    fn a_good_sample_verifies_and_its_copy_is_a_replay() {
        let mut s = Signer::new(key(1));
        let mut v = Verifier::new("rov1", s.public());
        let b = s.seal(STATE, &env(20, 100, 1));
        assert_eq!(v.verify(STATE, &b).unwrap(), env(20, 100, 1));
        assert_eq!(v.verify(STATE, &b).unwrap_err().kind(), "replayed");
        let older = s.seal(STATE, &env(19, 99, 1));
        assert_eq!(v.verify(STATE, &older).unwrap_err().kind(), "replayed");
        assert!(v.verify(STATE, &s.seal(STATE, &env(40, 101, 1))).is_ok());
        // Same tick, later time (a health or roster sample): fresh.
        assert!(v.verify(STATE, &s.seal(STATE, &env(40, 102, 1))).is_ok());
        // Other keys have their own order.
        let cmd = "auv/rov1/command";
        assert!(v.verify(cmd, &s.seal(cmd, &env(1, 1, 1))).is_ok());
    }

    #[test]
    fn a_new_run_starts_afresh_and_an_old_run_is_refused() {
        let mut s = Signer::new(key(1));
        let mut v = Verifier::new("rov1", s.public());
        let old = s.seal(STATE, &env(500, 500, 1));
        assert!(v.verify(STATE, &old).is_ok());
        assert!(v.verify(STATE, &s.seal(STATE, &env(0, 1, 2))).is_ok());
        assert_eq!(v.verify(STATE, &old).unwrap_err().kind(), "replayed");
        // A signed info of a later run moves the floor too.
        let info = "auv/rov1/info";
        assert!(v.verify_info(info, &s.seal(info, &env(0, 0, 3))).is_ok());
        let run2 = s.seal(STATE, &env(20, 2, 2));
        assert_eq!(v.verify(STATE, &run2).unwrap_err().kind(), "replayed");
    }

    #[test]
    fn tampering_wrong_keys_and_unsigned_are_refused() {
        let mut s = Signer::new(key(1));
        let mut v = Verifier::new("rov1", s.public());
        let good = s.seal(STATE, &env(20, 100, 1));
        // A payload byte changed (the last byte of the body: inside source_ns).
        let mut bad = good.clone();
        let body_end = good.len() - TRAILER_LEN;
        bad[body_end - 1] ^= 1;
        assert_eq!(
            v.authentic(STATE, &bad).unwrap_err(),
            Rejection::BadSignature
        );
        // A changed eta, re-encoded, with the old trailer.
        let mut e = env(20, 100, 1);
        if let Payload::State { eta, .. } = &mut e.payload {
            eta[0] = 99.0;
        }
        let mut forged = encode(&e);
        forged.extend_from_slice(&good[body_end..]);
        assert_eq!(
            v.authentic(STATE, &forged).unwrap_err(),
            Rejection::BadSignature
        );
        // The same bytes under another key expression.
        assert_eq!(
            v.authentic("auv/rov1/command", &good).unwrap_err(),
            Rejection::BadSignature
        );
        // Signed by another key: its own id, or ours with its signature.
        let mut other = Signer::new(key(2));
        let theirs = other.seal(STATE, &env(21, 101, 1));
        assert_eq!(v.authentic(STATE, &theirs).unwrap_err().kind(), "wrong key");
        let mut spoofed_id = theirs.clone();
        let n = spoofed_id.len();
        spoofed_id[n - TRAILER_LEN..n - 64].copy_from_slice(&key_id(&s.public()));
        assert_eq!(
            v.authentic(STATE, &spoofed_id).unwrap_err(),
            Rejection::BadSignature
        );
        // Unsigned, and a signature cut short.
        assert_eq!(
            v.authentic(STATE, &encode(&env(22, 102, 1))).unwrap_err(),
            Rejection::Unsigned
        );
        assert_eq!(
            v.authentic(STATE, &good[..n - 1]).unwrap_err().kind(),
            "undecodable"
        );
        // A sample of another vehicle, signed with our key: the vehicle id is checked.
        let mut e = env(23, 103, 1);
        e.vehicle_id = "rov2".into();
        let b = s.seal("auv/rov2/state", &e);
        assert_eq!(
            v.authentic("auv/rov2/state", &b).unwrap_err().kind(),
            "wrong vehicle"
        );
        // Nothing of that moved the replay state: the good one is still fresh.
        assert!(v.verify(STATE, &good).is_ok());
    }

    #[test]
    fn signing_appends_without_reallocating() {
        let mut s = Signer::new(key(1));
        let body = encode(&env(1, 1, 1));
        let mut b = Vec::with_capacity(body.len() + TRAILER_LEN);
        b.extend_from_slice(&body);
        let p = b.as_ptr();
        s.sign(STATE, &mut b);
        assert_eq!((b.as_ptr(), b.len()), (p, body.len() + TRAILER_LEN));
    }
}
