//! The `auv` command line: the in-process simulator (`auv sim`), the supervisor of the
//! multi-process stack (`auv run`), single services (`auv service`) and the remote
//! monitor (`auv monitor`).
//!
//! This is the root package so that the process tests in `tests/` own the binary they
//! spawn (`CARGO_BIN_EXE_auv`).

pub mod bench;
pub mod cli;
pub mod command;
pub mod faults;
pub mod host;
pub mod output;
pub mod plot;

pub mod run_dir_read;
pub mod sim;
pub mod study;
pub mod supervisor;
pub mod versus;
