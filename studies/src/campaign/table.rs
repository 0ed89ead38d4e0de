//! The campaign as a Markdown table (`DIR/faults.md`).

use auv_supervisor::faults::table::{opt, peak_pos_att};

use super::cases::Campaign;

/// `faults.md`: one row per case.
pub fn markdown(c: &Campaign) -> String {
    let mut s = format!(
        "# auv faults: {} ({}), {} s runs, faults at {} s\n\n{} of {} cases passed; {:.1} s in all. \
         Times in ms after the fault (recovery in s); peak error: largest of x, y, z (m) / of \
         phi, theta, psi (rad), against the fault-free run.\n\n",
        c.scenario,
        c.clock,
        c.duration_s,
        c.at_s,
        c.passed,
        c.passed + c.failed,
        c.wall_s
    );
    s.push_str("| case | exit | detected_by | detected_after_ms | failsafe_after_ms | restarted_after_ms | recovered_after_s | max peak error (m / rad) | rows_lost | refused | result |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in &c.cases {
        let result = if r.pass {
            "pass".to_string()
        } else {
            format!("FAIL: {}", r.reasons.join("; ").replace('|', "\\|"))
        };
        let exit = r
            .exit
            .code
            .map_or_else(|| r.exit.text.clone(), |c| c.to_string());
        let row = match &r.entry {
            Some(e) => {
                let (pos, att) = peak_pos_att(e);
                [
                    e.detected_by.clone().unwrap_or_else(|| "-".into()),
                    opt(e.detected_after_ms, 0),
                    opt(e.failsafe_after_ms, 0),
                    opt(e.restarted_after_ms, 0),
                    opt(e.recovered_after_s, 3),
                    format!("{pos:.2e} / {att:.2e}"),
                    e.rows_lost.to_string(),
                    e.refused.to_string(),
                ]
            }
            None => std::array::from_fn(|_| "-".to_string()),
        };
        s.push_str(&format!(
            "| `{}` | {} | {} | {} |\n",
            r.case.spec,
            exit.replace('|', "\\|"),
            row.join(" | "),
            result
        ));
    }
    s
}
