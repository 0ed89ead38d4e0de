//! The controller as a 1 kHz process: one tick per plant state `x_k`, publishing `tau_k`
//! (and its telemetry) at once. A tick whose command cannot be computed publishes a
//! command flagged `FAULT`, which the plant refuses.

use std::time::Duration;

use anyhow::Result;
use auv_shared::faults::{resolve_all, Injector};
use auv_shared::messages::{
    command_status, input_status, resume_valid, Command, ServiceKind, Telemetry,
};
use auv_shared::model::Model;
use auv_shared::reference::Reference;
use auv_shared::runtime::clock::now_ns;
use auv_shared::runtime::core::ServiceCore;
use auv_shared::runtime::follower::{follow, FollowOptions};
use auv_shared::runtime::input::{ProgressInput, StateInput};
use auv_shared::runtime::names;
use auv_shared::runtime::output::Output;
use auv_shared::runtime::rejoin::{await_resume, Join};
use auv_shared::runtime::stop::StopFlag;
use auv_shared::scenario::{RestartMode, Scenario};
use auv_shared::{State, Vector6, DT};

use crate::{AnyController, ControlOutput, Controller, LawState};

/// The evaluation a command was computed with (what a warm restart resumes from).
pub fn output_of(c: &Command) -> ControlOutput {
    ControlOutput {
        tau: Vector6::from(c.tau),
        saturated: c.saturated != 0,
        e: Vector6::zeros(),
        s: Vector6::from(c.s),
        s_pid: Vector6::from(c.s_pid),
        u_r: Vector6::from(c.u_r),
        i: Vector6::from(c.i),
        law: LawState(c.law),
    }
}

/// `join`: a controller restarted by `auv run` resumes from its last command
/// (`restart_mode = "warm"`) or from zero (`"cold"`), at the plant's current state.
pub fn run(
    scenario: &Scenario,
    reference: impl Reference,
    stop: &StopFlag,
    join: Join,
) -> Result<()> {
    let rt = &scenario.runtime;
    let mut core = ServiceCore::new(rt, ServiceKind::Controller)?;
    let bus = &core.bus;
    let input = StateInput::open_state(bus)?;
    let cmd_out = Output::<Command>::notifying(bus, names::COMMAND)?;
    let tel_out = Output::<Telemetry>::silent(bus, names::TELEMETRY)?;
    let progress = ProgressInput::open_progress(bus)?;
    let mut controller =
        AnyController::from_scenario(scenario, Model::new(scenario.vehicle.clone())?);
    let start = core.await_start(stop)?;
    let mut last_tick: Option<u64> = None;
    let mut was_stale = false;
    if join == Join::Rejoin {
        let resume = await_resume(bus, ServiceKind::Controller, stop, Duration::from_secs(5))?;
        if scenario.supervision.restart_mode == RestartMode::Warm
            && resume.valid & resume_valid::COMMAND != 0
            && resume.command.status & command_status::FAULT == 0
        {
            controller.resume(&output_of(&resume.command));
            last_tick = Some(resume.command.tick);
            // The command again, as its predecessor published it (the last value a
            // `stuck` fault that outlives its process goes on with): a plant restarted
            // with us may not have had it, and waits for it. One that had it ignores it.
            cmd_out.publish(resume.command, &mut core.stats);
        }
        // The plant connects to us and hands us its state at once.
        cmd_out.nudge();
    }
    let faults = resolve_all(&scenario.faults, scenario.duration_s).map_err(anyhow::Error::msg)?;
    let options = FollowOptions {
        state_timeout_ns: (rt.state_timeout_ms * 1e6) as u64,
        // Warm: the states up to the resumed command's were answered.
        answered: last_tick,
        faults: Injector::for_service(&faults, ServiceKind::Controller),
        refresh: || {
            cmd_out.refresh();
            tel_out.refresh();
        },
    };

    follow(
        &input,
        &start,
        stop,
        &mut core.stats,
        &core.heart,
        options,
        |x, ctx| {
            let t = x.tick as f64 * DT;
            let r = reference.sample(t);
            // What the sensors measured (the state itself with exact sensors).
            let state = State::new(Vector6::from(x.eta_meas), Vector6::from(x.nu_meas));
            // A vehicle without a position source: only what it measures is controlled.
            let state = crate::measured::measured_only(&state, &r, x.input_status);
            if last_tick.is_some_and(|t| x.tick != t.saturating_add(1)) {
                controller.skipped();
            }
            last_tick = Some(x.tick);
            if ctx.fault.reset {
                controller.reset();
            }
            // A vehicle's state the vehicle service flags stale is held, not measured (it
            // sends neutral meanwhile): nothing is integrated on it, and the filters start
            // again on the first fresh one. Never set off a vehicle run.
            let stale = x.input_status & input_status::VEHICLE_STALE != 0;
            if was_stale && !stale {
                controller.skipped();
            }
            was_stale = stale;
            let stepped = if stale {
                controller.evaluate(&state, &r)
            } else {
                controller.step(&state, &r)
            };
            if stepped.is_err() {
                controller.skipped();
            }
            let (command, telemetry) = match stepped {
                Ok(out) => {
                    let status = if out.saturated {
                        command_status::SATURATED
                    } else {
                        0
                    };
                    (
                        Command {
                            tick: x.tick,
                            status,
                            saturated: out.saturated as u32,
                            tau: out.tau.into(),
                            i: out.i.into(),
                            u_r: out.u_r.into(),
                            s: out.s.into(),
                            s_pid: out.s_pid.into(),
                            law: out.law.0,
                            ..Default::default()
                        },
                        Telemetry {
                            tick: x.tick,
                            status,
                            saturated: out.saturated as u32,
                            eta_ref: r.eta.into(),
                            e: out.e.into(),
                            s: out.s.into(),
                            s_pid: out.s_pid.into(),
                            u_r: out.u_r.into(),
                            tau: out.tau.into(),
                            i: out.i.into(),
                        },
                    )
                }
                Err(_) => (
                    Command {
                        tick: x.tick,
                        status: command_status::FAULT,
                        ..Default::default()
                    },
                    Telemetry {
                        tick: x.tick,
                        status: command_status::FAULT,
                        eta_ref: r.eta.into(),
                        ..Default::default()
                    },
                ),
            };
            let command = Command {
                state_publish_ns: x.publish_ns,
                publish_ns: now_ns(),
                ..command
            };
            ctx.publish(&cmd_out, command);
            ctx.publish(&tel_out, telemetry);
        },
    );
    if !stop.is_term_fault() {
        progress.linger(&core.heart, &core.stats, || {
            cmd_out.refresh();
            tel_out.refresh();
        });
    }
    Ok(())
}
