//! Studies over many in-process runs: gain tuning (`auv tune`) and robustness sweeps
//! (`auv sweep`), run in parallel with rayon. The commands in `command/` only parse
//! arguments and write files; everything that decides a number is here, so tests reach it.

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
