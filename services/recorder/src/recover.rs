//! `auv recover`'s work: a `recording.mcap` cut short (its writer killed: no summary, no
//! footer, perhaps half a chunk) rewritten into a complete file with every message that
//! can still be read, in order, and its bag's `metadata.yaml` again. Also what `auv run`
//! salvages at the end of a run whose recorder died. Every file it writes is opened
//! without following a symbolic link ([`create_no_follow`]).

use std::io::{BufWriter, Write};
use std::path::Path;

use anyhow::{bail, Context, Result};
use auv_shared::fs_bounded::read_bounded;
use auv_shared::lockfile::{lock_exclusive, LockError};
use auv_shared::rundir::{create_no_follow, LOCK_FILE};
use mcap::{Compression, WriteOptions};

/// The largest MCAP read (it is read whole into memory).
pub const MAX_MCAP: u64 = 4 << 30;

/// Refuse `path` if it is a symbolic link.
pub fn refuse_symlink(path: &Path) -> Result<()> {
    if std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) {
        bail!(
            "{}: a symbolic link; recover never writes through one (give the file it points to, or --out FILE)",
            path.display()
        );
    }
    Ok(())
}

/// The directory of `file` (`.` for a bare name).
pub fn dir_of(file: &Path) -> &Path {
    match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Refuse `file` if `dir` is a run directory that a live process holds (the recorder
/// writing there); otherwise hold that directory's lock (if it has one) for as long as
/// the returned file lives.
pub fn not_live(file: &Path, dir: &Path) -> Result<Option<std::fs::File>> {
    let lock = dir.join(LOCK_FILE);
    if std::fs::symlink_metadata(&lock).is_err() {
        return Ok(None);
    }
    match lock_exclusive(&lock) {
        Ok(f) => Ok(Some(f)),
        Err(LockError::Held(pid)) => bail!(
            "{}: the recording of a live run ({} is held by pid {pid}); recover it once that run has ended",
            file.display(),
            dir.display()
        ),
        Err(LockError::Symlink) => bail!("{}: a symbolic link", lock.display()),
        Err(LockError::Io(e)) => bail!("cannot lock {}: {e}", lock.display()),
    }
}

/// Whether `path` is a whole MCAP file: its end magic, a footer and a summary.
pub fn is_complete(path: &Path) -> Result<bool> {
    let bytes = read_bounded(path, MAX_MCAP)?;
    Ok(bytes.starts_with(mcap::MAGIC)
        && bytes.ends_with(mcap::MAGIC)
        && matches!(mcap::read::Summary::read(&bytes), Ok(Some(_))))
}

/// Rewrite `input` into `out` (which may be `input`): the messages written, and why the
/// rest could not be read (None: the file was whole).
pub fn recover(input: &Path, out: &Path) -> Result<(u64, Option<String>)> {
    let bytes = read_bounded(input, MAX_MCAP)?;
    if !bytes.starts_with(mcap::MAGIC) {
        bail!(
            "{}: not an MCAP file (no MCAP magic at its start)",
            input.display()
        );
    }
    // Written beside the target and renamed over it: a failure leaves the input as it was.
    let tmp = out.with_extension("mcap.recovering");
    let (messages, lost) = {
        let file = create_no_follow(&tmp).with_context(|| format!("{}", tmp.display()))?;
        // A ROS 2 bag stays one (its readers check the profile).
        let profile = crate::mcap_out::profile_of(&bytes).unwrap_or_default();
        let mut w = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .profile(profile)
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
    bag_metadata(out)?;
    Ok((messages, lost))
}

/// A bag's `recording.mcap` gets its `metadata.yaml` again (the counts of what is in it).
pub fn bag_metadata(file: &Path) -> Result<()> {
    use crate::mcap_out::{BagInfo, METADATA};
    let name = file.file_name().and_then(|n| n.to_str()).unwrap_or("");
    if name != "recording.mcap" {
        return Ok(());
    }
    let bytes = read_bounded(file, MAX_MCAP)?;
    if let Some(info) = BagInfo::of_mcap(&bytes) {
        let meta = dir_of(file).join(METADATA);
        let tmp = meta.with_extension("yaml.writing");
        create_no_follow(&tmp)
            .and_then(|mut f| f.write_all(info.yaml(name).as_bytes()))
            .with_context(|| format!("{}", tmp.display()))?;
        std::fs::rename(&tmp, &meta).with_context(|| format!("{}", meta.display()))?;
    }
    Ok(())
}
