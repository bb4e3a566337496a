//! Samples handed to a writer thread in batches: one queue operation (and at most one wake-up
//! of the thread, a context switch on each side) per batch instead of per sample. A batch goes
//! when it holds [`BATCH_SAMPLES`] samples or [`BATCH_ROWS`] vehicle rows, or its first sample
//! is [`BATCH_WALL_S`] old in wall time, so a paced live view is never more than that behind.
//! The row bound keeps what waits in the queue small for large swarms: at most
//! ([`QUEUE_BATCHES`] + 1) batches, a few thousand vehicle rows.

use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender};
use std::time::Instant;

use super::sample::Sample;

/// Most samples per batch (a second of simulated time at 50 Hz).
pub const BATCH_SAMPLES: usize = 50;
/// A batch goes once its samples hold this many vehicle rows (20 samples of 50 vehicles, one
/// of a thousand).
pub const BATCH_ROWS: usize = 1000;
/// Longest wall time a sample waits in a batch \[s\].
pub const BATCH_WALL_S: f64 = 0.05;
/// Batches that may wait for a writer before the simulation waits for it.
pub const QUEUE_BATCHES: usize = 4;

/// The batch being filled.
#[derive(Debug)]
pub struct Batcher<T> {
    pending: Vec<T>,
    /// Vehicle rows in `pending`.
    rows: usize,
    first: Option<Instant>,
}

impl<T> Default for Batcher<T> {
    fn default() -> Self {
        Self {
            pending: Vec::new(),
            rows: 0,
            first: None,
        }
    }
}

impl<T> Batcher<T> {
    /// Adds a sample of `rows` vehicle rows; returns the batch when it is due.
    pub fn push(&mut self, item: T, rows: usize) -> Option<Vec<T>> {
        let first = *self.first.get_or_insert_with(Instant::now);
        self.pending.push(item);
        self.rows += rows;
        let due = self.pending.len() >= BATCH_SAMPLES
            || self.rows >= BATCH_ROWS
            || first.elapsed().as_secs_f64() >= BATCH_WALL_S;
        if due { self.take() } else { None }
    }

    /// The samples not sent yet (none: nothing pending).
    pub fn take(&mut self) -> Option<Vec<T>> {
        self.first = None;
        self.rows = 0;
        (!self.pending.is_empty())
            .then(|| std::mem::replace(&mut self.pending, Vec::with_capacity(BATCH_SAMPLES)))
    }
}

/// What a writer thread is sent: batches of samples, then at most once how to finish.
pub enum Job<F> {
    /// Samples in order.
    Samples(Vec<Arc<Sample>>),
    /// The last job: what the thread needs to finish (the summary, or nothing).
    Finish(F),
}

/// The sending end of a writer thread's queue, with the batch being filled.
pub struct Feed<F> {
    batch: Batcher<Arc<Sample>>,
    tx: Option<SyncSender<Job<F>>>,
}

impl<F> Feed<F> {
    /// A queue of [`QUEUE_BATCHES`] batches: this end and the thread's.
    pub fn new() -> (Self, Receiver<Job<F>>) {
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE_BATCHES);
        let feed = Self {
            batch: Batcher::default(),
            tx: Some(tx),
        };
        (feed, rx)
    }

    /// Queues a sample (in batches), waiting while the queue is full; false when the thread
    /// has stopped or the feed is closed.
    pub fn send(&mut self, sample: Arc<Sample>) -> bool {
        let rows = sample.vehicles.len();
        match self.batch.push(sample, rows) {
            Some(batch) => self.send_job(Job::Samples(batch)),
            None => self.tx.is_some(),
        }
    }

    fn send_job(&self, job: Job<F>) -> bool {
        self.tx.as_ref().is_some_and(|tx| tx.send(job).is_ok())
    }

    /// Whether [`Feed::close`] was called.
    pub fn is_closed(&self) -> bool {
        self.tx.is_none()
    }

    /// Hands over the last batch and then `finish` (if any), and closes the queue; false when
    /// it was closed already.
    pub fn close(&mut self, finish: Option<F>) -> bool {
        if self.tx.is_none() {
            return false;
        }
        if let Some(batch) = self.batch.take() {
            self.send_job(Job::Samples(batch));
        }
        if let Some(f) = finish {
            self.send_job(Job::Finish(f));
        }
        self.tx = None;
        true
    }
}
