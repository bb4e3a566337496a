//! What every recording sink does: take the samples, and finish with the run's summary. The
//! snapshot system (`systems::record`) takes one [`Sample`] per record tick and hands it to
//! every sink in turn; `Simulation::finish` starts every sink's finishing, then waits for
//! each in the order they were added.

use std::any::Any;
use std::sync::Arc;

use super::RecordError;
use super::sample::Sample;
use crate::summary::Summary;

/// A recording sink: a file, a viewer, a live server, the figures.
pub trait Sink: Send + Sync + 'static {
    /// Takes one sample (a sink that formats on its own thread queues the `Arc`). A failure is
    /// kept and reported by [`Sink::finish`]; it never stops the simulation.
    fn write(&mut self, sample: &Arc<Sample>);

    /// The run is over and `summary` is final: a sink that finishes on a thread of its own
    /// starts it here, so that the sinks finish side by side rather than one after another
    /// (`Simulation::finish` calls this on every sink, then [`Sink::finish`] on each). The
    /// default does nothing.
    fn begin_finish(&mut self, summary: &Summary) {
        let _ = summary;
    }

    /// Finishes the output with the run's summary (the last samples, the summary message,
    /// indexes, the figures), waiting for it, and reports what failed.
    fn finish(self: Box<Self>, summary: &Summary) -> Result<(), RecordError>;

    /// The sink as `Any`, to reach a concrete sink's state (the figures' series).
    fn as_any(&self) -> &dyn Any;

    /// Whether the sink takes samples now. A live view with nobody connected does not: when
    /// no sink does, no sample is taken (nor are the events since the last one kept), so an
    /// idle live view costs the simulation no snapshots. A client that connects later gets
    /// the samples from then on and the static scene again.
    fn wants_samples(&self) -> bool {
        true
    }
}
