//! `auv scenarios`: the built-in scenarios.

use std::process::ExitCode;

use anyhow::Result;
use auv_shared::scenario;

pub fn run() -> Result<ExitCode> {
    for name in scenario::builtin_names() {
        let s = scenario::load(name)?;
        println!("{name:<22} {}", s.description);
    }
    Ok(ExitCode::SUCCESS)
}
