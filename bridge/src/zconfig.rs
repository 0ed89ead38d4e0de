//! Zenoh configuration: a json5 file (Zenoh's own format, `deploy/zenoh/`), or the built-in
//! loopback peer, with endpoint overrides from the command line.

use std::path::Path;

use anyhow::{Context, Result};
use zenoh::Config;

use crate::zerr;

/// `deploy/zenoh/peer-loopback.json5`, built in.
pub const DEFAULT: &str = include_str!("../../deploy/zenoh/peer-loopback.json5");
/// `deploy/zenoh/ros2.json5`, built in: the ROS 2 gateway's client of rmw_zenohd.
pub const ROS2_DEFAULT: &str = include_str!("../../deploy/zenoh/ros2.json5");
/// The endpoint the default bridge listens on, and a default monitor connects to.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

fn load(file: Option<&Path>) -> Result<Config> {
    match file {
        Some(p) => Config::from_file(p)
            .map_err(zerr)
            .with_context(|| format!("zenoh config {}", p.display())),
        None => Config::from_json5(DEFAULT)
            .map_err(zerr)
            .context("built-in zenoh config"),
    }
}

fn set(c: &mut Config, key: &str, json5: &str) -> Result<()> {
    c.insert_json5(key, json5)
        .map_err(zerr)
        .with_context(|| format!("zenoh config {key} = {json5}"))
}

fn endpoint_list(e: &str) -> Result<String> {
    anyhow::ensure!(
        e.contains('/') && !e.contains('"') && !e.contains('\\'),
        "endpoint {e:?}: expected <protocol>/<address>:<port>, e.g. tcp/127.0.0.1:7447"
    );
    Ok(format!("[\"{e}\"]"))
}

/// The bridge's configuration; `listen` replaces the file's listen endpoints.
pub fn bridge(file: Option<&Path>, listen: Option<&str>) -> Result<Config> {
    let mut c = load(file)?;
    if let Some(l) = listen {
        set(&mut c, "listen/endpoints", &endpoint_list(l)?)?;
    }
    Ok(c)
}

/// The ROS 2 gateway's configuration: the file or the built-in client of
/// `tcp/localhost:7447`, with `connect` replacing its connect endpoints.
pub fn ros2(file: Option<&Path>, connect: Option<&str>) -> Result<Config> {
    let mut c = match file {
        Some(_) => load(file)?,
        None => Config::from_json5(ROS2_DEFAULT)
            .map_err(zerr)
            .context("built-in ROS 2 zenoh config")?,
    };
    if let Some(e) = connect {
        set(&mut c, "connect/endpoints", &endpoint_list(e)?)?;
    }
    Ok(c)
}

/// How a default monitor retries its connect: every 100 ms, at most 250 ms apart. Zenoh's
/// own (1 s, doubling to 4 s) left a dashboard started before the run connected up to
/// 3 s into it, and those seconds were never shown.
pub const MONITOR_RETRY: &str =
    "{ period_init_ms: 100, period_max_ms: 250, period_increase_factor: 1.5 }";

/// A monitor's configuration. Without a file: a peer that listens nowhere, connects to
/// `connect` (default the local bridge) and retries as [`MONITOR_RETRY`]. With a file:
/// the file, and `connect` if given.
pub fn monitor(file: Option<&Path>, connect: Option<&str>) -> Result<Config> {
    let mut c = load(file)?;
    if file.is_none() {
        set(&mut c, "listen/endpoints", "[]")?;
        set(&mut c, "connect/retry", MONITOR_RETRY)?;
        set(
            &mut c,
            "connect/endpoints",
            &endpoint_list(connect.unwrap_or(DEFAULT_ENDPOINT))?,
        )?;
    } else if let Some(e) = connect {
        set(&mut c, "connect/endpoints", &endpoint_list(e)?)?;
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_configs_parse_and_the_default_listens_on_loopback_only() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/zenoh/");
        for f in [
            "peer-loopback.json5",
            "router.json5",
            "remote-client.json5",
            "tls-usrpwd.json5",
            "acl-router.json5",
            "acl-vehicle.json5",
            "acl-operator.json5",
            "ros2.json5",
        ] {
            Config::from_file(format!("{root}{f}")).unwrap_or_else(|e| panic!("{f}: {e}"));
        }
        let c = bridge(None, None).unwrap();
        assert_eq!(
            c.get_json("listen/endpoints").unwrap().replace(' ', ""),
            "[\"tcp/127.0.0.1:7447\"]"
        );
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(c.get_json("scouting/gossip/enabled").unwrap(), "false");
        let m = monitor(None, Some("tcp/127.0.0.1:9000")).unwrap();
        assert_eq!(
            m.get_json("listen/endpoints").unwrap().replace(' ', ""),
            "[]"
        );
        let retry = m.get_json("connect/retry").unwrap().replace(' ', "");
        assert!(retry.contains("\"period_max_ms\":250"), "{retry}");
        assert!(monitor(None, Some("not an endpoint")).is_err());
        let r = ros2(None, None).unwrap();
        assert_eq!(r.get_json("mode").unwrap(), "\"client\"");
        let r = ros2(None, Some("tcp/10.0.0.2:7447")).unwrap();
        assert_eq!(
            r.get_json("connect/endpoints").unwrap().replace(' ', ""),
            "[\"tcp/10.0.0.2:7447\"]"
        );
    }
}
