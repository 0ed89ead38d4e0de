//! `auv monitor` on a real terminal: the binary runs on a pseudo-terminal (openpty), its
//! bytes go through a terminal emulator (`vt100`) and the test reads the screen a person
//! would see. A vehicle that does not exist shows "no data from ... yet" and no number; a
//! live run shows its columns with the tick each is of; a run that ended shows its
//! services finished, none DEAD; `q` quits with status 0.

mod common;

use std::io::{Read, Write};
use std::os::fd::{FromRawFd, OwnedFd};
use std::os::unix::process::CommandExt;
use std::process::{Child, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::*;

const ROWS: u16 = 40;
const COLS: u16 = 120;

struct Terminal {
    master: std::fs::File,
    bytes: Arc<Mutex<Vec<u8>>>,
    child: Child,
}

impl Terminal {
    /// `auv <args>` on a new pseudo-terminal of ROWS x COLS, its controlling terminal.
    fn spawn(args: &[&str]) -> Terminal {
        let (mut master, mut slave) = (0, 0);
        let mut size = libc::winsize {
            ws_row: ROWS,
            ws_col: COLS,
            ws_xpixel: 0,
            ws_ypixel: 0,
        };
        // SAFETY: openpty writes the two descriptors; no name buffer, default termios.
        let rc = unsafe {
            libc::openpty(
                &mut master,
                &mut slave,
                std::ptr::null_mut(),
                std::ptr::null(),
                &mut size,
            )
        };
        assert_eq!(rc, 0, "openpty: {}", std::io::Error::last_os_error());
        // SAFETY: both descriptors are ours, just opened.
        let (master, slave) =
            unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
        let io = |fd: &OwnedFd| Stdio::from(fd.try_clone().unwrap());
        let mut cmd = auv();
        cmd.args(args)
            .stdin(io(&slave))
            .stdout(io(&slave))
            .stderr(io(&slave))
            .env("TERM", "xterm-256color")
            .env_remove("NO_COLOR");
        // SAFETY: between fork and exec only async-signal-safe calls: a session of its
        // own, with the pty (its stdin) as the controlling terminal.
        unsafe {
            cmd.pre_exec(|| {
                if libc::setsid() < 0 || libc::ioctl(0, libc::TIOCSCTTY, 0) < 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = cmd.spawn().unwrap();
        drop(slave);
        let master = std::fs::File::from(master);
        let bytes = Arc::new(Mutex::new(Vec::new()));
        let (mut r, b) = (master.try_clone().unwrap(), bytes.clone());
        std::thread::spawn(move || {
            let mut buf = [0u8; 65536];
            // EIO once the child has closed the terminal: the end.
            while let Ok(n) = r.read(&mut buf) {
                if n == 0 {
                    break;
                }
                b.lock().unwrap().extend_from_slice(&buf[..n]);
            }
        });
        Terminal {
            master,
            bytes,
            child,
        }
    }

    /// The screen now, as text.
    fn screen(&self) -> String {
        let mut p = vt100::Parser::new(ROWS, COLS, 0);
        p.process(&self.bytes.lock().unwrap());
        p.screen().contents()
    }

    fn until(&self, what: &str, f: impl Fn(&str) -> bool) -> String {
        let t0 = Instant::now();
        loop {
            let s = self.screen();
            if f(&s) {
                return s;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "the screen never showed {what}:\n{s}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// `q`, and the exit status.
    fn quit(mut self) -> std::process::ExitStatus {
        self.master.write_all(b"q").unwrap();
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s;
            }
            assert!(t0.elapsed() < Duration::from_secs(10), "q did not quit");
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Terminal {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn a_vehicle_that_does_not_exist_shows_no_numbers() {
    let port = free_port();
    let v = vehicle("rov9");
    let t = Terminal::spawn(&["monitor", "--vehicle", &v, "--connect", &endpoint(port)]);
    let s = t.until("the waiting line", |s| {
        s.contains(&format!("no data from {v} yet (waiting 2 s"))
    });
    // Nothing but the line: no table, no zeros shown as data.
    let others: Vec<&str> = s
        .lines()
        .filter(|l| !l.contains(&v) && l.chars().any(|c| c.is_ascii_digit()))
        .collect();
    assert!(
        others.is_empty(),
        "numbers beside the waiting line: {others:?}\n{s}"
    );
    assert!(!s.contains("DEAD") && !s.contains("eta"), "{s}");
    assert!(t.quit().success());
}

#[test]
fn a_live_run_shows_each_column_s_tick_and_its_end_shows_finished() {
    let _serial = serial();
    let (v, dir, port) = (vehicle("mpty"), tmp("mpty"), free_port());
    let t = Terminal::spawn(&["monitor", "--vehicle", &v, "--connect", &endpoint(port)]);
    let ep = endpoint(port);
    let run = spawn_in(
        &dir,
        &[
            "run",
            "--clock",
            "realtime",
            "--duration",
            "4",
            "--vehicle",
            &v,
            "--zenoh-listen",
            &ep,
        ],
    );
    let live = t.until("the live columns", |s| {
        s.contains("eta @") && s.contains("alive") && s.contains("plant")
    });
    eprintln!("live:\n{live}");
    // AUV_SCREENSHOT_MONITOR=FILE keeps the live screen (the book shows it).
    if let Ok(path) = std::env::var("AUV_SCREENSHOT_MONITOR") {
        let live = t.until("the services' health", |s| {
            s.lines()
                .filter(|l| l.contains(" alive "))
                .all(|l| l.contains(" Hz "))
        });
        std::fs::write(&path, live.trim_end()).unwrap();
    }
    assert!(!live.contains("DEAD"), "{live}");
    // A service shows numbers only from its health samples: never "0 Hz" before one.
    assert!(!live.contains(" 0 Hz"), "{live}");
    assert_completed(&run.wait_with_output().unwrap());
    let end = t.until("the services finished", |s| {
        // The bridge too: it has no final heartbeat, it is finished with the run.
        ["plant", "controller", "disturbance", "recorder", "bridge"]
            .iter()
            .all(|svc| s.lines().any(|l| l.contains(svc) && l.contains("finished")))
    });
    eprintln!("after the run:\n{end}");
    assert!(!end.contains("DEAD"), "{end}");
    assert!(t.quit().success());
    let _ = std::fs::remove_dir_all(&dir);
}
