//! The Zenoh side of a verifying monitor's challenge ([`crate::fresh`]): an `info` query
//! with a new nonce every [`CHALLENGE_EVERY`], and the replies of the queries still open,
//! each with the nonce and the time it was asked. Checking them is the verifier's.

use std::collections::VecDeque;
use std::time::Instant;

use zenoh::handlers::FifoChannelHandler;
use zenoh::query::{ConsolidationMode, QueryTarget, Reply};
use zenoh::Wait;

use crate::fresh::{self, Nonce, ANSWER_WITHIN, CHALLENGE_EVERY};

/// One reply to one of our challenges.
pub struct Answer {
    pub key: String,
    pub bytes: Vec<u8>,
    pub nonce: Nonce,
    pub sent_at: Instant,
}

pub struct Challenger {
    session: zenoh::Session,
    info_key: String,
    open: VecDeque<(Nonce, Instant, FifoChannelHandler<Reply>)>,
    next: Instant,
}

impl Challenger {
    /// The first challenge goes out at the first [`Challenger::poll`].
    pub fn new(session: zenoh::Session, info_key: String) -> Self {
        Self {
            session,
            info_key,
            open: VecDeque::new(),
            next: Instant::now(),
        }
    }

    /// Ask again if due; the replies that arrived since the last poll.
    pub fn poll(&mut self, now: Instant) -> Vec<Answer> {
        if now >= self.next {
            self.next = now + CHALLENGE_EVERY;
            let n = fresh::nonce();
            // Every reply, not one per key: a forger's reply must not displace the
            // vehicle's. A query that cannot be sent (no session yet) is tried again.
            if let Ok(r) = self
                .session
                .get(fresh::selector(&self.info_key, &n))
                .target(QueryTarget::All)
                .consolidation(ConsolidationMode::None)
                .timeout(ANSWER_WITHIN)
                .wait()
            {
                self.open.push_back((n, now, r));
            }
        }
        let mut out = Vec::new();
        self.open.retain(|(nonce, sent_at, replies)| loop {
            match replies.try_recv() {
                Ok(Some(r)) => {
                    if let Ok(s) = r.result() {
                        out.push(Answer {
                            key: s.key_expr().as_str().to_string(),
                            bytes: s.payload().to_bytes().to_vec(),
                            nonce: *nonce,
                            sent_at: *sent_at,
                        });
                    }
                }
                // Closed (timed out, all replied): forgotten.
                Err(_) => return false,
                Ok(None) => return now.saturating_duration_since(*sent_at) < ANSWER_WITHIN * 2,
            }
        });
        out
    }
}
