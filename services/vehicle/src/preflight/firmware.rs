//! The autopilot's firmware version (`AUTOPILOT_VERSION`), and the parameter names that
//! depend on it.

use serde::Serialize;

/// `AUTOPILOT_VERSION.flight_sw_version`: major, minor, patch, release type
/// (`FIRMWARE_VERSION_TYPE`: 0 dev, 64 alpha, 128 beta, 192 rc, 255 official), one byte
/// each from the top; `flight_custom_version` is the git hash.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Firmware {
    pub major: u8,
    pub minor: u8,
    pub patch: u8,
    pub release: &'static str,
    pub git: String,
}

impl Firmware {
    pub fn from_autopilot_version(flight_sw_version: u32, custom: &[u8; 8]) -> Self {
        let [major, minor, patch, kind] = flight_sw_version.to_be_bytes();
        let release = match kind {
            0..=63 => "dev",
            64..=127 => "alpha",
            128..=191 => "beta",
            192..=254 => "rc",
            255 => "official",
        };
        let git: String = custom
            .iter()
            .take_while(|&&b| b != 0)
            .filter(|b| b.is_ascii_alphanumeric())
            .map(|&b| b as char)
            .collect();
        Self {
            major,
            minor,
            patch,
            release,
            git,
        }
    }

    /// ArduSub 4.7 renamed the ground station's id and the stream rates
    /// (`SYSID_MYGCS` -> `MAV_GCS_SYSID`, `SRn_*` -> `MAV(n+1)_*`).
    pub fn has_mav_names(&self) -> bool {
        (self.major, self.minor) >= (4, 7)
    }

    pub fn text(&self) -> String {
        let kind = if self.release == "official" {
            String::new()
        } else {
            format!("-{}", self.release)
        };
        let git = if self.git.is_empty() {
            String::new()
        } else {
            format!(" ({})", self.git)
        };
        format!(
            "ArduSub {}.{}.{}{kind}{git}",
            self.major, self.minor, self.patch
        )
    }
}

/// The names a parameter goes by, the firmware's own first: `[4.7 and later, before]`.
/// Unknown firmware: both, the newer first.
pub fn names(fw: Option<&Firmware>, mav: &str, old: &str) -> [String; 2] {
    match fw {
        Some(f) if !f.has_mav_names() => [old.to_string(), mav.to_string()],
        _ => [mav.to_string(), old.to_string()],
    }
}

/// Channel 1's stream parameter (SERIAL0: the USB or the first MAVLink port, which the
/// companion computer's router uses on a BlueROV2): `MAV1_<stream>` in 4.7, `SR0_<stream>`
/// before.
pub fn stream_names(fw: Option<&Firmware>, stream: &str) -> [String; 2] {
    names(fw, &format!("MAV1_{stream}"), &format!("SR0_{stream}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ardusubs_sitl_version_reads_as_it_reports_itself() {
        // What ArduSub's own SITL (4.7.0-dev, 90700977) answers.
        let f = Firmware::from_autopilot_version(0x0407_0000, b"90700977");
        assert_eq!(f.text(), "ArduSub 4.7.0-dev (90700977)");
        assert!(f.has_mav_names());
        let f = Firmware::from_autopilot_version(0x0405_06ff, b"abc\0\0\0\0\0");
        assert_eq!(f.text(), "ArduSub 4.5.6 (abc)");
        assert!(!f.has_mav_names());
        assert_eq!(
            names(Some(&f), "MAV_GCS_SYSID", "SYSID_MYGCS")[0],
            "SYSID_MYGCS"
        );
        assert_eq!(stream_names(None, "EXTRA1"), ["MAV1_EXTRA1", "SR0_EXTRA1"]);
    }
}
