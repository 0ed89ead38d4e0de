//! Finding, reading and parsing a scenario.

use std::path::Path;

use super::error::ScenarioError;
use super::schema::Scenario;
use super::validate::validate;
use crate::fs_bounded::{read_to_string_bounded, BoundedErrorKind, SMALL};

/// The scenarios of `deploy/scenarios/`, built into the binary so that `--scenario paper`
/// works from any directory.
const BUILTIN: &[(&str, &str)] = &[
    (
        "paper",
        include_str!("../../../deploy/scenarios/paper.toml"),
    ),
    (
        "paper-exact",
        include_str!("../../../deploy/scenarios/paper-exact.toml"),
    ),
    (
        "paper-bad-gains",
        include_str!("../../../deploy/scenarios/paper-bad-gains.toml"),
    ),
    (
        "paper-no-disturbance",
        include_str!("../../../deploy/scenarios/paper-no-disturbance.toml"),
    ),
    ("ctc", include_str!("../../../deploy/scenarios/ctc.toml")),
    ("smc", include_str!("../../../deploy/scenarios/smc.toml")),
    (
        "heavy",
        include_str!("../../../deploy/scenarios/heavy.toml"),
    ),
    (
        "heavy-current",
        include_str!("../../../deploy/scenarios/heavy-current.toml"),
    ),
    (
        "heavy-noisy",
        include_str!("../../../deploy/scenarios/heavy-noisy.toml"),
    ),
    (
        "heavy-slow",
        include_str!("../../../deploy/scenarios/heavy-slow.toml"),
    ),
    (
        "first-dive",
        include_str!("../../../deploy/scenarios/first-dive.toml"),
    ),
    (
        "depth-hold",
        include_str!("../../../deploy/scenarios/depth-hold.toml"),
    ),
];

pub fn builtin_names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _)| *n).collect()
}

/// A scenario's text and how errors name it.
#[derive(Clone, Debug)]
pub struct Source {
    pub text: String,
    /// `deploy/scenarios/paper.toml` or the path given.
    pub file: String,
    /// The name used when the file has none.
    pub stem: String,
}

/// The text of a scenario, found as [`load`] finds it (a path, else a built-in name).
pub fn source(name_or_path: &str) -> Result<Source, ScenarioError> {
    let path = Path::new(name_or_path);
    if path.is_file() || name_or_path.ends_with(".toml") {
        // Bounded: a device or a huge file given as a scenario is an error, not memory.
        let text = read_to_string_bounded(path, SMALL).map_err(|e| match e.kind {
            BoundedErrorKind::Io(source) => ScenarioError::Io {
                path: path.to_path_buf(),
                source,
            },
            _ => ScenarioError::Read(e),
        })?;
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("scenario");
        return Ok(Source {
            text,
            file: path.display().to_string(),
            stem: stem.to_string(),
        });
    }
    match BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
        Some((n, text)) => Ok(Source {
            text: text.to_string(),
            file: format!("deploy/scenarios/{n}.toml"),
            stem: n.to_string(),
        }),
        None => Err(ScenarioError::NotFound {
            name: name_or_path.to_string(),
            builtins: builtin_names().join(", "),
        }),
    }
}

/// Load a scenario by path (anything that names an existing file, or ends in `.toml`) or
/// by built-in name.
pub fn load(name_or_path: &str) -> Result<Scenario, ScenarioError> {
    let src = source(name_or_path)?;
    parse(&src.text, &src.file, &src.stem)
}

/// Parse and check scenario text. `file` names it in errors; `default_name` is used when
/// the file has no `name`.
pub fn parse(src: &str, file: &str, default_name: &str) -> Result<Scenario, ScenarioError> {
    let de = toml::Deserializer::new(src);
    let mut scenario: Scenario = serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        let inner = e.into_inner();
        let line = inner.span().map(|s| line_of(src, s.start)).unwrap_or(1);
        let key = if key == "." { "(top level)" } else { &key };
        ScenarioError::invalid(file, line, key, inner.message())
    })?;
    if scenario.name.is_empty() {
        scenario.name = default_name.to_string();
    }
    validate(&scenario).map_err(|(key, message)| {
        ScenarioError::invalid(file, line_of_key(src, &key), &key, &message)
    })?;
    Ok(scenario)
}

/// 1-based line of a byte offset.
fn line_of(src: &str, offset: usize) -> usize {
    // Bytes, not a str slice: an offset inside a character must not panic.
    src.as_bytes()[..offset.min(src.len())]
        .iter()
        .filter(|b| **b == b'\n')
        .count()
        + 1
}

/// Line of a dotted key such as `controller.pid_ftsmc.alpha`, or of its deepest section
/// present in the file.
fn line_of_key(src: &str, key: &str) -> usize {
    let Ok(doc) = src.parse::<toml_edit::ImDocument<String>>() else {
        return 1;
    };
    let mut item = doc.as_item();
    let mut span = None;
    for part in key.split('.') {
        let Some(next) = item.get(part) else { break };
        if let Some(s) = next.span() {
            span = Some(s);
        }
        item = next;
    }
    span.map(|s| line_of(src, s.start)).unwrap_or(1)
}

/// [`load`], keeping the text: the tuned scenario is that text with the gains replaced,
/// comments and all.
pub fn load_with_source(name_or_path: &str) -> Result<(Scenario, Source), ScenarioError> {
    let src = source(name_or_path)?;
    let scenario = parse(&src.text, &src.file, &src.stem)?;
    Ok((scenario, src))
}

/// The loader's checks on a scenario changed in memory (a varied mass of 0 or a gain of -1
/// is refused exactly as it would be in a file, and never simulated): `Err((key, why))`.
pub fn revalidate(s: &Scenario) -> Result<(), (String, String)> {
    validate(s)
}
