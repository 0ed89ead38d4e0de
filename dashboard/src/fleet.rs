//! What the dashboard knows of each vehicle, kept whole so that a page that connects (or
//! that fell behind and lost frames) starts from a snapshot: its info, which services are
//! alive, their latest health, the latest tick, and the failsafe and stale counts of the
//! states received. Plots are fed by the frames that follow; this is the rest.

use std::collections::BTreeMap;

use auv_bridge::envelope::{Envelope, Info, Payload};
use auv_bridge::monitor::Event;
use serde::Serialize;

/// Bits of the plant's `input_status` (`auv_shared::messages::input_status`).
const STALE_COMMAND: u32 = 1 << 0;
const FAILSAFE: u32 = 1 << 1;
/// Bit of the plant's `status`: the run's last state.
const FINAL: u32 = 1 << 0;

#[derive(Default, Serialize, Clone, Debug, PartialEq)]
pub struct Vehicle {
    pub info: Option<Info>,
    /// Services by name: alive now or not (a service once seen stays listed).
    pub alive: BTreeMap<String, bool>,
    /// The latest health envelope per service (`payload.health`).
    pub health: BTreeMap<String, Envelope>,
    pub tick: u64,
    pub samples: u64,
    /// States received with the plant's failsafe (tau = 0) or a held (stale) command.
    pub failsafe_states: u64,
    pub stale_states: u64,
    /// The plant sent its last state.
    pub ended: bool,
    /// A verified vehicle: whether it answers our challenge (false: stale, its samples
    /// are not shown); none unverified.
    pub fresh: Option<bool>,
    /// This machine's wall clock (Unix ns) at the first and latest event of the vehicle.
    pub first_seen_ns: u64,
    pub last_seen_ns: u64,
}

/// Bounds on what the network can make the dashboard keep: without a `--trust` key anyone
/// on the Zenoh network can invent vehicle ids and service names.
pub const MAX_VEHICLES: usize = 64;
pub const MAX_SERVICES: usize = 16;
/// A full fleet makes room for a new vehicle by forgetting the one silent longest, if it
/// has been silent this long: vehicles invented in a burst fill the fleet only while they
/// go on talking, and a real vehicle that comes later still appears.
pub const EVICT_AFTER_NS: u64 = 10_000_000_000;

#[derive(Default, Serialize, Debug)]
pub struct Fleet {
    pub vehicles: BTreeMap<String, Vehicle>,
    /// Events refused because of [`MAX_VEHICLES`] or [`MAX_SERVICES`].
    pub over_limit: u64,
    /// Vehicles forgotten to make room since the last [`Fleet::take_evicted`].
    #[serde(skip)]
    evicted: Vec<String>,
}

/// What [`Fleet::apply`] made of an event.
#[derive(Debug, PartialEq, Clone, Copy)]
pub enum Applied {
    /// Kept, and what a page is told at connect time changed in a way no later frame
    /// repeats (a vehicle, a service's aliveness, the info, the run's end): the snapshot
    /// is to be made again before the frame goes out.
    Changed,
    /// Kept; the snapshot's counts or health are behind (a later health repeats them).
    Updated,
    /// Kept (a plotted sample: the snapshot does not change).
    Kept,
    /// Refused: a vehicle or service over the limits. Not forwarded.
    OverLimit,
}

impl Fleet {
    /// Take in one event (at `now_ns`, Unix ns).
    pub fn apply(&mut self, ev: &Event, now_ns: u64) -> Applied {
        let (id, service) = match ev {
            Event::Alive {
                vehicle, service, ..
            } => (vehicle, Some(service)),
            Event::Sample { env, .. } => match &env.payload {
                Payload::Health { service, .. } => (&env.vehicle_id, Some(service)),
                _ => (&env.vehicle_id, None),
            },
            Event::Fresh { vehicle, .. } => (vehicle, None),
        };
        if !self.vehicles.contains_key(id.as_str()) && self.vehicles.len() >= MAX_VEHICLES {
            self.evict_one(now_ns);
        }
        let known = self.vehicles.get(id.as_str());
        let over = match (known, service) {
            (None, _) => self.vehicles.len() >= MAX_VEHICLES,
            (Some(v), Some(s)) => {
                !v.alive.contains_key(s.as_str())
                    && !v.health.contains_key(s.as_str())
                    && v.alive.len().max(v.health.len()) >= MAX_SERVICES
            }
            (Some(_), None) => false,
        };
        if over {
            self.over_limit += 1;
            return Applied::OverLimit;
        }
        let new_vehicle = known.is_none();
        match self.take(ev, now_ns) {
            Applied::Kept | Applied::Updated if new_vehicle => Applied::Changed,
            a => a,
        }
    }

    /// Forget the vehicle silent longest, if silent for [`EVICT_AFTER_NS`].
    fn evict_one(&mut self, now_ns: u64) {
        let oldest = self
            .vehicles
            .iter()
            .min_by_key(|(_, v)| v.last_seen_ns)
            .filter(|(_, v)| now_ns.saturating_sub(v.last_seen_ns) >= EVICT_AFTER_NS)
            .map(|(id, _)| id.clone());
        if let Some(id) = oldest {
            self.vehicles.remove(&id);
            self.evicted.push(id);
        }
    }

    /// The vehicles forgotten since the last call (the pages are told).
    pub fn take_evicted(&mut self) -> Vec<String> {
        std::mem::take(&mut self.evicted)
    }

    fn take(&mut self, ev: &Event, now_ns: u64) -> Applied {
        let (vehicle, changed) = match ev {
            Event::Alive {
                vehicle,
                service,
                alive,
            } => (vehicle, (service, *alive)),
            Event::Fresh { vehicle, fresh } => {
                self.vehicle(vehicle, now_ns).fresh = Some(*fresh);
                return Applied::Changed;
            }
            Event::Sample { env, .. } => {
                let v = self.vehicle(&env.vehicle_id, now_ns);
                v.samples += 1;
                match &env.payload {
                    Payload::State {
                        status,
                        input_status,
                        ..
                    } => {
                        let before = (v.failsafe_states, v.stale_states);
                        let was_ended = v.ended;
                        v.tick = v.tick.max(env.tick);
                        v.failsafe_states += u64::from(input_status & FAILSAFE != 0);
                        v.stale_states += u64::from(input_status & STALE_COMMAND != 0);
                        if status & FINAL != 0 {
                            v.ended = true;
                        } else if v.ended && env.tick < v.tick {
                            v.ended = false;
                        }
                        if was_ended != v.ended {
                            return Applied::Changed;
                        }
                        if before == (v.failsafe_states, v.stale_states) {
                            return Applied::Kept;
                        }
                        return Applied::Updated;
                    }
                    Payload::Health { service, .. } => {
                        let new = v.health.insert(service.clone(), env.clone()).is_none();
                        return if new {
                            Applied::Changed
                        } else {
                            Applied::Updated
                        };
                    }
                    Payload::Info(i) => {
                        // A new run of the vehicle starts its counts afresh.
                        if v.info.as_ref().is_some_and(|o| {
                            o.start_time_unix_ns != i.start_time_unix_ns
                                && o.start_time_unix_ns.is_some()
                        }) {
                            v.failsafe_states = 0;
                            v.stale_states = 0;
                            v.ended = false;
                        }
                        v.info = Some(i.clone());
                    }
                    _ => return Applied::Kept,
                }
                return Applied::Changed;
            }
        };
        let v = self.vehicle(vehicle, now_ns);
        v.alive.insert(changed.0.clone(), changed.1);
        Applied::Changed
    }

    fn vehicle(&mut self, id: &str, now_ns: u64) -> &mut Vehicle {
        let v = self
            .vehicles
            .entry(id.to_string())
            .or_insert_with(|| Vehicle {
                first_seen_ns: now_ns,
                ..Vehicle::default()
            });
        v.last_seen_ns = now_ns;
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_bridge::envelope::FORMAT_VERSION;

    fn env(vehicle: &str, tick: u64, payload: Payload) -> Event {
        Event::Sample {
            key: format!("auv/{vehicle}/x"),
            env: Envelope {
                format_version: FORMAT_VERSION,
                vehicle_id: vehicle.into(),
                run_id: 1,
                tick,
                timestamp_ns: 1,
                payload,
            },
        }
    }

    fn state(vehicle: &str, tick: u64, status: u32, input_status: u32) -> Event {
        env(
            vehicle,
            tick,
            Payload::State {
                eta: [0.0; 6],
                nu: [0.0; 6],
                status,
                input_status,
                source_ns: 0,
            },
        )
    }

    #[test]
    fn vehicles_are_kept_apart_and_a_dead_service_stays_listed() {
        let mut f = Fleet::default();
        for (v, s, a) in [
            ("a", "plant", true),
            ("b", "plant", true),
            ("a", "plant", false),
        ] {
            let ev = Event::Alive {
                vehicle: v.into(),
                service: s.into(),
                alive: a,
            };
            assert_eq!(f.apply(&ev, 7), Applied::Changed);
        }
        f.apply(&state("a", 5, 0, FAILSAFE | STALE_COMMAND), 8);
        f.apply(&state("a", 6, 0, STALE_COMMAND), 9);
        f.apply(&state("b", 9, FINAL, 0), 9);
        let (a, b) = (&f.vehicles["a"], &f.vehicles["b"]);
        assert_eq!(a.alive["plant"], false);
        assert_eq!(b.alive["plant"], true);
        assert_eq!((a.tick, a.failsafe_states, a.stale_states), (6, 1, 2));
        assert_eq!((a.first_seen_ns, a.last_seen_ns), (7, 9));
        assert!(b.ended && !a.ended);
        let roster = env("a", 1, Payload::Roster { alive: vec![] });
        assert_eq!(f.apply(&roster, 10), Applied::Kept, "nothing shown changes");
    }

    #[test]
    fn invented_vehicles_and_services_are_bounded() {
        let mut f = Fleet::default();
        for i in 0..MAX_VEHICLES + 10 {
            f.apply(&state(&format!("v{i}"), 1, 0, 0), 1);
        }
        assert_eq!(f.vehicles.len(), MAX_VEHICLES);
        assert_eq!(f.over_limit, 10);
        for i in 0..MAX_SERVICES + 5 {
            f.apply(
                &Event::Alive {
                    vehicle: "v0".into(),
                    service: format!("s{i}"),
                    alive: true,
                },
                1,
            );
        }
        assert_eq!(f.vehicles["v0"].alive.len(), MAX_SERVICES);
        assert_eq!(f.over_limit, 15);
        // A known service and a known vehicle's samples still pass.
        let ev = Event::Alive {
            vehicle: "v0".into(),
            service: "s0".into(),
            alive: false,
        };
        assert_eq!(f.apply(&ev, 2), Applied::Changed);
        assert_eq!(f.apply(&state("v1", 2, 0, 0), 2), Applied::Kept);
        assert_eq!(f.apply(&state("v1", 3, 0, FAILSAFE), 3), Applied::Updated);
        assert_eq!(f.apply(&state("v1", 4, FINAL, 0), 3), Applied::Changed);
    }

    #[test]
    fn a_full_fleet_forgets_the_vehicle_silent_longest_once_silent_long_enough() {
        let mut f = Fleet::default();
        for i in 0..MAX_VEHICLES {
            f.apply(&state(&format!("v{i}"), 1, 0, 0), 1 + i as u64);
        }
        let late = EVICT_AFTER_NS;
        assert_eq!(f.apply(&state("real", 1, 0, 0), late), Applied::OverLimit);
        assert!(f.take_evicted().is_empty(), "none silent long enough");
        let t = EVICT_AFTER_NS + 2;
        assert_eq!(f.apply(&state("real", 2, 0, 0), t), Applied::Changed);
        assert_eq!(f.take_evicted(), vec!["v0".to_string()]);
        assert!(f.vehicles.contains_key("real") && !f.vehicles.contains_key("v0"));
        assert_eq!(f.vehicles.len(), MAX_VEHICLES);
        // A known vehicle's event evicts nobody.
        f.apply(&state("v1", 3, 0, 0), t + late);
        assert!(f.take_evicted().is_empty());
    }
}
