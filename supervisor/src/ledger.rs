//! What `trajectory.csv` holds of the run, tick by tick: the tick ranges missing from it
//! (the loss every report names) and the rows written more than once. Read after the run,
//! streamed (a run can be hours long), from the file itself: no count kept by a process
//! that may have died is trusted for it.

use std::path::Path;

use auv_shared::fs_bounded::{lines_bounded, CSV_LINE};
use auv_shared::DT;

/// The ticks of a run found in its `trajectory.csv`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Ledger {
    /// Ticks of `0..planned` with no row, as half-open ranges `[from, to)`, in order.
    pub lost: Vec<[u64; 2]>,
    /// Rows of a tick already seen.
    pub repeated: u64,
    /// Ticks of `0..planned` with a row.
    pub present: u64,
}

impl Ledger {
    /// Ticks lost in all.
    pub fn lost_ticks(&self) -> u64 {
        self.lost.iter().map(|[a, b]| b - a).sum()
    }

    /// Whether every planned tick is there once.
    pub fn whole(&self) -> bool {
        self.lost.is_empty() && self.repeated == 0
    }

    /// The lost ranges as people read them: `1975-1999, 4500-4999 (to the end)`, with
    /// ticks inclusive.
    pub fn describe(&self, planned: u64) -> String {
        describe(&self.lost, planned)
    }
}

/// See [`Ledger::describe`].
pub fn describe(lost: &[[u64; 2]], planned: u64) -> String {
    lost.iter()
        .map(|&[a, b]| {
            let end = if b >= planned { " (to the end)" } else { "" };
            if b == a + 1 {
                format!("{a}{end}")
            } else {
                format!("{a}-{}{end}", b - 1)
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// `path` against a run of `planned` ticks. A file that cannot be read has lost every tick;
/// reading ends at a line cut by a kill (no newline) or one too long to be a row.
pub fn scan(path: &Path, planned: u64) -> Ledger {
    let mut seen = vec![0u64; planned.div_ceil(64) as usize];
    let mut repeated = 0u64;
    if let Ok(lines) = lines_bounded(path, CSV_LINE) {
        for line in lines.map_while(Result::ok).take_while(|l| l.ended).skip(1) {
            let Some(k) = tick_of_row(&line.text) else {
                continue;
            };
            if k >= planned {
                continue;
            }
            let (w, bit) = ((k / 64) as usize, 1u64 << (k % 64));
            if seen[w] & bit != 0 {
                repeated += 1;
            }
            seen[w] |= bit;
        }
    }
    let mut lost = Vec::new();
    let mut present = 0;
    let mut start: Option<u64> = None;
    for k in 0..planned {
        let here = seen[(k / 64) as usize] & (1 << (k % 64)) != 0;
        match (here, start) {
            (true, Some(a)) => {
                lost.push([a, k]);
                start = None;
            }
            (false, None) => start = Some(k),
            _ => {}
        }
        present += here as u64;
    }
    if let Some(a) = start {
        lost.push([a, planned]);
    }
    Ledger {
        lost,
        repeated,
        present,
    }
}

/// The tick of a row: its first field is `t = k * DT`.
fn tick_of_row(line: &str) -> Option<u64> {
    let t: f64 = line.split(',').next()?.trim().parse().ok()?;
    let k = (t / DT).round();
    (t.is_finite() && k >= 0.0 && (k * DT - t).abs() < 0.25 * DT).then_some(k as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(name: &str, ticks: impl Iterator<Item = u64>, tail: &str) -> std::path::PathBuf {
        let p = std::env::temp_dir().join(format!("auv-ledger-{name}-{}", std::process::id()));
        let mut s = String::from("t,x\n");
        for k in ticks {
            s.push_str(&format!("{},0\n", k as f64 * DT));
        }
        s.push_str(tail);
        std::fs::write(&p, s).unwrap();
        p
    }

    #[test]
    fn a_gap_in_the_middle_and_a_cut_end_are_named_as_ranges() {
        let p = file(
            "gap",
            (0..1975).chain(2000..4975).chain([3000]),
            "4.975,0.1", // cut by a kill
        );
        let l = scan(&p, 5000);
        assert_eq!(l.lost, vec![[1975, 2000], [4975, 5000]]);
        assert_eq!((l.repeated, l.present, l.lost_ticks()), (1, 4950, 50));
        assert!(!l.whole());
        assert_eq!(l.describe(5000), "1975-1999, 4975-4999 (to the end)");
        let whole = file("whole", 0..100, "");
        assert!(scan(&whole, 100).whole());
        assert_eq!(scan(&whole.with_extension("none"), 10).lost, vec![[0, 10]]);
    }
}
