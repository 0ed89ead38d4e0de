//! `auv monitor`: a live terminal dashboard (ratatui) of one vehicle: per DOF the pose,
//! reference, error and tau; per service alive/finished/dead, tick rate, deadline misses
//! and lateness; a plot of the tracking error over the last seconds. `q` or Esc quits.
//!
//! It shows no number it cannot stand behind: until a sample comes, only "no data from
//! <vehicle> yet"; the pose and the telemetry (reference, error) come in different samples,
//! so each column names the tick it is of; a service whose last heartbeat was final is
//! "finished", not dead.

use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

use anyhow::Result;
use ratatui::crossterm::event::{self, Event as TermEvent, KeyCode, KeyModifiers};
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Style};
use ratatui::symbols;
use ratatui::text::Line;
use ratatui::widgets::{Axis, Block, Chart, Dataset, GraphType, Paragraph, Row, Table};
use ratatui::Frame;

use crate::envelope::{Payload, VehicleView};
use crate::monitor::{Event, Feed};

const DOF: [&str; 6] = ["x", "y", "z", "phi", "theta", "psi"];
const HISTORY_S: f64 = 20.0;

/// What the title says of authenticity.
#[derive(Clone, Copy)]
enum Verified {
    No,
    /// Signed, and the vehicle answers our challenge.
    Live,
    Stale,
}

#[derive(Default)]
struct View {
    /// The tick of the last state (`eta`) and of the last telemetry (`eta_ref`, `e`).
    tick: u64,
    tel_tick: u64,
    eta: [f64; 6],
    eta_ref: [f64; 6],
    e: [f64; 6],
    tau: [f64; 6],
    health: BTreeMap<String, (u64, f64, u64, f64)>,
    /// The phase of each service's last heartbeat (ready, running, final).
    phase: BTreeMap<String, u32>,
    alive: BTreeMap<String, bool>,
    /// The plant's last state (FINAL) came: the run is over.
    ended: bool,
    /// Which of state, telemetry and command have come (before one, its columns are "-").
    seen: [bool; 3],
    errors: VecDeque<(f64, f64, f64)>,
    samples: u64,
    /// A vehicle run: what the vehicle last said of itself.
    vehicle: Option<VehicleView>,
}

impl View {
    fn apply(&mut self, ev: Event) {
        match ev {
            Event::Alive { service, alive, .. } => {
                self.alive.insert(service, alive);
            }
            // The title says it (Feed::fresh); nothing else is shown while stale.
            Event::Fresh { .. } => {}
            Event::Sample { env, .. } => {
                self.samples += 1;
                match env.payload {
                    Payload::State { eta, status, .. } => {
                        if env.tick < self.tick {
                            self.ended = false; // a new run
                        }
                        self.tick = env.tick;
                        self.eta = eta;
                        self.ended |= status & 1 != 0;
                        self.seen[0] = true;
                    }
                    Payload::Telemetry { eta_ref, e, .. } => {
                        self.tel_tick = env.tick;
                        self.eta_ref = eta_ref;
                        self.e = e;
                        self.seen[1] = true;
                        let t = env.tick as f64 * 1e-3;
                        let pos = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
                        let att = (e[3] * e[3] + e[4] * e[4] + e[5] * e[5]).sqrt();
                        self.errors.push_back((t, pos, att));
                        while self
                            .errors
                            .front()
                            .is_some_and(|(t0, _, _)| t - t0 > HISTORY_S)
                        {
                            self.errors.pop_front();
                        }
                    }
                    Payload::Command { tau, .. } => {
                        self.tau = tau;
                        self.seen[2] = true;
                    }
                    Payload::Health {
                        service,
                        phase,
                        deadline_misses,
                        lateness_p99_us,
                        tick_rate_hz,
                        ticks,
                        ..
                    } => {
                        self.phase.insert(service.clone(), phase);
                        self.health.insert(
                            service,
                            (ticks, tick_rate_hz, deadline_misses, lateness_p99_us),
                        );
                    }
                    Payload::Vehicle(v) => self.vehicle = Some(v),
                    Payload::Disturbance { .. } | Payload::Roster { .. } | Payload::Info(_) => {}
                }
            }
        }
    }

    fn draw(&self, f: &mut Frame, vehicle: &str, bad: u64, verified: Verified, waited_s: f64) {
        if self.samples == 0 {
            let text = format!(
                "no data from {vehicle} yet (waiting {waited_s:.0} s; {bad} rejected)  [q quits]"
            );
            f.render_widget(
                Paragraph::new(text).block(Block::bordered().title(format!(" auv {vehicle} "))),
                f.area(),
            );
            return;
        }
        let [top, vehicle_area, mid, bottom] = Layout::vertical([
            Constraint::Length(9),
            Constraint::Length(if self.vehicle.is_some() { 5 } else { 0 }),
            Constraint::Length(8),
            Constraint::Min(8),
        ])
        .areas(f.area());
        if let Some(v) = &self.vehicle {
            let (lines, colour) = vehicle_lines(v);
            f.render_widget(
                Paragraph::new(lines.join("\n"))
                    .style(Style::default().fg(colour))
                    .block(Block::bordered().title(" vehicle (what ArduSub says) ")),
                vehicle_area,
            );
        }
        let [state, tel, cmd] = self.seen;
        let or_none = |seen: bool, text: String| if seen { text } else { format!("{:>10}", "-") };
        let rows = (0..6).map(|i| {
            let unit = if i < 3 { "m" } else { "rad" };
            Row::new(vec![
                format!("{} [{unit}]", DOF[i]),
                or_none(state, format!("{:>10.4}", self.eta[i])),
                or_none(tel, format!("{:>10.4}", self.eta_ref[i])),
                or_none(tel, format!("{:>11.3e}", self.e[i])),
                or_none(cmd, format!("{:>9.2}", self.tau[i])),
            ])
        });
        let title = format!(
            " auv {vehicle}  t = {:.3} s  ({} samples, {} bad, {}) ",
            self.tick as f64 * 1e-3,
            self.samples,
            bad,
            match verified {
                Verified::Live => "signed, live",
                Verified::Stale => "STALE: the vehicle does not answer",
                Verified::No => "NOT VERIFIED",
            }
        );
        f.render_widget(
            Table::new(
                rows,
                [
                    Constraint::Length(12),
                    Constraint::Length(14),
                    Constraint::Length(16),
                    Constraint::Length(14),
                    Constraint::Length(14),
                ],
            )
            .header(
                Row::new(vec![
                    "DOF".to_string(),
                    format!("eta @{}", self.tick),
                    format!("eta_ref @{}", self.tel_tick),
                    format!("e @{}", self.tel_tick),
                    "tau [N, N m]".to_string(),
                ])
                .style(Style::default().fg(Color::Yellow)),
            )
            .block(Block::bordered().title(title)),
            top,
        );
        let services = ["plant", "controller", "disturbance", "recorder", "bridge"]
            .iter()
            .map(|s| {
                let alive = self.alive.get(*s).copied().unwrap_or(false);
                // The bridge has no heartbeat of its own: it is finished with the run.
                let phase = self.phase.get(*s).copied().unwrap_or(0);
                let finished =
                    phase == auv_shared::messages::phase::FINAL || (*s == "bridge" && self.ended);
                // Waiting for the epoch: its 0 Hz is no rate.
                let ready = phase == auv_shared::messages::phase::READY && *s != "bridge";
                let health = self.health.get(*s).copied();
                let (ticks, rate, misses, p99) = health.unwrap_or_default();
                let (word, colour) = match (finished, alive) {
                    (true, _) => ("finished", Color::Gray),
                    (false, true) if ready => ("ready", Color::Yellow),
                    (false, true) => ("alive", Color::Green),
                    (false, false) => ("DEAD", Color::Red),
                };
                // Before its first health sample a service has no numbers to show.
                let cells = match health {
                    None => vec!["-".to_string(); 4],
                    Some(_) => vec![
                        format!("{ticks}"),
                        // A finished (or not yet started) service has no rate.
                        if finished || ready {
                            "-".into()
                        } else {
                            format!("{rate:.0} Hz")
                        },
                        // The bridge has no tick deadline: no misses, no lateness.
                        if *s == "bridge" {
                            "-".into()
                        } else {
                            format!("{misses}")
                        },
                        if *s == "bridge" {
                            "-".into()
                        } else {
                            format!("{p99:.1} us")
                        },
                    ],
                };
                Row::new([s.to_string(), word.to_string()].into_iter().chain(cells))
                    .style(Style::default().fg(colour))
            });
        f.render_widget(
            Table::new(
                services,
                [
                    Constraint::Length(12),
                    Constraint::Length(9),
                    Constraint::Length(9),
                    Constraint::Length(9),
                    Constraint::Length(8),
                    Constraint::Length(11),
                ],
            )
            .header(
                Row::new(vec!["service", "", "ticks", "rate", "misses", "late p99"])
                    .style(Style::default().fg(Color::Yellow)),
            )
            .block(Block::bordered().title(" services ")),
            mid,
        );
        let pos: Vec<(f64, f64)> = self
            .errors
            .iter()
            .map(|(t, p, _)| (*t, p.max(1e-9).log10()))
            .collect();
        let att: Vec<(f64, f64)> = self
            .errors
            .iter()
            .map(|(t, _, a)| (*t, a.max(1e-9).log10()))
            .collect();
        let t1 = self.errors.back().map(|e| e.0).unwrap_or(0.0);
        // The run's time only (not the seconds before it), and the decades the error
        // spans (an error of 10 m was drawn off the top of a fixed 1e-7..10).
        let t0 = (t1 - HISTORY_S).max(0.0);
        let t1 = t1.max(t0 + 1.0);
        let (lo, hi) = decades(pos.iter().chain(att.iter()).map(|p| p.1));
        let data = vec![
            Dataset::default()
                .name("|e| position")
                .marker(symbols::Marker::Braille)
                .graph_type(GraphType::Line)
                .style(Style::default().fg(Color::Cyan))
                .data(&pos),
            Dataset::default()
                .name("|e| attitude")
                .marker(symbols::Marker::Braille)
                .graph_type(GraphType::Line)
                .style(Style::default().fg(Color::Magenta))
                .data(&att),
        ];
        f.render_widget(
            Chart::new(data)
                .block(Block::bordered().title(" tracking error, log10 (m, rad)  [q quits] "))
                .x_axis(Axis::default().bounds([t0, t1]).labels([
                    Line::from(format!("{t0:.0}")),
                    Line::from(format!("{t1:.0} s")),
                ]))
                .y_axis(
                    Axis::default()
                        .bounds([lo as f64, hi as f64])
                        .labels([lo, (lo + hi) / 2, hi].map(|d| Line::from(power_of_ten(d)))),
                ),
            bottom,
        );
    }
}

/// Age (ms) of ArduSub's last heartbeat past which the link is called lost.
const HEARTBEAT_LOST_MS: f64 = 1000.0;

/// The vehicle's lines (what a ground station shows first: armed, mode, link and state
/// rates, battery, depth source) and their colour: red when the vehicle is not being
/// flown by us or the link is lost, yellow when a stream is missing, green otherwise.
fn vehicle_lines(v: &VehicleView) -> (Vec<String>, Color) {
    if !v.heard {
        return (vec!["no heartbeat from the vehicle yet".into()], Color::Red);
    }
    let rate = |name: &str| {
        v.rates_hz
            .iter()
            .find(|(n, _)| n == name)
            .map_or(0.0, |(_, r)| *r)
    };
    let ms = |x: Option<f64>| x.map_or("never".to_string(), |m| format!("{m:.0} ms"));
    let lost = v.heartbeat_age_ms.is_none_or(|m| m > HEARTBEAT_LOST_MS);
    let first = format!(
        "{}  {}  {}{}{}",
        if v.armed { "ARMED" } else { "DISARMED" },
        if v.mode.is_empty() { "?" } else { &v.mode },
        if v.given_up {
            "given up: a pilot took the vehicle"
        } else if v.commanded {
            "flown by auv"
        } else {
            "not flown by auv"
        },
        if v.failsafe { "  FAILSAFE" } else { "" },
        match (v.overridden, v.overridden_events) {
            (true, _) => "  SOMEONE ELSE IS FLYING IT (motor outputs not ours)".to_string(),
            (false, 0) => String::new(),
            (false, n) => format!("  flown by someone else {n} time(s)"),
        },
    );
    let link = format!(
        "link: heartbeat {} ago{}, state {} old{} | ATTITUDE {:.0} Hz, LOCAL_POSITION_NED {:.0} Hz, GLOBAL_POSITION_INT {:.0} Hz",
        ms(v.heartbeat_age_ms),
        if lost { " (LOST)" } else { "" },
        ms(v.state_age_ms),
        if v.state_refused > 0 {
            format!(", {} refused", v.state_refused)
        } else {
            String::new()
        },
        rate("ATTITUDE"),
        rate("LOCAL_POSITION_NED"),
        rate("GLOBAL_POSITION_INT"),
    );
    let battery = match (v.battery_v, v.battery_pct) {
        (Some(volts), Some(p)) => format!("battery {volts:.2} V, {p} %"),
        (Some(volts), None) => format!("battery {volts:.2} V"),
        _ => "battery unknown".to_string(),
    };
    let third = format!(
        "{battery} | depth from {}{} | SERVO_OUTPUT_RAW {:.0} Hz, HEARTBEAT {:.0} Hz",
        v.depth_source,
        if v.depth_sensor {
            ""
        } else {
            ", NO depth sensor"
        },
        rate("SERVO_OUTPUT_RAW"),
        rate("HEARTBEAT"),
    );
    let missing = rate("ATTITUDE") < 1.0 || v.depth_source == "none";
    let colour = if lost || v.failsafe || v.given_up || !v.armed || !v.commanded || v.overridden {
        Color::Red
    } else if missing {
        Color::Yellow
    } else {
        Color::Green
    };
    (vec![first, link, third], colour)
}

/// The whole decades that hold `log10` values: at least two and an even number, within
/// 1e-10..1e6.
fn decades(logs: impl Iterator<Item = f64>) -> (i32, i32) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for l in logs.filter(|l| l.is_finite()) {
        lo = lo.min(l);
        hi = hi.max(l);
    }
    if !lo.is_finite() {
        return (-3, 1);
    }
    let mut lo = (lo.floor() as i32).clamp(-9, 4);
    let mut hi = (hi.ceil() as i32).clamp(lo + 2, 6);
    // An even span: the middle label is a whole decade too.
    if (hi - lo) % 2 == 1 {
        if hi < 6 {
            hi += 1;
        } else {
            lo -= 1;
        }
    }
    (lo, hi)
}

fn power_of_ten(d: i32) -> String {
    match d {
        0 => "1".into(),
        1 => "10".into(),
        d => format!("1e{d}"),
    }
}

pub fn run(mut feed: Feed, vehicle: &str) -> Result<()> {
    let mut terminal = ratatui::init();
    let mut view = View::default();
    let started = Instant::now();
    let result = (|| -> Result<()> {
        let mut last_draw = Instant::now() - Duration::from_secs(1);
        loop {
            let until = Instant::now() + Duration::from_millis(30);
            while let Some(ev) = feed.next(until.saturating_duration_since(Instant::now())) {
                view.apply(ev);
                if Instant::now() >= until {
                    break;
                }
            }
            if last_draw.elapsed() >= Duration::from_millis(100) {
                last_draw = Instant::now();
                let verified = match (feed.verifying(), feed.fresh()) {
                    (false, _) => Verified::No,
                    (true, true) => Verified::Live,
                    (true, false) => Verified::Stale,
                };
                let bad = feed.bad;
                let waited = started.elapsed().as_secs_f64();
                terminal.draw(|f| view.draw(f, vehicle, bad, verified, waited))?;
            }
            if event::poll(Duration::ZERO)? {
                if let TermEvent::Key(k) = event::read()? {
                    let ctrl_c =
                        k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
                    if k.code == KeyCode::Char('q') || k.code == KeyCode::Esc || ctrl_c {
                        return Ok(());
                    }
                }
            }
        }
    })();
    ratatui::restore();
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envelope::Envelope;
    use ratatui::backend::TestBackend;
    use ratatui::Terminal;

    fn screen(view: &View) -> String {
        let mut t = Terminal::new(TestBackend::new(100, 30)).unwrap();
        t.draw(|f| view.draw(f, "rov9", 0, Verified::No, 3.2))
            .unwrap();
        let buf = t.backend().buffer().clone();
        (0..buf.area.height)
            .map(|y| {
                (0..buf.area.width)
                    .map(|x| buf[(x, y)].symbol().to_string())
                    .collect::<String>()
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    fn sample(tick: u64, payload: Payload) -> Event {
        Event::Sample {
            key: "auv/rov9/x".into(),
            env: Envelope {
                format_version: 1,
                vehicle_id: "rov9".into(),
                run_id: 1,
                tick,
                timestamp_ns: 0,
                payload,
            },
        }
    }

    #[test]
    fn the_error_axis_spans_the_decades_of_the_error() {
        assert_eq!(decades([0.7, -2.3].into_iter()), (-3, 1));
        assert_eq!(decades([-6.5, -6.4].into_iter()), (-7, -5));
        assert_eq!(decades(std::iter::empty()), (-3, 1));
        assert_eq!(decades([f64::NAN, 9.0].into_iter()), (4, 6));
        assert_eq!(
            decades([-1.0, 1.07].into_iter()),
            (-1, 3),
            "even: 1e-1, 1e1, 1e3"
        );
        assert_eq!(power_of_ten(-3), "1e-3");
    }

    fn status(armed: bool, heartbeat_age_us: u64) -> auv_shared::messages::VehicleStatus {
        use auv_shared::messages::{depth_source, vehicle_flags as f, VehicleStatus};
        let mut mode_name = [0u8; 20];
        mode_name[..6].copy_from_slice(b"MANUAL");
        VehicleStatus {
            tick: 1000,
            heartbeat_age_us,
            state_age_us: 4_200,
            flags: f::HEARD | f::DEPTH_SENSOR | if armed { f::ARMED } else { f::NOT_COMMANDED },
            mode: 19,
            depth_source: depth_source::SENSOR,
            battery_mv: 15_870,
            battery_pct: 87,
            rate_hz: [50.0, 199.0, 0.0, 201.0, 100.0, 5.0, 2.0],
            mode_name,
            ..Default::default()
        }
    }

    /// On a vehicle run the operator sees what a ground station shows first; a lost
    /// heartbeat or a disarmed vehicle is red, and a run without one shows no block.
    #[test]
    fn a_vehicle_run_shows_armed_mode_link_battery_and_depth_source() {
        let mut v = View::default();
        v.apply(sample(
            1000,
            Payload::Vehicle(VehicleView::of(&status(true, 12_000))),
        ));
        let s = screen(&v);
        for want in [
            "ARMED  MANUAL  flown by auv",
            "heartbeat 12 ms ago",
            "state 4 ms old",
            "ATTITUDE 199 Hz",
            "LOCAL_POSITION_NED 0 Hz",
            "battery 15.87 V, 87 %",
            "depth from depth sensor only",
        ] {
            assert!(s.contains(want), "{want:?} not in\n{s}");
        }
        let (_, colour) = vehicle_lines(&VehicleView::of(&status(true, 12_000)));
        assert_eq!(colour, Color::Green);
        let (lines, colour) = vehicle_lines(&VehicleView::of(&status(false, 3_000_000)));
        assert_eq!(colour, Color::Red);
        assert!(
            lines[0].starts_with("DISARMED") && lines[1].contains("(LOST)"),
            "{lines:?}"
        );
        // Someone else flying it: red, and said on the first line; after, counted.
        let mut s = status(true, 12_000);
        s.flags |= auv_shared::messages::vehicle_flags::OVERRIDDEN;
        s.overridden_events = 1;
        let (lines, colour) = vehicle_lines(&VehicleView::of(&s));
        assert_eq!(colour, Color::Red);
        assert!(lines[0].contains("SOMEONE ELSE IS FLYING IT"), "{lines:?}");
        s.flags &= !auv_shared::messages::vehicle_flags::OVERRIDDEN;
        let (lines, colour) = vehicle_lines(&VehicleView::of(&s));
        assert_eq!(colour, Color::Green);
        assert!(
            lines[0].contains("flown by someone else 1 time(s)"),
            "{lines:?}"
        );
        let never = VehicleView::of(&auv_shared::messages::VehicleStatus::default());
        assert_eq!(
            vehicle_lines(&never).0,
            ["no heartbeat from the vehicle yet"]
        );
        let s = screen(&View {
            samples: 1,
            ..View::default()
        });
        assert!(!s.contains("vehicle (what ArduSub says)"), "{s}");
    }

    #[test]
    fn no_data_shows_no_numbers() {
        let s = screen(&View::default());
        assert!(s.contains("no data from rov9 yet (waiting 3 s"), "{s}");
        assert!(!s.contains("0.0000") && !s.contains("DEAD"), "{s}");
    }

    #[test]
    fn each_column_names_its_tick_and_a_final_heartbeat_is_finished() {
        let mut v = View::default();
        v.apply(sample(
            1200,
            Payload::State {
                eta: [1.0; 6],
                nu: [0.0; 6],
                status: 0,
                input_status: 0,
                source_ns: 0,
            },
        ));
        v.apply(sample(
            1198,
            Payload::Telemetry {
                eta_ref: [2.0; 6],
                e: [-1.0; 6],
                s: [0.0; 6],
                s_pid: [0.0; 6],
                u_r: [0.0; 6],
                saturated: false,
            },
        ));
        v.apply(sample(
            1200,
            Payload::Health {
                service: "plant".into(),
                phase: auv_shared::messages::phase::FINAL,
                status: 0,
                ticks: 1200,
                deadline_misses: 0,
                lateness_p50_us: 0.0,
                lateness_p99_us: 0.0,
                lateness_max_us: 0.0,
                tick_rate_hz: 1000.0,
            },
        ));
        let s = screen(&v);
        assert!(
            s.contains("eta @1200") && s.contains("eta_ref @1198"),
            "{s}"
        );
        // No command yet: no tau; every row names its unit.
        let x = s.lines().find(|l| l.contains("x [m]")).unwrap();
        assert!(x.trim_end_matches(['│', ' ']).ends_with('-'), "{x}");
        assert!(s.contains("psi [rad]") && s.contains("tau [N, N m]"), "{s}");
        // No health sample of the controller yet: no numbers in its row.
        let controller = s.lines().find(|l| l.contains("controller")).unwrap();
        assert!(
            !controller.chars().any(|c| c.is_ascii_digit()),
            "{controller}"
        );
        let plant = s.lines().find(|l| l.contains("plant")).unwrap();
        assert!(
            plant.contains("finished") && !plant.contains("Hz"),
            "{plant}"
        );
    }
}
