//! Faults: scheduled events, leader failover, wind, solver-failure injection.

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;

use super::schedule::{SimStep, SimSystems};
use crate::resources::every;
use crate::systems::faults::{
    apply_faults, apply_wind, elect_leaders, ground_lost_vehicles, inject_solver_failures,
    track_reformation,
};

/// Applies the scenario's `[[faults]]` at their ticks. Needs the resources the scenario plugin
/// inserts (`FaultSchedule`, `ActiveFaults`, `EventLog`).
pub struct FaultsPlugin;

impl Plugin for FaultsPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(
            SimStep,
            (
                apply_faults,
                elect_leaders,
                inject_solver_failures,
                apply_wind,
            )
                .chain()
                .in_set(SimSystems::Events),
        )
        .add_systems(
            SimStep,
            ground_lost_vehicles
                .after(crate::systems::dynamics::integrate_rigid_bodies)
                .in_set(SimSystems::Integrate),
        )
        .add_systems(
            SimStep,
            track_reformation
                .run_if(every(|r| r.attitude_every))
                .in_set(SimSystems::Monitor)
                .after(crate::systems::monitor::sample_flight_metrics),
        );
    }
}
