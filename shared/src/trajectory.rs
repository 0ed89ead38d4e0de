//! `trajectory.csv`: one row per tick, numbers in shortest round-trip form.
//!
//! Row k holds the state at `t_k`, the reference at `t_k`, the `tau` applied over
//! `[t_k, t_k+1)` and the disturbance `d_k`.

use std::io::{self, Write};

use crate::types::Vector6;

pub const HEADER: &str = "t,x,y,z,phi,theta,psi,u,v,w,p,q,r,x_ref,y_ref,z_ref,phi_ref,theta_ref,psi_ref,tau_X,tau_Y,tau_Z,tau_K,tau_M,tau_N,d_X,d_Y,d_Z,d_K,d_M,d_N";

/// One tick of the recording.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct TrajectoryRow {
    pub t: f64,
    pub eta: Vector6,
    pub nu: Vector6,
    pub eta_ref: Vector6,
    pub tau: Vector6,
    pub d: Vector6,
}

/// Writes rows through `ryu` (shortest form that parses back to the same f64), no heap
/// allocation per row.
pub struct TrajectoryWriter<W: Write> {
    out: W,
    fmt: ryu::Buffer,
}

impl<W: Write> TrajectoryWriter<W> {
    pub fn new(mut out: W) -> io::Result<Self> {
        out.write_all(HEADER.as_bytes())?;
        out.write_all(b"\n")?;
        Ok(Self {
            out,
            fmt: ryu::Buffer::new(),
        })
    }

    /// Go on writing rows into a file that has its header already.
    pub fn continuing(out: W) -> Self {
        Self {
            out,
            fmt: ryu::Buffer::new(),
        }
    }

    fn num(&mut self, v: f64) -> io::Result<()> {
        // ryu prints integers as "5.0" and non-finite values as NaN / inf, which Rust's
        // f64 parser reads back.
        let s = self.fmt.format(v);
        self.out.write_all(s.as_bytes())
    }

    pub fn write(&mut self, row: &TrajectoryRow) -> io::Result<()> {
        self.num(row.t)?;
        for v in [&row.eta, &row.nu, &row.eta_ref, &row.tau, &row.d] {
            for x in v.iter() {
                self.out.write_all(b",")?;
                self.num(*x)?;
            }
        }
        self.out.write_all(b"\n")
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// Parse one data row back (for tests and tools).
pub fn parse_row(line: &str) -> Option<TrajectoryRow> {
    let mut it = line.split(',').map(|f| f.parse::<f64>().ok());
    let next6 = |it: &mut dyn Iterator<Item = Option<f64>>| -> Option<Vector6> {
        let mut v = Vector6::zeros();
        for i in 0..6 {
            v[i] = it.next()??;
        }
        Some(v)
    };
    let t = it.next()??;
    let row = TrajectoryRow {
        t,
        eta: next6(&mut it)?,
        nu: next6(&mut it)?,
        eta_ref: next6(&mut it)?,
        tau: next6(&mut it)?,
        d: next6(&mut it)?,
    };
    it.next().is_none().then_some(row)
}
