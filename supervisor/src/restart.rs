//! Restart policies (`[supervision]`, `--restart`): whether a service that died may start
//! again, after which backoff, and the budget of `max_restarts` within `window_s`.

use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

use auv_shared::scenario::{Restart, RestartPolicy, SupervisionSection};

pub struct Restarts {
    supervision: SupervisionSection,
    /// `--restart`: the same rule for every service.
    forced: Option<Restart>,
    /// When each service was restarted, within its window.
    recent: BTreeMap<&'static str, VecDeque<Instant>>,
    /// Restarts per service over the run.
    pub counts: BTreeMap<String, u32>,
}

/// Why a service is not restarted.
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    /// Its policy is `never`.
    Never,
    /// `max_restarts` within `window_s` used up.
    Exhausted { max: u32, window_s: f64 },
    /// The plant has ended the run: there is nothing to rejoin.
    RunOver,
    /// The vehicle service of a lockstep run: the vehicle's steps are the run's clock, and
    /// a vehicle that went on without them cannot be stepped back.
    VehicleLockstep,
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::Never => write!(f, "restart = never"),
            Refusal::Exhausted { max, window_s } => write!(
                f,
                "its restart budget is used up ({max} restarts within {window_s} s)"
            ),
            Refusal::RunOver => {
                write!(f, "the plant has ended the run: there is nothing to rejoin")
            }
            Refusal::VehicleLockstep => write!(
                f,
                "a vehicle service cannot rejoin a lockstep run (the vehicle's steps are the run's clock)"
            ),
        }
    }
}

impl Restarts {
    pub fn new(supervision: &SupervisionSection, forced: Option<Restart>) -> Self {
        Self {
            supervision: supervision.clone(),
            forced,
            recent: BTreeMap::new(),
            counts: BTreeMap::new(),
        }
    }

    pub fn policy(&self, name: &str) -> RestartPolicy {
        let mut p = self.supervision.policy_of(name);
        if let Some(r) = self.forced {
            p.restart = r;
        }
        p
    }

    /// `name` died (or, `clean`, exited with status 0 before the run's end): the backoff
    /// before its restart, or why there is none. A granted restart is counted.
    pub fn grant(
        &mut self,
        name: &'static str,
        clean: bool,
        now: Instant,
    ) -> Result<Duration, Refusal> {
        let p = self.policy(name);
        match p.restart {
            Restart::Never => return Err(Refusal::Never),
            // A clean exit of the bridge is its own business unless `always`.
            Restart::OnFailure if clean && name == "bridge" => return Err(Refusal::Never),
            _ => {}
        }
        let window = Duration::from_secs_f64(p.window_s);
        let recent = self.recent.entry(name).or_default();
        while recent
            .front()
            .is_some_and(|t| now.duration_since(*t) > window)
        {
            recent.pop_front();
        }
        if recent.len() as u32 >= p.max_restarts {
            return Err(Refusal::Exhausted {
                max: p.max_restarts,
                window_s: p.window_s,
            });
        }
        recent.push_back(now);
        *self.counts.entry(name.to_string()).or_default() += 1;
        Ok(Duration::from_secs_f64(p.backoff_ms * 1e-3))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_budget_counts_within_the_window() {
        let mut s = SupervisionSection::default();
        s.max_restarts = 2;
        s.window_s = 1.0;
        let mut r = Restarts::new(&s, None);
        let t0 = Instant::now();
        assert!(r.grant("controller", false, t0).is_ok());
        assert!(r.grant("controller", false, t0).is_ok());
        assert!(matches!(
            r.grant("controller", false, t0),
            Err(Refusal::Exhausted { max: 2, .. })
        ));
        assert!(r.grant("plant", false, t0).is_ok(), "per service");
        // After the window, the budget is back.
        assert!(r
            .grant("controller", false, t0 + Duration::from_secs(2))
            .is_ok());
        assert_eq!(r.counts["controller"], 3);
    }

    #[test]
    fn never_and_forced_policies() {
        let mut s = SupervisionSection::default();
        s.controller = Some(auv_shared::scenario::PolicyOverride {
            restart: Some(Restart::Never),
            max_restarts: None,
            window_s: None,
            backoff_ms: None,
        });
        let mut r = Restarts::new(&s, None);
        let now = Instant::now();
        assert_eq!(r.grant("controller", false, now), Err(Refusal::Never));
        assert!(r.grant("plant", false, now).is_ok());
        let mut forced = Restarts::new(&SupervisionSection::default(), Some(Restart::Never));
        assert_eq!(forced.grant("plant", false, now), Err(Refusal::Never));
        let mut always = Restarts::new(&SupervisionSection::default(), Some(Restart::Always));
        assert!(always.grant("bridge", true, now).is_ok());
        let mut on_failure = Restarts::new(&SupervisionSection::default(), None);
        assert_eq!(on_failure.grant("bridge", true, now), Err(Refusal::Never));
    }
}
