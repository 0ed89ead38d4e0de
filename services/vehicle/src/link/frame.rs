//! MAVLink 1 and 2 framing: bytes to checked frames, and messages to bytes.
//!
//! Written here rather than taken from the `mavlink` crate's readers, which skip what they
//! cannot use without saying so: a link must count its garbage, its bad checksums and its
//! unknown messages (frame layout: <https://mavlink.io/en/guide/serialization.html>). The
//! payloads are the crate's (`MavMessage::parse`, `write_v2_msg`).

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};

use super::signing::{self, Verifier, IFLAG_SIGNED, SIGNATURE_LEN};

const STX_V1: u8 = 0xFE;
const STX_V2: u8 = 0xFD;
/// The longest frame: MAVLink 2, 255 payload bytes, signed.
pub const MAX_FRAME: usize = 10 + 255 + 2 + SIGNATURE_LEN;

/// What a link received and what it threw away, since it opened.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Frames whose checksum held and whose message this dialect knows.
    pub frames: u64,
    /// Bytes outside any frame.
    pub garbage_bytes: u64,
    /// Frames whose checksum failed.
    pub bad_crc: u64,
    /// Frames with a message id this dialect does not know, or a payload it cannot parse.
    pub unknown: u64,
    /// MAVLink 2 frames with incompatibility flags we do not support.
    pub unsupported: u64,
    /// Frames from a system or component we do not listen to.
    pub foreign: u64,
    /// Frames dropped because their source sent more than its budget per second (the
    /// vehicle's own budget is separate from everyone else's).
    pub flood: u64,
    /// UDP datagrams from another address than the one the vehicle's first heartbeat came
    /// from: never decoded, never acted on (anyone can send to a `udpin` port).
    pub forged_datagrams: u64,
    /// With a signing key: frames without a signature, with one that is not the key's,
    /// and signed frames not newer than their stream's last (replays). Never acted on.
    pub unsigned: u64,
    pub bad_signature: u64,
    pub replayed: u64,
}

impl Counts {
    /// Everything received that was not acted on (frames; forged datagrams apart).
    pub fn ignored(&self) -> u64 {
        self.bad_crc
            + self.unknown
            + self.unsupported
            + self.foreign
            + self.flood
            + self.unsigned
            + self.bad_signature
            + self.replayed
    }
}

/// A frame with a good checksum, parsed.
#[derive(Clone, Debug)]
pub struct Frame {
    pub header: MavHeader,
    pub message: MavMessage,
}

/// Finds frames in a byte stream. For UDP, call [`Decoder::end_datagram`] after each
/// datagram: a frame never spans two.
pub struct Decoder {
    buf: [u8; 2 * MAX_FRAME],
    len: usize,
    pub counts: Counts,
    /// With a signing key: only frames signed with it, and newer than their stream's last.
    pub verifier: Option<Verifier>,
}

impl Default for Decoder {
    fn default() -> Self {
        Self {
            buf: [0; 2 * MAX_FRAME],
            len: 0,
            counts: Counts::default(),
            verifier: None,
        }
    }
}

enum Scan {
    /// Not enough bytes yet.
    More,
    /// Drop this many bytes (garbage or a bad frame's start byte).
    Skip(usize),
    /// A checked frame of this many bytes.
    Frame(usize, Frame),
}

impl Decoder {
    /// Feed bytes; `on_frame` gets every good frame, in order.
    pub fn push(&mut self, mut bytes: &[u8], mut on_frame: impl FnMut(Frame)) {
        while !bytes.is_empty() {
            let room = self.buf.len() - self.len;
            let n = room.min(bytes.len());
            self.buf[self.len..self.len + n].copy_from_slice(&bytes[..n]);
            self.len += n;
            bytes = &bytes[n..];
            loop {
                match self.scan() {
                    Scan::More => break,
                    Scan::Skip(k) => self.consume(k),
                    Scan::Frame(k, f) => {
                        self.consume(k);
                        on_frame(f);
                    }
                }
            }
            // A full buffer that holds no frame start at 0 is impossible (scan skips
            // garbage), but a frame longer than the buffer cannot be: keep room.
            if self.len == self.buf.len() {
                self.counts.garbage_bytes += 1;
                self.consume(1);
            }
        }
    }

    /// The end of a UDP datagram: what is left is a cut frame.
    pub fn end_datagram(&mut self) {
        self.counts.garbage_bytes += self.len as u64;
        self.len = 0;
    }

    fn consume(&mut self, k: usize) {
        self.buf.copy_within(k..self.len, 0);
        self.len -= k;
    }

    fn scan(&mut self) -> Scan {
        let b = &self.buf[..self.len];
        let Some(start) = b.iter().position(|&c| c == STX_V1 || c == STX_V2) else {
            self.counts.garbage_bytes += b.len() as u64;
            return if b.is_empty() {
                Scan::More
            } else {
                Scan::Skip(b.len())
            };
        };
        if start > 0 {
            self.counts.garbage_bytes += start as u64;
            return Scan::Skip(start);
        }
        if b.len() < 3 {
            return Scan::More;
        }
        let payload_len = b[1] as usize;
        let (version, header_len, total) = if b[0] == STX_V2 {
            let signed = b[2] & IFLAG_SIGNED != 0;
            (
                MavlinkVersion::V2,
                10,
                12 + payload_len + if signed { SIGNATURE_LEN } else { 0 },
            )
        } else {
            (MavlinkVersion::V1, 6, 8 + payload_len)
        };
        if b.len() < total {
            return Scan::More;
        }
        let (seq, sysid, compid, msgid) = match version {
            MavlinkVersion::V2 => (b[4], b[5], b[6], u32::from_le_bytes([b[7], b[8], b[9], 0])),
            MavlinkVersion::V1 => (b[2], b[3], b[4], b[5] as u32),
        };
        let crc_at = header_len + payload_len;
        let crc = u16::from_le_bytes([b[crc_at], b[crc_at + 1]]);
        if MavMessage::default_message_from_id(msgid).is_none() {
            // No CRC extra to check it with: a message of another dialect, or garbage.
            self.counts.unknown += 1;
            return Scan::Skip(1);
        }
        let extra = MavMessage::extra_crc(msgid);
        if mavlink::calculate_crc(&b[1..crc_at], extra) != crc {
            self.counts.bad_crc += 1;
            // Resynchronise after the start byte: the frame may have been garbage.
            return Scan::Skip(1);
        }
        if version == MavlinkVersion::V2 && b[2] & !IFLAG_SIGNED != 0 {
            self.counts.unsupported += 1;
            return Scan::Skip(total);
        }
        if let Some(v) = self.verifier.as_mut() {
            let verdict = if version == MavlinkVersion::V2 {
                v.check(&b[..total])
            } else {
                signing::Check::Unsigned
            };
            let c = &mut self.counts;
            match verdict {
                signing::Check::Good => {}
                signing::Check::Unsigned => c.unsigned += 1,
                signing::Check::BadSignature => c.bad_signature += 1,
                signing::Check::Replayed => c.replayed += 1,
            }
            if verdict != signing::Check::Good {
                return Scan::Skip(total);
            }
        }
        match MavMessage::parse(version, msgid, &b[header_len..crc_at]) {
            Ok(message) => {
                self.counts.frames += 1;
                Scan::Frame(
                    total,
                    Frame {
                        header: MavHeader {
                            system_id: sysid.into(),
                            component_id: compid,
                            sequence: seq,
                        },
                        message,
                    },
                )
            }
            Err(_) => {
                self.counts.unknown += 1;
                Scan::Skip(total)
            }
        }
    }
}

/// `message` as one MAVLink 2 frame in `out`; its length (0 if it does not fit).
pub fn encode(header: MavHeader, message: &MavMessage, out: &mut [u8; MAX_FRAME]) -> usize {
    let mut w: &mut [u8] = &mut out[..];
    mavlink::write_v2_msg(&mut w, header, message).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{
        MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
    };

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 19,
            mavtype: MavType::MAV_TYPE_SUBMARINE,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    fn frame_bytes(seq: u8) -> Vec<u8> {
        let mut out = [0u8; MAX_FRAME];
        let h = MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: seq,
        };
        let n = encode(h, &heartbeat(), &mut out);
        out[..n].to_vec()
    }

    fn decode(bytes: &[u8]) -> (Vec<Frame>, Counts) {
        let mut d = Decoder::default();
        let mut got = Vec::new();
        d.push(bytes, |f| got.push(f));
        d.end_datagram();
        (got, d.counts)
    }

    #[test]
    fn frames_survive_garbage_around_them_and_the_garbage_is_counted() {
        let mut bytes = b"\x00junk\xfe\x05".to_vec();
        bytes.extend(frame_bytes(7));
        bytes.extend(b"more");
        bytes.extend(frame_bytes(8));
        let (got, c) = decode(&bytes);
        assert_eq!(got.len(), 2);
        assert_eq!(got[0].header.sequence, 7);
        assert_eq!(got[1].header.sequence, 8);
        assert_eq!(c.frames, 2);
        assert!(c.garbage_bytes >= 9, "{c:?}");
    }

    #[test]
    fn a_bad_checksum_is_counted_and_never_delivered() {
        let mut bytes = frame_bytes(1);
        let n = bytes.len();
        bytes[n - 1] ^= 0x55;
        let (got, c) = decode(&bytes);
        assert!(got.is_empty());
        assert_eq!(c.bad_crc, 1);
        // A flipped payload byte too.
        let mut bytes = frame_bytes(1);
        bytes[12] ^= 1;
        let (got, c) = decode(&bytes);
        assert!(got.is_empty());
        assert_eq!(c.bad_crc, 1);
    }

    #[test]
    fn a_frame_cut_by_the_end_of_a_datagram_is_garbage() {
        let bytes = frame_bytes(1);
        let (got, c) = decode(&bytes[..bytes.len() - 3]);
        assert!(got.is_empty());
        assert_eq!(c.garbage_bytes as usize, bytes.len() - 3);
    }

    #[test]
    fn a_stream_delivers_frames_split_anywhere() {
        let mut all = Vec::new();
        for s in 0..20 {
            all.extend(frame_bytes(s));
        }
        for chunk in [1, 2, 7, 13, 64] {
            let mut d = Decoder::default();
            let mut n = 0;
            for c in all.chunks(chunk) {
                d.push(c, |_| n += 1);
            }
            assert_eq!(n, 20, "chunks of {chunk}");
            assert_eq!(d.counts.garbage_bytes, 0);
        }
    }

    #[test]
    fn random_bytes_never_panic() {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut d = Decoder::default();
        for _ in 0..20_000 {
            let mut chunk = [0u8; 97];
            for b in chunk.iter_mut() {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                *b = if x % 5 == 0 { STX_V2 } else { x as u8 };
            }
            d.push(&chunk, |_| {});
        }
        assert!(d.counts.garbage_bytes > 0);
    }
}
