//! The Foxglove sink (MCAP file, live view): hands each sample to the writer thread, which
//! encodes and logs it.

use std::any::Any;
use std::sync::Arc;

use super::writer::{Targets, WriterThread};
use crate::recording::sample::Sample;
use crate::recording::{RecordError, RunContext, Sink};
use crate::summary::Summary;

/// The open MCAP file and live server. Errors are kept and reported by `finish`; a failed
/// write never stops the simulation.
pub struct FoxgloveSink {
    path: String,
    writer: WriterThread,
    error: Option<String>,
}

impl FoxgloveSink {
    /// Opens the targets, logs the run context (`/scenario`) and the static obstacles (with
    /// danger shells of `danger_m`, if positive), and starts the writer thread.
    pub fn create(
        targets: &Targets,
        context: &RunContext,
        danger_m: f64,
    ) -> Result<Self, RecordError> {
        let path = match (&targets.mcap, targets.live) {
            (Some(p), _) => p.display().to_string(),
            (None, Some(a)) => format!("ws://{a}"),
            (None, None) => String::new(),
        };
        Ok(Self {
            path,
            writer: WriterThread::create(targets, context, danger_m)?,
            error: None,
        })
    }

    /// The live server's address, when there is one.
    pub fn live_addr(&self) -> Option<std::net::SocketAddr> {
        self.writer.live_addr()
    }
}

impl Sink for FoxgloveSink {
    fn write(&mut self, sample: &Arc<Sample>) {
        if !self.writer.send(sample.clone()) && self.error.is_none() {
            self.error = Some("the Foxglove writer stopped early".into());
        }
    }

    /// Hands the last samples and the summary to the writer thread, which logs them, writes
    /// the summary section and indexes, closes the file and stops the server.
    fn begin_finish(&mut self, summary: &Summary) {
        self.writer.close(summary.clone());
    }

    /// Waits for the writer thread to finish (started here if [`Sink::begin_finish`] was not
    /// called).
    fn finish(mut self: Box<Self>, summary: &Summary) -> Result<(), RecordError> {
        if !self.writer.is_closed() {
            self.writer.close(summary.clone());
        }
        let result = self.writer.finish();
        let err = |message: String| RecordError::Mcap {
            path: self.path.clone(),
            message,
        };
        // The writer's own error says more than "stopped early"; report it first.
        match (result, self.error.take()) {
            (Err(e), _) | (Ok(()), Some(e)) => Err(err(e)),
            (Ok(()), None) => Ok(()),
        }
    }

    fn as_any(&self) -> &dyn Any {
        self
    }

    fn wants_samples(&self) -> bool {
        self.writer.wants_samples()
    }
}
