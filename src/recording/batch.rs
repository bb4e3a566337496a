//! Samples handed to a writer thread in small batches: one queue operation (and at most one
//! wake-up of the thread) per batch instead of per sample. A batch goes when it holds
//! [`BATCH_SAMPLES`] samples or its first sample is [`BATCH_WALL_S`] old in wall time, so a
//! paced live view is never more than that behind.

use std::time::Instant;

/// Samples per batch.
pub const BATCH_SAMPLES: usize = 10;
/// Longest wall time a sample waits in a batch [s].
pub const BATCH_WALL_S: f64 = 0.05;
/// Batches that may wait for a writer before the simulation waits for it (about the 32
/// samples a writer could lag behind before batching).
pub const QUEUE_BATCHES: usize = 4;

/// The batch being filled.
#[derive(Debug)]
pub struct Batcher<T> {
    pending: Vec<T>,
    first: Option<Instant>,
}

impl<T> Default for Batcher<T> {
    fn default() -> Self {
        Self {
            pending: Vec::new(),
            first: None,
        }
    }
}

impl<T> Batcher<T> {
    /// Adds a sample; returns the batch when it is due.
    pub fn push(&mut self, item: T) -> Option<Vec<T>> {
        let first = *self.first.get_or_insert_with(Instant::now);
        self.pending.push(item);
        let due =
            self.pending.len() >= BATCH_SAMPLES || first.elapsed().as_secs_f64() >= BATCH_WALL_S;
        if due { self.take() } else { None }
    }

    /// The samples not sent yet (none: nothing pending).
    pub fn take(&mut self) -> Option<Vec<T>> {
        self.first = None;
        (!self.pending.is_empty())
            .then(|| std::mem::replace(&mut self.pending, Vec::with_capacity(BATCH_SAMPLES)))
    }
}
