//! `GET /register_service`: what BlueOS's service scanner reads of an extension's web page
//! (it scans the ports, takes a page whose `/` answers 200 and whose `/register_service`
//! answers this JSON, and lists it in its menu under `name`, with `icon`).

use serde::Serialize;

/// BlueOS's register_service fields, as its scanner parses them.
#[derive(Serialize, Debug, Clone, PartialEq)]
pub struct Registration {
    pub name: &'static str,
    pub description: &'static str,
    /// A Material Design icon name, as BlueOS's menu shows it.
    pub icon: &'static str,
    pub company: &'static str,
    pub version: &'static str,
    pub webpage: &'static str,
    /// No HTTP API: the dashboard is read-only (GET routes and one WebSocket).
    pub api: &'static str,
    /// Asset, WebSocket and runs links are all relative: the page works under BlueOS's
    /// proxy path as well as on its own port.
    pub works_in_relative_paths: bool,
}

pub const REGISTRATION: Registration = Registration {
    name: "auv",
    description: "PID-FTSMC trajectory tracking of the BlueROV2: the 1 kHz stack's dashboard and the runs kept on the vehicle",
    icon: "mdi-waves",
    company: "auv",
    version: env!("CARGO_PKG_VERSION"),
    webpage: "",
    api: "",
    works_in_relative_paths: true,
};
