//! Zenoh key expressions: `auv/<vehicle_id>/<topic>`.

pub fn topic(vehicle: &str, topic: &str) -> String {
    format!("auv/{vehicle}/{topic}")
}

pub fn health(vehicle: &str, service: &str) -> String {
    format!("auv/{vehicle}/health/{service}")
}

pub fn alive(vehicle: &str, service: &str) -> String {
    format!("auv/{vehicle}/alive/{service}")
}

pub fn info(vehicle: &str) -> String {
    format!("auv/{vehicle}/info")
}

/// The vehicle id in `auv/<id>/...`.
pub fn vehicle_of(key: &str) -> Option<&str> {
    let mut it = key.split('/');
    (it.next() == Some("auv")).then(|| it.next()).flatten()
}

/// The last chunk: the service of `auv/<id>/alive/<service>`.
pub fn last_chunk(key: &str) -> &str {
    key.rsplit('/').next().unwrap_or(key)
}
