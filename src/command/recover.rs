//! `auv recover FILE`: a `recording.mcap` cut short (its writer killed: no summary, no
//! footer, perhaps half a chunk) rewritten into a complete file that every reader opens,
//! with every message that can still be read, in order.
//!
//! Refused: the recording of a live run (its directory's lock is held: the recorder still
//! writes into the file, and a file renamed over it would be unlinked under the writer),
//! a symbolic link where the result would go (a rename would replace the link with a
//! file; as a run never writes through a link, neither does recover: give the target), and
//! anything but a regular file of at most `auv_recorder::recover::MAX_MCAP`. A complete file (end magic, footer
//! and summary) is left as it is.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Result};
use auv_recorder::recover::{dir_of, is_complete, not_live, recover, refuse_symlink};
use clap::Args;

#[derive(Args, Debug)]
pub struct RecoverArgs {
    /// The MCAP file to recover.
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    /// Write the recovered file here instead of replacing FILE.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

pub fn run(args: RecoverArgs) -> Result<ExitCode> {
    let out = args.out.clone().unwrap_or_else(|| args.file.clone());
    refuse_symlink(&out)?;
    match std::fs::metadata(&args.file) {
        Ok(m) if !m.is_file() => bail!("{}: not a regular file", args.file.display()),
        Ok(_) => {}
        Err(e) => bail!("{}: {e}", args.file.display()),
    }
    // Held until the file is written: no run starts in the directory meanwhile.
    let mut dirs = vec![dir_of(&args.file), dir_of(&out)];
    dirs.dedup();
    let _locks = dirs
        .iter()
        .map(|d| not_live(&args.file, d))
        .collect::<Result<Vec<_>>>()?;
    if is_complete(&args.file)? {
        println!(
            "{}: already complete (end magic, footer and summary): left untouched, nothing written",
            args.file.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let (messages, lost) = recover(&args.file, &out)?;
    match lost {
        Some(why) => println!(
            "recovered {messages} messages into {} (the rest is unreadable: {why})",
            out.display()
        ),
        None => println!(
            "{}: every message was readable, but the file had no summary; rewrote {messages} messages into {}",
            args.file.display(),
            out.display()
        ),
    }
    Ok(ExitCode::SUCCESS)
}
