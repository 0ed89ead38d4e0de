//! `--vary KEY=LOW..HIGH[:N]` and `--vary KEY*=LOW..HIGH[:N]`: which scenario numbers a
//! sweep changes, over what range, and the samples (a grid, or a seeded random set).
//!
//! `=` sets the value; `*=` multiplies the scenario's own value (so
//! `vehicle.linear_damping*=0.7..1.3` is +-30% on every coefficient, signs kept;
//! `vehicle.damping*=` scales the linear and the quadratic coefficients together). A vector
//! key without an index changes every entry alike; `KEY[i]` one entry. The vehicle keys
//! change the plant only: the controller keeps the scenario's model (the model is wrong,
//! which is the question a sweep asks). The actuator keys change the thrusters, which the
//! controller knows (the lag-robust law compensates the lag it is told of).

use auv_shared::scenario::Scenario;

/// The keys a sweep may vary, and how many entries each has.
pub const KEYS: &[(&str, usize)] = &[
    ("vehicle.m", 1),
    ("vehicle.W", 1),
    ("vehicle.B", 1),
    ("vehicle.z_g", 1),
    ("vehicle.inertia", 3),
    ("vehicle.added_mass", 6),
    ("vehicle.damping", 12),
    ("vehicle.linear_damping", 6),
    ("vehicle.quadratic_damping", 6),
    ("actuator.tau_max", 6),
    ("actuator.time_constant_s", 1),
    ("actuator.time_scale", 1),
    ("disturbance.wrench", 6),
];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Op {
    Set,
    Scale,
}

/// One `--vary`.
#[derive(Clone, Debug, PartialEq)]
pub struct Vary {
    /// As written, for the reports (`vehicle.m*=`...).
    pub text: String,
    /// The key with its index, e.g. `vehicle.linear_damping[2]`.
    pub key: String,
    base: &'static str,
    index: Option<usize>,
    pub op: Op,
    pub low: f64,
    pub high: f64,
    /// Grid points; `None`: the default (3), or a random sample.
    pub points: Option<usize>,
}

impl Vary {
    pub fn parse(text: &str) -> Result<Self, String> {
        let err = |why: &str| format!("--vary {text:?}: {why}");
        let (key, op, range) = if let Some((k, r)) = text.split_once("*=") {
            (k, Op::Scale, r)
        } else if let Some((k, r)) = text.split_once('=') {
            (k, Op::Set, r)
        } else {
            return Err(err("expected KEY=LOW..HIGH[:N] or KEY*=LOW..HIGH[:N]"));
        };
        let key = key.trim();
        let (base_name, index) = match key.split_once('[') {
            Some((b, rest)) => {
                let i = rest
                    .strip_suffix(']')
                    .and_then(|i| i.parse::<usize>().ok())
                    .ok_or_else(|| err("expected KEY[INDEX]"))?;
                (b, Some(i))
            }
            None => (key, None),
        };
        let known = || KEYS.iter().map(|(k, _)| *k).collect::<Vec<_>>().join(", ");
        let &(base, len) = KEYS.iter().find(|(k, _)| *k == base_name).ok_or_else(|| {
            err(&format!(
                "unknown key {base_name:?}, expected one of {}",
                known()
            ))
        })?;
        if let Some(i) = index {
            if i >= len {
                return Err(err(&format!(
                    "{base} has {len} entries (index 0 to {})",
                    len - 1
                )));
            }
        }
        let (range, points) = match range.split_once(':') {
            Some((r, n)) => {
                let n: usize = n
                    .trim()
                    .parse()
                    .map_err(|_| err("expected :N, a number of grid points"))?;
                if n < 2 {
                    return Err(err(
                        "expected N >= 2 grid points (a fixed value belongs in the scenario)",
                    ));
                }
                (r, Some(n))
            }
            None => (range, None),
        };
        let (lo, hi) = range
            .split_once("..")
            .ok_or_else(|| err("expected a range LOW..HIGH"))?;
        let num = |s: &str| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(&format!("{:?} is not a finite number", s.trim())))
        };
        let (low, high) = (num(lo)?, num(hi)?);
        if low >= high {
            return Err(err(&format!(
                "the range {}..{} is empty or reversed: expected LOW < HIGH",
                auv_shared::fmt::num(low),
                auv_shared::fmt::num(high)
            )));
        }
        Ok(Vary {
            text: text.to_string(),
            key: key.to_string(),
            base,
            index,
            op,
            low,
            high,
            points,
        })
    }

    /// Whether it changes the plant's vehicle (and not the controller's model).
    pub fn is_vehicle(&self) -> bool {
        self.base.starts_with("vehicle.")
    }

    /// Apply `value` to `s` (every entry, or the indexed one).
    pub fn apply(&self, s: &mut Scenario, value: f64) -> Result<(), String> {
        if self.base == "vehicle.damping" {
            // Linear and quadratic alike: one factor for the whole of `D(nu)`.
            if self.op == Op::Set || self.index.is_some() {
                return Err(format!(
                    "--vary {}: vehicle.damping is both damping vectors: scale it (`*=`), whole",
                    self.text
                ));
            }
            let v = &mut s.vehicle;
            for d in v
                .linear_damping
                .iter_mut()
                .chain(v.quadratic_damping.iter_mut())
            {
                *d *= value;
            }
            return Ok(());
        }
        let v = &mut s.vehicle;
        let slots: &mut [f64] = match self.base {
            "vehicle.m" => std::slice::from_mut(&mut v.m),
            "vehicle.W" => std::slice::from_mut(&mut v.weight),
            "vehicle.B" => std::slice::from_mut(&mut v.buoyancy),
            "vehicle.z_g" => std::slice::from_mut(&mut v.z_g),
            "vehicle.inertia" => &mut v.inertia,
            "vehicle.added_mass" => &mut v.added_mass,
            "vehicle.linear_damping" => &mut v.linear_damping,
            "vehicle.quadratic_damping" => &mut v.quadratic_damping,
            "actuator.tau_max" => &mut s.actuator.tau_max,
            "actuator.time_constant_s" => std::slice::from_mut(&mut s.actuator.time_constant_s),
            "actuator.time_scale" => std::slice::from_mut(&mut s.actuator.time_scale),
            "disturbance.wrench" => match s.disturbance.wrench.as_mut() {
                Some(w) => w,
                None => {
                    return Err(format!(
                        "--vary {}: the scenario's disturbance has no wrench (only kind = \"constant\" has one)",
                        self.text
                    ))
                }
            },
            other => unreachable!("{other} is in KEYS"),
        };
        let range = match self.index {
            Some(i) => i..i + 1,
            None => 0..slots.len(),
        };
        for x in &mut slots[range] {
            *x = match self.op {
                Op::Set => value,
                Op::Scale => *x * value,
            };
        }
        Ok(())
    }
}

/// How the samples are drawn.
#[derive(Clone, Debug, PartialEq)]
pub enum Design {
    /// Every combination of each key's grid points (the first key varies slowest).
    Grid,
    /// This many points, uniform in the box, from `seed`.
    Random { samples: usize, seed: u64 },
}

/// The grid points of one key when none are given.
pub const DEFAULT_POINTS: usize = 3;

/// Why a design cannot be made; checked before anything runs.
pub fn check_design(vary: &[Vary], design: &Design) -> Result<usize, String> {
    if vary.is_empty() {
        return Err("nothing to vary: give --vary KEY=LOW..HIGH[:N] (or [study.sweep] vary in the scenario)".into());
    }
    for (i, a) in vary.iter().enumerate() {
        if let Some(b) = vary[..i].iter().find(|b| b.key == a.key) {
            return Err(format!(
                "--vary {:?} and {:?} change the same key",
                b.text, a.text
            ));
        }
    }
    match design {
        Design::Grid => vary.iter().try_fold(1usize, |n, v| {
            n.checked_mul(v.points.unwrap_or(DEFAULT_POINTS))
                .filter(|n| *n <= 10_000_000)
                .ok_or_else(|| "the grid has more than 10 million points".to_string())
        }),
        Design::Random { samples, .. } => {
            if let Some(v) = vary.iter().find(|v| v.points.is_some()) {
                return Err(format!(
                    "--vary {:?}: :N is a grid size; with --samples the ranges are sampled at random",
                    v.text
                ));
            }
            if *samples == 0 || *samples > 10_000_000 {
                return Err(format!("--samples {samples}: expected 1 to 10 million"));
            }
            Ok(*samples)
        }
    }
}

/// The values of sample `k` (one per key). Depends on `(design, k)` alone, so a shard
/// computes its samples without the others.
pub fn sample(vary: &[Vary], design: &Design, k: usize) -> Vec<f64> {
    match design {
        Design::Grid => {
            let mut rest = k;
            let mut out = vec![0.0; vary.len()];
            for (i, v) in vary.iter().enumerate().rev() {
                let n = v.points.unwrap_or(DEFAULT_POINTS);
                let j = rest % n;
                rest /= n;
                out[i] = v.low + (v.high - v.low) * j as f64 / (n - 1) as f64;
            }
            out
        }
        Design::Random { seed, .. } => vary
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let u = unit(splitmix64(seed ^ splitmix64((k as u64) << 8 | i as u64)));
                v.low + (v.high - v.low) * u
            })
            .collect(),
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): a counter-based mixer, so sample `k` needs no
/// generator state from samples before it.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The top 53 bits as a number in [0, 1).
fn unit(x: u64) -> f64 {
    (x >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_the_forms_and_refuse_the_rest() {
        let v = Vary::parse("vehicle.m=10..14:5").unwrap();
        assert_eq!(
            (v.op, v.low, v.high, v.points),
            (Op::Set, 10.0, 14.0, Some(5))
        );
        let v = Vary::parse("vehicle.linear_damping[2]*=0.7..1.3").unwrap();
        assert_eq!(
            (v.op, v.points, v.key.as_str()),
            (Op::Scale, None, "vehicle.linear_damping[2]")
        );
        for bad in [
            "vehicle.mass=1..2",
            "controller.pid_ftsmc.kp=1..2",
            "vehicle.m=5..5",
            "vehicle.m=5..1",
            "vehicle.m=1..2:0",
            "vehicle.m=1..2:1",
            "vehicle.m=1..nan",
            "vehicle.m",
            "vehicle.m=3",
            "vehicle.inertia[3]=1..2",
        ] {
            assert!(Vary::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn scale_keeps_signs_and_an_index_changes_one_entry() {
        let mut s = auv_shared::scenario::load("paper").unwrap();
        let d0 = s.vehicle.linear_damping;
        Vary::parse("vehicle.linear_damping*=0.5..2")
            .unwrap()
            .apply(&mut s, 2.0)
            .unwrap();
        assert_eq!(s.vehicle.linear_damping[0], 2.0 * d0[0]);
        Vary::parse("vehicle.added_mass[1]=-3..-1")
            .unwrap()
            .apply(&mut s, -2.0)
            .unwrap();
        assert_eq!(s.vehicle.added_mass[1], -2.0);
        assert_eq!(s.vehicle.added_mass[0], -5.5);
        let w = Vary::parse("disturbance.wrench=0..1").unwrap();
        assert!(
            w.apply(&mut s, 1.0).is_err(),
            "paper has no constant wrench"
        );
    }

    #[test]
    fn the_grid_covers_every_combination_and_random_samples_stay_in_range() {
        let vary = vec![
            Vary::parse("vehicle.m=10..14:3").unwrap(),
            Vary::parse("vehicle.W=100..110:2").unwrap(),
        ];
        assert_eq!(check_design(&vary, &Design::Grid), Ok(6));
        let pts: Vec<_> = (0..6).map(|k| sample(&vary, &Design::Grid, k)).collect();
        assert_eq!(pts[0], vec![10.0, 100.0]);
        assert_eq!(pts[1], vec![10.0, 110.0]);
        assert_eq!(pts[5], vec![14.0, 110.0]);
        let vary = vec![Vary::parse("vehicle.m=10..14").unwrap()];
        let d = Design::Random {
            samples: 50,
            seed: 7,
        };
        let xs: Vec<f64> = (0..50).map(|k| sample(&vary, &d, k)[0]).collect();
        assert!(xs.iter().all(|x| (10.0..14.0).contains(x)));
        assert_eq!(
            xs,
            (0..50).map(|k| sample(&vary, &d, k)[0]).collect::<Vec<_>>()
        );
        let other = Design::Random {
            samples: 50,
            seed: 8,
        };
        assert_ne!(xs[0], sample(&vary, &other, 0)[0]);
        assert!(check_design(
            &vary,
            &Design::Random {
                samples: 0,
                seed: 1
            }
        )
        .is_err());
        assert!(check_design(&[], &Design::Grid).is_err());
    }
}
