//! The head-to-head's measures: per flight, over the hold (from the metrics window's start
//! to the first step) the RMS error in x, y, z and attitude; over the step (from it to the
//! end) the RMS and largest depth error. Errors against the same reference, by ArduSub's
//! own estimate.

use std::fmt::Write as _;

use auv_shared::scenario::Scenario;

use super::Flight;

/// `[from, to)` (s).
pub type Window = (f64, f64);

/// The hold and the step windows of a scenario (no step: the metrics window, none).
/// Both within the run (a run cut short before its step has no step window).
pub fn windows(s: &Scenario) -> (Window, Option<Window>) {
    let end = s.duration_s;
    let from = s.metrics.window_s[0].min(end);
    match s.reference.steps.as_deref().and_then(|st| st.first()) {
        Some(step) if step[0] > from && step[0] < end => ((from, step[0]), Some((step[0], end))),
        _ => ((from, s.metrics.window_s[1].min(end)), None),
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Measures {
    pub name: String,
    pub who: String,
    /// RMS of e_x, e_y, e_z over the hold (m); x, y none where the mode does not hold them.
    pub hold_xy: Option<[f64; 2]>,
    pub hold_z: f64,
    /// RMS of |e| in roll, pitch, yaw over the hold (rad).
    pub hold_attitude: f64,
    /// RMS and largest |e_z| over the step (m).
    pub step_z: Option<(f64, f64)>,
    /// Samples in the hold window (none: nothing to judge by).
    pub hold_samples: usize,
}

fn rms(v: impl Iterator<Item = f64>) -> (f64, usize) {
    let (mut ss, mut n) = (0.0, 0);
    for x in v {
        ss += x * x;
        n += 1;
    }
    (
        if n == 0 {
            f64::NAN
        } else {
            (ss / n as f64).sqrt()
        },
        n,
    )
}

pub fn measure(f: &Flight, hold: Window, step: Option<Window>) -> Measures {
    let within = |w: Window| f.samples.iter().filter(move |s| s.t >= w.0 && s.t < w.1);
    let e = |s: &super::Sample, i: usize| s.eta[i] - s.eta_ref[i];
    let axis = |i: usize| rms(within(hold).map(|s| e(s, i))).0;
    let (hold_z, hold_samples) = rms(within(hold).map(|s| e(s, 2)));
    let hold_attitude =
        rms(within(hold).map(|s| (3..6).map(|i| e(s, i).powi(2)).sum::<f64>().sqrt())).0;
    let step_z = step.map(|w| {
        let r = rms(within(w).map(|s| e(s, 2))).0;
        let max = within(w).map(|s| e(s, 2).abs()).fold(0.0, f64::max);
        (r, max)
    });
    Measures {
        name: f.name.to_string(),
        who: f.who.clone(),
        hold_xy: f.holds_xy.then(|| [axis(0), axis(1)]),
        hold_z,
        hold_attitude,
        step_z,
        hold_samples,
    }
}

fn mm(x: f64) -> String {
    if x.is_finite() {
        format!("{:.1}", x * 1e3)
    } else {
        "-".into()
    }
}

/// The table (markdown).
pub fn markdown(m: &[Measures], hold: Window, step: Option<Window>) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| flown by | RMS e_x / e_y / e_z over the hold [{:.0}, {:.0}) s (mm) | RMS attitude error over the hold (mrad) | {} |",
        hold.0,
        hold.1,
        match step {
            Some(w) => format!(
                "RMS / largest e_z over the step [{:.0}, {:.0}) s (mm)",
                w.0, w.1
            ),
            None => "step".into(),
        }
    );
    t.push_str("|---|---|---|---|\n");
    for x in m {
        let xy = match x.hold_xy {
            Some([a, b]) => format!("{} / {}", mm(a), mm(b)),
            None => "not held / not held".into(),
        };
        let step = match x.step_z {
            Some((r, max)) => format!("{} / {}", mm(r), mm(max)),
            None => "-".into(),
        };
        let _ = writeln!(
            t,
            "| {} | {xy} / {} | {} | {step} |",
            x.who,
            mm(x.hold_z),
            mm(x.hold_attitude)
        );
    }
    t
}

/// The same numbers, one row a flight (SI units).
pub fn csv(m: &[Measures]) -> String {
    let mut t = String::from(
        "flight,hold_rms_x_m,hold_rms_y_m,hold_rms_z_m,hold_rms_attitude_rad,step_rms_z_m,step_max_z_m,hold_samples\n",
    );
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.6}"));
    for x in m {
        let _ = writeln!(
            t,
            "{},{},{},{:.6},{:.6},{},{},{}",
            x.name,
            opt(x.hold_xy.map(|v| v[0])),
            opt(x.hold_xy.map(|v| v[1])),
            x.hold_z,
            x.hold_attitude,
            opt(x.step_z.map(|v| v.0)),
            opt(x.step_z.map(|v| v.1)),
            x.hold_samples
        );
    }
    t
}

#[cfg(test)]
mod tests {
    use super::super::Sample;
    use super::*;

    fn flight(e_z: f64, holds_xy: bool) -> Flight {
        Flight {
            name: "f",
            who: "f".into(),
            samples: (0..1000)
                .map(|k| {
                    let t = k as f64 * 0.1;
                    let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                    Sample {
                        t,
                        eta: [0.01 * sign, 0.0, 5.0 + e_z * sign, 0.0, 0.0, 0.002],
                        eta_ref: [0.0, 0.0, 5.0, 0.0, 0.0, 0.0],
                    }
                })
                .collect(),
            holds_xy,
        }
    }

    /// An error of +-a is an RMS of a; the windows split at the first step; a mode that
    /// does not hold x and y is not judged on them.
    #[test]
    fn rms_of_a_square_wave_is_its_amplitude_and_windows_split_at_the_step() {
        let m = measure(&flight(0.02, true), (10.0, 45.0), Some((45.0, 75.0)));
        assert!((m.hold_z - 0.02).abs() < 1e-12, "{m:?}");
        assert!((m.hold_xy.unwrap()[0] - 0.01).abs() < 1e-12);
        assert!((m.hold_attitude - 0.002).abs() < 1e-12);
        assert_eq!(m.hold_samples, 350);
        let (r, max) = m.step_z.unwrap();
        assert!((r - 0.02).abs() < 1e-12 && (max - 0.02).abs() < 1e-12);
        let a = measure(&flight(0.02, false), (10.0, 45.0), None);
        assert!(a.hold_xy.is_none() && a.step_z.is_none());
        let text = markdown(&[m, a], (10.0, 45.0), Some((45.0, 75.0)));
        assert!(
            text.contains("| f | 10.0 / 0.0 / 20.0 | 2.0 | 20.0 / 20.0 |"),
            "{text}"
        );
        assert!(text.contains("not held / not held / 20.0"), "{text}");
        // Nothing in the window: said, not a zero.
        let none = measure(&flight(0.02, true), (500.0, 600.0), None);
        assert_eq!(none.hold_samples, 0);
        assert!(markdown(&[none], (500.0, 600.0), None).contains("| - / - / - | - |"));
    }

    #[test]
    fn the_depth_hold_scenario_holds_from_25_s_and_steps_at_45_s() {
        let s = auv_shared::scenario::load("depth-hold").unwrap();
        assert_eq!(windows(&s), ((25.0, 45.0), Some((45.0, 75.0))));
        let mut short = s.clone();
        short.duration_s = 40.0;
        assert_eq!(windows(&short), ((25.0, 40.0), None));
    }
}
