//! `auv sitl` as a test's vehicle: started on a free UDP port with `--events` (every
//! change of its motor pulses, arming and mode, CLOCK_MONOTONIC ns), read back at the end.

use std::path::PathBuf;
use std::process::{Child, Stdio};
use std::time::Duration;

use super::*;

pub struct Sitl {
    pub child: Child,
    pub port: u16,
    pub events: PathBuf,
    pub log: PathBuf,
    /// The sitl sends to the service's `udpin` port (as ArduSub and MAVProxy do with
    /// `udpout`), instead of listening.
    sends: bool,
}

#[derive(Debug, Clone, Copy)]
pub struct Event {
    pub t_ns: u64,
    /// The eight motor pulses the sitl applied from then on.
    pub pwm: [u16; 8],
    pub neutral: bool,
    pub armed: bool,
    pub failsafe: bool,
}

impl Sitl {
    pub fn start(name: &str, extra: &[&str]) -> Sitl {
        Self::start_with(name, extra, false)
    }

    pub fn start_with(name: &str, extra: &[&str], sends: bool) -> Sitl {
        let port = free_udp_port();
        let events = tmp(&format!("{name}-events.jsonl"));
        let log = tmp(&format!("{name}-sitl.log"));
        let link = if sends {
            format!("udpout:127.0.0.1:{port}")
        } else {
            format!("udpin:127.0.0.1:{port}")
        };
        let child = auv()
            .args([
                "sitl",
                "--scenario",
                "heavy-current",
                "--link",
                &link,
                "--events",
            ])
            .arg(&events)
            .args(extra)
            // ArduSub's EKF takes its position 10-20 s after boot (the sitl's default
            // 10 s); here it is ready at once unless a test says otherwise.
            .args(if extra.contains(&"--ekf-delay") {
                &[][..]
            } else {
                &["--ekf-delay", "0"][..]
            })
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap();
        // Listening once its first event (neutral, disarmed) is written.
        wait_for_lines(&events, 1, Duration::from_secs(10));
        Sitl {
            child,
            port,
            events,
            log,
            sends,
        }
    }

    pub fn link(&self) -> String {
        if self.sends {
            format!("udpin:127.0.0.1:{}", self.port)
        } else {
            format!("udpout:127.0.0.1:{}", self.port)
        }
    }

    /// Its motors have run: an event armed and off neutral.
    pub fn flown(&self) -> bool {
        std::fs::read_to_string(&self.events).is_ok_and(|t| {
            t.lines().any(|l| {
                let v = json(l);
                v["armed"] == true
                    && v["pwm"]
                        .as_array()
                        .is_some_and(|p| p.iter().any(|p| p != 1500))
            })
        })
    }

    pub fn stop(mut self) -> (Vec<Event>, String) {
        signal(self.child.id() as i32, libc::SIGINT);
        let _ = self.child.wait();
        let text = std::fs::read_to_string(&self.events).unwrap();
        let events = text
            .lines()
            .map(|l| {
                let v = json(l);
                let pwm: Vec<u16> = v["pwm"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|p| p.as_u64().unwrap() as u16)
                    .collect();
                Event {
                    t_ns: v["t_ns"].as_u64().unwrap(),
                    pwm: pwm.try_into().unwrap(),
                    neutral: v["pwm"].as_array().unwrap().iter().all(|p| p == 1500),
                    armed: v["armed"].as_bool().unwrap(),
                    failsafe: v["failsafe"].as_bool().unwrap(),
                }
            })
            .collect();
        (events, std::fs::read_to_string(&self.log).unwrap())
    }
}
