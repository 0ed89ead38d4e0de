//! ArduSub's own SITL (ArduPilot's `ardusub` binary) as a BlueROV2 Heavy: its model
//! `vectored_6dof`, the `sub-6dof.parm` beside the binary, home at 0 m (so that depth is
//! `-alt`), in a directory of its own (it writes `eeprom.bin` and `logs/` there).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use anyhow::{Context, Result};

pub struct ArduSubSitl {
    child: Child,
    pub instance: u16,
}

impl ArduSubSitl {
    /// Start instance `instance` (`-I`, ports 5760 + 10 I) in `dir`, from a cold boot with
    /// the default parameters: what an earlier start left in `dir` (its `eeprom.bin` keeps
    /// parameters) is removed first. Refused when one of its ports is taken (another SITL,
    /// another `auv versus`): a ground station would fly someone else's vehicle.
    pub fn start(bin: &Path, dir: &Path, instance: u16) -> Result<Self> {
        for serial in [0, 2, 3] {
            let port = 5760 + 10 * instance + serial;
            if let Err(e) = std::net::TcpListener::bind(("127.0.0.1", port)) {
                anyhow::bail!(
                    "ArduSub SITL -I{instance}: TCP port {port} is taken ({e}): another SITL or auv versus? Pick another --instance"
                );
            }
        }
        let parm = bin.with_file_name("sub-6dof.parm");
        anyhow::ensure!(
            parm.is_file(),
            "{}: not there (ArduSub's SITL needs its sub-6dof.parm beside the binary)",
            parm.display()
        );
        if dir.exists() {
            std::fs::remove_dir_all(dir).with_context(|| dir.display().to_string())?;
        }
        std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
        let log = std::fs::File::create(dir.join("ardusub.log"))
            .with_context(|| dir.join("ardusub.log").display().to_string())?;
        // It runs in `dir`: a relative path is of here.
        let child = Command::new(absolute(bin))
            .current_dir(dir)
            .args(["--model", "vectored_6dof", "--speedup", "1", "--defaults"])
            .arg(absolute(&parm))
            .arg(format!("-I{instance}"))
            .args(["--home", "-35.363261,149.165230,0,0", "--serial0", "tcp:0"])
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(Stdio::null())
            .spawn()
            .with_context(|| format!("cannot start {}", bin.display()))?;
        Ok(Self { child, instance })
    }

    /// The TCP port of SERIAL0 (where a ground station connects).
    pub fn port(&self) -> u16 {
        5760 + 10 * self.instance
    }

    /// Whether it is still running.
    pub fn running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }
}

impl Drop for ArduSubSitl {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn absolute(p: &Path) -> PathBuf {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}
