//! Recording sinks as plugins: each takes an already opened sink (opening can fail; a plugin
//! cannot report errors) and registers its system in the `Record` set at the record rate.

use std::sync::Mutex;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;

use super::schedule::{SimStep, SimSystems};
use crate::recording::{RecordRate, on_record_tick};

/// Records to MCAP (Foxglove schemas) at the record rate.
#[cfg(feature = "mcap")]
pub struct McapPlugin {
    sink: Mutex<Option<crate::systems::record_mcap::McapSink>>,
    rate: RecordRate,
}

#[cfg(feature = "mcap")]
impl McapPlugin {
    /// A plugin that will own `sink` and sample every `rate.every` ticks.
    pub fn new(sink: crate::systems::record_mcap::McapSink, rate: RecordRate) -> Self {
        Self {
            sink: Mutex::new(Some(sink)),
            rate,
        }
    }
}

#[cfg(feature = "mcap")]
impl Plugin for McapPlugin {
    fn build(&self, app: &mut App) {
        if let Some(sink) = self.sink.lock().unwrap_or_else(|p| p.into_inner()).take() {
            app.insert_resource(sink);
        }
        app.insert_resource(self.rate).add_systems(
            SimStep,
            crate::systems::record_mcap::record_mcap
                .run_if(
                    resource_exists::<crate::systems::record_mcap::McapSink>
                        .and_then(on_record_tick),
                )
                .in_set(SimSystems::Record),
        );
    }
}

/// Records to rerun (file, viewer or memory) at the record rate.
#[cfg(feature = "rerun")]
pub struct RerunPlugin {
    sink: Mutex<Option<crate::systems::record_rerun::RerunSink>>,
    rate: RecordRate,
}

#[cfg(feature = "rerun")]
impl RerunPlugin {
    /// A plugin that will own `sink` and sample every `rate.every` ticks.
    pub fn new(sink: crate::systems::record_rerun::RerunSink, rate: RecordRate) -> Self {
        Self {
            sink: Mutex::new(Some(sink)),
            rate,
        }
    }
}

#[cfg(feature = "rerun")]
impl Plugin for RerunPlugin {
    fn build(&self, app: &mut App) {
        if let Some(sink) = self.sink.lock().unwrap_or_else(|p| p.into_inner()).take() {
            app.insert_resource(sink);
        }
        app.insert_resource(self.rate).add_systems(
            SimStep,
            crate::systems::record_rerun::record_rerun
                .run_if(
                    resource_exists::<crate::systems::record_rerun::RerunSink>
                        .and_then(on_record_tick),
                )
                .in_set(SimSystems::Record),
        );
    }
}
