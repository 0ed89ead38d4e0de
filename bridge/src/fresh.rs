//! Proof that a vehicle is live now, not a recording: the monitor's challenge.
//!
//! A signature says who made a sample, not when: anyone can record a run's signed samples
//! (and its signed `info` replies) and play them back later, to a monitor that has never
//! seen a newer run. So a verifying monitor asks the vehicle's `info` queryable with a
//! nonce of its own (`auv/<id>/info?nonce=<32 hex>`), every [`CHALLENGE_EVERY`]; the bridge
//! signs its reply over the nonce too ([`crate::auth::Signer::seal_challenge`]). Only the
//! holder of the vehicle's key can answer a nonce nobody has seen before, so a verified
//! answer proves that run `run_id` was live when the nonce was sent.
//!
//! What is then shown ([`Proof::admits`]): only samples of the run proven live, while the
//! proof is younger than [`FRESH_FOR`] (a vehicle that stops answering turns stale and
//! nothing more is shown), and not more than [`SAMPLE_LAG_NS`] older (by the vehicle's own
//! clock, so no clock agreement is needed) than the newest answer (a recording of the live
//! run's earlier samples is refused too). Before the first answer nothing is shown.

use std::time::{Duration, Instant};

use crate::envelope::Envelope;
use crate::rejection::Rejection;

/// How often a verifying monitor renews its challenge.
pub const CHALLENGE_EVERY: Duration = Duration::from_secs(1);
/// How long an answered challenge proves the run live (from the moment its nonce was
/// sent): three renewals, so a loaded machine or a lost reply does not flicker.
pub const FRESH_FOR: Duration = Duration::from_secs(3);
/// How long a challenge's replies are waited for.
pub const ANSWER_WITHIN: Duration = Duration::from_secs(2);
/// How much older than the newest answer (vehicle clock) a sample may be.
pub const SAMPLE_LAG_NS: u64 = 3_000_000_000;
/// The query parameter that carries the nonce.
pub const NONCE_PARAM: &str = "nonce";
pub const NONCE_LEN: usize = 16;

pub type Nonce = [u8; NONCE_LEN];

/// A fresh random nonce.
pub fn nonce() -> Nonce {
    let mut n = [0u8; NONCE_LEN];
    // A failing OS random source leaves a zero nonce: answerable from a recording of a
    // reply to the same zero nonce, so say it (it does not happen on Linux).
    if let Err(e) = getrandom::fill(&mut n) {
        tracing::warn!("monitor: no random nonce ({e}): freshness is not proven");
    }
    n
}

/// The `info` selector that carries `nonce`.
pub fn selector(info_key: &str, nonce: &Nonce) -> String {
    format!("{info_key}?{NONCE_PARAM}={}", hex::encode(nonce))
}

/// The nonce of a query's parameter value (the bridge's side): `None` unless it is
/// exactly [`NONCE_LEN`] bytes of hex.
pub fn parse_nonce(param: &str) -> Option<Nonce> {
    let mut n = [0u8; NONCE_LEN];
    hex::decode_to_slice(param, &mut n).ok()?;
    Some(n)
}

/// The monitor's memory of the newest proof.
#[derive(Default, Debug, Clone)]
pub struct Proof {
    /// Run proven live, when its nonce was sent (this machine), and the vehicle's clock
    /// in the answer.
    newest: Option<(u64, Instant, u64)>,
}

impl Proof {
    /// An answer to a nonce sent at `sent_at`, already verified.
    pub fn answered(&mut self, env: &Envelope, sent_at: Instant) {
        if self.newest.is_none_or(|(_, at, _)| sent_at >= at) {
            self.newest = Some((env.run_id, sent_at, env.timestamp_ns));
        }
    }

    /// The run proven live now, if any.
    pub fn live_run(&self, now: Instant) -> Option<u64> {
        let (run, at, _) = self.newest?;
        (now.saturating_duration_since(at) < FRESH_FOR).then_some(run)
    }

    pub fn is_fresh(&self, now: Instant) -> bool {
        self.live_run(now).is_some()
    }

    /// Whether an authentic sample may be shown now (see the module doc).
    pub fn admits(&self, env: &Envelope, now: Instant) -> Result<(), Rejection> {
        let Some((run, _, vehicle_ns)) = self.newest else {
            return Err(Rejection::Unproven("no answer to our challenge yet".into()));
        };
        if self.live_run(now).is_none() {
            return Err(Rejection::Unproven(format!(
                "the vehicle has not answered our challenge for {} s (stale)",
                FRESH_FOR.as_secs()
            )));
        }
        if env.run_id != run {
            return Err(Rejection::Replayed(format!(
                "run {}, not the run {run} proven live",
                env.run_id
            )));
        }
        if env.timestamp_ns.saturating_add(SAMPLE_LAG_NS) < vehicle_ns {
            return Err(Rejection::Replayed(format!(
                "made {} ms before the vehicle's latest answer",
                (vehicle_ns - env.timestamp_ns) / 1_000_000
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::{Payload, FORMAT_VERSION};

    fn env(run: u64, ts: u64) -> Envelope {
        Envelope {
            format_version: FORMAT_VERSION,
            vehicle_id: "rov1".into(),
            run_id: run,
            tick: 1,
            timestamp_ns: ts,
            payload: Payload::Roster { alive: vec![] },
        }
    }

    #[test]
    fn nothing_before_an_answer_then_only_the_proven_run_while_fresh() {
        let t0 = Instant::now();
        let mut p = Proof::default();
        let s = SAMPLE_LAG_NS;
        assert_eq!(p.admits(&env(2, s), t0).unwrap_err().kind(), "unproven");
        p.answered(&env(2, 2 * s), t0);
        assert!(p.admits(&env(2, 2 * s), t0).is_ok());
        assert!(p.admits(&env(2, s), t0).is_ok(), "as old as the lag allows");
        assert_eq!(p.admits(&env(2, s - 1), t0).unwrap_err().kind(), "replayed");
        assert_eq!(p.admits(&env(1, 2 * s), t0).unwrap_err().kind(), "replayed");
        assert_eq!(p.admits(&env(3, 2 * s), t0).unwrap_err().kind(), "replayed");
        let later = t0 + FRESH_FOR;
        assert!(!p.is_fresh(later));
        assert_eq!(
            p.admits(&env(2, 2 * s), later).unwrap_err().kind(),
            "unproven"
        );
        // An answer to an older nonce arriving late does not replace a newer one.
        p.answered(&env(3, 3 * s), t0 + Duration::from_secs(1));
        p.answered(&env(2, 3 * s), t0);
        assert_eq!(p.live_run(t0 + Duration::from_secs(1)), Some(3));
    }

    #[test]
    fn nonces_round_trip_and_bad_ones_are_refused() {
        let n = nonce();
        let sel = selector("auv/rov1/info", &n);
        let param = sel.split_once("?nonce=").unwrap().1;
        assert_eq!(parse_nonce(param), Some(n));
        assert_ne!(nonce(), n);
        for bad in ["", "zz", &param[..30], &format!("{param}00")] {
            assert_eq!(parse_nonce(bad), None, "{bad:?}");
        }
    }
}
