//! Scenario errors a user can act on: file, line, key, and what was expected.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("scenario {name:?} not found: not a file, and not a built-in scenario (built in: {builtins})")]
    NotFound { name: String, builtins: String },
    #[error("scenario {}: cannot read: {source}", one_line(&path.display().to_string()))]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// Too large (more than 1 MiB: a device, a huge file), or not text.
    #[error("scenario {}", one_line(&.0.to_string()))]
    Read(crate::fs_bounded::BoundedError),
    /// `scenario deploy/scenarios/x.toml:12: key controller.pid_ftsmc.kp: invalid length 5, expected 6`.
    /// Made with [`ScenarioError::invalid`], so it is one line whatever the file holds.
    #[error("scenario {file}:{line}: key {key}: {message}")]
    Invalid {
        file: String,
        line: usize,
        key: String,
        message: String,
    },
}

impl ScenarioError {
    /// An `Invalid` error whose parts are made one line each (see [`one_line`]): a key or
    /// a file name may hold any character.
    pub fn invalid(file: &str, line: usize, key: &str, message: &str) -> Self {
        ScenarioError::Invalid {
            file: one_line(file),
            line,
            key: one_line(key),
            message: one_line(&joined(message)),
        }
    }
}

/// toml's multi-line messages ("invalid table header\nduplicate key ...") as one line
/// joined by ": ".
fn joined(message: &str) -> String {
    let parts: Vec<&str> = message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    parts.join(": ")
}

/// Control characters (newlines, escape sequences) written as Rust escapes: an error is
/// one line on the terminal and cannot rewrite it.
pub fn one_line(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}
