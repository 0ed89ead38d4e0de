//! Classical fixed-step RK4 (the paper's Simulink ode4 at 1 ms).

use crate::types::State;

/// One RK4 step of `x_dot = f(stage, t, x)` from `x` at `t` over `h`.
///
/// `stage` is 0..4 so that callers can hold inputs (tick scheme) or re-evaluate them at
/// stages 2-4 (stage scheme, sheet sec. 6). An error from `f` aborts the step.
pub fn rk4<E>(
    x: &State,
    t: f64,
    h: f64,
    mut f: impl FnMut(usize, f64, &State) -> Result<State, E>,
) -> Result<State, E> {
    let k1 = f(0, t, x)?;
    let k2 = f(1, t + 0.5 * h, &x.advanced(0.5 * h, &k1))?;
    let k3 = f(2, t + 0.5 * h, &x.advanced(0.5 * h, &k2))?;
    let k4 = f(3, t + h, &x.advanced(h, &k3))?;
    Ok(State {
        eta: x.eta + (k1.eta + k2.eta * 2.0 + k3.eta * 2.0 + k4.eta) * (h / 6.0),
        nu: x.nu + (k1.nu + k2.nu * 2.0 + k3.nu * 2.0 + k4.nu) * (h / 6.0),
    })
}
