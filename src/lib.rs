//! The `auv` command line and nothing else: parsing (`cli`), one file per subcommand
//! (`command/*`: its `Args` and the turning of them into a plan of the crate that does the
//! work), and where a command's files go (`output`). The work is in the crates below it:
//! `auv-sim` (the in-process simulator), `auv-supervisor` (`auv run`), `auv-studies`
//! (tune, sweep, faults, versus), `auv-bench` (bench, doctor), `auv-plot` (figures, run
//! directories read back), the services' crates, the bridge and the dashboard.
//!
//! This is the root package so that the process tests in `tests/` own the binary they
//! spawn (`CARGO_BIN_EXE_auv`).

pub mod cli;
pub mod command;
pub mod output;
