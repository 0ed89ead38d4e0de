//! `auv plot`: each figure is a PNG of the expected size that decodes, with the runs' colours
//! (and the reference's and the limits') in its pixels. No golden images: the pixels of a
//! correct figure may change with any layout edit; the colours must not go missing.

mod common;

use std::path::{Path, PathBuf};

use auv_plot::style::{run_colour, LIMIT, REFERENCE, SIZE};
use common::{assert_ok, auv, output_in, tmp, vehicle};
use plotters::style::RGBColor;

const FIGURES: [&str; 6] = [
    "path3d.png",
    "pose.png",
    "error.png",
    "velocity.png",
    "thrust.png",
    "disturbance.png",
];

/// Width, height and the RGB pixels of a PNG.
fn decode(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let step = match info.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => panic!("{}: colour type {other:?}", path.display()),
    };
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    let px = buf[..info.buffer_size()]
        .chunks(step)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (info.width, info.height, px)
}

fn count(px: &[[u8; 3]], c: RGBColor) -> usize {
    px.iter().filter(|p| **p == [c.0, c.1, c.2]).count()
}

fn plot(runs: &[&Path], out: &Path) -> String {
    let o = auv()
        .arg("plot")
        .args(runs)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert_ok(&o);
    String::from_utf8(o.stdout).unwrap()
}

fn sim(root: &Path, scenario: &str, duration: &str) -> PathBuf {
    let dir = root.join(scenario);
    assert_ok(&output_in(
        &dir,
        &["sim", "--scenario", scenario, "--duration", duration],
    ));
    dir
}

fn assert_figure(path: &Path, colours: &[(&str, RGBColor)]) {
    let (w, h, px) = decode(path);
    assert_eq!((w, h), SIZE, "{}", path.display());
    // Mostly white paper: a figure drawn wrong (black, or empty) fails here.
    let white = count(&px, RGBColor(255, 255, 255));
    assert!(
        white > px.len() / 2,
        "{}: {white} white pixels",
        path.display()
    );
    for (what, c) in colours {
        let n = count(&px, *c);
        assert!(n > 200, "{}: {what} has {n} pixels", path.display());
    }
}

#[test]
fn plot_of_two_sim_runs_overlays_them() {
    let root = tmp("plot-sim");
    let (a, b) = (sim(&root, "paper", "20"), sim(&root, "ctc", "20"));
    let out = root.join("figures");
    let stdout = plot(&[&a, &b], &out);
    for f in FIGURES {
        assert!(stdout.contains(f), "{stdout}");
        let mut colours = vec![("paper", run_colour(0)), ("ctc", run_colour(1))];
        match f {
            "pose.png" | "path3d.png" => colours.push(("the reference", REFERENCE)),
            "thrust.png" => colours.push(("the actuator limits", LIMIT)),
            _ => {}
        }
        assert_figure(&out.join(f), &colours);
    }
    // An in-process run has no status.csv: no timing figure; no Heavy, no thrusters.
    assert!(!out.join("timing.png").exists());
    assert!(!out.join("thrusters.png").exists());
    // A third run's colour is not in a figure of two.
    let (_, _, px) = decode(&out.join("pose.png"));
    assert_eq!(count(&px, run_colour(2)), 0);
}

#[test]
fn plot_of_a_multi_process_run_draws_its_timing() {
    let root = tmp("plot-run");
    let dir = root.join("run");
    let v = vehicle("plot");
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
    let out = root.join("figures");
    let stdout = plot(&[&dir], &out);
    assert!(stdout.contains("timing.png"), "{stdout}");
    for f in FIGURES.iter().chain(&["timing.png"]) {
        assert_figure(&out.join(f), &[("the run", run_colour(0))]);
    }
}

#[test]
fn plot_refuses_a_broken_trajectory_with_one_line() {
    let root = tmp("plot-bad");
    let dir = sim(&root, "paper", "1");
    let path = dir.join("trajectory.csv");
    let mut text = std::fs::read_to_string(&path).unwrap();
    text.insert_str(text.find('\n').unwrap() + 1, "0,1,2\n");
    std::fs::write(&path, text).unwrap();
    let o = auv()
        .arg("plot")
        .arg(&dir)
        .arg("--out")
        .arg(root.join("f"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("trajectory.csv:2"), "{err}");
}

#[test]
fn plot_of_a_heavy_run_draws_its_eight_thrusters() {
    let root = tmp("plot-heavy");
    let a = sim(&root, "heavy", "5");
    let out = root.join("figures");
    let stdout = plot(&[&a], &out);
    assert!(stdout.contains("thrusters.png"), "{stdout}");
    assert_figure(
        &out.join("thrusters.png"),
        &[("heavy", run_colour(0)), ("the thrust limits", LIMIT)],
    );
    // tau is B f: no per-axis box is drawn on thrust.png.
    let (_, _, px) = decode(&out.join("thrust.png"));
    // (A few anti-aliased pixels of text share the colour; a dashed box has thousands.)
    assert!(count(&px, LIMIT) < 200, "no box for the Heavy");
    let _ = std::fs::remove_dir_all(&root);
}
