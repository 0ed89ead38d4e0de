//! `--shard I/N`: the I-th of N deterministic slices of a sweep's samples (sample `k`
//! belongs to shard `k mod N + 1`), so N machines can share a sweep without talking to
//! each other, and `auv sweep merge` puts the parts back together.

use std::fmt;
use std::str::FromStr;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    /// 1-based.
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    pub fn contains(&self, sample: usize) -> bool {
        sample % self.count == self.index - 1
    }

    /// The samples of this shard among `0..total`, in order.
    pub fn samples(&self, total: usize) -> impl Iterator<Item = usize> + '_ {
        (self.index - 1..total).step_by(self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard {s:?}: expected I/N with 1 <= I <= N");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_samples() {
        for n in 1..5 {
            let mut seen = vec![0; 11];
            for i in 1..=n {
                let s = Shard { index: i, count: n };
                for k in s.samples(11) {
                    assert!(s.contains(k));
                    seen[k] += 1;
                }
            }
            assert_eq!(seen, vec![1; 11], "{n}");
        }
    }

    #[test]
    fn bad_shards_are_refused() {
        for bad in ["3/2", "0/2", "1/0", "1", "a/b", "-1/2", ""] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        assert_eq!("2/3".parse::<Shard>(), Ok(Shard { index: 2, count: 3 }));
    }
}
