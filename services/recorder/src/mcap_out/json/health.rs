//! `/auv/health/<service>`: every heartbeat the recorder receives (10 Hz per service), one
//! channel per service, the fields named as in `summary.json`'s `services` (`ServiceStats`),
//! with `t` and `tick` (the service's tick) as on the other channels, and `phase` (1 ready,
//! 2 running, 3 final: a service repeats its tick in the ready and final beats); log time
//! the tick's time. Written on the writer thread; a channel is added at its service's first heartbeat.

use std::collections::BTreeMap;

use anyhow::Result;
use auv_shared::messages::{Heartbeat, ServiceKind};
use auv_shared::summary::ServiceStats;
use auv_shared::DT;

use super::JsonRecording;

/// `ServiceStats`' fields: the integers, then the numbers (the last two only for the plant,
/// as in `summary.json`).
const INTEGERS: [&str; 7] = [
    "pid",
    "ticks",
    "deadline_misses",
    "rejected",
    "gaps",
    "tick_allocations",
    "publish_failures",
];
const NUMBERS: [&str; 7] = [
    "lateness_p50_us",
    "lateness_p99_us",
    "lateness_p999_us",
    "lateness_max_us",
    "cpu_s",
    "loop_latency_p50_us",
    "loop_latency_p99_us",
];

/// The JSON Schema (draft 2020-12) of `auv.Health`.
pub fn health_schema() -> String {
    let mut props = serde_json::Map::new();
    props.insert(
        "t".into(),
        serde_json::json!({"type": "number", "description": "sim time of the service's tick (s)"}),
    );
    props.insert(
        "tick".into(),
        serde_json::json!({"type": "integer", "minimum": 0}),
    );
    props.insert(
        "phase".into(),
        serde_json::json!({"type": "integer", "enum": [1, 2, 3], "description": "1 ready, 2 running, 3 final"}),
    );
    for f in INTEGERS {
        props.insert(
            f.into(),
            serde_json::json!({"type": "integer", "minimum": 0}),
        );
    }
    for f in NUMBERS {
        props.insert(f.into(), serde_json::json!({"type": "number"}));
    }
    let mut required = vec!["t", "tick", "phase"];
    required.extend(INTEGERS);
    required.extend(&NUMBERS[..5]);
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "auv.Health",
        "type": "object",
        "properties": props,
        "required": required,
        "additionalProperties": false,
    })
    .to_string()
}

impl JsonRecording {
    /// One heartbeat on its service's channel; a heartbeat of no known service is skipped.
    pub fn write_health(&mut self, hb: &Heartbeat) -> Result<()> {
        let Some(kind) = ServiceKind::from_u32(hb.service) else {
            return Ok(());
        };
        let Some(slot) = self.health.get(kind as usize).copied() else {
            return Ok(());
        };
        let id = match slot {
            Some(id) => id,
            None => {
                let schema = match self.health_schema {
                    Some(s) => s,
                    None => {
                        let s = self.w.add_schema(
                            "auv.Health",
                            "jsonschema",
                            health_schema().as_bytes(),
                        )?;
                        self.health_schema = Some(s);
                        s
                    }
                };
                let topic = format!("/auv/health/{}", kind.name());
                let id = self
                    .w
                    .add_channel(schema, &topic, "json", &BTreeMap::new())?;
                self.health[kind as usize] = Some(id);
                id
            }
        };
        let mut msg = serde_json::to_value(ServiceStats::from_heartbeat(hb))?;
        if let Some(o) = msg.as_object_mut() {
            // The channel's fields are numbers (its schema); the real time is in the
            // summary, from the same heartbeat's status.
            o.remove("real_time");
            o.insert("t".into(), serde_json::json!(hb.tick as f64 * DT));
            o.insert("tick".into(), serde_json::json!(hb.tick));
            o.insert("phase".into(), serde_json::json!(hb.phase));
        }
        self.buf.clear();
        self.buf.push_str(&msg.to_string());
        self.put(id, hb.tick.saturating_mul(1_000_000))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schema_names_every_field_of_service_stats() {
        let stats = serde_json::to_value(ServiceStats {
            loop_latency_p50_us: Some(1.0),
            loop_latency_p99_us: Some(2.0),
            ..Default::default()
        })
        .unwrap();
        let schema: serde_json::Value = serde_json::from_str(&health_schema()).unwrap();
        let mut a: Vec<_> = stats.as_object().unwrap().keys().cloned().collect();
        let mut b: Vec<_> = schema["properties"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect();
        b.retain(|k| !["t", "tick", "phase"].contains(&k.as_str()));
        a.sort();
        b.sort();
        assert_eq!(a, b);
    }
}
