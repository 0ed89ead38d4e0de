//! Rows from the plant's state stream: row k is the state at `t_k` and the inputs the plant
//! applied over `[t_k, t_k+1)`, which arrive with the state of tick k+1.

use auv_shared::messages::{input_status, plant_status, PlantState};
use auv_shared::reference::{AnyReference, Reference};
use auv_shared::trajectory::TrajectoryRow;
use auv_shared::{Vector6, DT};

/// The plant's view of one tick, for `status.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct StatusRow {
    pub tick: u64,
    pub input_status: u32,
    pub command_tick: u64,
}

impl StatusRow {
    pub const HEADER: &'static str = "tick,t,input_status,failsafe,stale_command,command_tick";

    pub fn failsafe(&self) -> bool {
        self.input_status & input_status::FAILSAFE != 0
    }
}

pub struct Assembler {
    reference: AnyReference,
    pending: Option<PlantState>,
    /// Tick of the next state message expected.
    next: u64,
    pub gaps: u64,
    pub received: u64,
    pub finished: bool,
    /// Set from a DIVERGED state: the time of that state.
    pub diverged_at_s: Option<f64>,
}

impl Assembler {
    pub fn new(reference: AnyReference) -> Self {
        Self {
            reference,
            pending: None,
            next: 0,
            gaps: 0,
            received: 0,
            finished: false,
            diverged_at_s: None,
        }
    }

    /// A restarted recorder: rows `0..rows` are on disk; the first state taken is the one
    /// of tick `rows`.
    pub fn resume_at(&mut self, rows: u64) {
        self.next = rows;
        self.pending = None;
    }

    /// Feed one state message; returns the completed row of the previous tick, if any.
    pub fn push(&mut self, x: &PlantState) -> Option<(TrajectoryRow, StatusRow)> {
        self.received += 1;
        if x.tick < self.next {
            // A duplicate or an old sample; the plant repeats its last state flagged FINAL
            // when it is stopped early.
            if x.status & plant_status::FINAL != 0 && x.tick.saturating_add(1) == self.next {
                self.finished = true;
            }
            return None;
        }
        if x.tick > self.next {
            self.gaps += x.tick - self.next;
            self.pending = None;
        }
        self.next = x.tick.saturating_add(1);
        if x.status & plant_status::FINAL != 0 {
            self.finished = true;
        }
        if x.status & plant_status::DIVERGED != 0 {
            self.diverged_at_s = Some(x.tick as f64 * DT);
        }
        let row = self.pending.take().map(|p| {
            let t = p.tick as f64 * DT;
            (
                TrajectoryRow {
                    t,
                    eta: Vector6::from(p.eta),
                    nu: Vector6::from(p.nu),
                    eta_ref: self.reference.sample(t).eta,
                    tau: Vector6::from(x.tau_applied),
                    d: Vector6::from(x.d_applied),
                    thrust: x.thrust.into(),
                    eta_meas: Vector6::from(p.eta_meas),
                    nu_meas: Vector6::from(p.nu_meas),
                },
                StatusRow {
                    tick: p.tick,
                    input_status: x.input_status,
                    command_tick: x.command_tick,
                },
            )
        });
        if x.status & (plant_status::DIVERGED | plant_status::FINAL) == 0 {
            self.pending = Some(*x);
        }
        row
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(tick: u64, status: u32) -> PlantState {
        PlantState {
            tick,
            status,
            eta: [tick as f64; 6],
            tau_applied: [tick as f64 * 10.0; 6],
            ..Default::default()
        }
    }

    #[test]
    fn row_k_takes_the_inputs_from_state_k_plus_1() {
        let mut a = Assembler::new(AnyReference::paper());
        assert!(a.push(&state(0, 0)).is_none());
        let (row, st) = a.push(&state(1, 0)).unwrap();
        assert_eq!(
            (row.t, row.eta[0], row.tau[0], st.tick),
            (0.0, 0.0, 10.0, 0)
        );
        let (row, _) = a.push(&state(2, plant_status::FINAL)).unwrap();
        assert_eq!((row.eta[0], row.tau[0]), (1.0, 20.0));
        assert!(a.finished && a.gaps == 0);
    }

    #[test]
    fn gaps_are_counted_and_no_row_spans_them() {
        let mut a = Assembler::new(AnyReference::paper());
        a.push(&state(0, 0));
        assert!(a.push(&state(3, 0)).is_none());
        assert_eq!(a.gaps, 2);
        assert!(a.push(&state(3, 0)).is_none(), "duplicates are ignored");
        assert_eq!(a.push(&state(4, 0)).unwrap().0.eta[0], 3.0);
    }

    #[test]
    fn a_repeated_last_state_flagged_final_ends_the_recording() {
        let mut a = Assembler::new(AnyReference::paper());
        a.push(&state(0, 0));
        a.push(&state(1, 0));
        assert!(!a.finished);
        assert!(a.push(&state(1, plant_status::FINAL)).is_none());
        assert!(a.finished && a.gaps == 0);
    }
}
