//! The failsafe and refused ticks that an injected fault caused are the fault's (they are
//! in its report entry), not held against the run by the `max_no_command` rule.

use std::io::{BufRead, BufReader};
use std::path::Path;

use auv_shared::messages::input_status;

const NO_COMMAND: u32 = input_status::FAILSAFE | input_status::COMMAND_REJECTED;

/// The no-command ticks of `status` (input status per tick) that belong to a fault: for
/// each span `(at, end)`, from `at` until the first tick at or after `end` with an
/// admitted command.
pub fn excused(status: &[u32], spans: &[(u64, u64)]) -> u64 {
    let mut mine = vec![false; status.len()];
    for &(at, end) in spans {
        let mut t = at as usize;
        while t < status.len() {
            let no_command = status[t] & NO_COMMAND != 0;
            if !no_command && t as u64 >= end {
                break;
            }
            if no_command {
                mine[t] = true;
            }
            t += 1;
        }
    }
    mine.iter().filter(|m| **m).count() as u64
}

/// The input status column of `dir/status.csv` (rows in order; what does not parse ends it).
pub fn status_column(dir: &Path) -> Vec<u32> {
    let Ok(f) = std::fs::File::open(dir.join("status.csv")) else {
        return Vec::new();
    };
    BufReader::new(f)
        .lines()
        .skip(1)
        .map_while(|l| l.ok()?.split(',').nth(2)?.parse::<u32>().ok())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fault_owns_its_episode_and_no_more() {
        let f = input_status::FAILSAFE;
        //            0  1  2  3  4  5  6  7  8  9
        let status = [f, 0, 0, f, f, f, 0, f, f, 0];
        assert_eq!(excused(&status, &[]), 0);
        // A fault at 2 lasting to 4: ticks 3, 4, 5 (the episode runs past its end).
        assert_eq!(excused(&status, &[(2, 4)]), 3);
        // The failsafe at 7-8 is not that fault's.
        assert_eq!(excused(&status, &[(2, 4), (7, 7)]), 5);
        assert_eq!(excused(&status, &[(2, 4), (2, 5)]), 3, "counted once");
    }
}
