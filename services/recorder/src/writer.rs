//! The recorder's writer thread: `trajectory.csv` and `status.csv`, written in batches
//! handed over by the tick loop, so file I/O never blocks a tick.

use std::io::{BufWriter, Write};

use anyhow::Result;
use auv_shared::messages::input_status;
use auv_shared::rundir::RunDir;
use auv_shared::spool::Spool;
use auv_shared::trajectory::{TrajectoryRow, TrajectoryWriter};

use crate::assemble::StatusRow;

pub type Rows = Spool<(TrajectoryRow, StatusRow)>;

/// Create both files in `out_dir` and start the writer.
pub fn start(out_dir: &RunDir) -> Result<Rows> {
    let csv = out_dir.create("trajectory.csv")?;
    let status_csv = out_dir.create("status.csv")?;
    let mut traj = TrajectoryWriter::new(BufWriter::with_capacity(1 << 20, csv))?;
    let mut status_out = BufWriter::with_capacity(1 << 18, status_csv);
    writeln!(status_out, "{}", StatusRow::HEADER)?;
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
            status_out.flush()
        },
    )?;
    Ok(spool)
}
