//! The paper's law and the baselines give, bit for bit, the trajectories they gave before
//! the lag-robust law and the T200's dynamics were added (issue 20): `trajectory.csv` of
//! `auv sim` against the FNV-1a digests of the previous build's files (commit a01d92a).
//! `heavy-slow` is the previous `heavy` (first-order 0.1 s), kept as the stress case.

mod common;
use common::*;

/// FNV-1a, 64 bits.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ *b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

#[test]
fn the_papers_law_and_the_baselines_did_not_move_by_one_bit() {
    for (scenario, controller, digest) in [
        ("paper", None, 0x8392_3b91_60ac_363d_u64),
        ("paper-exact", None, 0xc02b_ee65_2b31_cb43),
        ("paper-bad-gains", None, 0x5ff7_2ab5_6968_96b7),
        ("ctc", None, 0x8ac1_db86_0088_a06b),
        ("smc", None, 0xe709_e843_ff8a_498c),
        ("heavy-slow", Some("pid-ftsmc"), 0xf69f_1d87_273b_91c8),
        ("heavy-slow", Some("ctc"), 0xa861_b672_2e1e_f7c8),
        ("heavy-slow", Some("smc"), 0x3530_a502_6857_28d4),
    ] {
        let dir = tmp(&format!(
            "unchanged-{scenario}-{}",
            controller.unwrap_or("")
        ));
        let mut args = vec!["sim", "--scenario", scenario, "--record", "csv"];
        if let Some(c) = controller {
            args.extend(["--controller", c]);
        }
        assert_ok(&output_in(&dir, &args));
        let csv = std::fs::read(dir.join("trajectory.csv")).unwrap();
        assert!(csv.len() > 1_000_000, "{scenario}: a whole run");
        assert_eq!(
            fnv1a(&csv),
            digest,
            "{scenario} {controller:?}: trajectory.csv is not the previous build's"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
