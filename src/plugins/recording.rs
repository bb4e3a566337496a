//! Recording sinks as plugins: each takes an already opened sink (opening can fail; a plugin
//! cannot report errors) and registers its system in the `Record` set at the record rate.

use std::sync::Mutex;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;

use super::schedule::{SimStep, SimSystems};
use crate::recording::{RecordRate, on_record_tick};

/// Records to MCAP and serves the live view (Foxglove SDK) at the record rate.
#[cfg(feature = "mcap")]
pub struct FoxglovePlugin {
    sink: Mutex<Option<crate::systems::record_foxglove::FoxgloveSink>>,
    rate: RecordRate,
}

#[cfg(feature = "mcap")]
impl FoxglovePlugin {
    /// A plugin that will own `sink` and sample every `rate.every` ticks.
    pub fn new(sink: crate::systems::record_foxglove::FoxgloveSink, rate: RecordRate) -> Self {
        Self {
            sink: Mutex::new(Some(sink)),
            rate,
        }
    }
}

#[cfg(feature = "mcap")]
impl Plugin for FoxglovePlugin {
    fn build(&self, app: &mut App) {
        if let Some(sink) = self.sink.lock().unwrap_or_else(|p| p.into_inner()).take() {
            app.insert_resource(sink);
        }
        app.insert_resource(self.rate).add_systems(
            SimStep,
            crate::systems::record_foxglove::record_foxglove
                .run_if(
                    resource_exists::<crate::systems::record_foxglove::FoxgloveSink>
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

/// Collects the figure series at the record rate; the figures are drawn when the run ends
/// (`Simulation::finish`).
#[cfg(feature = "figures")]
pub struct FiguresPlugin {
    recorder: Mutex<Option<crate::systems::record_figures::FigureRecorder>>,
    rate: RecordRate,
}

#[cfg(feature = "figures")]
impl FiguresPlugin {
    /// A plugin that will own `recorder` and sample every `rate.every` ticks.
    pub fn new(recorder: crate::systems::record_figures::FigureRecorder, rate: RecordRate) -> Self {
        Self {
            recorder: Mutex::new(Some(recorder)),
            rate,
        }
    }
}

#[cfg(feature = "figures")]
impl Plugin for FiguresPlugin {
    fn build(&self, app: &mut App) {
        use crate::systems::record_figures::{FigureRecorder, record_figures};
        if let Some(r) = self
            .recorder
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take()
        {
            app.insert_resource(r);
        }
        app.insert_resource(self.rate).add_systems(
            SimStep,
            record_figures
                .run_if(resource_exists::<FigureRecorder>.and_then(on_record_tick))
                .in_set(SimSystems::Record),
        );
    }
}
