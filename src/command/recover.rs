//! `auv recover FILE`: a `recording.mcap` cut short (its writer killed: no summary, no
//! footer, perhaps half a chunk) rewritten into a complete file that every reader opens,
//! with every message that can still be read, in order.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::Args;
use mcap::{Compression, WriteOptions};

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
    let (messages, lost) = recover(&args.file, &out)?;
    match lost {
        Some(why) => println!(
            "recovered {messages} messages into {} (the rest is unreadable: {why})",
            out.display()
        ),
        None => println!(
            "{}: complete already; rewrote {messages} messages into {}",
            args.file.display(),
            out.display()
        ),
    }
    Ok(ExitCode::SUCCESS)
}

/// Rewrite `input` into `out` (which may be `input`): the messages written, and why the
/// rest could not be read (None: the file was whole).
pub fn recover(input: &std::path::Path, out: &std::path::Path) -> Result<(u64, Option<String>)> {
    let bytes = std::fs::read(input).with_context(|| format!("{}", input.display()))?;
    if !bytes.starts_with(mcap::MAGIC) {
        bail!(
            "{}: not an MCAP file (no MCAP magic at its start)",
            input.display()
        );
    }
    // Written beside the target and renamed over it: a failure leaves the input as it was.
    let tmp = out.with_extension("mcap.recovering");
    let (messages, lost) = {
        let file = File::create(&tmp).with_context(|| format!("{}", tmp.display()))?;
        let mut w = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .library(concat!("auv recover ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(1 << 20, file))?;
        let stream = match mcap::MessageStream::new(&bytes) {
            Ok(s) => s,
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                bail!("{}: not an MCAP file: {e}", input.display());
            }
        };
        let mut n = 0u64;
        let mut lost = None;
        for m in stream {
            match m {
                Ok(m) => {
                    w.write(&m)?;
                    n += 1;
                }
                // The cut: what follows it cannot be read.
                Err(e) => {
                    lost = Some(e.to_string());
                    break;
                }
            }
        }
        w.finish()?;
        (n, lost)
    };
    std::fs::rename(&tmp, out).with_context(|| format!("{}", out.display()))?;
    Ok((messages, lost))
}
