//! MAVLink 2 message signing (<https://mavlink.io/en/guide/message_signing.html>): a
//! 32-byte secret shared with the vehicle, and on each frame 13 bytes more: the link id,
//! a 48-bit timestamp (10 us units since 2015-01-01 UTC) and the first 48 bits of
//! SHA-256(key, the frame from its start byte through its CRC, link id, timestamp).
//!
//! A [`Signer`] signs what we send, its timestamps strictly increasing, across restarts
//! too (the last one reserved ahead in a file beside the key). A [`Verifier`] takes only
//! frames signed with the key, each newer than the last of its stream (system,
//! component, link id): an unsigned frame, a bad signature and a replay are counted,
//! never handed on. No heap, no lock: both run in the link's threads.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use sha2::{Digest, Sha256};

/// The 13 bytes a signature adds: link id, timestamp, signature.
pub const SIGNATURE_LEN: usize = 13;
/// MAVLink 2 incompatibility flag: signed.
pub const IFLAG_SIGNED: u8 = 0x01;
/// The signing epoch, 2015-01-01 00:00:00 UTC, in Unix seconds.
const EPOCH_2015_S: u64 = 1_420_070_400;
/// A new stream's first timestamp may be this much older than ours (10 us units: 60 s),
/// the spec's window; older is a replay.
const NEW_STREAM_WINDOW: u64 = 6_000_000;
/// How far ahead the last timestamp is reserved in the file (10 us units: 60 s).
const RESERVE: u64 = 6_000_000;
/// Streams a verifier tells apart (system, component, link id).
const STREAMS: usize = 16;

/// The shared secret.
#[derive(Clone)]
pub struct Key(pub [u8; 32]);

impl std::fmt::Debug for Key {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Key(..)")
    }
}

/// A key file: 32 raw bytes, or their 64 hex digits, or their base64 (one line). Refused
/// with one line when it is a symbolic link, readable by group or others, bigger than
/// 4 KiB, or anything else.
pub fn load_key(path: &Path) -> Result<Key> {
    use std::os::unix::fs::PermissionsExt;
    let meta = std::fs::symlink_metadata(path)
        .with_context(|| format!("signing key {}", path.display()))?;
    if meta.file_type().is_symlink() {
        bail!(
            "signing key {}: a symbolic link; give the file itself",
            path.display()
        );
    }
    let mode = meta.permissions().mode() & 0o777;
    if mode & 0o077 != 0 {
        bail!(
            "signing key {}: mode {mode:o} lets group or others read it (chmod 600 {})",
            path.display(),
            path.display()
        );
    }
    let bytes = auv_shared::fs_bounded::read_bounded(path, 4096)
        .map_err(|e| anyhow::anyhow!("signing key {e}"))?;
    parse_key(&bytes).ok_or_else(|| {
        anyhow::anyhow!(
            "signing key {}: not 32 bytes, nor 64 hex digits, nor their base64 ({} bytes)",
            path.display(),
            bytes.len()
        )
    })
}

fn parse_key(bytes: &[u8]) -> Option<Key> {
    if let Ok(raw) = <[u8; 32]>::try_from(bytes) {
        return Some(Key(raw));
    }
    let text = std::str::from_utf8(bytes).ok()?.trim();
    if text.len() == 64 {
        let v = hex::decode(text).ok()?;
        return v.try_into().ok().map(Key);
    }
    base64(text).map(Key)
}

/// Standard base64 of exactly 32 bytes (44 characters, one `=`).
fn base64(text: &str) -> Option<[u8; 32]> {
    const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let t = text.as_bytes();
    if t.len() != 44 || t[43] != b'=' || t[42] == b'=' {
        return None;
    }
    let mut bits: u32 = 0;
    let (mut n, mut out, mut k) = (0, [0u8; 33], 0);
    for &c in &t[..43] {
        let v = A.iter().position(|&a| a == c)? as u32;
        bits = bits << 6 | v;
        n += 6;
        if n >= 8 {
            n -= 8;
            out[k] = (bits >> n) as u8;
            k += 1;
        }
    }
    (k == 32).then(|| out[..32].try_into().ok()).flatten()
}

/// Now as a signing timestamp.
pub fn timestamp_now() -> u64 {
    let unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    (unix.as_micros() as u64 / 10).saturating_sub(EPOCH_2015_S * 100_000)
}

/// The 6 signature bytes of `frame` (start byte through CRC), `link_id`, `timestamp`.
pub fn signature(key: &Key, frame: &[u8], link_id: u8, timestamp: u64) -> [u8; 6] {
    let mut h = Sha256::new();
    h.update(key.0);
    h.update(frame);
    h.update([link_id]);
    h.update(&timestamp.to_le_bytes()[..6]);
    let d = h.finalize();
    [d[0], d[1], d[2], d[3], d[4], d[5]]
}

/// Signs what a link sends.
pub struct Signer {
    key: Key,
    pub link_id: u8,
    last: u64,
    /// Where the reservation is kept, and up to which timestamp it reserves.
    store: Option<PathBuf>,
    reserved: u64,
    /// The store could not be written (said once).
    pub store_failed: bool,
}

impl Signer {
    /// A signer whose timestamps go on after the ones `store` reserved (a restart of
    /// the service after a clock that went back never repeats one).
    pub fn new(key: Key, link_id: u8, store: Option<PathBuf>) -> Self {
        let before = store
            .as_deref()
            .and_then(|p| auv_shared::fs_bounded::read_to_string_bounded(p, 64).ok())
            .and_then(|t| t.trim().parse::<u64>().ok())
            .unwrap_or(0);
        let mut s = Self {
            key,
            link_id,
            last: before.max(timestamp_now()),
            store,
            reserved: 0,
            store_failed: false,
        };
        s.reserve();
        s
    }

    fn reserve(&mut self) {
        let Some(path) = &self.store else { return };
        let until = self.last + RESERVE;
        let written = auv_shared::rundir::create_no_follow(path)
            .and_then(|mut f| f.write_all(format!("{until}\n").as_bytes()));
        match written {
            Ok(()) => self.reserved = until,
            Err(e) => {
                if !self.store_failed {
                    tracing::warn!(
                        "{}: the signing timestamp cannot be kept ({e}): a restart after the clock went back could repeat one",
                        path.display()
                    );
                }
                self.store_failed = true;
                // Not again until as far as if it had been written.
                self.reserved = until;
            }
        }
    }

    /// The next timestamp: now, and always after the last.
    pub fn next_timestamp(&mut self) -> u64 {
        self.last = timestamp_now().max(self.last + 1);
        if self.last >= self.reserved {
            self.reserve();
        }
        self.last
    }

    /// Sign the unsigned MAVLink 2 frame in `buf[..len]` in place: the signed flag set,
    /// the CRC made again over it (`crc_extra` of its message), the 13 bytes appended.
    /// Returns the new length (`len` if it is not a MAVLink 2 frame or does not fit).
    pub fn sign(&mut self, buf: &mut [u8], len: usize, crc_extra: u8) -> usize {
        if len < 12 || buf[0] != 0xFD || len + SIGNATURE_LEN > buf.len() {
            return len;
        }
        buf[2] |= IFLAG_SIGNED;
        let crc = mavlink::calculate_crc(&buf[1..len - 2], crc_extra);
        buf[len - 2..len].copy_from_slice(&crc.to_le_bytes());
        let ts = self.next_timestamp();
        let sig = signature(&self.key, &buf[..len], self.link_id, ts);
        buf[len] = self.link_id;
        buf[len + 1..len + 7].copy_from_slice(&ts.to_le_bytes()[..6]);
        buf[len + 7..len + 13].copy_from_slice(&sig);
        len + SIGNATURE_LEN
    }
}

/// What a verifier says of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Check {
    Good,
    Unsigned,
    BadSignature,
    /// Signed with the key, but not newer than its stream's last (or, for a new stream,
    /// older than the window): a replay.
    Replayed,
}

/// Checks what a link receives.
pub struct Verifier {
    key: Key,
    /// (system, component, link id, last timestamp); 0 system: free.
    streams: [(u8, u8, u8, u64); STREAMS],
}

impl Verifier {
    pub fn new(key: Key) -> Self {
        Self {
            key,
            streams: [(0, 0, 0, 0); STREAMS],
        }
    }

    /// `frame`: a whole MAVLink 2 frame whose CRC held (signed or not).
    pub fn check(&mut self, frame: &[u8]) -> Check {
        if frame.len() < 12 + SIGNATURE_LEN || frame[0] != 0xFD || frame[2] & IFLAG_SIGNED == 0 {
            return Check::Unsigned;
        }
        let body = frame.len() - SIGNATURE_LEN;
        let s = &frame[body..];
        let link_id = s[0];
        let mut t = [0u8; 8];
        t[..6].copy_from_slice(&s[1..7]);
        let ts = u64::from_le_bytes(t);
        if signature(&self.key, &frame[..body], link_id, ts) != s[7..13] {
            return Check::BadSignature;
        }
        // System 0 is no system: kept as 1, since 0 marks a free slot.
        let (sys, comp) = (frame[5].max(1), frame[6]);
        let slot = self
            .streams
            .iter()
            .position(|x| x.0 == sys && x.1 == comp && x.2 == link_id);
        match slot {
            Some(i) if ts <= self.streams[i].3 => Check::Replayed,
            Some(i) => {
                self.streams[i].3 = ts;
                Check::Good
            }
            None => {
                if ts + NEW_STREAM_WINDOW < timestamp_now() {
                    return Check::Replayed;
                }
                // A free slot, else the stream heard from longest ago.
                let i = self
                    .streams
                    .iter()
                    .position(|x| x.0 == 0)
                    .unwrap_or_else(|| {
                        (0..STREAMS).min_by_key(|&i| self.streams[i].3).unwrap_or(0)
                    });
                self.streams[i] = (sys, comp, link_id, ts);
                Check::Good
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::frame::{encode, Decoder, MAX_FRAME};
    use mavlink::dialects::ardupilotmega::{MavMessage, HEARTBEAT_DATA};
    use mavlink::{MavHeader, Message};

    fn signed(signer: &mut Signer, seq: u8) -> Vec<u8> {
        let mut buf = [0u8; MAX_FRAME];
        let m = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let h = MavHeader {
            system_id: 255,
            component_id: 191,
            sequence: seq,
        };
        let n = encode(h, &m, &mut buf);
        let n = signer.sign(&mut buf, n, MavMessage::extra_crc(m.message_id()));
        buf[..n].to_vec()
    }

    #[test]
    fn signed_frames_verify_and_still_decode_and_a_replay_or_a_flip_is_refused() {
        let key = Key([7; 32]);
        let mut s = Signer::new(key.clone(), 3, None);
        let mut v = Verifier::new(key);
        let a = signed(&mut s, 1);
        let b = signed(&mut s, 2);
        // The CRC holds over the signed flag: our decoder takes it.
        let mut d = Decoder::default();
        let mut got = 0;
        d.push(&a, |_| got += 1);
        assert_eq!((got, d.counts.bad_crc), (1, 0));
        assert_eq!(v.check(&a), Check::Good);
        assert_eq!(v.check(&b), Check::Good);
        assert_eq!(v.check(&a), Check::Replayed);
        assert_eq!(v.check(&b), Check::Replayed);
        let mut c = signed(&mut s, 3);
        let n = c.len();
        c[n - 1] ^= 1;
        assert_eq!(v.check(&c), Check::BadSignature);
        let mut other = Verifier::new(Key([8; 32]));
        assert_eq!(other.check(&signed(&mut s, 4)), Check::BadSignature);
        // Unsigned.
        let mut buf = [0u8; MAX_FRAME];
        let h = MavHeader::default();
        let n = encode(
            h,
            &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()),
            &mut buf,
        );
        assert_eq!(v.check(&buf[..n]), Check::Unsigned);
    }

    #[test]
    fn an_old_frame_of_a_new_stream_is_a_replay() {
        let key = Key([1; 32]);
        let mut s = Signer::new(key.clone(), 0, None);
        s.last = timestamp_now() - 2 * NEW_STREAM_WINDOW;
        // Make its next timestamp old: the clock far behind its last.
        let mut buf = [0u8; MAX_FRAME];
        let m = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let n = encode(MavHeader::default(), &m, &mut buf);
        buf[2] |= IFLAG_SIGNED;
        let crc = mavlink::calculate_crc(&buf[1..n - 2], MavMessage::extra_crc(0));
        buf[n - 2..n].copy_from_slice(&crc.to_le_bytes());
        let ts = s.last;
        let sig = signature(&key, &buf[..n], 0, ts);
        buf[n] = 0;
        buf[n + 1..n + 7].copy_from_slice(&ts.to_le_bytes()[..6]);
        buf[n + 7..n + 13].copy_from_slice(&sig);
        let mut v = Verifier::new(key);
        assert_eq!(v.check(&buf[..n + 13]), Check::Replayed);
    }

    #[test]
    fn timestamps_go_on_after_a_restart_whose_clock_went_back() {
        let dir = std::env::temp_dir().join(format!("auv-signing-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let store = dir.join("k.timestamp");
        let future = timestamp_now() + 1_000_000_000;
        std::fs::write(&store, format!("{future}\n")).unwrap();
        let mut s = Signer::new(Key([0; 32]), 0, Some(store.clone()));
        assert!(s.next_timestamp() > future);
        let kept: u64 = std::fs::read_to_string(&store)
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        assert!(kept > future + RESERVE / 2);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn key_files_in_three_spellings_and_nothing_else() {
        let k: Vec<u8> = (0..32).collect();
        assert_eq!(parse_key(&k).unwrap().0.to_vec(), k);
        let hexed = hex::encode(&k) + "\n";
        assert_eq!(parse_key(hexed.as_bytes()).unwrap().0.to_vec(), k);
        // base64 of 0..32
        let b64 = "AAECAwQFBgcICQoLDA0ODxAREhMUFRYXGBkaGxwdHh8=";
        assert_eq!(parse_key(b64.as_bytes()).unwrap().0.to_vec(), k);
        assert!(parse_key(&k[..31]).is_none());
        assert!(parse_key(b"not a key").is_none());
        assert!(parse_key(&[0u8; 33]).is_none());
    }
}
