//! A trusting dashboard says when a vehicle stops answering its challenge: its bridge
//! SIGSTOPped, the pages are told it is stale, and live again once it answers.

use std::process::Stdio;
use std::time::{Duration, Instant};

mod common;
use common::*;
#[path = "common/page.rs"]
mod page;
use page::{dashboard, Page};

#[test]
fn a_stopped_vehicle_turns_stale_on_the_page() {
    let _serial = serial();
    let (v, keys, port, http) = (
        vehicle("dfresh"),
        tmp("dfresh-keys"),
        free_port(),
        free_port(),
    );
    assert_ok(
        &auv()
            .args(["keygen", "--vehicle", &v, "--out"])
            .arg(&keys)
            .output()
            .unwrap(),
    );
    let (secret, public) = (keys.join(format!("{v}.key")), keys.join(format!("{v}.pub")));
    let ep = endpoint(port);
    let mut bridge = auv()
        .args([
            "service",
            "bridge",
            "--vehicle",
            &v,
            "--zenoh-listen",
            &ep,
            "--signing-key",
        ])
        .arg(&secret)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let log = tmp("dfresh").with_extension("log");
    let trust = public.display().to_string();
    let mut dash = dashboard(http, &["--connect", &ep, "--trust", &trust], &log);
    let mut page = Page::open(http, Duration::from_secs(30));
    let fresh = |page: &mut Page, want: bool, within: u64| {
        page.until(
            Duration::from_secs(within),
            &format!("fresh = {want}"),
            |f| {
                (f["type"] == "fresh" && f["vehicle"] == v.as_str() && f["fresh"] == want)
                    .then_some(())
            },
        )
    };
    fresh(&mut page, true, 30);
    let pid = bridge.id() as i32;
    signal(pid, libc::SIGSTOP);
    let t0 = Instant::now();
    fresh(&mut page, false, 8);
    eprintln!("stale {:.1} s after SIGSTOP", t0.elapsed().as_secs_f64());
    let snap = Page::open(http, Duration::from_secs(5)).next().unwrap();
    assert_eq!(
        snap["fleet"]["vehicles"][v.as_str()]["fresh"],
        false,
        "{snap}"
    );
    signal(pid, libc::SIGCONT);
    fresh(&mut page, true, 10);
    let _ = dash.kill();
    let _ = dash.wait();
    signal(pid, libc::SIGTERM);
    let _ = bridge.wait();
    let _ = std::fs::remove_dir_all(&keys);
}
