//! A symbolic link planted in a run directory under the name of a file the run writes
//! outside the recorder's own claimed files (the end-of-run merge's
//! `recording.mcap.merging`, `auv recover`'s `.mcap.recovering`) is never followed: the
//! operation fails with the link named, and the file it points to is left as it was.
//! (Before, `File::create` followed the link and wrote the recording over its target.)

use std::path::{Path, PathBuf};

use auv_recorder::mcap_out::merge::merge;
use auv_recorder::recover::{recover, MAX_MCAP};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auv-symlinks-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A victim outside the directory, and a link to it planted as `planted` in `dir`.
fn plant(dir: &Path, planted: &str) -> PathBuf {
    let victim = dir.with_extension("victim");
    std::fs::write(&victim, b"precious").unwrap();
    std::os::unix::fs::symlink(&victim, dir.join(planted)).unwrap();
    victim
}

/// What a cut recording starts with: MCAP's magic, then whatever the writer had.
fn cut_recording(path: &Path) {
    let mut b = mcap::MAGIC.to_vec();
    b.extend_from_slice(&[0u8; 64]);
    std::fs::write(path, b).unwrap();
}

fn untouched(victim: &Path, link: &Path) {
    assert_eq!(
        std::fs::read(victim).unwrap(),
        b"precious",
        "written through the link"
    );
    // Its own temporary name may be cleaned away (the link removed, not followed); if it
    // is still there, it is still the link.
    if let Ok(m) = std::fs::symlink_metadata(link) {
        assert!(
            m.file_type().is_symlink(),
            "the link was replaced by a file"
        );
    }
}

#[test]
fn the_merge_never_writes_through_a_planted_link() {
    let dir = scratch("merge");
    let parts = [
        dir.join("recording-before-restart.mcap"),
        dir.join("recording.mcap"),
    ];
    for p in &parts {
        cut_recording(p);
    }
    let victim = plant(&dir, "recording.mcap.merging");
    let e = merge(&parts, &dir.join("recording.mcap"), MAX_MCAP).unwrap_err();
    assert!(format!("{e:#}").contains("recording.mcap.merging"), "{e:#}");
    untouched(&victim, &dir.join("recording.mcap.merging"));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&victim);
}

#[test]
fn recover_never_writes_through_a_planted_link() {
    let dir = scratch("recover");
    let file = dir.join("recording.mcap");
    cut_recording(&file);
    let victim = plant(&dir, "recording.mcap.recovering");
    let e = recover(&file, &file).unwrap_err();
    assert!(
        format!("{e:#}").contains("recording.mcap.recovering"),
        "{e:#}"
    );
    untouched(&victim, &dir.join("recording.mcap.recovering"));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&victim);
}
