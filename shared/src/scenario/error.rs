//! Scenario errors a user can act on: file, line, key, and what was expected.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("scenario {name:?} not found: not a file, and not a built-in scenario (built in: {builtins})")]
    NotFound { name: String, builtins: String },
    #[error("scenario {}: cannot read: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// `scenario deploy/scenarios/x.toml:12: key controller.pid_ftsmc.kp: invalid length 5, expected 6`
    #[error("scenario {file}:{line}: key {key}: {message}")]
    Invalid {
        file: String,
        line: usize,
        key: String,
        message: String,
    },
}
