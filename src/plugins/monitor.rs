//! The collision monitor and metrics; contacts as [`CollisionStarted`] messages.

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;

use super::schedule::{LayerTicks, SimStep, SimSystems};
use crate::resources::{
    CollisionStarted, ContactMetrics, ContactTotals, FlightMetrics, LastAttitudeTick, Separation,
    SwarmIndex,
};
use crate::systems::monitor::{
    count_contacts, detect_collisions, index_positions, measure_separation, sample_flight_metrics,
};

/// Contacts every tick; separations and flight metrics at the attitude rate (10 ms by default).
pub struct CollisionMonitorPlugin;

impl Plugin for CollisionMonitorPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<SwarmIndex>()
            .init_resource::<ContactMetrics>()
            .init_resource::<ContactTotals>()
            .init_resource::<Messages<CollisionStarted>>()
            .init_resource::<Separation>()
            .init_resource::<LastAttitudeTick>()
            .init_resource::<FlightMetrics>();
        app.add_systems(
            SimStep,
            (
                index_positions,
                detect_collisions,
                count_contacts,
                (measure_separation, sample_flight_metrics)
                    .chain()
                    .in_set(LayerTicks::Attitude),
            )
                .chain()
                .in_set(SimSystems::Monitor),
        );
    }
}
