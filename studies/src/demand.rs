//! What the reference asks of the thrusters: the wrench a vehicle that followed the
//! reference exactly would need at each tick (inverse dynamics along `eta_ref`), and
//! whether the Heavy's eight T200s can make it. Where they cannot, no controller tracks the
//! reference there: it is the vehicle's limit, not the law's.
//!
//! `nu_ref = J^-1 eta_ref_dot`, `nu_ref_dot = J^-1 (eta_ref_ddot - J_dot nu_ref)`, and
//! `tau_ref = M nu_ref_dot - (tau = 0 response)`: the wrench that, with the disturbance and
//! the current at the reference state, gives that acceleration (Fossen 2021, eq. 10.1).

use auv_disturbance::{AnyDisturbance, Disturbance};
use auv_shared::model::kinematics::{jacobian_dot, jacobian_inv};
use auv_shared::model::{Current, Model};
use auv_shared::reference::{AnyReference, Reference};
use auv_shared::scenario::Scenario;
use auv_shared::{State, Vector6, DT};

/// The reference's demand over a window.
#[derive(Clone, Debug, PartialEq)]
pub struct Demand {
    /// Ticks of the window whose `tau_ref` the thrusters cannot make.
    pub unattainable_ticks: u64,
    pub ticks: u64,
    /// The smallest `lambda` with `lambda tau_ref` attainable (1: always attainable).
    pub min_scale: f64,
    /// When it was smallest (s).
    pub min_scale_at_s: f64,
    /// The largest forward and reverse thrust one thruster would need (the least-norm
    /// thrusts of `tau_ref`, no limits; N, reverse as a positive number).
    pub peak_forward_n: f64,
    pub peak_reverse_n: f64,
}

/// The demand of `s`'s reference on its vehicle over `[from_s, to_s]`; `None` for the box
/// actuator (it has no thrusters to ask).
pub fn demand(s: &Scenario, from_s: f64, to_s: f64) -> Option<Demand> {
    let actuator = s.actuator.actuator();
    let heavy = actuator.heavy()?;
    let model = Model::new(s.vehicle.clone()).ok()?;
    let reference = AnyReference::from_scenario(s);
    let mut disturbance = AnyDisturbance::from_scenario(s);
    let current = Current::from_section(&s.current);
    let mut d = Demand {
        unattainable_ticks: 0,
        ticks: 0,
        min_scale: 1.0,
        min_scale_at_s: from_s,
        peak_forward_n: 0.0,
        peak_reverse_n: 0.0,
    };
    let (k0, k1) = ((from_s / DT).round() as u64, (to_s / DT).round() as u64);
    for k in k0..=k1 {
        let t = k as f64 * DT;
        let r = reference.sample(t);
        let nu = jacobian_inv(&r.eta) * r.eta_dot;
        let nu_dot = jacobian_inv(&r.eta) * (r.eta_ddot - jacobian_dot(&r.eta, &nu).ok()? * nu);
        let x = State::new(r.eta, nu);
        let w = disturbance.wrench(t, &x);
        let free = match &current {
            None => model.state_rate(&x, &Vector6::zeros(), &w),
            Some(c) => model.state_rate_in_current(&x, &Vector6::zeros(), &w, &c.at(t)),
        }
        .ok()?;
        let tau = model.m * (nu_dot - free.nu);
        let a = heavy.allocator.allocate(&tau);
        d.ticks += 1;
        if a.saturated {
            d.unattainable_ticks += 1;
        }
        if a.scale < d.min_scale {
            (d.min_scale, d.min_scale_at_s) = (a.scale, t);
        }
        let f = heavy.allocator.least_norm(&tau);
        d.peak_forward_n = d.peak_forward_n.max(f.max());
        d.peak_reverse_n = d.peak_reverse_n.max(-f.min());
    }
    Some(d)
}
