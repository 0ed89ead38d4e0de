//! Checks that serde cannot express: ranges, and sections that a `kind` requires.

use super::schema::*;

type Check = Result<(), (String, String)>;

fn fail(key: &str, message: impl Into<String>) -> Check {
    Err((key.to_string(), message.into()))
}

fn finite(key: &str, v: &[f64]) -> Check {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => fail(key, format!("entry {i} is not a finite number")),
        None => Ok(()),
    }
}

fn non_negative(key: &str, v: &[f64]) -> Check {
    finite(key, v)?;
    match v.iter().position(|x| *x < 0.0) {
        Some(i) => fail(key, format!("entry {i} is {}, expected a gain >= 0", v[i])),
        None => Ok(()),
    }
}

pub(super) fn validate(s: &Scenario) -> Check {
    if !(s.duration_s.is_finite() && s.duration_s > 0.0 && s.duration_s <= 1e6) {
        return fail(
            "duration_s",
            format!("{} s: expected 0 < duration_s <= 1e6", s.duration_s),
        );
    }
    let v = &s.vehicle;
    if !(v.m > 0.0 && v.weight > 0.0 && v.buoyancy > 0.0) {
        return fail("vehicle", "m, W and B must be > 0");
    }
    finite("vehicle.inertia", &v.inertia)?;
    finite("vehicle.added_mass", &v.added_mass)?;
    finite("vehicle.linear_damping", &v.linear_damping)?;
    finite("vehicle.quadratic_damping", &v.quadratic_damping)?;
    if v.inertia.iter().any(|i| *i <= 0.0) {
        return fail("vehicle.inertia", "moments of inertia must be > 0");
    }
    if s.actuator
        .tau_max
        .iter()
        .any(|t| !(t.is_finite() && *t > 0.0))
    {
        return fail(
            "actuator.tau_max",
            "every limit must be a finite number > 0",
        );
    }
    let c = &s.controller;
    match c.kind {
        ControllerKind::PidFtsmc => {
            let Some(g) = &c.pid_ftsmc else {
                return fail(
                    "controller",
                    "kind = \"pid-ftsmc\" needs a [controller.pid_ftsmc] section",
                );
            };
            for (k, v) in [
                ("kp", &g.kp),
                ("ki", &g.ki),
                ("k1", &g.k1),
                ("k2", &g.k2),
                ("k3", &g.k3),
                ("a", &g.a),
            ] {
                non_negative(&format!("controller.pid_ftsmc.{k}"), v)?;
            }
            if !(g.alpha > 1.0 && g.alpha.is_finite()) {
                return fail(
                    "controller.pid_ftsmc.alpha",
                    format!("{}: expected alpha > 1 (Lemma 1)", g.alpha),
                );
            }
            if !(g.gamma > 0.0 && g.gamma < 1.0) {
                return fail(
                    "controller.pid_ftsmc.gamma",
                    format!("{}: expected 0 < gamma < 1", g.gamma),
                );
            }
            if !(g.eps > 0.0 && g.eps.is_finite()) {
                return fail(
                    "controller.pid_ftsmc.eps",
                    format!("{}: expected eps > 0", g.eps),
                );
            }
        }
        ControllerKind::Ctc => {
            let Some(g) = &c.ctc else {
                return fail(
                    "controller",
                    "kind = \"ctc\" needs a [controller.ctc] section",
                );
            };
            non_negative("controller.ctc.kp", &g.kp)?;
            non_negative("controller.ctc.kd", &g.kd)?;
        }
        ControllerKind::Smc => {
            let Some(g) = &c.smc else {
                return fail(
                    "controller",
                    "kind = \"smc\" needs a [controller.smc] section",
                );
            };
            non_negative("controller.smc.lambda", &g.lambda)?;
            non_negative("controller.smc.K", &g.k)?;
        }
    }
    match (s.disturbance.kind, &s.disturbance.wrench) {
        (DisturbanceKind::Constant, None) => {
            return fail(
                "disturbance",
                "kind = \"constant\" needs wrench = [X, Y, Z, K, M, N]",
            )
        }
        (DisturbanceKind::Constant, Some(w)) => finite("disturbance.wrench", w)?,
        (_, Some(_)) => {
            return fail(
                "disturbance.wrench",
                "wrench is only for kind = \"constant\"",
            )
        }
        _ => {}
    }
    match (s.reference.kind, &s.reference.eta) {
        (ReferenceKind::Hold, None) => {
            return fail(
                "reference",
                "kind = \"hold\" needs eta = [x, y, z, phi, theta, psi]",
            )
        }
        (ReferenceKind::Hold, Some(e)) => finite("reference.eta", e)?,
        (_, Some(_)) => return fail("reference.eta", "eta is only for kind = \"hold\""),
        _ => {}
    }
    finite("initial.eta", &s.initial.eta)?;
    finite("initial.nu", &s.initial.nu)?;
    let [w0, w1] = s.metrics.window_s;
    if !(w0.is_finite() && w1.is_finite() && 0.0 <= w0 && w0 < w1) {
        return fail(
            "metrics.window_s",
            "expected [start, end] with 0 <= start < end",
        );
    }
    if !(s.metrics.settle_band > 0.0) {
        return fail("metrics.settle_band", "expected a band > 0");
    }
    let r = &s.runtime;
    if r.vehicle_id.is_empty()
        || r.vehicle_id.len() > 32
        || !r
            .vehicle_id
            .chars()
            .all(|ch| ch.is_ascii_alphanumeric() || ch == '-' || ch == '_')
    {
        return fail(
            "runtime.vehicle_id",
            "expected 1-32 characters of [A-Za-z0-9_-]",
        );
    }
    if !(r.command_timeout_ms >= 1.0 && r.command_timeout_ms <= 10_000.0) {
        return fail(
            "runtime.command_timeout_ms",
            "expected 1 <= command_timeout_ms <= 10000",
        );
    }
    if !(r.state_timeout_ms >= 1.0 && r.state_timeout_ms <= 10_000.0) {
        return fail(
            "runtime.state_timeout_ms",
            "expected 1 <= state_timeout_ms <= 10000",
        );
    }
    if !(1..=99).contains(&r.fifo_priority) {
        return fail("runtime.fifo_priority", "expected 1..=99");
    }
    let p = &r.phase_us;
    if [p.plant, p.controller, p.disturbance, p.recorder]
        .iter()
        .any(|v| *v >= 1000)
    {
        return fail(
            "runtime.phase_us",
            "every phase must be < 1000 us (within the tick)",
        );
    }
    if !(r.start_timeout_s.is_finite() && r.start_timeout_s >= 0.0) {
        return fail(
            "runtime.start_timeout_s",
            "expected seconds >= 0 (0: wait forever)",
        );
    }
    let b = &s.bridge.rates;
    for (k, v) in [
        ("state", b.state),
        ("command", b.command),
        ("disturbance", b.disturbance),
        ("telemetry", b.telemetry),
        ("health", b.health),
    ] {
        if !(v.is_finite() && (0.0..=1000.0).contains(&v)) {
            return fail(
                &format!("bridge.rates.{k}"),
                format!("{v}: expected 0 to 1000 Hz"),
            );
        }
    }
    Ok(())
}
