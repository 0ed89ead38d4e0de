//! A MAVLink link: a URL ([`url`]), its transport ([`transport`]), checked framing
//! ([`frame`]); a [`Receiver`] for one thread and a [`Sender`] for another.

pub mod frame;
pub mod signing;
pub mod transport;
pub mod url;

use std::io;
use std::time::Instant;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::MavHeader;

pub use frame::{Counts, Frame};
pub use url::LinkUrl;

use frame::{Decoder, MAX_FRAME};
use transport::{RxHalf, TxHalf};

/// Frames a receiver acts on per second at most from the vehicle (the system whose first
/// heartbeat pinned the link), and before it is known from anyone; the rest of a flood is
/// counted, not read.
pub const FRAMES_PER_S_MAX: u64 = 20_000;
/// Frames per second at most from every other system together, once the vehicle is known:
/// a flood from another system never takes the vehicle's own frames' place.
pub const OTHER_FRAMES_PER_S_MAX: u64 = 2_000;

pub fn open(url: &LinkUrl, system_id: u8, component_id: u8) -> io::Result<(Receiver, Sender)> {
    let (rx, tx) = transport::open(url)?;
    Ok((
        Receiver {
            rx,
            decoder: Decoder::default(),
            buf: [0; 4096],
            second: Instant::now(),
            in_second: 0,
            others_in_second: 0,
            vehicle: None,
            pins: false,
        },
        Sender {
            tx,
            header: MavHeader {
                system_id: system_id.into(),
                component_id,
                sequence: 0,
            },
            buf: [0; MAX_FRAME],
            sent: 0,
            signer: None,
        },
    ))
}

/// Sign what `tx` sends and take only what is signed with `key` on `rx` (MAVLink 2
/// signing, [`signing`]); the signing timestamps are kept in `store`.
pub fn sign(
    rx: &mut Receiver,
    tx: &mut Sender,
    key: &signing::Key,
    link_id: u8,
    store: Option<std::path::PathBuf>,
) {
    rx.decoder.verifier = Some(signing::Verifier::new(key.clone()));
    tx.signer = Some(signing::Signer::new(key.clone(), link_id, store));
}

pub struct Receiver {
    rx: RxHalf,
    decoder: Decoder,
    buf: [u8; 4096],
    second: Instant,
    in_second: u64,
    others_in_second: u64,
    /// The system whose heartbeat `accept` took first: the vehicle (its budget is its
    /// own; on UDP its address is pinned then, see [`RxHalf::pin`]).
    vehicle: Option<u32>,
    /// Pin at the first heartbeat taken ([`Receiver::pin_to_the_vehicle`]); else the
    /// newest sender is answered (what ArduSub itself does, and `auv sitl` after it: a
    /// restarted ground station comes back from another port).
    pins: bool,
}

impl Receiver {
    /// The side that listens to a vehicle: the first heartbeat `accept` takes pins the
    /// link to its system and (UDP) its address for the rest of the link's life.
    pub fn pin_to_the_vehicle(&mut self) {
        self.pins = true;
    }

    /// Wait up to [`transport::RECV_TIMEOUT`] for bytes; every good frame goes to
    /// `accept`, which says whether it was from whom we listen to (else it is counted
    /// foreign). The first `HEARTBEAT` it takes pins the link: its system is the vehicle,
    /// and on UDP its address is the only one heard from then on (a datagram from any
    /// other is counted forged, never decoded). Returns whether anything arrived.
    pub fn poll(&mut self, mut accept: impl FnMut(&Frame) -> bool) -> io::Result<bool> {
        let Some(got) = self.rx.recv(&mut self.buf)? else {
            return Ok(false);
        };
        if let Some(from) = got.from.filter(|_| self.pins) {
            if !self.rx.is_pinned_to(from) {
                self.decoder.counts.forged_datagrams += 1;
                return Ok(true);
            }
        }
        let now = Instant::now();
        if now.duration_since(self.second).as_secs() >= 1 {
            self.second = now;
            self.in_second = 0;
            self.others_in_second = 0;
        }
        let (mut any_good, mut foreign, mut flood) = (false, 0, 0);
        let mut pin = None;
        let vehicle = self.vehicle;
        let pins = self.pins;
        let (in_second, others) = (&mut self.in_second, &mut self.others_in_second);
        self.decoder.push(&self.buf[..got.len], |f| {
            // The vehicle's own frames (or anyone's before it is known) on one budget,
            // every other system's on a smaller one of their own.
            let sys = f.header.system_id;
            let (count, max) = match vehicle {
                Some(v) if v != sys => (&mut *others, OTHER_FRAMES_PER_S_MAX),
                _ => (&mut *in_second, FRAMES_PER_S_MAX),
            };
            if *count >= max {
                flood += 1;
                return;
            }
            *count += 1;
            if accept(&f) {
                any_good = true;
                if pins
                    && vehicle.is_none()
                    && pin.is_none()
                    && matches!(f.message, MavMessage::HEARTBEAT(_))
                {
                    pin = Some(sys);
                }
            } else {
                foreign += 1;
            }
        });
        if pin.is_some() {
            self.vehicle = pin;
        }
        if let Some(from) = got.from {
            self.decoder.end_datagram();
            if pin.is_some() {
                self.rx.pin(from);
            } else if any_good {
                self.rx.learn(from);
            }
        }
        self.decoder.counts.foreign += foreign;
        self.decoder.counts.flood += flood;
        Ok(true)
    }

    pub fn counts(&self) -> Counts {
        self.decoder.counts
    }

    /// Whether it takes only signed frames ([`sign`]).
    pub fn signed(&self) -> bool {
        self.decoder.verifier.is_some()
    }
}

pub struct Sender {
    tx: TxHalf,
    header: MavHeader,
    buf: [u8; MAX_FRAME],
    pub sent: u64,
    /// Signs every frame, once a key is set ([`sign`]).
    pub signer: Option<signing::Signer>,
}

impl Sender {
    /// Send one message (MAVLink 2; signed with a key). `Ok(false)`: no peer yet.
    pub fn send(&mut self, message: &MavMessage) -> io::Result<bool> {
        use mavlink::Message as _;
        let mut n = frame::encode(self.header, message, &mut self.buf);
        if let Some(s) = self.signer.as_mut() {
            n = s.sign(
                &mut self.buf,
                n,
                MavMessage::extra_crc(message.message_id()),
            );
        }
        self.header.sequence = self.header.sequence.wrapping_add(1);
        let sent = self.tx.send(&self.buf[..n])?;
        self.sent += u64::from(sent);
        Ok(sent)
    }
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

    /// `udpin` answers the sender of good frames; the same frames forged from another
    /// address while it speaks do not take the link.
    #[test]
    fn a_forged_sender_cannot_take_a_udpin_link() {
        let (mut rx, mut tx) = open(&LinkUrl::parse("udpin:127.0.0.1:0").unwrap(), 1, 1)
            .unwrap_or_else(|e| panic!("{e}"));
        let port = match &rx.rx {
            RxHalf::Udp { socket, .. } => socket.local_addr().unwrap().port(),
            _ => unreachable!(),
        };
        let to = format!("udpout:127.0.0.1:{port}");
        let (mut first_rx, mut first) = open(&LinkUrl::parse(&to).unwrap(), 1, 1).unwrap();
        let (mut forged_rx, mut forger) = open(&LinkUrl::parse(&to).unwrap(), 1, 1).unwrap();
        first.send(&heartbeat()).unwrap();
        while !rx.poll(|_| true).unwrap() {}
        forger.send(&heartbeat()).unwrap();
        while !rx.poll(|_| true).unwrap() {}
        tx.send(&heartbeat()).unwrap();
        let mut got = 0;
        for _ in 0..10 {
            first_rx
                .poll(|_| {
                    got += 1;
                    true
                })
                .unwrap();
            if got > 0 {
                break;
            }
        }
        assert_eq!(got, 1, "the first sender lost the link");
        let mut stolen = 0;
        forged_rx
            .poll(|_| {
                stolen += 1;
                true
            })
            .unwrap();
        assert_eq!(stolen, 0, "a forged sender took the link");
    }

    fn udpin() -> (Receiver, Sender, u16) {
        let (mut rx, tx) = open(&LinkUrl::parse("udpin:127.0.0.1:0").unwrap(), 255, 190)
            .unwrap_or_else(|e| panic!("{e}"));
        rx.pin_to_the_vehicle();
        let port = match &rx.rx {
            RxHalf::Udp { socket, .. } => socket.local_addr().unwrap().port(),
            _ => unreachable!(),
        };
        (rx, tx, port)
    }

    /// Frames of `system` in one datagram, from `socket`.
    fn datagram(socket: &std::net::UdpSocket, port: u16, system: u8, m: &MavMessage, n: usize) {
        let mut bytes = Vec::new();
        let mut buf = [0u8; MAX_FRAME];
        for k in 0..n {
            let h = MavHeader {
                system_id: system.into(),
                component_id: 1,
                sequence: k as u8,
            };
            let len = frame::encode(h, m, &mut buf);
            bytes.extend_from_slice(&buf[..len]);
        }
        socket.send_to(&bytes, ("127.0.0.1", port)).unwrap();
    }

    use mavlink::Message as _;

    /// Read until nothing comes for a receive timeout.
    fn drain(rx: &mut Receiver, got: &mut Vec<(u32, u32)>) {
        while rx
            .poll(|f| {
                got.push((f.header.system_id, f.message.message_id()));
                true
            })
            .unwrap()
        {}
    }

    /// Once the vehicle's first heartbeat came, its address is the vehicle's: the same
    /// system's heartbeats and attitudes from another address are never handed on
    /// (counted forged), and our replies still go to the vehicle.
    #[test]
    fn after_the_first_heartbeat_another_address_is_never_the_vehicle() {
        let (mut rx, mut tx, port) = udpin();
        let vehicle = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let forger = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        vehicle
            .set_read_timeout(Some(std::time::Duration::from_millis(200)))
            .unwrap();
        forger
            .set_read_timeout(Some(std::time::Duration::from_millis(50)))
            .unwrap();
        let mut got = Vec::new();
        datagram(&vehicle, port, 1, &heartbeat(), 1);
        drain(&mut rx, &mut got);
        assert_eq!(got, [(1, 0)]);
        let attitude = MavMessage::ATTITUDE(mavlink::dialects::ardupilotmega::ATTITUDE_DATA {
            roll: 1.0,
            ..Default::default()
        });
        for _ in 0..3 {
            datagram(&forger, port, 1, &heartbeat(), 1);
            datagram(&forger, port, 1, &attitude, 4);
        }
        drain(&mut rx, &mut got);
        assert_eq!(got, [(1, 0)], "a forged frame was handed on");
        assert_eq!(rx.counts().forged_datagrams, 6);
        // The real one goes on being heard, and answered.
        datagram(&vehicle, port, 1, &attitude, 1);
        drain(&mut rx, &mut got);
        assert_eq!(got.last(), Some(&(1, attitude.message_id())));
        tx.send(&heartbeat()).unwrap();
        let mut buf = [0u8; 512];
        assert!(
            vehicle.recv_from(&mut buf).is_ok(),
            "our reply went elsewhere"
        );
        assert!(
            forger.recv_from(&mut buf).is_err(),
            "our reply went to the forger"
        );
    }

    /// A flood of another system's valid frames through the vehicle's own address (a
    /// router forwarding both) is held to its own budget: the vehicle's frames in the same
    /// second are all handed on.
    #[test]
    fn a_flood_from_another_system_never_takes_the_vehicles_budget() {
        let (mut rx, _tx, port) = udpin();
        let router = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut got = Vec::new();
        datagram(&router, port, 1, &heartbeat(), 1);
        drain(&mut rx, &mut got);
        let mut flooded = 0;
        let mut ours = 1;
        // 30 000 frames: more than the one budget of 20 000 a second the link had.
        for k in 0..300 {
            datagram(&router, port, 77, &heartbeat(), 100);
            flooded += 100;
            if k % 10 == 0 {
                datagram(&router, port, 1, &heartbeat(), 1);
                ours += 1;
            }
            rx.poll(|f| {
                got.push((f.header.system_id, 0));
                true
            })
            .unwrap();
        }
        drain(&mut rx, &mut got);
        let from_vehicle = got.iter().filter(|(s, _)| *s == 1).count();
        let from_77 = got.iter().filter(|(s, _)| *s == 77).count() as u64;
        assert_eq!(from_vehicle, ours, "the vehicle's frames were dropped");
        // Within one second (the test is shorter): the others' budget, the rest a flood.
        assert!(from_77 <= OTHER_FRAMES_PER_S_MAX * 2, "{from_77}");
        assert!(rx.counts().flood > 0 && rx.counts().flood + from_77 <= flooded);
    }
}
