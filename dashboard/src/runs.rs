//! The runs kept on the vehicle (`--runs DIR`): `/runs`, a page that lists each run
//! directory, and `/runs/<name>.tar`, one of them as a tarball, streamed.
//!
//! A name is served only when it is a plain directory directly in DIR whose name is
//! letters, digits, `.`, `_` and `-` (not starting with `.`): no path, no `..`, no link
//! out of DIR. The tarball is written by a blocking task into a channel of a few 64 KiB
//! chunks, so a run of any size takes bounded memory, and a page that stops reading stops
//! the writer. Symbolic links inside a run are archived as links, never followed.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use axum::body::{Body, Bytes};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};

/// Chunks in flight between the tar writer and the page.
const CHUNKS: usize = 8;
const CHUNK: usize = 64 * 1024;

/// A run directory's name as a URL may give it, or why not.
pub fn checked_name(name: &str) -> Option<&str> {
    let ok = !name.is_empty()
        && name.len() <= 200
        && !name.starts_with('.')
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'_' | b'-'));
    ok.then_some(name)
}

/// One run directory: its name, bytes in its files (not below links) and last change.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub name: String,
    pub bytes: u64,
    pub modified: Option<SystemTime>,
}

/// The run directories in `dir`, newest first.
pub fn list(dir: &Path) -> std::io::Result<Vec<Run>> {
    let mut runs = Vec::new();
    for e in std::fs::read_dir(dir)?.flatten() {
        let Ok(meta) = std::fs::symlink_metadata(e.path()) else {
            continue;
        };
        let name = e.file_name().to_string_lossy().into_owned();
        if !meta.is_dir() || checked_name(&name).is_none() {
            continue;
        }
        runs.push(Run {
            bytes: bytes_in(&e.path()),
            modified: meta.modified().ok(),
            name,
        });
    }
    runs.sort_by(|a, b| b.modified.cmp(&a.modified).then(a.name.cmp(&b.name)));
    Ok(runs)
}

fn bytes_in(dir: &Path) -> u64 {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return 0;
    };
    rd.flatten()
        .filter_map(|e| std::fs::symlink_metadata(e.path()).ok().map(|m| (e, m)))
        .map(|(e, m)| {
            if m.is_dir() {
                bytes_in(&e.path())
            } else if m.is_file() {
                m.len()
            } else {
                0
            }
        })
        .sum()
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn utc(t: Option<SystemTime>) -> String {
    t.map_or_else(
        || "?".into(),
        |t| humantime::format_rfc3339_seconds(t).to_string(),
    )
}

/// The `/runs` page. Links are relative, so it works behind BlueOS's proxy path too.
pub fn page(dir: Option<&Path>) -> Response {
    let body = match dir.map(|d| (d, list(d))) {
        None => {
            "<p>No runs folder: this dashboard was started without <code>--runs DIR</code>.</p>"
                .to_string()
        }
        Some((d, Err(e))) => format!(
            "<p>The runs folder {} cannot be read: {}</p>",
            escape(&d.display().to_string()),
            escape(&e.to_string())
        ),
        Some((d, Ok(runs))) if runs.is_empty() => {
            format!("<p>No run yet in {}.</p>", escape(&d.display().to_string()))
        }
        Some((d, Ok(runs))) => {
            let rows: String = runs
                .iter()
                .map(|r| {
                    format!(
                        "<tr><td><a href=\"runs/{n}.tar\" download>{n}.tar</a></td><td>{:.1} MB</td><td>{}</td></tr>",
                        r.bytes as f64 / 1e6,
                        utc(r.modified),
                        n = escape(&r.name),
                    )
                })
                .collect();
            format!(
                "<p>{} runs in {}, newest first; each downloads as one tarball.</p><table><thead><tr><th>run</th><th>size</th><th>last written</th></tr></thead><tbody>{rows}</tbody></table>",
                runs.len(),
                escape(&d.display().to_string())
            )
        }
    };
    let html = format!(
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>auv runs</title><link rel=\"stylesheet\" href=\"style.css\"></head><body><header><h1>runs kept on the vehicle</h1><a href=\"./\">dashboard</a></header><main class=\"runs\">{body}</main></body></html>"
    );
    (
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        html,
    )
        .into_response()
}

/// `GET /runs/<name>.tar`.
pub fn tarball(dir: Option<&Path>, file: &str) -> Response {
    let not_found = |why: &str| (StatusCode::NOT_FOUND, format!("{why}\n")).into_response();
    let Some(dir) = dir else {
        return not_found("no runs folder (--runs)");
    };
    let Some(name) = file.strip_suffix(".tar").and_then(checked_name) else {
        return not_found("not a run's tarball: runs/<name>.tar");
    };
    let path = dir.join(name);
    if !std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_dir()) {
        return not_found("no such run");
    }
    let (tx, rx) = tokio::sync::mpsc::channel::<std::io::Result<Bytes>>(CHUNKS);
    let top = name.to_string();
    tokio::task::spawn_blocking(move || {
        let mut out = ChunkWriter {
            tx,
            buf: Vec::with_capacity(CHUNK),
        };
        let result = write_tar(&mut out, &path, &top).and_then(|()| out.flush());
        if let Err(e) = result {
            // The page sees a cut-short body (its download fails), never a silent short tar.
            let _ = out.tx.blocking_send(Err(e));
        }
    });
    let stream =
        futures_util::stream::unfold(rx, |mut rx| async move { rx.recv().await.map(|c| (c, rx)) });
    let disposition = format!("attachment; filename=\"{name}.tar\"");
    Response::builder()
        .header(header::CONTENT_TYPE, "application/x-tar")
        .header(header::CONTENT_DISPOSITION, disposition)
        .body(Body::from_stream(stream))
        .unwrap_or_else(|_| StatusCode::INTERNAL_SERVER_ERROR.into_response())
}

/// The run directory `path` as `top/...` in a tar stream. A file is archived at the size
/// it had when its header was written, whatever it does meanwhile (a run in progress
/// appends to its CSV files: copied as it grew, the archive would be corrupt from that
/// file on); a file gone meanwhile is left out.
pub fn write_tar(out: &mut impl Write, path: &Path, top: &str) -> std::io::Result<()> {
    let mut b = tar::Builder::new(out);
    b.follow_symlinks(false);
    b.mode(tar::HeaderMode::Deterministic);
    add(&mut b, path, &PathBuf::from(top))?;
    b.finish()
}

fn add<W: Write>(b: &mut tar::Builder<W>, src: &Path, name: &Path) -> std::io::Result<()> {
    let meta = match std::fs::symlink_metadata(src) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e),
    };
    if meta.is_file() {
        let file = match std::fs::File::open(src) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
            Err(e) => return Err(e),
        };
        let len = meta.len();
        let mut h = tar::Header::new_gnu();
        h.set_metadata_in_mode(&meta, tar::HeaderMode::Deterministic);
        h.set_size(len);
        // Exactly len bytes: what is there, then zeros if it shrank.
        let data = file.take(len).chain(std::io::repeat(0)).take(len);
        return b.append_data(&mut h, name, data);
    }
    b.append_path_with_name(src, name)?;
    if meta.is_dir() {
        let mut entries: Vec<_> = std::fs::read_dir(src)?.flatten().collect();
        entries.sort_by_key(|e| e.file_name());
        for e in entries {
            add(b, &e.path(), &name.join(e.file_name()))?;
        }
    }
    Ok(())
}

/// Bytes into the channel, a chunk at a time; a closed channel (the page went) ends it.
struct ChunkWriter {
    tx: tokio::sync::mpsc::Sender<std::io::Result<Bytes>>,
    buf: Vec<u8>,
}

impl Write for ChunkWriter {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        let n = data.len().min(CHUNK - self.buf.len());
        self.buf.extend_from_slice(&data[..n]);
        if self.buf.len() == CHUNK {
            self.flush()?;
        }
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if self.buf.is_empty() {
            return Ok(());
        }
        let chunk = Bytes::from(std::mem::replace(&mut self.buf, Vec::with_capacity(CHUNK)));
        self.tx
            .blocking_send(Ok(chunk))
            .map_err(|_| std::io::Error::new(std::io::ErrorKind::BrokenPipe, "the page went"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_with_a_path_or_a_dot_first_are_refused() {
        for bad in ["", "..", ".hidden", "a/b", "a\\b", "run%2F..", "ü", "a b"] {
            assert_eq!(checked_name(bad), None, "{bad:?}");
        }
        for good in ["paper-20261225T120000Z", "heavy_current.1"] {
            assert_eq!(checked_name(good), Some(good));
        }
    }

    #[test]
    fn a_tar_holds_the_run_under_its_name_and_a_link_stays_a_link() {
        let dir = std::env::temp_dir().join(format!("auv-runs-unit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let run = dir.join("r1");
        std::fs::create_dir_all(run.join("sub")).unwrap();
        std::fs::write(run.join("summary.json"), b"{}").unwrap();
        std::fs::write(run.join("sub/x.csv"), b"1,2\n").unwrap();
        std::os::unix::fs::symlink("/etc/passwd", run.join("link")).unwrap();
        let mut bytes = Vec::new();
        write_tar(&mut bytes, &run, "r1").unwrap();
        let mut a = tar::Archive::new(&bytes[..]);
        let mut seen: Vec<(String, bool)> = a
            .entries()
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                let link = e.header().entry_type().is_symlink();
                (e.path().unwrap().display().to_string(), link)
            })
            .collect();
        seen.sort();
        assert!(
            seen.contains(&("r1/summary.json".into(), false)),
            "{seen:?}"
        );
        assert!(seen.contains(&("r1/sub/x.csv".into(), false)), "{seen:?}");
        assert!(seen.contains(&("r1/link".into(), true)), "{seen:?}");
        let runs = list(&dir).unwrap();
        assert_eq!(runs.len(), 1);
        assert_eq!(runs[0].bytes, 2 + 4);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_file_growing_while_it_is_archived_leaves_the_archive_whole() {
        let dir = std::env::temp_dir().join(format!("auv-runs-grow-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("a.csv");
        std::fs::write(&csv, vec![b'x'; 1 << 20]).unwrap();
        std::fs::write(dir.join("z.json"), b"{}").unwrap();
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let grower = {
            let (csv, stop) = (csv.clone(), stop.clone());
            std::thread::spawn(move || {
                let mut f = std::fs::OpenOptions::new().append(true).open(csv).unwrap();
                // Up to 32 MiB, as a run's CSV grows (bounded: each archive is in memory).
                for _ in 0..(31 << 8) {
                    if stop.load(std::sync::atomic::Ordering::Relaxed) {
                        break;
                    }
                    f.write_all(&[b'y'; 4096]).unwrap();
                    std::thread::sleep(std::time::Duration::from_micros(20));
                }
            })
        };
        let mut archived = 0;
        while !grower.is_finished() || archived < 3 {
            archived += 1;
            let mut bytes = Vec::new();
            write_tar(&mut bytes, &dir, "r").unwrap();
            let mut a = tar::Archive::new(&bytes[..]);
            let names: Vec<String> = a
                .entries()
                .unwrap()
                .map(|e| {
                    let mut e = e.unwrap();
                    let mut body = Vec::new();
                    e.read_to_end(&mut body).unwrap();
                    assert_eq!(body.len() as u64, e.header().size().unwrap());
                    e.path().unwrap().display().to_string()
                })
                .collect();
            assert_eq!(
                names,
                ["r", "r/a.csv", "r/z.json"],
                "every entry after the growing one"
            );
        }
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        grower.join().unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_date_is_civil() {
        let t = SystemTime::UNIX_EPOCH + std::time::Duration::from_secs(1_798_200_000);
        assert_eq!(utc(Some(t)), "2026-12-25T12:00:00Z");
    }
}
