//! Reading a file named by a user, bounded: a device (`/dev/zero`), a FIFO fed without end
//! or a huge (sparse) file given where a scenario or a key belongs must be a clear error,
//! not gigabytes of memory. Every read goes through `take(max + 1)`: the size the kernel
//! reports is not trusted (a device says 0), only the bytes that arrive.

use std::fmt;
use std::fs::File;
use std::io::{self, BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// A scenario, a key, a summary, a tuned set of gains: text a person writes or a run
/// writes once, never near a mebibyte.
pub const SMALL: u64 = 1 << 20;

/// The longest line of a run's CSV files (a row is a few hundred bytes).
pub const CSV_LINE: usize = 64 << 10;

/// Why a bounded read failed; its message names the path (and the limit).
#[derive(Debug)]
pub struct BoundedError {
    pub path: PathBuf,
    pub kind: BoundedErrorKind,
}

#[derive(Debug)]
pub enum BoundedErrorKind {
    Io(io::Error),
    /// More than `max` bytes.
    TooLarge {
        max: u64,
    },
    /// Line `line` (1-based) is longer than `max` bytes.
    LineTooLong {
        line: usize,
        max: usize,
    },
    NotUtf8,
}

impl BoundedError {
    /// The error of the file's opening or reading, if that is what it was.
    pub fn io_kind(&self) -> Option<io::ErrorKind> {
        match &self.kind {
            BoundedErrorKind::Io(e) => Some(e.kind()),
            _ => None,
        }
    }
}

impl fmt::Display for BoundedError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.path.display();
        match &self.kind {
            BoundedErrorKind::Io(e) => write!(f, "{p}: {e}"),
            BoundedErrorKind::TooLarge { max } => write!(
                f,
                "{p}: larger than {} (the limit for this kind of file): not read",
                size(*max)
            ),
            BoundedErrorKind::LineTooLong { line, max } => write!(
                f,
                "{p}:{line}: a line longer than {} (the limit): not read",
                size(*max as u64)
            ),
            BoundedErrorKind::NotUtf8 => write!(f, "{p}: not UTF-8 text"),
        }
    }
}

impl std::error::Error for BoundedError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            BoundedErrorKind::Io(e) => Some(e),
            _ => None,
        }
    }
}

/// `1 MiB`, `64 KiB`, `4096 bytes`.
fn size(bytes: u64) -> String {
    if bytes >= 1 << 30 && bytes % (1 << 30) == 0 {
        format!("{} GiB", bytes >> 30)
    } else if bytes >= 1 << 20 && bytes % (1 << 20) == 0 {
        format!("{} MiB", bytes >> 20)
    } else if bytes >= 1 << 10 && bytes % (1 << 10) == 0 {
        format!("{} KiB", bytes >> 10)
    } else {
        format!("{bytes} bytes")
    }
}

fn open(path: &Path) -> Result<File, BoundedError> {
    File::open(path).map_err(|e| BoundedError {
        path: path.to_path_buf(),
        kind: BoundedErrorKind::Io(e),
    })
}

/// The bytes of `path`, at most `max` of them (more is an error, and no more than
/// `max + 1` are ever read).
pub fn read_bounded(path: &Path, max: u64) -> Result<Vec<u8>, BoundedError> {
    let err = |kind| BoundedError {
        path: path.to_path_buf(),
        kind,
    };
    let file = open(path)?;
    // A regular file says its size: refuse a large one before reading any of it.
    if let Ok(m) = file.metadata() {
        if m.is_file() && m.len() > max {
            return Err(err(BoundedErrorKind::TooLarge { max }));
        }
    }
    let mut bytes = Vec::new();
    file.take(max.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| err(BoundedErrorKind::Io(e)))?;
    if bytes.len() as u64 > max {
        return Err(err(BoundedErrorKind::TooLarge { max }));
    }
    Ok(bytes)
}

/// The text of `path`, at most `max` bytes.
pub fn read_to_string_bounded(path: &Path, max: u64) -> Result<String, BoundedError> {
    let bytes = read_bounded(path, max)?;
    String::from_utf8(bytes).map_err(|_| BoundedError {
        path: path.to_path_buf(),
        kind: BoundedErrorKind::NotUtf8,
    })
}

/// One line of [`lines_bounded`], without its `\n`.
#[derive(Debug, PartialEq, Eq)]
pub struct Line {
    /// 1-based.
    pub number: usize,
    pub text: String,
    /// False for a last line cut short (a writer killed before its newline).
    pub ended: bool,
}

/// The lines of `path`, streamed (a run's CSV may be larger than memory should hold at
/// once as text), each at most `max_line` bytes.
pub fn lines_bounded(path: &Path, max_line: usize) -> Result<BoundedLines, BoundedError> {
    Ok(BoundedLines {
        reader: BufReader::with_capacity(1 << 16, open(path)?),
        path: path.to_path_buf(),
        max: max_line,
        number: 0,
        done: false,
    })
}

pub struct BoundedLines {
    reader: BufReader<File>,
    path: PathBuf,
    max: usize,
    number: usize,
    done: bool,
}

impl Iterator for BoundedLines {
    type Item = Result<Line, BoundedError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        self.number += 1;
        let err = |kind| {
            Some(Err(BoundedError {
                path: self.path.clone(),
                kind,
            }))
        };
        let mut buf = Vec::new();
        let limit = self.max as u64 + 1;
        match (&mut self.reader).take(limit).read_until(b'\n', &mut buf) {
            Ok(0) => {
                self.done = true;
                return None;
            }
            Ok(_) => {}
            Err(e) => {
                self.done = true;
                return err(BoundedErrorKind::Io(e));
            }
        }
        let ended = buf.last() == Some(&b'\n');
        if ended {
            buf.pop();
        } else if buf.len() > self.max {
            self.done = true;
            return err(BoundedErrorKind::LineTooLong {
                line: self.number,
                max: self.max,
            });
        } else {
            self.done = true;
        }
        match String::from_utf8(buf) {
            Ok(text) => Some(Ok(Line {
                number: self.number,
                text,
                ended,
            })),
            Err(_) => {
                self.done = true;
                err(BoundedErrorKind::NotUtf8)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("auv-bounded-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(name)
    }

    #[test]
    fn a_device_without_end_is_refused_after_the_limit() {
        let e = read_to_string_bounded(Path::new("/dev/zero"), SMALL).unwrap_err();
        assert_eq!(
            e.to_string(),
            "/dev/zero: larger than 1 MiB (the limit for this kind of file): not read"
        );
    }

    #[test]
    fn a_huge_sparse_file_is_refused_unread_and_a_small_one_read() {
        let p = tmp("sparse");
        let f = File::create(&p).unwrap();
        f.set_len(10 << 30).unwrap();
        let e = read_bounded(&p, SMALL).unwrap_err();
        assert!(
            matches!(e.kind, BoundedErrorKind::TooLarge { max: SMALL }),
            "{e}"
        );
        f.set_len(0).unwrap();
        std::fs::write(&p, "abc").unwrap();
        assert_eq!(read_to_string_bounded(&p, 3).unwrap(), "abc");
        assert!(read_to_string_bounded(&p, 2).is_err());
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn lines_are_bounded_and_a_cut_last_line_is_marked() {
        let p = tmp("lines");
        std::fs::write(&p, "ab\ncde\nf").unwrap();
        let lines: Vec<Line> = lines_bounded(&p, 3).unwrap().map(Result::unwrap).collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(
            (lines[1].number, lines[1].text.as_str(), lines[1].ended),
            (2, "cde", true)
        );
        assert_eq!((lines[2].text.as_str(), lines[2].ended), ("f", false));
        let e = lines_bounded(&p, 2).unwrap().find_map(Result::err).unwrap();
        assert!(
            matches!(e.kind, BoundedErrorKind::LineTooLong { line: 2, max: 2 }),
            "{e}"
        );
        let mut zero = lines_bounded(Path::new("/dev/zero"), 1000).unwrap();
        assert!(zero.next().unwrap().is_err());
        assert!(zero.next().is_none());
    }
}
