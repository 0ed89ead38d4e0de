//! Asking the vehicle what the checks need, over a link that nothing else uses yet: its
//! heartbeat, its firmware (`AUTOPILOT_VERSION`), every parameter (`PARAM_REQUEST_LIST`,
//! the lost ones again by index), its EKF origin (`GPS_GLOBAL_ORIGIN`) and whether a
//! position estimate comes (`LOCAL_POSITION_NED`). Nothing is changed on the vehicle.

use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavCmd, MavMessage, MavType, COMMAND_LONG_DATA, PARAM_REQUEST_LIST_DATA,
    PARAM_REQUEST_READ_DATA,
};

use super::checks::Facts;
use super::firmware::Firmware;
use super::params::Collect;
use crate::link::{Receiver, Sender};

/// How long to wait for the vehicle's heartbeat, and then for its first parameter.
pub const ANSWER_TIMEOUT: Duration = Duration::from_secs(5);
/// The whole parameter list at most (a 57 600 baud radio takes about 10 s for ArduSub's).
pub const LIST_TIMEOUT: Duration = Duration::from_secs(60);
/// How long the list may pause before the missing ones are asked by index.
const LIST_PAUSE: Duration = Duration::from_millis(700);
/// Rounds of asking the missing ones again.
const RETRIES: u32 = 5;
/// How long a position estimate and the origin are listened for (ArduSub streams the
/// position at 3 Hz by default, and answers a request at once).
const LISTEN: Duration = Duration::from_millis(1500);

/// What was asked and what came.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Answers {
    pub vehicle_system: u8,
    /// `param_count` as the vehicle said it.
    pub param_count: Option<u16>,
    pub params_received: u64,
    pub params_missing: usize,
    pub seconds: f64,
}

const MSG_GPS_GLOBAL_ORIGIN: f32 = 49.0;
const MSG_LOCAL_POSITION_NED: f32 = 32.0;
const MSG_AUTOPILOT_VERSION: f32 = 148.0;

struct Asker<'a> {
    tx: &'a mut Sender,
    sys: u8,
    comp: u8,
}

impl Asker<'_> {
    fn send(&mut self, m: &MavMessage) {
        // A failed send shows as no answer.
        let _ = self.tx.send(m);
    }

    fn heartbeat(&mut self) {
        self.send(&crate::ardusub::gcs_heartbeat());
    }

    fn request_message(&mut self, id: f32) {
        self.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: id,
            command: MavCmd::MAV_CMD_REQUEST_MESSAGE,
            target_system: self.sys,
            target_component: self.comp,
            ..Default::default()
        }));
    }

    fn list(&mut self) {
        self.send(&MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: self.sys,
            target_component: self.comp,
        }));
    }

    fn read(&mut self, index: u16) {
        self.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: index as i16,
            target_system: self.sys,
            target_component: self.comp,
            param_id: "".into(),
        }));
    }
}

/// The first heartbeat of an ArduSub submarine (component 1): its system and component.
fn wait_heartbeat(rx: &mut Receiver, tx: &mut Sender, link: &str) -> Result<(u8, u8)> {
    let t0 = Instant::now();
    let mut asker = Asker {
        tx,
        sys: 0,
        comp: 0,
    };
    let mut beat = t0;
    asker.heartbeat();
    let mut found = None;
    let mut foreign = None;
    while found.is_none() && t0.elapsed() < ANSWER_TIMEOUT {
        if beat.elapsed() >= Duration::from_secs(1) {
            beat = Instant::now();
            asker.heartbeat();
        }
        rx.poll(|f| match &f.message {
            MavMessage::HEARTBEAT(h)
                if h.mavtype == MavType::MAV_TYPE_SUBMARINE
                    && h.autopilot == MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA
                    && f.header.component_id == 1 =>
            {
                found = Some((f.header.system_id as u8, f.header.component_id));
                true
            }
            MavMessage::HEARTBEAT(h)
                if h.mavtype != MavType::MAV_TYPE_GCS
                    && h.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID =>
            {
                foreign = Some(h.mavtype as u32);
                false
            }
            _ => false,
        })?;
    }
    match (found, foreign) {
        (Some(v), _) => Ok(v),
        (None, Some(t)) => bail!(
            "{link}: the system there is not an ArduSub submarine (its heartbeat says MAV_TYPE {t}); nothing was armed"
        ),
        (None, None) if rx.counts().bad_signature + rx.counts().unsigned > 0 => bail!(
            "{link}: no heartbeat signed with our key within {} s ({} frames with another key's signature, {} unsigned: the vehicle signs with another key, or none); nothing was armed",
            ANSWER_TIMEOUT.as_secs(),
            rx.counts().bad_signature,
            rx.counts().unsigned
        ),
        (None, None) if rx.signed() => bail!(
            "{link}: no heartbeat from an ArduSub vehicle within {} s (is it there? On a signed link, a vehicle with another key, or with none, ignores everything we send); nothing was armed",
            ANSWER_TIMEOUT.as_secs()
        ),
        (None, None) => bail!(
            "{link}: no heartbeat from an ArduSub vehicle within {} s (is ArduSub or `auv sitl` there?); nothing was armed",
            ANSWER_TIMEOUT.as_secs()
        ),
    }
}

/// Ask, and gather the facts. Errors: nobody there, not a submarine, no parameters.
pub fn ask(rx: &mut Receiver, tx: &mut Sender, link: &str) -> Result<(Facts, Answers)> {
    let t0 = Instant::now();
    let (sys, comp) = wait_heartbeat(rx, tx, link)?;
    let mut asker = Asker { tx, sys, comp };
    asker.request_message(MSG_AUTOPILOT_VERSION);
    asker.request_message(MSG_GPS_GLOBAL_ORIGIN);
    asker.request_message(MSG_LOCAL_POSITION_NED);
    asker.list();
    let asked = Instant::now();
    let mut facts = Facts::default();
    let mut collect = Collect::default();
    let (mut beat, mut last_param, mut retries, mut version_asks) = (asked, asked, 0, 1);
    let mut version_asked = asked;
    loop {
        let now = Instant::now();
        if now.duration_since(beat) >= Duration::from_secs(1) {
            beat = now;
            asker.heartbeat();
        }
        if collect.received == 0 && now.duration_since(asked) > ANSWER_TIMEOUT {
            bail!(
                "{link}: the vehicle answered no parameter within {} s of a PARAM_REQUEST_LIST; nothing was armed",
                ANSWER_TIMEOUT.as_secs()
            );
        }
        let list_done =
            collect.complete() || retries >= RETRIES || now.duration_since(asked) > LIST_TIMEOUT;
        if !list_done && collect.received > 0 && now.duration_since(last_param) > LIST_PAUSE {
            // The list paused with holes: ask for them (a burst at most, then listen).
            retries += 1;
            last_param = now;
            let missing: Vec<u16> = collect.missing().take(64).collect();
            for i in missing {
                asker.read(i);
            }
        }
        if facts.firmware.is_none()
            && version_asks < 3
            && now.duration_since(version_asked) > Duration::from_secs(1)
        {
            version_asks += 1;
            version_asked = now;
            asker.request_message(MSG_AUTOPILOT_VERSION);
            if !facts.origin {
                asker.request_message(MSG_GPS_GLOBAL_ORIGIN);
            }
        }
        let listened = now.duration_since(asked) >= LISTEN;
        if list_done && listened && (facts.firmware.is_some() || version_asks >= 3) {
            break;
        }
        rx.poll(|f| {
            if f.header.system_id as u8 != sys {
                return false;
            }
            match &f.message {
                MavMessage::PARAM_VALUE(p) => {
                    collect.take(p);
                    last_param = Instant::now();
                }
                MavMessage::AUTOPILOT_VERSION(v) => {
                    facts.firmware = Some(Firmware::from_autopilot_version(
                        v.flight_sw_version,
                        &v.flight_custom_version,
                    ));
                }
                MavMessage::GPS_GLOBAL_ORIGIN(_) => facts.origin = true,
                MavMessage::LOCAL_POSITION_NED(p) => {
                    facts.position |= p.x.is_finite() && p.y.is_finite() && p.z.is_finite();
                }
                _ => {}
            }
            true
        })?;
    }
    let answers = Answers {
        vehicle_system: sys,
        param_count: collect.count,
        params_received: collect.received,
        params_missing: collect.missing_count(),
        seconds: t0.elapsed().as_secs_f64(),
    };
    facts.params = collect.params;
    Ok((facts, answers))
}
