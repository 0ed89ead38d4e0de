//! The recorder: subscribes to every topic, never drops a sample (and counts the gaps if
//! one goes missing anyway), and writes the same `trajectory.csv` and `summary.json` as
//! `auv sim`, plus `status.csv` (the plant's input status per tick), and `recording.mcap`
//! ([`mcap_out`], on the writer thread).
//!
//! [`assemble`] is the pure part (state messages in, rows out); [`ticker`] is one tick of
//! the loop, [`writer`] the thread that writes the files, [`service`] the process.

pub mod assemble;
pub mod mcap_out;
pub mod recover;
pub mod resume;
pub mod service;
pub mod ticker;
pub mod writer;
