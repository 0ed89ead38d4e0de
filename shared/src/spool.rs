//! A spool: rows handed from a tick loop to a writer thread in recycled batches, so file
//! I/O never runs on the tick and nothing is allocated once the batches exist.

use std::io;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError, TrySendError};
use std::thread::JoinHandle;

/// The tick-loop side of a spool.
pub struct Spool<T: Copy + Send + 'static> {
    full: Option<SyncSender<Vec<T>>>,
    empty: Receiver<Vec<T>>,
    current: Vec<T>,
    batch: usize,
    writer: Option<JoinHandle<io::Result<u64>>>,
    /// Batches that had to be allocated because the writer fell behind.
    pub overflow_allocations: u64,
}

impl<T: Copy + Send + 'static> Spool<T> {
    /// Start the writer thread. `write` gets each batch in order; its first error stops it
    /// and is returned by [`finish`](Self::finish). `batches` batches of `batch` rows are
    /// allocated now.
    pub fn start(
        name: &str,
        batch: usize,
        batches: usize,
        mut write: impl FnMut(&[T]) -> io::Result<()> + Send + 'static,
    ) -> io::Result<Self> {
        let (full_tx, full_rx) = sync_channel::<Vec<T>>(batches + 1);
        let (empty_tx, empty_rx) = sync_channel::<Vec<T>>(batches + 1);
        for _ in 1..batches {
            empty_tx
                .send(Vec::with_capacity(batch))
                .expect("receiver alive");
        }
        let writer = std::thread::Builder::new()
            .name(name.to_string())
            .spawn(move || {
                let mut rows = 0u64;
                let mut result = Ok(());
                for mut b in full_rx {
                    if result.is_ok() {
                        result = write(&b);
                        rows += b.len() as u64;
                    }
                    b.clear();
                    let _ = empty_tx.try_send(b);
                }
                result.map(|_| rows)
            })?;
        Ok(Self {
            full: Some(full_tx),
            empty: empty_rx,
            current: Vec::with_capacity(batch),
            batch,
            writer: Some(writer),
            overflow_allocations: 0,
        })
    }

    /// Queue one row. Never blocks; allocates only if every batch is still being written.
    pub fn push(&mut self, row: T) {
        self.current.push(row);
        if self.current.len() >= self.batch {
            self.flush_batch();
        }
    }

    /// Hand what is queued to the writer now, full batch or not (never blocks, no
    /// allocation in the steady state): a caller that flushes every 50 ms loses at most
    /// that much when it is killed.
    pub fn flush(&mut self) {
        if !self.current.is_empty() {
            self.flush_batch();
        }
    }

    fn flush_batch(&mut self) {
        let next = match self.empty.try_recv() {
            Ok(b) => b,
            Err(TryRecvError::Empty) | Err(TryRecvError::Disconnected) => {
                self.overflow_allocations += 1;
                Vec::with_capacity(self.batch)
            }
        };
        let full = std::mem::replace(&mut self.current, next);
        if let Some(tx) = &self.full {
            match tx.try_send(full) {
                Ok(()) => {}
                // The channel holds every batch there is, so it is full only when batches
                // were allocated on overflow: wait then (off the steady state).
                Err(TrySendError::Full(b)) => {
                    let _ = tx.send(b);
                }
                Err(TrySendError::Disconnected(_)) => {}
            }
        }
    }

    /// Write what is queued, stop the writer and return the rows written.
    pub fn finish(mut self) -> io::Result<u64> {
        if !self.current.is_empty() {
            let last = std::mem::take(&mut self.current);
            if let Some(tx) = &self.full {
                let _ = tx.send(last);
            }
        }
        self.full = None;
        match self.writer.take().map(|h| h.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(io::Error::other("the writer thread panicked")),
            None => Ok(0),
        }
    }
}
