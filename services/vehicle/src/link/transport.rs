//! The byte transports under a MAVLink link: UDP (in and out), TCP (in and out), serial.
//! Each opens as a receiving half and a sending half, for two threads.

use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::url::LinkUrl;

/// How long a receive waits before it returns to check whether to stop.
pub const RECV_TIMEOUT: Duration = Duration::from_millis(20);
/// A `udpin` peer silent this long may be replaced by another sender.
pub const PEER_SILENT: Duration = Duration::from_secs(1);
/// How long opening a TCP connection or waiting for one may take.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// Where a UDP reply goes: fixed (`udpout`) or the good sender (`udpin`, see
/// [`RxHalf::learn`]).
pub type Peer = Arc<Mutex<Option<SocketAddr>>>;

pub enum RxHalf {
    Udp {
        socket: UdpSocket,
        peer: Peer,
        learns: bool,
        /// When the peer last sent a good frame (`udpin`).
        heard: Option<Instant>,
        /// The vehicle's address, once its first heartbeat came: the only one heard
        /// from, and answered, for the rest of the link's life.
        pinned: Option<SocketAddr>,
    },
    Stream(Box<dyn Read + Send>),
}

pub enum TxHalf {
    Udp { socket: UdpSocket, peer: Peer },
    Stream(Box<dyn Write + Send>),
}

/// One read: the bytes, and for UDP the datagram's sender.
pub struct Received {
    pub len: usize,
    pub from: Option<SocketAddr>,
}

pub fn open(url: &LinkUrl) -> io::Result<(RxHalf, TxHalf)> {
    match url {
        LinkUrl::UdpIn(addr) => {
            let socket = UdpSocket::bind(addr)?;
            socket.set_read_timeout(Some(RECV_TIMEOUT))?;
            let peer: Peer = Arc::new(Mutex::new(None));
            Ok((
                RxHalf::Udp {
                    socket: socket.try_clone()?,
                    peer: peer.clone(),
                    learns: true,
                    heard: None,
                    pinned: None,
                },
                TxHalf::Udp { socket, peer },
            ))
        }
        LinkUrl::UdpOut(host) => {
            let to = resolve(host)?;
            let any: SocketAddr = if to.is_ipv4() {
                "0.0.0.0:0".parse().unwrap_or(to)
            } else {
                "[::]:0".parse().unwrap_or(to)
            };
            let socket = UdpSocket::bind(any)?;
            // Connected: datagrams from anyone but the vehicle never reach us.
            socket.connect(to)?;
            socket.set_read_timeout(Some(RECV_TIMEOUT))?;
            let peer: Peer = Arc::new(Mutex::new(Some(to)));
            Ok((
                RxHalf::Udp {
                    socket: socket.try_clone()?,
                    peer: peer.clone(),
                    learns: false,
                    heard: None,
                    pinned: None,
                },
                TxHalf::Udp { socket, peer },
            ))
        }
        LinkUrl::TcpOut(host) => {
            let stream = TcpStream::connect_timeout(&resolve(host)?, CONNECT_TIMEOUT)?;
            stream_halves(stream)
        }
        LinkUrl::TcpIn(addr) => {
            let listener = TcpListener::bind(addr)?;
            listener.set_nonblocking(true)?;
            let until = Instant::now() + CONNECT_TIMEOUT;
            loop {
                match listener.accept() {
                    Ok((stream, _)) => {
                        stream.set_nonblocking(false)?;
                        return stream_halves(stream);
                    }
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock && Instant::now() < until => {
                        std::thread::sleep(Duration::from_millis(10))
                    }
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                        return Err(io::Error::new(
                            io::ErrorKind::TimedOut,
                            format!("nobody connected to tcpin:{addr} within {CONNECT_TIMEOUT:?}"),
                        ))
                    }
                    Err(e) => return Err(e),
                }
            }
        }
        LinkUrl::Serial { path, baud } => {
            let port = serialport::new(path, *baud)
                .timeout(RECV_TIMEOUT)
                .open()
                .map_err(|e| io::Error::other(format!("{path}: {e}")))?;
            let tx = port
                .try_clone()
                .map_err(|e| io::Error::other(format!("{path}: {e}")))?;
            Ok((RxHalf::Stream(Box::new(port)), TxHalf::Stream(Box::new(tx))))
        }
    }
}

fn resolve(host: &str) -> io::Result<SocketAddr> {
    host.to_socket_addrs()?
        .next()
        .ok_or_else(|| io::Error::new(io::ErrorKind::NotFound, format!("{host}: no address")))
}

fn stream_halves(stream: TcpStream) -> io::Result<(RxHalf, TxHalf)> {
    stream.set_read_timeout(Some(RECV_TIMEOUT))?;
    // A peer that stops reading must not hold the sender (and its watchdog) in a write.
    stream.set_write_timeout(Some(RECV_TIMEOUT))?;
    stream.set_nodelay(true)?;
    let tx = stream.try_clone()?;
    Ok((
        RxHalf::Stream(Box::new(stream)),
        TxHalf::Stream(Box::new(tx)),
    ))
}

impl RxHalf {
    /// One datagram or one chunk of the stream; `Ok(None)` when nothing came within
    /// [`RECV_TIMEOUT`].
    pub fn recv(&mut self, buf: &mut [u8]) -> io::Result<Option<Received>> {
        let r = match self {
            RxHalf::Udp { socket, .. } => socket.recv_from(buf).map(|(len, from)| Received {
                len,
                from: Some(from),
            }),
            RxHalf::Stream(s) => match s.read(buf) {
                Ok(0) => {
                    return Err(io::Error::new(
                        io::ErrorKind::UnexpectedEof,
                        "the other end closed the link",
                    ))
                }
                Ok(len) => Ok(Received { len, from: None }),
                Err(e) => Err(e),
            },
        };
        match r {
            Ok(r) => Ok(Some(r)),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(None)
            }
            // A UDP send to a closed port reports ECONNREFUSED on the next receive.
            Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => Ok(None),
            Err(e) => Err(e),
        }
    }

    /// `udpin`: replies go to the sender of good frames; another sender takes the link
    /// only after the current one has been silent for [`PEER_SILENT`] (a restarted
    /// peer on a new port), never while it speaks (a forged frame from elsewhere).
    /// Whether a datagram from `from` is to be read: before the vehicle is known, from
    /// anyone; after, from its address only. A vehicle that comes back from another
    /// address (a restarted router) is not taken back during the link's life: without
    /// signing nothing tells it from a forger, and the watchdog and ArduSub's failsafes
    /// act on the silence.
    pub fn is_pinned_to(&self, from: SocketAddr) -> bool {
        match self {
            RxHalf::Udp {
                pinned: Some(p), ..
            } => *p == from,
            _ => true,
        }
    }

    /// The vehicle's heartbeat came from `from`: it is the vehicle's address, and the
    /// one answered.
    pub fn pin(&mut self, from: SocketAddr) {
        if let RxHalf::Udp {
            peer,
            learns,
            pinned,
            heard,
            ..
        } = self
        {
            *pinned = Some(from);
            *heard = Some(Instant::now());
            if *learns {
                if let Ok(mut p) = peer.lock() {
                    *p = Some(from);
                }
            }
        }
    }

    pub fn learn(&mut self, from: SocketAddr) {
        if let RxHalf::Udp {
            peer,
            learns: true,
            heard,
            pinned: None,
            ..
        } = self
        {
            let Ok(mut p) = peer.lock() else { return };
            let now = Instant::now();
            let silent = heard.is_none_or(|t| now.duration_since(t) > PEER_SILENT);
            if *p == Some(from) || p.is_none() || silent {
                *p = Some(from);
                *heard = Some(now);
            }
        }
    }
}

impl TxHalf {
    /// Send one frame. `Ok(false)`: nowhere to send yet (`udpin` before anyone spoke).
    pub fn send(&mut self, bytes: &[u8]) -> io::Result<bool> {
        match self {
            TxHalf::Udp { socket, peer } => {
                let to = peer.lock().ok().and_then(|p| *p);
                let Some(to) = to else { return Ok(false) };
                let r = if socket.peer_addr().is_ok() {
                    socket.send(bytes)
                } else {
                    socket.send_to(bytes, to)
                };
                match r {
                    Ok(_) => Ok(true),
                    // Nobody listening there (yet): a datagram lost, not a broken link.
                    Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => Ok(false),
                    Err(e) => Err(e),
                }
            }
            TxHalf::Stream(s) => s.write_all(bytes).map(|()| true),
        }
    }
}
