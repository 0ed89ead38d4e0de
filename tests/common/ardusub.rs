//! ArduSub's own SITL (`../shared/ardusub/ardusub`, ArduPilot's code) for the tests that
//! fly it, and the two witnesses of those tests:
//!
//! - [`Proxy`]: a TCP relay between the vehicle service and ArduSub's SERIAL0 that keeps
//!   what went over the wire each way (commands, acks, overrides, texts; per-second counts
//!   of the state messages);
//! - [`Witness`]: a second link to ArduSub (SERIAL1) that keeps what ArduSub says of
//!   itself: its heartbeats (armed, mode), motor pulses, depth and texts.
//!
//! Each SITL runs in a scratch directory of its own with its own instance (`-I`, ports
//! 5760 + 10 I and up).

#![allow(dead_code)]

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use auv_vehicle::link::frame::Decoder;
use auv_vehicle::link::{self, LinkUrl};
use auv_vehicle::mavlink::dialects::ardupilotmega::{
    MavCmd, MavMessage, MavModeFlag, COMMAND_LONG_DATA, RC_CHANNELS_OVERRIDE_DATA,
};

use crate::common::{mono_ns, tmp};

/// The ArduSub SITL binary, or `None` (said, unless `AUV_REQUIRE_ARDUSUB=1`: then a
/// failure).
pub fn binary() -> Option<PathBuf> {
    let path = std::env::var_os("AUV_ARDUSUB")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/ardusub/ardusub")
        });
    if path.is_file() {
        return Some(path);
    }
    if std::env::var("AUV_REQUIRE_ARDUSUB").as_deref() == Ok("1") {
        panic!(
            "AUV_REQUIRE_ARDUSUB=1 and no ArduSub SITL at {}",
            path.display()
        );
    }
    eprintln!("SKIPPED: no ArduSub SITL at {}", path.display());
    None
}

pub struct ArduSub {
    child: Child,
    pub instance: u16,
    pub dir: PathBuf,
}

impl ArduSub {
    /// ArduSub as a BlueROV2 Heavy (`vectored_6dof`, `sub-6dof.parm` beside the binary),
    /// home at 0 m, with `extra` parameter lines appended to its defaults.
    pub fn start(bin: &PathBuf, name: &str, instance: u16, extra: &[&str]) -> ArduSub {
        let dir = tmp(&format!("ardusub-{name}"));
        std::fs::create_dir_all(&dir).unwrap();
        let mut parm = std::fs::read_to_string(bin.with_file_name("sub-6dof.parm")).unwrap();
        for line in extra {
            parm.push_str(line);
            parm.push('\n');
        }
        let parm_path = dir.join("defaults.parm");
        std::fs::write(&parm_path, parm).unwrap();
        let child = Command::new(bin)
            .current_dir(&dir)
            .args(["--model", "vectored_6dof", "--speedup", "1", "--defaults"])
            .arg(&parm_path)
            .args([
                &format!("-I{instance}"),
                "--home",
                "-35.363261,149.165230,0,0",
                "--serial0",
                "tcp:0",
            ])
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(dir.join("ardusub.log")).unwrap())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        ArduSub {
            child,
            instance,
            dir,
        }
    }

    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    pub fn port(&self, serial: u16) -> u16 {
        5760 + 10 * self.instance
            + match serial {
                0 => 0,
                1 => 2,
                _ => 3,
            }
    }

    /// Connect to SERIAL`serial` once it listens.
    pub fn connect(&self, serial: u16, sysid: u8, compid: u8) -> (link::Receiver, link::Sender) {
        let url = LinkUrl::parse(&format!("tcp:127.0.0.1:{}", self.port(serial))).unwrap();
        let until = Instant::now() + Duration::from_secs(30);
        loop {
            match link::open(&url, sysid, compid) {
                Ok(l) => return l,
                Err(e) if Instant::now() < until => {
                    let _ = e;
                    std::thread::sleep(Duration::from_millis(200));
                }
                Err(e) => panic!("ArduSub SITL -I{}: {e}", self.instance),
            }
        }
    }
}

impl Drop for ArduSub {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A message as one of the witnesses kept it, with its CLOCK_MONOTONIC time.
#[derive(Clone, Debug)]
pub struct Seen {
    pub t_ns: u64,
    /// The sender's system id.
    pub sysid: u32,
    pub message: MavMessage,
}

/// What ArduSub says of itself on SERIAL1.
pub struct Witness {
    pub seen: Arc<Mutex<Vec<Seen>>>,
    quit: Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

fn kept(m: &MavMessage) -> bool {
    matches!(
        m,
        MavMessage::HEARTBEAT(_)
            | MavMessage::SERVO_OUTPUT_RAW(_)
            | MavMessage::STATUSTEXT(_)
            | MavMessage::GLOBAL_POSITION_INT(_)
            | MavMessage::LOCAL_POSITION_NED(_)
            | MavMessage::COMMAND_ACK(_)
            | MavMessage::COMMAND_LONG(_)
            | MavMessage::RC_CHANNELS_OVERRIDE(_)
            | MavMessage::PARAM_SET(_)
    )
}

impl Witness {
    /// On SERIAL1, as system 250 (not a ground station ArduSub takes pilot input from),
    /// with the motor pulses and the position at 20 Hz, the heartbeat at 50 Hz, asked for
    /// this link.
    pub fn start(sub: &ArduSub) -> Witness {
        let (mut rx, mut tx) = sub.connect(1, 250, 1);
        let seen = Arc::new(Mutex::new(Vec::new()));
        let quit = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (s, q) = (seen.clone(), quit.clone());
        let thread = std::thread::spawn(move || {
            let mut asked = Instant::now() - Duration::from_secs(10);
            while !q.load(std::sync::atomic::Ordering::Acquire) {
                if asked.elapsed() > Duration::from_secs(2) {
                    asked = Instant::now();
                    for (id, us) in [
                        (36.0, 50_000.0),
                        (32.0, 50_000.0),
                        (33.0, 50_000.0),
                        (0.0, 100_000.0),
                    ] {
                        let _ = tx.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                            command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                            param1: id,
                            param2: us,
                            target_system: 1,
                            target_component: 1,
                            ..Default::default()
                        }));
                    }
                }
                let r = rx.poll(|f| {
                    if kept(&f.message) {
                        s.lock().unwrap().push(Seen {
                            t_ns: mono_ns(),
                            sysid: f.header.system_id.into(),
                            message: f.message.clone(),
                        });
                    }
                    true
                });
                if r.is_err() {
                    std::thread::sleep(Duration::from_millis(50));
                }
            }
        });
        Witness {
            seen,
            quit,
            thread: Some(thread),
        }
    }

    pub fn snapshot(&self) -> Vec<Seen> {
        self.seen.lock().unwrap().clone()
    }

    /// Wait until ArduSub's EKF has a position (its first `LOCAL_POSITION_NED`), or, for
    /// a vehicle without one, `settle` after its first `GLOBAL_POSITION_INT`.
    pub fn wait_ready(&self, position: bool, timeout: Duration) {
        let until = Instant::now() + timeout;
        while Instant::now() < until {
            let s = self.seen.lock().unwrap();
            let got = s.iter().any(|m| match &m.message {
                MavMessage::LOCAL_POSITION_NED(_) => position,
                MavMessage::GLOBAL_POSITION_INT(_) => !position,
                _ => false,
            });
            drop(s);
            if got {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        panic!(
            "ArduSub had no {} within {timeout:?}",
            if position {
                "position estimate"
            } else {
                "depth"
            }
        );
    }

    /// ArduSub's heartbeats (its own, system 1): `(t_ns, armed, mode)`.
    pub fn heartbeats(&self) -> Vec<(u64, bool, u32)> {
        self.snapshot()
            .iter()
            .filter(|m| m.sysid == 1)
            .filter_map(|m| match &m.message {
                MavMessage::HEARTBEAT(h) => Some((
                    m.t_ns,
                    h.base_mode
                        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
                    h.custom_mode,
                )),
                _ => None,
            })
            .collect()
    }

    /// Whether ArduSub says it is disarmed within `within` (a disarm sent as a run ends
    /// reaches this link's heartbeat some milliseconds after the run has exited).
    pub fn disarmed_within(&self, within: Duration) -> bool {
        let until = Instant::now() + within;
        loop {
            if self.heartbeats().last().is_some_and(|h| !h.1) {
                return true;
            }
            if Instant::now() >= until {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn texts(&self) -> Vec<String> {
        self.snapshot()
            .iter()
            .filter_map(|m| match &m.message {
                MavMessage::STATUSTEXT(t) => Some(
                    t.text
                        .to_str()
                        .unwrap_or("")
                        .trim_end_matches('\0')
                        .to_string(),
                ),
                _ => None,
            })
            .collect()
    }

    /// ArduSub's depth sensor's depths (m): `GLOBAL_POSITION_INT.relative_alt`.
    pub fn depths(&self) -> Vec<(u64, f64)> {
        self.snapshot()
            .iter()
            .filter_map(|m| match &m.message {
                MavMessage::GLOBAL_POSITION_INT(g) => {
                    Some((m.t_ns, -f64::from(g.relative_alt) / 1000.0))
                }
                _ => None,
            })
            .collect()
    }
}

impl Drop for Witness {
    fn drop(&mut self) {
        self.quit.store(true, std::sync::atomic::Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Which way a frame went through the [`Proxy`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Way {
    /// From the vehicle service to ArduSub.
    ToVehicle,
    /// From ArduSub to the vehicle service.
    FromVehicle,
}

/// A TCP relay between one client and ArduSub's SERIAL0: the wire as the witness.
pub struct Proxy {
    pub port: u16,
    /// Frames kept (see [`kept`]), each way.
    pub frames: Arc<Mutex<Vec<(Way, Seen)>>>,
    /// `ATTITUDE` frames from ArduSub, per second since the relay connected.
    pub attitude_per_s: Arc<Mutex<Vec<u32>>>,
}

impl Proxy {
    pub fn start(sub: &ArduSub) -> Proxy {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let upstream = sub.port(0);
        let frames = Arc::new(Mutex::new(Vec::new()));
        let attitude_per_s = Arc::new(Mutex::new(Vec::new()));
        let (f, a) = (frames.clone(), attitude_per_s.clone());
        std::thread::spawn(move || {
            let Ok((client, _)) = listener.accept() else {
                return;
            };
            let Ok(vehicle) = TcpStream::connect(("127.0.0.1", upstream)) else {
                return;
            };
            let t0 = mono_ns();
            let pipe = |mut from: TcpStream, mut to: TcpStream, way: Way| {
                let (f, a) = (f.clone(), a.clone());
                std::thread::spawn(move || {
                    let mut d = Decoder::default();
                    let mut buf = [0u8; 4096];
                    loop {
                        let n = match from.read(&mut buf) {
                            Ok(0) | Err(_) => break,
                            Ok(n) => n,
                        };
                        if to.write_all(&buf[..n]).is_err() {
                            break;
                        }
                        let now = mono_ns();
                        d.push(&buf[..n], |fr| {
                            if way == Way::FromVehicle {
                                if let MavMessage::ATTITUDE(_) = fr.message {
                                    let s = ((now - t0) / 1_000_000_000) as usize;
                                    let mut a = a.lock().unwrap();
                                    if a.len() <= s {
                                        a.resize(s + 1, 0);
                                    }
                                    a[s] += 1;
                                }
                            }
                            if kept(&fr.message) {
                                f.lock().unwrap().push((
                                    way,
                                    Seen {
                                        t_ns: now,
                                        sysid: fr.header.system_id.into(),
                                        message: fr.message,
                                    },
                                ));
                            }
                        });
                    }
                    let _ = to.shutdown(std::net::Shutdown::Both);
                })
            };
            let up = pipe(
                client.try_clone().unwrap(),
                vehicle.try_clone().unwrap(),
                Way::ToVehicle,
            );
            let down = pipe(vehicle, client, Way::FromVehicle);
            let _ = up.join();
            let _ = down.join();
        });
        Proxy {
            port,
            frames,
            attitude_per_s,
        }
    }

    pub fn link(&self) -> String {
        format!("tcp:127.0.0.1:{}", self.port)
    }

    pub fn frames(&self) -> Vec<(Way, Seen)> {
        self.frames.lock().unwrap().clone()
    }
}

/// A second ground station on system 255 (QGroundControl beside us), on SERIAL2.
pub struct Gcs {
    tx: link::Sender,
    _rx: link::Receiver,
}

impl Gcs {
    pub fn connect(sub: &ArduSub) -> Gcs {
        let (rx, tx) = sub.connect(2, 255, 190);
        Gcs { tx, _rx: rx }
    }

    fn command(&mut self, command: MavCmd, p: [f32; 2]) {
        let _ = self.tx.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            command,
            param1: p[0],
            param2: p[1],
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }));
    }

    pub fn disarm(&mut self) {
        self.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0, 0.0]);
    }

    pub fn arm(&mut self) {
        self.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0]);
    }

    /// The pilot's sticks: `RC_CHANNELS_OVERRIDE` of channels 1-6 at 1 kHz for `for_`.
    pub fn sticks(&mut self, channels: [u16; 6], for_: Duration) {
        let o = MavMessage::RC_CHANNELS_OVERRIDE(RC_CHANNELS_OVERRIDE_DATA {
            target_system: 1,
            target_component: 1,
            chan1_raw: channels[0],
            chan2_raw: channels[1],
            chan3_raw: channels[2],
            chan4_raw: channels[3],
            chan5_raw: channels[4],
            chan6_raw: channels[5],
            ..Default::default()
        });
        let until = Instant::now() + for_;
        while Instant::now() < until {
            let _ = self.tx.send(&o);
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// `MAV_CMD_DO_SET_MODE` to an ArduSub custom mode.
    pub fn mode(&mut self, mode: u32) {
        self.command(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, mode as f32]);
    }
}
