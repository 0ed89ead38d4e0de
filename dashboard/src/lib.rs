//! `auv dashboard`: the operator's browser dashboard of one vehicle or a fleet, fed
//! through Zenoh.
//!
//! Its own crate because it is the only place with tokio and an HTTP/WebSocket server
//! (axum): it runs on the operator's side, as one more Zenoh subscriber, never on a
//! vehicle's tick path, and nothing of it is linked into the 1 kHz services. The decoding,
//! key expressions, Zenoh configuration and `--trust` verification are the bridge's
//! ([`auv_bridge::monitor::Feed`]), shared with `auv monitor`.
//!
//! - [`decimate`]: at most 50 Hz per series, the latest value always delivered.
//! - [`fleet`]: what the page is told at connect time (vehicles, services, counts).
//! - [`history`]: each vehicle's run as plotted, bounded, so a page opened late starts
//!   from tick 0.
//! - [`finite`]: NaN and infinity from the network (`null` in a frame, counted).
//! - [`hub`]: the Zenoh thread: feed -> fleet -> frames (broadcast, never blocked).
//! - [`server`]: the page and the WebSocket, one task per client, drops counted.
//! - [`clients`]: the cap on pages (503 past it); [`priority`]: its threads at nice 10.
//! - [`runs`]: the runs kept on the vehicle, a tarball each; [`register`]: BlueOS's
//!   `/register_service` (the page as a BlueOS extension).
//!
//! Read-only by construction: it declares no publisher or queryable on Zenoh (only
//! subscribers and `info` queries), and its HTTP side has GET routes only; what a browser
//! sends on the WebSocket is read and discarded.

use std::net::SocketAddr;

use anyhow::{Context, Result};
use auv_bridge::monitor::Trust;

pub mod clients;
pub mod decimate;
pub mod finite;
pub mod fleet;
pub mod history;
pub mod hub;
pub mod priority;
pub mod register;
pub mod runs;
pub mod server;

pub struct Options {
    pub listen: SocketAddr,
    pub zenoh: auv_bridge::zenoh::Config,
    /// With keys: one verified feed per trusted vehicle; without: every vehicle, unverified.
    pub trust: Option<Trust>,
    /// Pages served at once ([`clients`]).
    pub max_clients: usize,
    /// The nice value of its threads ([`priority`]; 0: as started).
    pub nice: i32,
    /// The run directories offered for download ([`runs`]), if any.
    pub runs: Option<std::path::PathBuf>,
}

/// The kernel's send buffer of each page's connection. Small, so that a page that stalls
/// has at most a fraction of a second of frames waiting in the kernel and the rest of its
/// backlog in its bounded queue ([`hub::QUEUE`]), where the oldest are dropped and
/// counted: when it reads again, what it gets is recent. (Linux's default grows to 4 MB:
/// half a minute of one vehicle's frames, all of them stale.)
pub const SEND_BUFFER: usize = 128 * 1024;

/// The listening socket (each accepted connection inherits its send buffer size).
pub fn bind(addr: SocketAddr) -> Result<std::net::TcpListener> {
    use socket2::{Domain, Socket, Type};
    let s = Socket::new(Domain::for_address(addr), Type::STREAM, None)?;
    s.set_reuse_address(true)?;
    s.set_send_buffer_size(SEND_BUFFER)?;
    s.bind(&addr.into())
        .and_then(|()| s.listen(1024))
        .with_context(|| format!("--listen {addr}"))?;
    s.set_nonblocking(true)?;
    Ok(s.into())
}

/// Bind, connect, serve until killed. The port is bound first, so a port in use is a
/// clear error before anything else starts.
pub fn run(o: Options) -> Result<()> {
    anyhow::ensure!(
        (1..=clients::MOST).contains(&o.max_clients),
        "--max-clients {}: 1 to {}",
        o.max_clients,
        clients::MOST
    );
    // First: every thread started later inherits it.
    priority::lower(o.nice)?;
    let listener = bind(o.listen)?;
    let session = auv_bridge::monitor::open_session(o.zenoh)?;
    let hub = hub::spawn(session, o.trust)?;
    let addr = listener.local_addr()?;
    eprintln!("auv dashboard: http://{addr}/");
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    rt.block_on(async move {
        let listener = tokio::net::TcpListener::from_std(listener)?;
        let shared = server::Shared {
            hub,
            clients: clients::Clients::new(o.max_clients),
            runs: o.runs.map(std::sync::Arc::from),
        };
        server::serve(listener, shared).await
    })
}
