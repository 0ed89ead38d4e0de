//! The recorder's writer thread: `trajectory.csv`, `status.csv` and `recording.mcap`,
//! written in batches handed over by the tick loop, so file I/O never blocks a tick.

use std::io::{BufWriter, Write};

use std::sync::{Arc, Mutex};

use anyhow::{Context, Result};
use auv_shared::messages::input_status;
use auv_shared::rundir::RunDir;
use auv_shared::spool::Spool;
use auv_shared::trajectory::{TrajectoryRow, TrajectoryWriter};

use crate::assemble::StatusRow;
use crate::mcap_out::McapRecording;

pub type Rows = Spool<(TrajectoryRow, StatusRow)>;

/// `recording.mcap`, written by the writer thread and finished (its summary section)
/// once the spool has ended. The tick loop never touches it: the lock is taken by the
/// writer thread per batch and by [`Mcap::finish`] after the writer has stopped.
pub struct Mcap(Arc<Mutex<Option<McapRecording>>>);

impl Mcap {
    /// Write the file's summary; call after the spool has finished.
    pub fn finish(self) -> Result<()> {
        let taken = self.0.lock().unwrap_or_else(|p| p.into_inner()).take();
        if let Some(m) = taken {
            m.finish().context("cannot write recording.mcap")?;
        }
        Ok(())
    }
}

/// Create the files in `out_dir` (`recording.mcap` only with `mcap`: the CSV files are
/// always written, the supervisor's report reads them) and start the writer.
pub fn start(out_dir: &RunDir, mcap: bool) -> Result<(Rows, Mcap)> {
    let csv = out_dir.create("trajectory.csv")?;
    let status_csv = out_dir.create("status.csv")?;
    let mut traj = TrajectoryWriter::new(BufWriter::with_capacity(1 << 20, csv))?;
    let mut status_out = BufWriter::with_capacity(1 << 18, status_csv);
    writeln!(status_out, "{}", StatusRow::HEADER)?;
    let mcap = match mcap {
        true => Some(McapRecording::create_with_status(
            out_dir.create("recording.mcap")?,
        )?),
        false => None,
    };
    let mcap = Arc::new(Mutex::new(mcap));
    let mcap_w = Arc::clone(&mcap);
    // 32 batches of 1024 rows: in realtime a flush every 50 ms sends about 50 rows, so the
    // writer may fall 1.6 s behind before a batch has to be allocated.
    let spool = Spool::start(
        "recorder-writer",
        1024,
        32,
        move |rows: &[(TrajectoryRow, StatusRow)]| {
            let mut fmt = ryu::Buffer::new();
            for (r, s) in rows {
                traj.write(r)?;
                writeln!(
                    status_out,
                    "{},{},{},{},{},{}",
                    s.tick,
                    fmt.format(r.t),
                    s.input_status,
                    s.failsafe() as u8,
                    (s.input_status & input_status::STALE_COMMAND != 0) as u8,
                    if s.command_tick == u64::MAX {
                        -1
                    } else {
                        s.command_tick as i64
                    }
                )?;
            }
            traj.flush()?;
            status_out.flush()?;
            let mut m = mcap_w.lock().unwrap_or_else(|p| p.into_inner());
            if let Some(m) = m.as_mut() {
                for (r, s) in rows {
                    m.write_status(r, s).map_err(std::io::Error::other)?;
                    m.write(r).map_err(std::io::Error::other)?;
                }
            }
            Ok(())
        },
    )?;
    Ok((spool, Mcap(mcap)))
}
