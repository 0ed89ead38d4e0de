//! Authenticity of what the bridge publishes: an Ed25519 signature over the Zenoh key
//! expression and the envelope body, checked by a monitor that trusts the vehicle's public
//! key, and a replay rule.
//!
//! Signed message: `"auv-envelope-v2\0" || key expression || "\0" || body`. The key
//! expression is in it so a sample cannot be moved to another key (a `command` sample
//! replayed as `state`, or one vehicle's sample under another's key); key expressions
//! cannot hold a NUL, so the split is unambiguous.
//!
//! An answer to a monitor's challenge (an `info` reply to a query with a nonce, see
//! [`crate::fresh`]) is signed over `"auv-challenge-v1\0" || key expression || "\0" ||
//! nonce || body`: another context, so no sample's signature answers a challenge, and the
//! nonce, so no recorded answer does.
//!
//! Replay rule (per monitor): a sample is shown only if it is of the run the vehicle has
//! proven live by answering our nonce ([`crate::fresh::Proof`]), and, per key expression,
//! `(tick, timestamp_ns)` increases strictly within that run. A copy of a real sample is
//! therefore refused, and so is any older one, and any sample of another run.

use std::collections::HashMap;

use ed25519_dalek::{Signature, Signer as _};
/// Re-exported for tools and tests that sign or verify.
pub use ed25519_dalek::{SigningKey, VerifyingKey};

use crate::envelope::{decode_parts, Envelope, KEY_ID_LEN, TRAILER_LEN};
use crate::fresh::{Nonce, Proof};
pub use crate::rejection::Rejection;

const CONTEXT: &[u8] = b"auv-envelope-v2\0";
const CHALLENGE_CONTEXT: &[u8] = b"auv-challenge-v1\0";

pub fn key_id(key: &VerifyingKey) -> [u8; KEY_ID_LEN] {
    let mut id = [0u8; KEY_ID_LEN];
    id.copy_from_slice(&key.as_bytes()[..KEY_ID_LEN]);
    id
}

pub fn key_id_hex(key: &VerifyingKey) -> String {
    hex::encode(key_id(key))
}

/// The signed message in `scratch` (reused: no allocation once it is big enough): of a
/// sample, or with a nonce of an answer to a challenge.
fn message<'a>(
    scratch: &'a mut Vec<u8>,
    key_expr: &str,
    nonce: Option<&Nonce>,
    body: &[u8],
) -> &'a [u8] {
    scratch.clear();
    scratch.extend_from_slice(if nonce.is_some() {
        CHALLENGE_CONTEXT
    } else {
        CONTEXT
    });
    scratch.extend_from_slice(key_expr.as_bytes());
    scratch.push(0);
    if let Some(n) = nonce {
        scratch.extend_from_slice(n);
    }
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
        self.sign_with(key_expr, None, bytes)
    }

    fn sign_with(&mut self, key_expr: &str, nonce: Option<&Nonce>, bytes: &mut Vec<u8>) {
        let sig = self
            .key
            .sign(message(&mut self.scratch, key_expr, nonce, bytes));
        bytes.extend_from_slice(&self.id);
        bytes.extend_from_slice(&sig.to_bytes());
    }

    /// Encode and sign one envelope into a new buffer of exactly the right size.
    pub fn seal(&mut self, key_expr: &str, env: &Envelope) -> Vec<u8> {
        self.seal_with(key_expr, None, env)
    }

    /// Encode and sign an answer to the challenge `nonce` (see the module doc).
    pub fn seal_challenge(&mut self, key_expr: &str, nonce: &Nonce, env: &Envelope) -> Vec<u8> {
        self.seal_with(key_expr, Some(nonce), env)
    }

    fn seal_with(&mut self, key_expr: &str, nonce: Option<&Nonce>, env: &Envelope) -> Vec<u8> {
        let mut body = Vec::new();
        crate::envelope::encode_into(env, &mut body);
        let mut out = Vec::with_capacity(body.len() + TRAILER_LEN);
        out.extend_from_slice(&body);
        self.sign_with(key_expr, nonce, &mut out);
        out
    }
}

/// The monitor's side for one vehicle: signature and key, then the replay rule.
pub struct Verifier {
    vehicle: String,
    key: VerifyingKey,
    id: [u8; KEY_ID_LEN],
    scratch: Vec<u8>,
    fresh: Freshness,
    proof: Proof,
}

impl Verifier {
    pub fn new(vehicle: &str, key: VerifyingKey) -> Self {
        Self {
            vehicle: vehicle.to_string(),
            id: key_id(&key),
            key,
            scratch: Vec::with_capacity(1024),
            fresh: Freshness::default(),
            proof: Proof::default(),
        }
    }

    pub fn vehicle(&self) -> &str {
        &self.vehicle
    }

    /// Signature, key and vehicle only (no replay rule): what `info` replies and a
    /// listing need.
    pub fn authentic(&mut self, key_expr: &str, bytes: &[u8]) -> Result<Envelope, Rejection> {
        self.authentic_with(key_expr, None, bytes)
    }

    fn authentic_with(
        &mut self,
        key_expr: &str,
        nonce: Option<&Nonce>,
        bytes: &[u8],
    ) -> Result<Envelope, Rejection> {
        let p = decode_parts(bytes).map_err(Rejection::Decode)?;
        let Some((id, sig)) = p.trailer else {
            return Err(Rejection::Unsigned);
        };
        if id != self.id {
            return Err(Rejection::WrongKey(hex::encode(id)));
        }
        let sig = Signature::from_slice(sig).map_err(|_| Rejection::BadSignature)?;
        self.key
            .verify_strict(message(&mut self.scratch, key_expr, nonce, p.body), &sig)
            .map_err(|_| Rejection::BadSignature)?;
        if p.env.vehicle_id != self.vehicle
            || crate::keys::vehicle_of(key_expr) != Some(self.vehicle.as_str())
        {
            return Err(Rejection::WrongVehicle(p.env.vehicle_id));
        }
        Ok(p.env)
    }

    /// A sample: authentic, of the run proven live, and in order.
    pub fn verify(&mut self, key_expr: &str, bytes: &[u8]) -> Result<Envelope, Rejection> {
        let env = self.authentic(key_expr, bytes)?;
        self.proof.admits(&env, std::time::Instant::now())?;
        self.fresh.check(key_expr, &env)?;
        Ok(env)
    }

    /// An answer to our challenge `nonce`, sent at `sent_at`: authentic over the nonce.
    /// It proves its run live (see [`crate::fresh`]).
    pub fn verify_answer(
        &mut self,
        key_expr: &str,
        nonce: &Nonce,
        sent_at: std::time::Instant,
        bytes: &[u8],
    ) -> Result<Envelope, Rejection> {
        let env = self.authentic_with(key_expr, Some(nonce), bytes)?;
        self.proof.answered(&env, sent_at);
        Ok(env)
    }

    /// Whether the vehicle has answered a challenge recently enough to show its samples.
    pub fn is_fresh(&self) -> bool {
        self.proof.is_fresh(std::time::Instant::now())
    }
}

/// The order rule's memory (see the module doc): per key, the latest sample of the run.
#[derive(Default)]
pub struct Freshness {
    run: u64,
    last: HashMap<String, (u64, u64)>,
}

impl Freshness {
    /// `env` is of the run proven live: another run than the last starts afresh.
    pub fn check(&mut self, key_expr: &str, env: &Envelope) -> Result<(), Rejection> {
        if env.run_id != self.run {
            self.run = env.run_id;
            self.last.clear();
        }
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

    const INFO: &str = "auv/rov1/info";

    /// The vehicle answers the verifier's challenge for run `run` at vehicle time `ts`.
    fn prove(v: &mut Verifier, s: &mut Signer, run: u64, ts: u64) {
        let n = crate::fresh::nonce();
        let answer = s.seal_challenge(INFO, &n, &env(0, ts, run));
        v.verify_answer(INFO, &n, std::time::Instant::now(), &answer)
            .unwrap();
    }

    #[test]
    fn a_good_sample_verifies_and_its_copy_is_a_replay() {
        let mut s = Signer::new(key(1));
        let mut v = Verifier::new("rov1", s.public());
        let b = s.seal(STATE, &env(20, 100, 1));
        assert_eq!(v.verify(STATE, &b).unwrap_err().kind(), "unproven");
        prove(&mut v, &mut s, 1, 100);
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
    fn only_the_run_proven_live_is_shown() {
        let mut s = Signer::new(key(1));
        let mut v = Verifier::new("rov1", s.public());
        let old = s.seal(STATE, &env(500, 500, 1));
        prove(&mut v, &mut s, 2, 1);
        assert_eq!(v.verify(STATE, &old).unwrap_err().kind(), "replayed");
        assert!(v.verify(STATE, &s.seal(STATE, &env(0, 1, 2))).is_ok());
        // A later run, not yet proven, is not shown either; once proven it starts afresh.
        let run3 = s.seal(STATE, &env(0, 2, 3));
        assert_eq!(v.verify(STATE, &run3).unwrap_err().kind(), "replayed");
        prove(&mut v, &mut s, 3, 2);
        assert!(v.verify(STATE, &run3).is_ok());
        assert!(v.is_fresh());
    }

    #[test]
    fn an_answer_verifies_only_for_its_own_nonce_and_context() {
        let mut s = Signer::new(key(1));
        let mut v = Verifier::new("rov1", s.public());
        let (n, other) = (crate::fresh::nonce(), crate::fresh::nonce());
        let now = std::time::Instant::now();
        let answer = s.seal_challenge(INFO, &n, &env(0, 1, 1));
        assert_eq!(
            v.verify_answer(INFO, &other, now, &answer).unwrap_err(),
            Rejection::BadSignature,
            "a recorded answer to another nonce"
        );
        let plain = s.seal(INFO, &env(0, 1, 1));
        assert_eq!(
            v.verify_answer(INFO, &n, now, &plain).unwrap_err(),
            Rejection::BadSignature,
            "an info reply signed without the nonce"
        );
        assert_eq!(
            v.authentic(INFO, &answer).unwrap_err(),
            Rejection::BadSignature,
            "an answer is not a sample"
        );
        assert!(!v.is_fresh());
        assert!(v.verify_answer(INFO, &n, now, &answer).is_ok());
        assert!(v.is_fresh());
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
        prove(&mut v, &mut s, 1, 100);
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
