//! `auv paper`: the five scenarios, their figures, the table and the README in one directory.

mod common;

use auv_plot::style::SIZE;
use common::{assert_ok, auv, tmp};

#[test]
fn paper_writes_figures_table_and_readme() {
    let dir = tmp("paper");
    let out = auv().args(["paper", "--out"]).arg(&dir).output().unwrap();
    assert_ok(&out);
    let scenarios = ["paper-exact", "paper", "paper-bad-gains", "ctc", "smc"];
    for s in scenarios {
        assert!(
            dir.join("runs").join(s).join("summary.json").is_file(),
            "{s}"
        );
    }
    let figures = [
        "path3d.png",
        "pose.png",
        "error.png",
        "velocity.png",
        "thrust.png",
        "disturbance.png",
    ];
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    for set in ["reproduced", "limited"] {
        for f in figures {
            let path = dir.join(set).join(f);
            let decoder =
                png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
            let info = decoder.read_info().unwrap();
            assert_eq!(
                (info.info().width, info.info().height),
                SIZE,
                "{}",
                path.display()
            );
            assert!(readme.contains(f), "README.md does not say what {f} shows");
        }
        assert!(readme.contains(&format!("`{set}/`")), "{readme}");
    }
    // The table has a column per scenario, and the README carries it.
    let table = std::fs::read_to_string(dir.join("comparison.md")).unwrap();
    let head = table.lines().next().unwrap();
    for s in scenarios {
        assert!(head.contains(&format!(" {s} ")), "{head}");
    }
    assert!(readme.contains(head));
    let csv = std::fs::read_to_string(dir.join("comparison.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 5 * 6);
    // Its runs are claimed: a second `auv paper` into the same directory is refused...
    let again = auv().args(["paper", "--out"]).arg(&dir).output().unwrap();
    assert_eq!(again.status.code(), Some(1));
    // ...unless told to overwrite, and then gives the same table (deterministic runs).
    let again = auv()
        .args(["paper", "--overwrite", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_ok(&again);
    assert_eq!(
        std::fs::read_to_string(dir.join("comparison.md")).unwrap(),
        table
    );
}
