//! Studies over many in-process runs: gain tuning (`auv tune`) and robustness sweeps
//! (`auv sweep`), run in parallel with rayon. The commands in `command/` only parse
//! arguments and write files; everything that decides a number is here, so tests reach it.
//! Also the studies of many processes: the fault campaign (`auv faults`, [`campaign`]) and
//! the head-to-head with ArduSub's own controllers (`auv versus`, [`versus`]).
//!
//! The crate may use the simulator, the supervisor's fault report and `shared` (its
//! figures are drawn by the command, with `auv-plot`: a plot's change rebuilds no study); it never opens the bus itself (a study of the stack runs `auv run`).

pub mod campaign;
pub mod demand;
pub mod estimate;
pub mod gains;
pub mod interrupt;
pub mod objective;
pub mod outdir;
pub mod pool;
pub mod report;
pub mod robust;
pub mod shard;
pub mod sweep;
pub mod tune;
pub mod tuned;
pub mod vary;
pub mod versus;
