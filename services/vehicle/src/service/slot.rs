//! A single-writer sequence lock over `N` words: how the vehicle service's threads hand
//! values to each other without a lock (the tick thread never waits on the link threads,
//! nor they on it).
//!
//! The writer makes the sequence odd, writes, makes it even; a reader that saw the same
//! even sequence before and after its read has a consistent copy. A reader never blocks:
//! after a few failed tries (a writer preempted mid-write) it reports `None` and keeps what
//! it had.

use std::sync::atomic::{fence, AtomicU64, Ordering};

pub struct Slot<const N: usize> {
    seq: AtomicU64,
    words: [AtomicU64; N],
}

impl<const N: usize> Default for Slot<N> {
    fn default() -> Self {
        Self {
            seq: AtomicU64::new(0),
            words: std::array::from_fn(|_| AtomicU64::new(0)),
        }
    }
}

/// Tries before a reader gives up for this time.
const TRIES: usize = 16;

impl<const N: usize> Slot<N> {
    /// Write all words (one writer only).
    pub fn write(&self, words: &[u64; N]) {
        let s = self.seq.load(Ordering::Relaxed);
        self.seq.store(s.wrapping_add(1), Ordering::Relaxed);
        fence(Ordering::Release);
        for (w, v) in self.words.iter().zip(words) {
            w.store(*v, Ordering::Relaxed);
        }
        self.seq.store(s.wrapping_add(2), Ordering::Release);
    }

    /// A consistent copy and its sequence (0: never written), or `None` if the writer
    /// kept it busy.
    pub fn read(&self) -> Option<(u64, [u64; N])> {
        for _ in 0..TRIES {
            let s1 = self.seq.load(Ordering::Acquire);
            if s1 % 2 == 1 {
                std::hint::spin_loop();
                continue;
            }
            let mut out = [0u64; N];
            for (o, w) in out.iter_mut().zip(&self.words) {
                *o = w.load(Ordering::Relaxed);
            }
            fence(Ordering::Acquire);
            if self.seq.load(Ordering::Relaxed) == s1 {
                return Some((s1 / 2, out));
            }
        }
        None
    }
}

/// A reader that keeps the last consistent copy: a read the writer kept busy (preempted
/// mid-write) gives the copy before it, never "nothing since the start". What a reader
/// acts on is always a value the writer wrote whole.
pub struct Latest<const N: usize> {
    last: (u64, [u64; N]),
    /// Reads that found the writer busy and gave the copy before.
    pub busy: u64,
}

impl<const N: usize> Default for Latest<N> {
    fn default() -> Self {
        Self {
            last: (0, [0; N]),
            busy: 0,
        }
    }
}

impl<const N: usize> Latest<N> {
    /// The newest whole copy and its sequence (0: never written).
    pub fn read(&mut self, slot: &Slot<N>) -> (u64, [u64; N]) {
        match slot.read() {
            Some(v) => self.last = v,
            None => self.busy += 1,
        }
        self.last
    }
}

/// `f64`s as words.
pub fn pack<const N: usize>(v: &[f64; N]) -> [u64; N] {
    std::array::from_fn(|i| v[i].to_bits())
}

pub fn unpack<const N: usize>(w: &[u64; N]) -> [f64; N] {
    std::array::from_fn(|i| f64::from_bits(w[i]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    impl<const N: usize> Slot<N> {
        /// A writer preempted mid-write: the sequence left odd.
        fn stall_mid_write(&self) {
            self.seq.fetch_add(1, Ordering::AcqRel);
        }
        fn resume_write(&self, words: &[u64; N]) {
            for (w, v) in self.words.iter().zip(words) {
                w.store(*v, Ordering::Relaxed);
            }
            self.seq.fetch_add(1, Ordering::Release);
        }
    }

    /// The writer preempted between its two sequence stores: a plain read fails, and the
    /// reader that acts on the state keeps the copy before (the spurious "no state for
    /// 1 s" of a real ArduSub link was a failed read taken for "never written").
    #[test]
    fn a_writer_preempted_mid_write_leaves_the_last_whole_copy() {
        let slot = Slot::<4>::default();
        let mut latest = Latest::default();
        assert_eq!(latest.read(&slot), (0, [0; 4]));
        slot.write(&[7; 4]);
        assert_eq!(latest.read(&slot), (1, [7; 4]));
        slot.stall_mid_write();
        assert_eq!(slot.read(), None, "a busy writer fails a plain read");
        for _ in 0..100 {
            assert_eq!(latest.read(&slot), (1, [7; 4]));
        }
        assert_eq!(latest.busy, 100);
        slot.resume_write(&[9; 4]);
        assert_eq!(latest.read(&slot), (2, [9; 4]));
    }

    #[test]
    fn a_reader_never_sees_a_torn_write() {
        let slot = Arc::new(Slot::<8>::default());
        let w = slot.clone();
        let writer = std::thread::spawn(move || {
            for i in 1..=200_000u64 {
                w.write(&[i; 8]);
            }
        });
        let mut seen = 0;
        while !writer.is_finished() {
            if let Some((_, v)) = slot.read() {
                assert!(v.iter().all(|x| *x == v[0]), "torn: {v:?}");
                seen += 1;
            }
        }
        writer.join().unwrap();
        assert!(seen > 0);
        assert_eq!(slot.read().unwrap(), (200_000, [200_000; 8]));
    }
}
