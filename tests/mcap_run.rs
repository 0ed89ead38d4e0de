//! The recorder of a multi-process run writes `recording.mcap` too (on its writer thread):
//! the rows of `trajectory.csv` and `status.csv`, one message per tick and channel.

mod common;

use auv_shared::trajectory::parse_row;
use common::{assert_ok, csv_lines, output_in, tmp, vehicle};

#[test]
fn recorder_writes_recording_mcap() {
    let dir = tmp("mcap-run");
    let v = vehicle("mcap");
    assert_ok(&output_in(
        &dir,
        &[
            "run",
            "--no-bridge",
            "--clock",
            "lockstep",
            "--duration",
            "2",
            "--vehicle",
            &v,
        ],
    ));
    let rows: Vec<_> = csv_lines(&dir.join("trajectory.csv"))
        .iter()
        .map(|l| parse_row(l).unwrap())
        .collect();
    let status = csv_lines(&dir.join("status.csv"));
    assert_eq!(rows.len(), 2000);
    assert_eq!(status.len(), 2000);
    let bytes = std::fs::read(dir.join("recording.mcap")).unwrap();
    let summary = mcap::read::Summary::read(&bytes)
        .unwrap()
        .expect("a complete file");
    assert_eq!(summary.chunk_indexes.len(), 2, "a chunk per second");
    let (mut states, mut statuses) = (0usize, 0usize);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let msg: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        match m.channel.topic.as_str() {
            "/auv/state" => {
                let k = msg["tick"].as_u64().unwrap() as usize;
                assert_eq!(k, states);
                assert_eq!(msg["x"].as_f64().unwrap(), rows[k].eta[0]);
                assert_eq!(msg["r"].as_f64().unwrap(), rows[k].nu[5]);
                states += 1;
            }
            "/auv/status" => {
                let k = msg["tick"].as_u64().unwrap() as usize;
                assert_eq!(k, statuses);
                // tick,t,input_status,failsafe,stale_command,command_tick
                let f: Vec<&str> = status[k].split(',').collect();
                assert_eq!(msg["input_status"].to_string(), f[2]);
                assert_eq!(msg["failsafe"].to_string(), f[3]);
                assert_eq!(msg["stale_command"].to_string(), f[4]);
                assert_eq!(msg["command_tick"].to_string(), f[5]);
                statuses += 1;
            }
            _ => {}
        }
    }
    assert_eq!((states, statuses), (2000, 2000));
}
