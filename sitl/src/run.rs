//! The simulated vehicle's loop: our plant model (1 kHz RK4, the Heavy's thrusters, the
//! scenario's current and disturbance) behind a MAVLink endpoint that answers as ArduSub.
//!
//! Every 1 ms tick the plant steps with the thrust the motor pulses ask for; at 400 Hz
//! (ticks where `floor(0.4 k)` moves on) the autopilot runs: override timeouts, the
//! pilot-input failsafe, the mixer. The state goes out at the requested intervals.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::Arc;

use anyhow::{Context, Result};
use auv_disturbance::AnyDisturbance;
use auv_plant::Plant;
use auv_shared::model::{Current, Model};
use auv_shared::runtime::clock::{now_ns, sleep_until_ns, TICK_NS};
use auv_shared::runtime::stop::StopFlag;
use auv_shared::scenario::Scenario;
use auv_shared::{State, Vector6, DT};
use auv_vehicle::ardusub::VEHICLE_COMPID;
use auv_vehicle::link::{self, Counts, Frame, LinkUrl};
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::MavHeader;

use crate::autopilot::Autopilot;
use crate::vehicle::{ardusub_loop, heartbeat, step, stream};

pub struct Options {
    pub link: LinkUrl,
    pub sysid: u8,
    /// Stop after this many seconds (None: until SIGTERM/SIGINT).
    pub duration_s: Option<f64>,
    /// No position source (no DVL): `LOCAL_POSITION_NED` is never sent.
    pub no_position: bool,
    /// Seconds from the start before the estimate has a position (ArduSub's EKF takes
    /// its GPS 10-20 s after boot): no `LOCAL_POSITION_NED` and `VFR_HUD.alt` 0 before.
    pub ekf_delay_s: f64,
    /// Write the motor pulses, arming and mode, at each change, as JSON lines.
    pub events: Option<std::path::PathBuf>,
    /// `FS_PILOT_TIMEOUT` (s).
    pub pilot_timeout_s: f64,
    /// Armed in MANUAL from the start (a pilot armed it).
    pub armed: bool,
    /// `FRAME_CONFIG` as it answers it (2, the Heavy; another value tests the vehicle
    /// service's refusal: the physics stay the Heavy's).
    pub frame_config: u32,
    /// Step the plant one tick per step request of the vehicle service (`auv run
    /// --clock lockstep --vehicle-link`), not on the clock.
    pub lockstep: bool,
    /// MAVLink 2 signing (`--signing-key`): sign, and take only frames signed with it.
    pub signing_key: Option<auv_vehicle::link::signing::Key>,
    /// Parameters set at boot (`--param NAME=VALUE`), or taken away (`None`, `--no-param`).
    pub params: Vec<(String, Option<f32>)>,
}

pub struct Report {
    pub counts: Counts,
    pub pilot_inputs: u64,
    pub ignored: u64,
    pub ticks: u64,
    /// The simulated vehicle diverged at this time (s): the sitl stopped there.
    pub diverged_at_s: Option<f64>,
}

pub fn run(scenario: &Scenario, opts: &Options, stop: &StopFlag) -> Result<Report> {
    let actuator = scenario.actuator.actuator();
    anyhow::ensure!(
        actuator.heavy().is_some(),
        "scenario {}: auv sitl simulates a BlueROV2 Heavy (ArduSub's 8-thruster frame); use a scenario with [actuator] model = \"heavy\"",
        scenario.name
    );
    let x0 = State::new(
        Vector6::from(scenario.initial.eta),
        Vector6::from(scenario.initial.nu),
    );
    let mut plant = Plant::new(Model::new(scenario.vehicle.clone())?, actuator, x0)
        .with_current(Current::from_section(&scenario.current));
    let mut disturbance = AnyDisturbance::from_scenario(scenario);
    let (mut receiver, mut sender) = link::open(&opts.link, opts.sysid, VEHICLE_COMPID)
        .with_context(|| format!("cannot open {}", opts.link))?;
    if let Some(key) = &opts.signing_key {
        link::sign(&mut receiver, &mut sender, key, 0, None);
    }
    let mut events = match &opts.events {
        Some(p) => Some(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("{}", p.display()))?,
        )),
        None => None,
    };

    // The receiver thread: checked frames to the loop.
    let (tx, rx) = mpsc::sync_channel::<Frame>(4096);
    let quit = Arc::new(AtomicBool::new(false));
    let q = quit.clone();
    let recv = std::thread::Builder::new()
        .name("sitl-rx".into())
        .spawn(move || {
            let mut dropped = 0u64;
            while !q.load(Ordering::Acquire) {
                let r = receiver.poll(|f| {
                    if tx.try_send(f.clone()).is_err() {
                        dropped += 1;
                    }
                    true
                });
                if r.is_err() {
                    std::thread::sleep(std::time::Duration::from_millis(20));
                }
            }
            let mut c = receiver.counts();
            c.flood += dropped;
            c
        })?;

    let mut ap = Autopilot::new(opts.sysid);
    ap.pilot_timeout_s = opts.pilot_timeout_s;
    ap.set_param("FRAME_CONFIG", opts.frame_config as f32);
    ap.set_param("FS_PILOT_TIMEOUT", opts.pilot_timeout_s as f32);
    for (name, value) in &opts.params {
        match value {
            Some(v) => anyhow::ensure!(
                ap.boot_param(name, *v),
                "--param {name}={}: refused (a whole number for a whole-number parameter, in its range; FS_PILOT_TIMEOUT 0.1 to 3; a name of A-Z, 0-9, _)",
                auv_shared::fmt::num(f64::from(*v))
            ),
            None => anyhow::ensure!(ap.params.remove(name), "--no-param {name}: it has no such parameter"),
        }
    }
    ap.origin = opts.lockstep && !opts.no_position;
    if opts.armed {
        ap = ap.armed_at_boot();
    }
    if opts.lockstep {
        let (k, diverged) = crate::lockstep::run(
            crate::lockstep::Parts {
                plant: &mut plant,
                disturbance: &mut disturbance,
                ap: &mut ap,
                sender: &mut sender,
                rx: &rx,
                events: events.as_mut(),
                no_position: opts.no_position,
            },
            stop,
        );
        if let Some(mut w) = events {
            let _ = w.flush();
        }
        quit.store(true, Ordering::Release);
        let counts = recv.join().unwrap_or_default();
        return Ok(Report {
            counts,
            pilot_inputs: ap.pilot_inputs,
            ignored: ap.ignored,
            ticks: k,
            diverged_at_s: diverged,
        });
    }
    let epoch = now_ns();
    let ticks = opts.duration_s.map(|d| (d / DT).round() as u64);
    let mut k: u64 = 0;
    let mut pwm = [1500u16; 8];
    let mut last_event: Option<([u16; 8], bool, u32)> = None;
    let mut last_flush = 0.0;
    let mut diverged = None;
    let mut had_position = false;
    let header_ns = epoch;
    while !stop.is_set() && ticks.is_none_or(|n| k < n) {
        let t = k as f64 * DT;
        let now = now_ns();
        let now_s = (now - epoch) as f64 * 1e-9;
        // Messages in.
        while let Ok(f) = rx.try_recv() {
            let mut replies: [Option<MavMessage>; 2] = [None, None];
            let mut n = 0;
            ap.handle(&f.header, &f.message, now_s, now as i64, &mut |m| {
                if n < 2 {
                    replies[n] = Some(m);
                    n += 1;
                }
            });
            for m in replies.into_iter().flatten() {
                let _ = sender.send(&m);
            }
        }
        ardusub_loop(&mut ap, k, now_s, &mut pwm, &mut sender);
        let ev = (pwm, ap.armed, ap.mode);
        if let Some(w) = events.as_mut() {
            if last_event != Some(ev) {
                let _ = writeln!(
                    w,
                    "{{\"t_ns\":{now},\"pwm\":{:?},\"armed\":{},\"mode\":{},\"failsafe\":{}}}",
                    pwm, ap.armed, ap.mode, ap.failsafe
                );
                last_event = Some(ev);
            }
            if now_s - last_flush > 0.05 {
                let _ = w.flush();
                last_flush = now_s;
            }
        }
        if !step(&mut plant, &mut disturbance, t, &pwm) {
            diverged = Some(t);
            break;
        }
        let position = !opts.no_position && now_s >= opts.ekf_delay_s;
        ap.origin = position;
        // A parameter list in progress: a few a tick, as ArduSub streams them.
        for _ in 0..4 {
            match ap.params.next_listed() {
                Some(m) => {
                    let _ = sender.send(&m);
                }
                None => break,
            }
        }
        if position && !had_position {
            had_position = true;
            ap.text = Some("EKF3 IMU0 is using GPS".into());
        }
        // What goes out.
        if std::mem::take(&mut ap.heartbeat_now) {
            let _ = sender.send(&heartbeat(&ap));
        }
        let x = *plant.state();
        let boot_ms = ((now - header_ns) / 1_000_000) as u32;
        for i in 0..ap.streams.len() {
            let (id, dt, due) = ap.streams[i];
            if dt <= 0.0 || now_s < due {
                continue;
            }
            ap.streams[i].2 = if now_s - due > dt {
                now_s + dt
            } else {
                due + dt
            };
            if id == 0 {
                let _ = sender.send(&heartbeat(&ap));
            } else if let Some(m) = stream(id, &x, &pwm, boot_ms, now, position) {
                let _ = sender.send(&m);
            }
        }
        k += 1;
        sleep_until_ns(epoch + k * TICK_NS);
    }
    if let Some(mut w) = events {
        let _ = w.flush();
    }
    quit.store(true, Ordering::Release);
    let counts = recv.join().unwrap_or_default();
    let _ = MavHeader::default();
    Ok(Report {
        counts,
        pilot_inputs: ap.pilot_inputs,
        ignored: ap.ignored,
        ticks: k,
        diverged_at_s: diverged,
    })
}
