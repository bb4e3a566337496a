//! The collision monitor and metrics.

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;

use super::schedule::{SimStep, SimSystems};
use crate::resources::{RunMetrics, every};
use crate::systems::monitor::{detect_collisions, measure_separation, sample_flight_metrics};

/// Contacts every tick; separations and flight metrics at the attitude rate (10 ms by default).
pub struct CollisionMonitorPlugin;

impl Plugin for CollisionMonitorPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<RunMetrics>().add_systems(
            SimStep,
            (
                detect_collisions,
                (measure_separation, sample_flight_metrics)
                    .chain()
                    .run_if(every(|r| r.attitude_every)),
            )
                .chain()
                .in_set(SimSystems::Monitor),
        );
    }
}
