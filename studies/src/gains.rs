//! The space `auv tune` searches: the controller's gain vectors, log-scaled between
//! bounds, and folded so that an unbounded optimiser can never leave the box.
//!
//! Each dimension is one gain for a group of axes: by default translation (x y z) and
//! rotation (phi theta psi) share a value, as the paper's gains do (12 dimensions for
//! PID-FTSMC, 4 for CTC and SMC); `per_axis` tunes the six axes separately. A point `z`
//! of R^d maps to the box by `u = (1 - cos(pi z)) / 2` in [0, 1] per dimension, and
//! `gain = low (high/low)^u`: smooth, onto the box, and no penalty to weigh.

use std::collections::BTreeMap;

use auv_shared::scenario::{
    ControllerKind, CtcGains, PidFtsmcGains, PidFtsmcRobustGains, Scenario, SmcGains,
};

/// The gain vectors of each controller, as named in the scenario file.
pub fn gain_names(kind: ControllerKind) -> &'static [&'static str] {
    match kind {
        ControllerKind::PidFtsmc => &["kp", "ki", "k1", "k2", "k3", "a"],
        ControllerKind::PidFtsmcRobust => &["kp", "ki", "k1", "k2", "k3", "phi", "observer"],
        ControllerKind::Ctc => &["kp", "kd"],
        ControllerKind::Smc => &["lambda", "K"],
    }
}

/// The built-in bounds of a gain: wide, around the values of the built-in scenarios.
pub fn default_bounds(kind: ControllerKind, gain: &str) -> [f64; 2] {
    match (kind, gain) {
        (ControllerKind::PidFtsmc, "kp") => [0.5, 1000.0],
        (ControllerKind::PidFtsmc, "ki") => [0.01, 50.0],
        (ControllerKind::PidFtsmc, "k1") => [0.1, 200.0],
        (ControllerKind::PidFtsmc, "k2") => [0.1, 200.0],
        (ControllerKind::PidFtsmc, "k3") => [0.1, 1000.0],
        (ControllerKind::PidFtsmc, "a") => [0.01, 100.0],
        (ControllerKind::PidFtsmcRobust, "kp") => [0.1, 50.0],
        (ControllerKind::PidFtsmcRobust, "ki") => [0.001, 20.0],
        (ControllerKind::PidFtsmcRobust, "k1") => [0.01, 20.0],
        (ControllerKind::PidFtsmcRobust, "k2") => [0.01, 20.0],
        (ControllerKind::PidFtsmcRobust, "k3") => [0.01, 100.0],
        (ControllerKind::PidFtsmcRobust, "phi") => [0.01, 100.0],
        (ControllerKind::PidFtsmcRobust, "observer") => [0.1, 50.0],
        (ControllerKind::Ctc, "kp") => [0.1, 400.0],
        (ControllerKind::Ctc, "kd") => [0.1, 100.0],
        (ControllerKind::Smc, "lambda") => [0.05, 50.0],
        (ControllerKind::Smc, "K") => [0.05, 200.0],
        _ => [0.01, 100.0],
    }
}

/// One dimension of the search.
#[derive(Clone, Debug, PartialEq)]
pub struct Dim {
    pub gain: &'static str,
    /// The axes this value is written to.
    pub axes: std::ops::Range<usize>,
    pub low: f64,
    pub high: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct GainSpace {
    pub kind: ControllerKind,
    pub dims: Vec<Dim>,
}

/// The gain vectors of `s` for `kind`, in [`gain_names`] order; `None` if the scenario has
/// no section for that controller.
pub fn gains_of(s: &Scenario, kind: ControllerKind) -> Option<Vec<[f64; 6]>> {
    let c = &s.controller;
    match kind {
        ControllerKind::PidFtsmc => c
            .pid_ftsmc
            .as_ref()
            .map(|g| vec![g.kp, g.ki, g.k1, g.k2, g.k3, g.a]),
        ControllerKind::PidFtsmcRobust => c
            .pid_ftsmc_robust
            .as_ref()
            .map(|g| vec![g.kp, g.ki, g.k1, g.k2, g.k3, g.phi, g.observer]),
        ControllerKind::Ctc => c.ctc.as_ref().map(|g| vec![g.kp, g.kd]),
        ControllerKind::Smc => c.smc.as_ref().map(|g| vec![g.lambda, g.k]),
    }
}

/// Make `kind` the scenario's controller with these gain vectors ([`gain_names`] order);
/// PID-FTSMC keeps the scenario's `alpha`, `gamma`, `eps` (or their defaults).
pub fn set_gains(s: &mut Scenario, kind: ControllerKind, v: &[[f64; 6]]) {
    let c = &mut s.controller;
    c.kind = kind;
    match kind {
        ControllerKind::PidFtsmc => {
            let (alpha, gamma, eps) = c
                .pid_ftsmc
                .as_ref()
                .map(|g| (g.alpha, g.gamma, g.eps))
                .unwrap_or((1.5, 0.8, 1e-3));
            c.pid_ftsmc = Some(PidFtsmcGains {
                kp: v[0],
                ki: v[1],
                k1: v[2],
                k2: v[3],
                k3: v[4],
                a: v[5],
                alpha,
                gamma,
                eps,
            });
        }
        ControllerKind::PidFtsmcRobust => {
            // The rest of the law (widths, caps, filters, lead) stays the scenario's, or
            // that of the built-in `heavy`.
            let base = c.pid_ftsmc_robust.clone().unwrap_or_else(|| {
                auv_shared::scenario::load("heavy")
                    .ok()
                    .and_then(|h| h.controller.pid_ftsmc_robust)
                    .expect("the built-in heavy scenario has pid-ftsmc-robust gains")
            });
            c.pid_ftsmc_robust = Some(PidFtsmcRobustGains {
                kp: v[0],
                ki: v[1],
                k1: v[2],
                k2: v[3],
                k3: v[4],
                phi: v[5],
                observer: v[6],
                ..base
            });
        }
        ControllerKind::Ctc => c.ctc = Some(CtcGains { kp: v[0], kd: v[1] }),
        ControllerKind::Smc => {
            c.smc = Some(SmcGains {
                lambda: v[0],
                k: v[1],
            })
        }
    }
}

impl GainSpace {
    /// The space of `kind`'s gains; `bounds` (from `[study.tune.bounds]`) replaces the
    /// built-in bounds of the gains it names.
    pub fn new(
        kind: ControllerKind,
        per_axis: bool,
        bounds: &BTreeMap<String, [f64; 2]>,
    ) -> Result<Self, String> {
        let names = gain_names(kind);
        if let Some(k) = bounds.keys().find(|k| !names.contains(&k.as_str())) {
            return Err(format!(
                "study.tune.bounds.{k}: not a gain of {} (expected one of {})",
                kind.as_str(),
                names.join(", ")
            ));
        }
        let groups: Vec<std::ops::Range<usize>> = if per_axis {
            (0..6).map(|i| i..i + 1).collect()
        } else {
            vec![0..3, 3..6]
        };
        let mut dims = Vec::new();
        for gain in names {
            let [low, high] = bounds
                .get(*gain)
                .copied()
                .unwrap_or_else(|| default_bounds(kind, gain));
            if !(low.is_finite() && high.is_finite() && 0.0 < low && low < high) {
                return Err(format!(
                    "study.tune.bounds.{gain}: [{}, {}]: expected 0 < low < high (the search is log-scaled)",
                    auv_shared::fmt::num(low),
                    auv_shared::fmt::num(high)
                ));
            }
            for axes in &groups {
                dims.push(Dim {
                    gain,
                    axes: axes.clone(),
                    low,
                    high,
                });
            }
        }
        Ok(Self { kind, dims })
    }

    pub fn len(&self) -> usize {
        self.dims.len()
    }

    pub fn is_empty(&self) -> bool {
        self.dims.is_empty()
    }

    /// The point of the optimiser's space nearest to the gains `v` (a group takes the
    /// geometric mean of its axes; values outside the box are taken to its edge).
    pub fn point_of(&self, v: &[[f64; 6]]) -> Vec<f64> {
        let names = gain_names(self.kind);
        self.dims
            .iter()
            .map(|d| {
                let g = names.iter().position(|n| *n == d.gain).expect("a gain");
                let logs: f64 = d
                    .axes
                    .clone()
                    .map(|i| v[g][i].clamp(d.low, d.high).ln())
                    .sum::<f64>()
                    / d.axes.len() as f64;
                let u = ((logs - d.low.ln()) / (d.high / d.low).ln()).clamp(0.0, 1.0);
                (1.0 - 2.0 * u).acos() / std::f64::consts::PI
            })
            .collect()
    }

    /// The gain vectors of a point, each value rounded to 4 significant digits (what the
    /// tuned scenario file says is what was evaluated).
    pub fn gains_at(&self, z: &[f64]) -> Vec<[f64; 6]> {
        let names = gain_names(self.kind);
        let mut v = vec![[0.0; 6]; names.len()];
        for (d, zi) in self.dims.iter().zip(z) {
            let u = 0.5 * (1.0 - (std::f64::consts::PI * zi).cos());
            let gain = round_sig(d.low * (d.high / d.low).powf(u), 4).clamp(d.low, d.high);
            let g = names.iter().position(|n| *n == d.gain).expect("a gain");
            for i in d.axes.clone() {
                v[g][i] = gain;
            }
        }
        v
    }
}

/// `x` to `digits` significant digits, through its decimal text (so 2.75e2 stays 275).
pub fn round_sig(x: f64, digits: usize) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    format!("{:.*e}", digits - 1, x).parse().unwrap_or(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_gains_map_to_a_point_and_back() {
        let s = auv_shared::scenario::load("paper").unwrap();
        let space = GainSpace::new(ControllerKind::PidFtsmc, false, &BTreeMap::new()).unwrap();
        assert_eq!(space.len(), 12);
        let v = gains_of(&s, ControllerKind::PidFtsmc).unwrap();
        let z = space.point_of(&v);
        assert_eq!(space.gains_at(&z), v);
    }

    #[test]
    fn every_point_of_r_d_lands_in_the_box() {
        let space = GainSpace::new(ControllerKind::Smc, true, &BTreeMap::new()).unwrap();
        for z in [-7.3, -1.0, -0.2, 0.0, 0.4, 1.0, 2.6, 1e6] {
            let v = space.gains_at(&vec![z; space.len()]);
            for (d, _) in space.dims.iter().zip(0..) {
                let g = gain_names(space.kind)
                    .iter()
                    .position(|n| *n == d.gain)
                    .unwrap();
                for i in d.axes.clone() {
                    assert!(d.low <= v[g][i] && v[g][i] <= d.high, "{z}: {}", v[g][i]);
                }
            }
        }
    }

    #[test]
    fn bounds_must_name_a_gain_and_be_a_positive_interval() {
        let mut b = BTreeMap::new();
        b.insert("kq".to_string(), [1.0, 2.0]);
        assert!(GainSpace::new(ControllerKind::PidFtsmc, false, &b).is_err());
        for bad in [[0.0, 1.0], [2.0, 1.0], [1.0, 1.0], [1.0, f64::INFINITY]] {
            let mut b = BTreeMap::new();
            b.insert("kp".to_string(), bad);
            assert!(
                GainSpace::new(ControllerKind::Ctc, false, &b).is_err(),
                "{bad:?}"
            );
        }
    }

    #[test]
    fn round_sig_keeps_four_digits() {
        assert_eq!(round_sig(275.0, 4), 275.0);
        assert_eq!(round_sig(123.456789, 4), 123.5);
        assert_eq!(round_sig(0.000123456, 4), 0.0001235);
    }
}
