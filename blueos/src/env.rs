//! `auv.env` in the extension's folder: what the stack on the vehicle runs, in the
//! systemd units' format (`KEY=VALUE`, `#` comments), checked whole before anything starts.
//! A key that is unknown, misspelt or malformed is an error that names the file, the line
//! and the key; a missing file is an error that names the keys to write.

use std::fmt;
use std::path::{Path, PathBuf};

use auv_vehicle::link::LinkUrl;

/// The file's name in the extension's folder.
pub const FILE: &str = "auv.env";
/// An example written beside it (never over it) when it is missing.
pub const EXAMPLE: &str = "auv.env.example";

/// The keys, each with what it takes.
pub const KEYS: &[(&str, &str)] = &[
    (
        "AUV_VEHICLE_LINK",
        "ArduSub's MAVLink endpoint in BlueOS's router, e.g. udpout:127.0.0.1:14660 (required)",
    ),
    (
        "AUV_ARM",
        "empty (never arm: a pilot arms) or --arm (enter MANUAL and arm at the start)",
    ),
    (
        "AUV_SCENARIO",
        "a built-in Heavy scenario or a .toml path in this folder (default first-dive)",
    ),
    (
        "AUV_VEHICLE",
        "the vehicle id, 1-32 of [A-Za-z0-9_-] (default rov1)",
    ),
    (
        "AUV_DURATION",
        "seconds, over the scenario's duration_s (default: the scenario's)",
    ),
    (
        "AUV_RT",
        "strict, warn or off (default: strict when armed, else warn)",
    ),
    (
        "AUV_VEHICLE_LINK_KEY",
        "a 32-byte MAVLink signing key file in this folder (default: unsigned)",
    ),
    ("AUV_CLOCK", "realtime (the only clock of a vehicle run)"),
];

/// What the stack runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub vehicle_link: String,
    pub arm: bool,
    /// A built-in name, or a path made absolute against the folder.
    pub scenario: String,
    pub vehicle: String,
    pub duration: Option<f64>,
    pub rt: Option<String>,
    pub vehicle_link_key: Option<PathBuf>,
}

/// Why the file cannot be used: the file, the line (0: the file as a whole), the key.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvError {
    pub path: PathBuf,
    pub line: usize,
    pub key: String,
    pub why: String,
}

impl fmt::Display for EnvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            0 => write!(f, "{}: key {}: {}", self.path.display(), self.key, self.why),
            n => write!(
                f,
                "{}:{n}: key {}: {}",
                self.path.display(),
                self.key,
                self.why
            ),
        }
    }
}

/// The example file: every key, commented, with what it takes.
pub fn example() -> String {
    let mut s = String::from(
        "# auv.env: what the auv extension runs (copy to auv.env, edit, and restart the extension).\n",
    );
    for (k, what) in KEYS {
        s.push_str(&format!("# {k}: {what}\n"));
    }
    s.push_str("AUV_VEHICLE_LINK=udpout:127.0.0.1:14660\nAUV_ARM=\nAUV_SCENARIO=first-dive\n");
    s
}

/// The most of a file read: an auv.env is a few hundred bytes.
const MOST: u64 = 64 * 1024;

/// Read and check `dir/auv.env`.
pub fn load(dir: &Path) -> Result<Config, EnvError> {
    use std::io::Read;
    let path = dir.join(FILE);
    let read = std::fs::File::open(&path).and_then(|f| {
        let mut bytes = Vec::new();
        f.take(MOST + 1).read_to_end(&mut bytes).map(|_| bytes)
    });
    if read.as_ref().is_ok_and(|b| b.len() as u64 > MOST) {
        return Err(EnvError {
            path,
            line: 0,
            key: "-".into(),
            why: format!("over {MOST} bytes: not an auv.env"),
        });
    }
    match read {
        Ok(bytes) => match String::from_utf8(bytes) {
            Ok(text) => parse(&text, &path, dir),
            Err(_) => Err(EnvError {
                path,
                line: 0,
                key: "-".into(),
                why: "not UTF-8 text".into(),
            }),
        },
        Err(e) => Err(EnvError {
            path,
            line: 0,
            key: "AUV_VEHICLE_LINK".into(),
            why: format!(
                "the file cannot be read ({e}): write it with at least AUV_VEHICLE_LINK (every key is in {EXAMPLE} beside it)"
            ),
        }),
    }
}

fn unquote(v: &str) -> &str {
    let v = v.trim();
    for q in ['"', '\''] {
        if let Some(inner) = v.strip_prefix(q).and_then(|r| r.strip_suffix(q)) {
            return inner;
        }
    }
    v
}

/// `text` as the file `path` in the folder `dir`.
pub fn parse(text: &str, path: &Path, dir: &Path) -> Result<Config, EnvError> {
    let err = |line: usize, key: &str, why: String| EnvError {
        path: path.to_path_buf(),
        line,
        key: key.to_string(),
        why,
    };
    let mut c = Config {
        vehicle_link: String::new(),
        arm: false,
        scenario: "first-dive".into(),
        vehicle: "rov1".into(),
        duration: None,
        rt: None,
        vehicle_link_key: None,
    };
    let mut seen: Vec<&str> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let n = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            return Err(err(n, line, "expected KEY=VALUE".into()));
        };
        let key = key
            .trim()
            .strip_prefix("export ")
            .unwrap_or(key.trim())
            .trim();
        let Some(&(key, _)) = KEYS.iter().find(|(k, _)| *k == key) else {
            let known: Vec<&str> = KEYS.iter().map(|(k, _)| *k).collect();
            return Err(err(
                n,
                key,
                format!("unknown (known: {})", known.join(", ")),
            ));
        };
        if seen.contains(&key) {
            return Err(err(n, key, "given twice".into()));
        }
        seen.push(key);
        let v = unquote(value);
        let bad = |why: String| err(n, key, format!("{v:?}: {why}"));
        match key {
            "AUV_VEHICLE_LINK" => {
                LinkUrl::parse(v).map_err(|e| err(n, key, e.to_string()))?;
                c.vehicle_link = v.to_string();
            }
            "AUV_ARM" => {
                c.arm = match v {
                    "" => false,
                    "--arm" => true,
                    _ => return Err(bad("empty or --arm".into())),
                }
            }
            "AUV_SCENARIO" => {
                let s = if v.contains('/') || v.ends_with(".toml") {
                    dir.join(v).display().to_string()
                } else {
                    v.to_string()
                };
                auv_shared::scenario::load(&s).map_err(|e| bad(e.to_string()))?;
                c.scenario = s;
            }
            "AUV_VEHICLE" => {
                if !auv_shared::runtime::names::is_vehicle_id(v) {
                    return Err(bad("expected 1-32 characters of [A-Za-z0-9_-]".into()));
                }
                c.vehicle = v.to_string();
            }
            "AUV_DURATION" => {
                c.duration = match v {
                    "" => None,
                    _ => match v.parse::<f64>() {
                        Ok(d) if auv_shared::scenario::check_duration(d).is_ok() => Some(d),
                        _ => return Err(bad("a duration in seconds (above 0, finite)".into())),
                    },
                }
            }
            "AUV_RT" => {
                c.rt = match v {
                    "" => None,
                    "strict" | "warn" | "off" => Some(v.to_string()),
                    _ => return Err(bad("strict, warn or off".into())),
                }
            }
            "AUV_VEHICLE_LINK_KEY" => {
                c.vehicle_link_key = match v {
                    "" => None,
                    _ => {
                        let p = dir.join(v);
                        if !p.is_file() {
                            return Err(bad(format!("no such file ({})", p.display())));
                        }
                        Some(p)
                    }
                }
            }
            "AUV_CLOCK" => {
                if !matches!(v, "" | "realtime") {
                    return Err(bad("a vehicle runs on the realtime clock only".into()));
                }
            }
            _ => unreachable!("every key of KEYS has its arm"),
        }
    }
    if c.vehicle_link.is_empty() {
        return Err(err(
            0,
            "AUV_VEHICLE_LINK",
            "missing: ArduSub's MAVLink endpoint is required (e.g. udpout:127.0.0.1:14660, an endpoint added in BlueOS's MAVLink Endpoints page)".into(),
        ));
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(text: &str) -> Result<Config, EnvError> {
        parse(text, Path::new("/x/auv.env"), Path::new("/x"))
    }

    #[test]
    fn the_example_parses() {
        let c = p(&example()).unwrap();
        assert_eq!(c.vehicle_link, "udpout:127.0.0.1:14660");
        assert!(!c.arm);
        assert_eq!(c.scenario, "first-dive");
    }

    #[test]
    fn each_bad_line_names_its_line_and_key() {
        let cases = [
            (
                "AUV_VEHICLE_LINK=udpout:h:1\nAUV_ARMED=--arm\n",
                2,
                "AUV_ARMED",
            ),
            ("AUV_VEHICLE_LINK=udpout:h:1\n\nAUV_ARM=yes\n", 3, "AUV_ARM"),
            ("AUV_VEHICLE_LINK=bogus\n", 1, "AUV_VEHICLE_LINK"),
            (
                "AUV_VEHICLE_LINK=udpout:h:1\nAUV_DURATION=nan\n",
                2,
                "AUV_DURATION",
            ),
            (
                "AUV_VEHICLE_LINK=udpout:h:1\nAUV_DURATION=-1\n",
                2,
                "AUV_DURATION",
            ),
            ("AUV_VEHICLE_LINK=udpout:h:1\nAUV_RT=hard\n", 2, "AUV_RT"),
            (
                "AUV_VEHICLE_LINK=udpout:h:1\nAUV_SCENARIO=nope\n",
                2,
                "AUV_SCENARIO",
            ),
            (
                "AUV_VEHICLE_LINK=udpout:h:1\nAUV_VEHICLE=a/b\n",
                2,
                "AUV_VEHICLE",
            ),
            (
                "AUV_VEHICLE_LINK=udpout:h:1\nAUV_CLOCK=lockstep\n",
                2,
                "AUV_CLOCK",
            ),
            (
                "AUV_VEHICLE_LINK=udpout:h:1\nAUV_VEHICLE_LINK=udpout:h:2\n",
                2,
                "AUV_VEHICLE_LINK",
            ),
            ("AUV_VEHICLE_LINK=udpout:h:1\njunk\n", 2, "junk"),
            (
                "AUV_VEHICLE_LINK=udpout:h:1\nAUV_VEHICLE_LINK_KEY=none.key\n",
                2,
                "AUV_VEHICLE_LINK_KEY",
            ),
            ("AUV_ARM=--arm\n", 0, "AUV_VEHICLE_LINK"),
        ];
        for (text, line, key) in cases {
            let e = p(text).expect_err(text);
            assert_eq!((e.line, e.key.as_str()), (line, key), "{text:?}: {e}");
            assert!(e.to_string().starts_with("/x/auv.env"), "{e}");
        }
    }

    #[test]
    fn quotes_export_and_comments_are_the_units_format() {
        let c = p("# a comment\nexport AUV_VEHICLE_LINK=\"udpout:127.0.0.1:14660\"\nAUV_ARM='--arm'\nAUV_DURATION=20\n").unwrap();
        assert!(c.arm);
        assert_eq!(c.duration, Some(20.0));
        assert_eq!(c.vehicle_link, "udpout:127.0.0.1:14660");
    }

    #[test]
    fn a_file_written_on_windows_parses_and_a_huge_one_is_refused() {
        let c = p("AUV_VEHICLE_LINK=udpout:127.0.0.1:14660\r\nAUV_ARM=--arm\r\n").unwrap();
        assert!(c.arm);
        let dir = std::env::temp_dir().join(format!("auv-env-huge-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(FILE), vec![b'#'; 1 << 20]).unwrap();
        let e = load(&dir).unwrap_err();
        assert!(e.why.contains("not an auv.env"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_shipped_systemd_file_is_a_valid_one() {
        let text = include_str!("../../deploy/systemd/auv.env");
        // The units' file names a sim scenario (paper) and a strict RT: both keys known.
        let e = p(text);
        assert!(e.is_ok(), "{e:?}");
    }
}
