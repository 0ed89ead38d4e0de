//! The preflight: before anything is armed, the vehicle's own parameters and state against
//! what a dive flown by this service needs ([`checks`], pure), asked over the link
//! ([`query`]), as a table for a person and `preflight.json` for the run.
//!
//! `auv preflight` runs it alone; the vehicle service runs it on its link before it flies
//! and flies nothing on a failure (exit [`EXIT_PREFLIGHT`]), unless told to skip it.

pub mod checks;
pub mod firmware;
pub mod params;
pub mod query;

use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;

pub use checks::{Check, Facts, Verdict};
pub use query::Answers;

use crate::link::{self, LinkUrl};

/// The exit status of a preflight that failed (`auv preflight`, the vehicle service, and
/// `auv run`): nothing was armed.
pub const EXIT_PREFLIGHT: u8 = 5;

/// The file in the run directory.
pub const FILE: &str = "preflight.json";

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    /// Every check passed.
    Passed,
    /// Nothing failed; something to know (a warning, an unknown that does not block).
    Warnings,
    /// Something failed: nothing is flown.
    Failed,
    /// Not run (`--skip-preflight`): flown without it.
    Skipped,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub link: String,
    pub outcome: Outcome,
    pub failures: usize,
    pub warnings: usize,
    pub unknown: usize,
    pub checks: Vec<Check>,
    pub answers: Option<Answers>,
}

impl Report {
    pub fn of(link: &LinkUrl, checks: Vec<Check>, answers: Answers) -> Self {
        let failures = checks.iter().filter(|c| c.blocks()).count();
        let warnings = checks.iter().filter(|c| c.verdict == Verdict::Warn).count();
        let unknown = checks
            .iter()
            .filter(|c| c.verdict == Verdict::Unknown)
            .count();
        let outcome = if failures > 0 {
            Outcome::Failed
        } else if warnings + unknown > 0 {
            Outcome::Warnings
        } else {
            Outcome::Passed
        };
        Self {
            link: link.to_string(),
            outcome,
            failures,
            warnings,
            unknown,
            checks,
            answers: Some(answers),
        }
    }

    /// The preflight was skipped: what a summary says of a run flown without it.
    pub fn skipped(link: &LinkUrl) -> Self {
        Self {
            link: link.to_string(),
            outcome: Outcome::Skipped,
            failures: 0,
            warnings: 0,
            unknown: 0,
            checks: Vec::new(),
            answers: None,
        }
    }

    /// The table: parameter, value, needed, verdict, and what to do.
    pub fn table(&self) -> String {
        let w = |f: &dyn Fn(&Check) -> usize, head: &str| {
            self.checks.iter().map(f).max().unwrap_or(0).max(head.len())
        };
        let value = |c: &Check| c.value.clone().unwrap_or_else(|| "-".into());
        let (wn, wv, wd) = (
            w(&|c| c.name.len(), "parameter"),
            w(&|c| value(c).len(), "value"),
            w(&|c| c.needed.len(), "needed"),
        );
        let mut out = format!(
            "{:wn$}  {:wv$}  {:wd$}  {:7}  fix\n",
            "parameter", "value", "needed", "verdict"
        );
        for c in &self.checks {
            out += &format!(
                "{:wn$}  {:wv$}  {:wd$}  {:7}  {}\n",
                c.name,
                value(c),
                c.needed,
                c.verdict.word(),
                c.fix
            );
        }
        out
    }

    /// One line: the outcome and its counts.
    pub fn line(&self) -> String {
        let counts = format!(
            "{} failing, {} warning(s), {} unknown",
            self.failures, self.warnings, self.unknown
        );
        match self.outcome {
            Outcome::Passed => format!("preflight passed ({} checks)", self.checks.len()),
            Outcome::Warnings => format!("preflight passed with warnings: {counts}"),
            Outcome::Failed => format!("preflight FAILED: {counts}; nothing was armed"),
            Outcome::Skipped => "preflight skipped (--skip-preflight): flown without it".into(),
        }
    }

    /// Write `preflight.json` in `dir` (made if missing; never through a symbolic link).
    pub fn write(&self, dir: &Path) -> Result<()> {
        use std::io::Write;
        std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
        let path = dir.join(FILE);
        let mut f = auv_shared::rundir::create_no_follow(&path)
            .with_context(|| format!("cannot write {}", path.display()))?;
        let text = serde_json::to_string_pretty(self).unwrap_or_default() + "\n";
        f.write_all(text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))
    }
}

/// Ask over an open link and judge.
pub fn run_on(rx: &mut link::Receiver, tx: &mut link::Sender, url: &LinkUrl) -> Result<Report> {
    let (facts, answers) = query::ask(rx, tx, &url.to_string())?;
    Ok(Report::of(url, checks::all(&facts), answers))
}

/// `auv preflight`: a link of its own, as the ground station's system (signed with `key`).
pub fn run(url: &LinkUrl, key: Option<&link::signing::Key>) -> Result<Report> {
    let (mut rx, mut tx) = link::open(url, crate::ardusub::GCS_SYSID, crate::ardusub::OUR_COMPID)
        .with_context(|| format!("cannot open the MAVLink link {url}"))?;
    rx.pin_to_the_vehicle();
    if let Some(k) = key {
        link::sign(&mut rx, &mut tx, k, 0, None);
    }
    run_on(&mut rx, &mut tx, url)
}
