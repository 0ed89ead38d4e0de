//! The sections about motion: `[actuator]`, `[controller]`, `[disturbance]`,
//! `[reference]`, `[initial]`, `[metrics]`.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use super::check::{fail, positive, within, Check};
use crate::fmt::num;
use crate::model::kinematics::GIMBAL_EPS;
use crate::scenario::schema::*;

/// Upper bound of every controller gain (the paper's are at most 300).
const MAX_GAIN: f64 = 1e9;
/// Bound of a position (m), a body velocity (m/s, rad/s) and a force or torque (N, N m).
const MAX_POSITION_M: f64 = 1e4;
const MAX_VELOCITY: f64 = 100.0;
const MAX_WRENCH: f64 = 1e6;

pub(super) fn actuator(a: &ActuatorSection, evaluation: Evaluation) -> Check {
    positive(
        "actuator.tau_max",
        &a.tau_max,
        MAX_WRENCH,
        "0 < limit <= 1e6 N, N m",
    )?;
    if a.model == ActuatorModel::Box {
        return Ok(());
    }
    if !a.limit {
        return fail(
            "actuator.limit",
            "model = \"heavy-t200\" has the thrusters' own limits: limit = false is for the box",
        );
    }
    if evaluation == Evaluation::Stage {
        return fail(
            "actuator.model",
            "model = \"heavy-t200\" needs evaluation = \"tick\" (thrusters respond once per tick)",
        );
    }
    for key in ["forward_max_n", "reverse_max_n"] {
        let v = if key == "forward_max_n" {
            a.forward_max_n
        } else {
            a.reverse_max_n
        };
        positive(&format!("actuator.{key}"), &[v], 1e4, "0 < thrust <= 1e4 N")?;
    }
    within(
        "actuator.time_constant_s",
        &[a.time_constant_s],
        0.0,
        10.0,
        "0 <= time constant <= 10 s",
    )?;
    within(
        "actuator.time_scale",
        &[a.time_scale],
        0.1,
        100.0,
        "0.1 <= time scale <= 100 (1: the T200 as identified)",
    )?;
    within(
        "actuator.deadband_n",
        &[a.deadband_n],
        0.0,
        a.forward_max_n.min(a.reverse_max_n),
        "0 <= dead band <= the smaller of forward_max_n and reverse_max_n",
    )?;
    if let Some(r) = a.rate_max_n_per_s {
        positive(
            "actuator.rate_max_n_per_s",
            &[r],
            1e9,
            "0 < rate <= 1e9 N/s (leave it out for no limit)",
        )?;
    }
    Ok(())
}

/// The lag-robust law's gains: the paper's ranges, and positive widths and filters.
fn robust(g: &PidFtsmcRobustGains) -> Check {
    fixed_time(
        "controller.pid_ftsmc_robust",
        [&g.kp, &g.ki, &g.k1, &g.k2, &g.k3, &g.a],
        g.alpha,
        g.gamma,
    )?;
    if g.alpha >= 2.0 {
        // Inside e0 the branch's slope at 0 is (2 - alpha) e0^(alpha-1): negative from
        // alpha = 2 on, which would push the error the wrong way (surface.rs).
        return fail(
            "controller.pid_ftsmc_robust.alpha",
            format!(
                "{}: expected 1 < alpha < 2 (the surface's branch at e = 0 needs it)",
                num(g.alpha)
            ),
        );
    }
    positive(
        "controller.pid_ftsmc_robust.e0",
        &g.e0,
        100.0,
        "0 < e0 <= 100 (m, rad)",
    )?;
    positive(
        "controller.pid_ftsmc_robust.v_max",
        &g.v_max,
        1e3,
        "0 < v_max <= 1e3 (m/s, rad/s)",
    )?;
    positive(
        "controller.pid_ftsmc_robust.phi",
        &g.phi,
        1e6,
        "0 < phi <= 1e6 (a boundary layer has a width)",
    )?;
    within(
        "controller.pid_ftsmc_robust.observer",
        &g.observer,
        0.0,
        500.0,
        "0 <= observer bandwidth <= 500 rad/s (0: none; L dt <= 0.5 at the 1 kHz tick)",
    )?;
    within(
        "controller.pid_ftsmc_robust.s_dot_filter_s",
        &[g.s_dot_filter_s],
        0.0,
        10.0,
        "0 <= time constant <= 10 s",
    )?;
    within(
        "controller.pid_ftsmc_robust.lead_s",
        &[g.lead_s.unwrap_or(0.0)],
        0.0,
        1.0,
        "0 <= lead <= 1 s",
    )?;
    positive(
        "controller.pid_ftsmc_robust.lead_filter_s",
        &[g.lead_filter_s],
        10.0,
        "0 < time constant <= 10 s",
    )
}

/// What both PID-FTSMC laws share: the gain vectors `kp ki k1 k2 k3 a` of `section`, and
/// the surface's exponents.
fn fixed_time(section: &str, v: [&[f64; 6]; 6], alpha: f64, gamma: f64) -> Check {
    for (k, v) in ["kp", "ki", "k1", "k2", "k3", "a"].iter().zip(v) {
        gains(&format!("{section}.{k}"), v)?;
    }
    if !(alpha > 1.0 && alpha <= 10.0) {
        return fail(
            &format!("{section}.alpha"),
            format!(
                "{}: expected 1 < alpha <= 10 (alpha > 1: Lemma 1)",
                num(alpha)
            ),
        );
    }
    if !(gamma > 0.0 && gamma < 1.0) {
        return fail(
            &format!("{section}.gamma"),
            format!("{}: expected 0 < gamma < 1", num(gamma)),
        );
    }
    Ok(())
}

fn gains(key: &str, v: &[f64; 6]) -> Check {
    within(key, v, 0.0, MAX_GAIN, "a gain 0 <= k <= 1e9")
}

/// The section `kind` names must be there, and every gains section that is there must be
/// valid: `--controller` switches to another section after the file was loaded.
pub(super) fn controller(c: &ControllerSection) -> Check {
    let missing = |kind: &str, section: &str| {
        fail(
            "controller",
            format!("kind = \"{kind}\" needs a [controller.{section}] section"),
        )
    };
    match c.kind {
        ControllerKind::PidFtsmc if c.pid_ftsmc.is_none() => {
            return missing("pid-ftsmc", "pid_ftsmc")
        }
        ControllerKind::PidFtsmcRobust if c.pid_ftsmc_robust.is_none() => {
            return fail(
                "controller.pid_ftsmc_robust",
                "kind = \"pid-ftsmc-robust\" needs a [controller.pid_ftsmc_robust] section",
            )
        }
        ControllerKind::Ctc if c.ctc.is_none() => return missing("ctc", "ctc"),
        ControllerKind::Smc if c.smc.is_none() => return missing("smc", "smc"),
        _ => {}
    }
    if let Some(g) = &c.pid_ftsmc {
        pid_ftsmc(g)?;
    }
    if let Some(g) = &c.pid_ftsmc_robust {
        robust(g)?;
    }
    if let Some(g) = &c.ctc {
        gains("controller.ctc.kp", &g.kp)?;
        gains("controller.ctc.kd", &g.kd)?;
    }
    if let Some(g) = &c.smc {
        gains("controller.smc.lambda", &g.lambda)?;
        gains("controller.smc.K", &g.k)?;
    }
    Ok(())
}

/// The paper's gains (sheet sec. 5).
fn pid_ftsmc(g: &PidFtsmcGains) -> Check {
    fixed_time(
        "controller.pid_ftsmc",
        [&g.kp, &g.ki, &g.k1, &g.k2, &g.k3, &g.a],
        g.alpha,
        g.gamma,
    )?;
    positive("controller.pid_ftsmc.eps", &[g.eps], 1.0, "0 < eps <= 1")
}

pub(super) fn disturbance(d: &DisturbanceSection) -> Check {
    match (d.kind, &d.wrench) {
        (DisturbanceKind::Constant, None) => fail(
            "disturbance",
            "kind = \"constant\" needs wrench = [X, Y, Z, K, M, N]",
        ),
        (DisturbanceKind::Constant, Some(w)) => within(
            "disturbance.wrench",
            w,
            -MAX_WRENCH,
            MAX_WRENCH,
            "|wrench| <= 1e6 N, N m",
        ),
        (_, Some(_)) => fail(
            "disturbance.wrench",
            "wrench is only for kind = \"constant\"",
        ),
        _ => Ok(()),
    }
}

/// A pose `[x, y, z, phi, theta, psi]`: positions within 1e4 m, `|phi| <= pi`,
/// `|psi| <= 2 pi`, and theta strictly inside +-90 deg, where `T(phi, theta)` exists.
fn pose(key: &str, eta: &[f64; 6]) -> Check {
    within(
        key,
        &eta[..3],
        -MAX_POSITION_M,
        MAX_POSITION_M,
        "|x|, |y|, |z| <= 1e4 m",
    )?;
    let [phi, theta, psi] = [eta[3], eta[4], eta[5]];
    if !(phi.abs() <= PI) {
        return fail(
            key,
            format!("entry 3 (phi) {}: expected |phi| <= pi", num(phi)),
        );
    }
    if !(theta.abs() < FRAC_PI_2 && theta.cos() >= GIMBAL_EPS) {
        return fail(
            key,
            format!(
                "entry 4 (theta) {}: expected |theta| < pi/2; T(phi, theta) (eq. 4) does not exist at +-90 deg",
                num(theta)
            ),
        );
    }
    if !(psi.abs() <= TAU) {
        return fail(
            key,
            format!("entry 5 (psi) {}: expected |psi| <= 2 pi", num(psi)),
        );
    }
    Ok(())
}

pub(super) fn reference(r: &ReferenceSection) -> Check {
    if !(r.ramp_s.is_finite() && (0.0..=MAX_RAMP_S).contains(&r.ramp_s)) {
        return fail(
            "reference.ramp_s",
            format!("{}: expected 0 to 3600 s", num(r.ramp_s)),
        );
    }
    match (r.kind, &r.eta, &r.steps) {
        (ReferenceKind::Paper | ReferenceKind::Hold, _, Some(_)) => {
            fail("reference.steps", "steps are only for kind = \"steps\"")
        }
        (ReferenceKind::Hold | ReferenceKind::Steps, None, _) => fail(
            "reference",
            "kind = \"hold\" and \"steps\" need eta = [x, y, z, phi, theta, psi]",
        ),
        (ReferenceKind::Paper, Some(_), _) => fail(
            "reference.eta",
            "eta is only for kind = \"hold\" and \"steps\"",
        ),
        (ReferenceKind::Steps, _, None) => fail(
            "reference",
            "kind = \"steps\" needs steps = [[at_s, x, y, z, phi, theta, psi], ...]",
        ),
        (_, Some(e), steps) => {
            pose("reference.eta", e)?;
            match steps {
                Some(st) => reference_steps(st, r.ramp_s),
                None => Ok(()),
            }
        }
        (ReferenceKind::Paper, None, None) => Ok(()),
    }
}

/// The longest ramp (s).
const MAX_RAMP_S: f64 = 3600.0;

fn reference_steps(steps: &[[f64; 7]], ramp_s: f64) -> Check {
    use crate::reference::MAX_STEPS;
    if steps.is_empty() || steps.len() > MAX_STEPS {
        return fail(
            "reference.steps",
            format!("{} steps: expected 1 to {MAX_STEPS}", steps.len()),
        );
    }
    let mut after = 0.0;
    for (i, st) in steps.iter().enumerate() {
        let at = st[0];
        if !(at.is_finite() && at > after && at <= 1e6) {
            return fail(
                "reference.steps",
                format!(
                    "step {i}: at_s {}: expected after the start, after the last step's ramp ({} s) and at most 1e6 s",
                    num(at),
                    num(after)
                ),
            );
        }
        let p: [f64; 6] = std::array::from_fn(|k| st[k + 1]);
        pose("reference.steps", &p).map_err(|(k, m)| (k, format!("step {i}: {m}")))?;
        after = at + ramp_s;
    }
    Ok(())
}

pub(super) fn initial(i: &InitialSection) -> Check {
    pose("initial.eta", &i.eta)?;
    within(
        "initial.nu",
        &i.nu,
        -MAX_VELOCITY,
        MAX_VELOCITY,
        "|u|, |v|, |w| <= 100 m/s, |p|, |q|, |r| <= 100 rad/s",
    )
}

pub(super) fn metrics(m: &MetricsSection) -> Check {
    let [w0, w1] = m.window_s;
    if !(0.0 <= w0 && w0 < w1 && w1 <= 1e6) {
        return fail(
            "metrics.window_s",
            format!(
                "[{}, {}]: expected [start, end] with 0 <= start < end <= 1e6 s",
                num(w0),
                num(w1)
            ),
        );
    }
    positive(
        "metrics.settle_band",
        &[m.settle_band],
        1e3,
        "0 < band <= 1e3 (m or rad)",
    )
}
