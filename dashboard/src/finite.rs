//! Non-finite numbers from the network. JSON has no NaN or infinity: in a frame they are
//! `null` (serde_json writes them so), which the page takes as "missing", never as a
//! number. This counts the samples that had one, so the operator is told (a forged or a
//! broken sample), and they are still forwarded: a real vehicle's NaN is news too.

use auv_bridge::envelope::Payload;

/// Whether any number of the payload is NaN or infinite.
pub fn has_non_finite(p: &Payload) -> bool {
    let bad = |xs: &[f64]| xs.iter().any(|x| !x.is_finite());
    match p {
        Payload::State { eta, nu, .. } => bad(eta) || bad(nu),
        Payload::Command { tau, .. } => bad(tau),
        Payload::Disturbance { wrench } => bad(wrench),
        Payload::Telemetry {
            eta_ref,
            e,
            s,
            s_pid,
            u_r,
            ..
        } => [eta_ref, e, s, s_pid, u_r].iter().any(|a| bad(&a[..])),
        Payload::Health {
            lateness_p50_us,
            lateness_p99_us,
            lateness_max_us,
            tick_rate_hz,
            ..
        } => bad(&[
            *lateness_p50_us,
            *lateness_p99_us,
            *lateness_max_us,
            *tick_rate_hz,
        ]),
        Payload::Roster { .. } => false,
        Payload::Info(i) => {
            bad(&[i.tick_rate_hz, i.duration_s])
                || i.tau_max.is_some_and(|t| bad(&t))
                || i.thrust_limits.is_some_and(|t| bad(&t))
        }
        Payload::Vehicle(v) => {
            v.rates_hz.iter().any(|(_, r)| !r.is_finite())
                || [v.heartbeat_age_ms, v.state_age_ms, v.battery_v]
                    .iter()
                    .any(|x| x.is_some_and(|x| !x.is_finite()))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_numbers_are_found_and_become_null_in_a_frame() {
        let mut p = Payload::Health {
            service: "plant".into(),
            phase: 2,
            status: 0,
            ticks: 1,
            deadline_misses: 0,
            lateness_p50_us: 1.0,
            lateness_p99_us: 2.0,
            lateness_max_us: 3.0,
            tick_rate_hz: 1000.0,
        };
        assert!(!has_non_finite(&p));
        if let Payload::Health { tick_rate_hz, .. } = &mut p {
            *tick_rate_hz = f64::NAN;
        }
        assert!(has_non_finite(&p));
        let text = serde_json::to_string(&p).unwrap();
        let back: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert!(back["health"]["tick_rate_hz"].is_null(), "{text}");
        let s = Payload::State {
            eta: [0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0],
            nu: [0.0; 6],
            status: 0,
            input_status: 0,
            source_ns: 0,
        };
        assert!(has_non_finite(&s));
        assert!(serde_json::to_value(&s).unwrap()["state"]["eta"][1].is_null());
    }
}
