//! A dashboard page as a test sees it: `auv dashboard` started, and WebSocket clients of
//! its `/ws` that read (or do not read) its JSON frames.
#![allow(dead_code)]

use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use auv_bridge::envelope::{encode, Envelope, Payload, FORMAT_VERSION};
use auv_bridge::zenoh::{self, Wait};
use serde_json::Value;
use tungstenite::{Message, WebSocket};

/// `auv dashboard --listen 127.0.0.1:<http> <args>`, its stderr in `log`; killed when
/// dropped (a failing test leaves no dashboard behind).
pub fn dashboard(http: u16, args: &[&str], log: &Path) -> Dashboard {
    Dashboard(
        super::auv()
            .arg("dashboard")
            .args(["--listen", &format!("127.0.0.1:{http}")])
            .args(args)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(log).unwrap())
            .spawn()
            .unwrap(),
    )
}

pub struct Dashboard(pub Child);

impl Dashboard {
    pub fn id(&self) -> u32 {
        self.0.id()
    }

    pub fn kill(&mut self) -> std::io::Result<()> {
        self.0.kill()
    }

    pub fn wait(&mut self) -> std::io::Result<std::process::ExitStatus> {
        self.0.wait()
    }
}

impl Drop for Dashboard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

pub struct Page {
    ws: WebSocket<TcpStream>,
    pub frames: u64,
    pub drops: u64,
}

impl Page {
    /// Connect to `/ws`, retrying while the dashboard starts.
    pub fn open(http: u16, timeout: Duration) -> Page {
        let t0 = Instant::now();
        loop {
            if let Ok(tcp) = TcpStream::connect(("127.0.0.1", http)) {
                tcp.set_read_timeout(Some(Duration::from_millis(200)))
                    .unwrap();
                if let Ok((ws, _)) = tungstenite::client(format!("ws://127.0.0.1:{http}/ws"), tcp) {
                    return Page {
                        ws,
                        frames: 0,
                        drops: 0,
                    };
                }
            }
            assert!(t0.elapsed() < timeout, "no dashboard on port {http}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// The next frame, or `None` after about 200 ms without one.
    pub fn next(&mut self) -> Option<Value> {
        loop {
            match self.ws.read() {
                Ok(Message::Text(t)) => {
                    self.frames += 1;
                    let v: Value = serde_json::from_str(&t)
                        .unwrap_or_else(|e| panic!("a frame that is not JSON ({e}): {t}"));
                    if v["type"] == "client" {
                        self.drops = v["drops"].as_u64().unwrap();
                    }
                    return Some(v);
                }
                Ok(_) => continue,
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return None
                }
                Err(e) => panic!("the dashboard's WebSocket: {e}"),
            }
        }
    }

    /// A frame if one is there now (reads already buffered, waits at most 1 ms).
    pub fn next_now(&mut self) -> Option<Value> {
        self.ws
            .get_ref()
            .set_read_timeout(Some(Duration::from_millis(1)))
            .unwrap();
        let f = self.next();
        self.ws
            .get_ref()
            .set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        f
    }

    /// Read frames until `f` returns `Some`, failing after `timeout`.
    pub fn until<T>(
        &mut self,
        timeout: Duration,
        what: &str,
        mut f: impl FnMut(&Value) -> Option<T>,
    ) -> T {
        let t0 = Instant::now();
        loop {
            if let Some(v) = self.next() {
                if let Some(x) = f(&v) {
                    return x;
                }
            }
            assert!(
                t0.elapsed() < timeout,
                "no frame within {timeout:?}: {what}"
            );
        }
    }
}

/// A sample frame's vehicle, topic (`state`, `health`, ...) and payload.
pub fn sample(v: &Value) -> Option<(&str, &str, &Value)> {
    if v["type"] != "sample" {
        return None;
    }
    let env = &v["env"];
    let (topic, p) = env["payload"].as_object()?.iter().next()?;
    Some((env["vehicle_id"].as_str()?, topic.as_str(), p))
}

/// An unsigned sample of `vehicle` at `tick` (run 1), as a peer without a key puts it.
pub fn forged(vehicle: &str, tick: u64, payload: Payload) -> Vec<u8> {
    encode(&Envelope {
        format_version: FORMAT_VERSION,
        vehicle_id: vehicle.to_string(),
        run_id: 1,
        tick,
        timestamp_ns: tick,
        payload,
    })
}

/// An unsigned state of `vehicle` at `tick` (eta = tick), as a peer without a key puts it.
pub fn state(vehicle: &str, tick: u64) -> Vec<u8> {
    forged(
        vehicle,
        tick,
        Payload::State {
            eta: [tick as f64; 6],
            nu: [0.0; 6],
            status: 0,
            input_status: 0,
            source_ns: 0,
        },
    )
}

/// A Zenoh peer of the test's own, listening where the dashboard connects.
pub fn peer(port: u16) -> zenoh::Session {
    let config = auv_bridge::zconfig::bridge(None, Some(&super::endpoint(port))).unwrap();
    zenoh::open(config).wait().unwrap()
}
