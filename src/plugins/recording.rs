//! One plugin for every recording sink: it takes an already opened sink (opening can fail; a
//! plugin cannot report errors), adds it to the [`Sinks`], and the first one registers the
//! recording systems in the `Record` set (messages every tick, a sample at the record rate).

use std::sync::Mutex;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;

use super::schedule::{SimStep, SimSystems};
use crate::recording::{RecordRate, Sink};
use crate::resources::{CollisionStarted, SlackUsed, SwarmEvent};
use crate::systems::record::{SinceLastSample, Sinks, on_record_ticks, record_sample};

/// Records to a sink (MCAP and live view, rerun, figures, or one of one's own) at the record
/// rate. Several can be added; they share the rate of the first and one sample per record
/// tick, and `Simulation::finish` finishes them in the order they were added.
pub struct SinkPlugin {
    sink: Mutex<Option<Box<dyn Sink>>>,
    rate: RecordRate,
}

impl SinkPlugin {
    /// A plugin that will own `sink` and sample every `rate.every` ticks.
    pub fn new(sink: impl Sink, rate: RecordRate) -> Self {
        Self::boxed(Box::new(sink), rate)
    }

    /// The same for a sink already boxed (as `recording::open_sinks` gives them).
    pub fn boxed(sink: Box<dyn Sink>, rate: RecordRate) -> Self {
        Self {
            sink: Mutex::new(Some(sink)),
            rate,
        }
    }
}

impl Plugin for SinkPlugin {
    fn build(&self, app: &mut App) {
        let sink = self.sink.lock().unwrap_or_else(|p| p.into_inner()).take();
        let world = app.world_mut();
        let first = !world.contains_resource::<Sinks>();
        if first {
            world.insert_resource(Sinks::default());
            world.insert_resource(self.rate);
            world.init_resource::<SinceLastSample>();
            // The recorder reads these even when no plugin writes them.
            world.init_resource::<Messages<SwarmEvent>>();
            world.init_resource::<Messages<CollisionStarted>>();
            world.init_resource::<Messages<SlackUsed>>();
        }
        if let Some(sink) = sink {
            world.resource_mut::<Sinks>().0.push(sink);
        }
        if first {
            app.add_systems(
                SimStep,
                // Only on record ticks: the sample's queries are costly, and the messages in
                // between are kept by their buffers' rotation (`SinceLastSample`).
                record_sample
                    .run_if(on_record_ticks(self.rate))
                    .in_set(SimSystems::Record),
            );
        }
    }

    fn is_unique(&self) -> bool {
        false
    }
}
