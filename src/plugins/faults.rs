//! Faults: scheduled events, leader failover, wind, solver-failure injection.

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;

use super::schedule::{LayerTicks, SimStep, SimSystems};
use crate::resources::{FaultsInPlay, SwarmEvent, faults_in_play};
use crate::systems::events::log_events;
use crate::systems::faults::{
    apply_faults, apply_wind, ground_lost_vehicles, inject_solver_failures, mark_faults_in_play,
};
use crate::systems::formation::{end_reformation, fail_over, watch_reformation};

/// Applies the scenario's `[[faults]]` at their ticks, fails over the formations whose leader
/// is lost (an observer on `Lost`), and logs the run's [`SwarmEvent`]s. Needs the resources the
/// scenario plugin inserts (`FaultSchedule`, `ActiveFaults`, `EventLog`, `FaultsInPlay`).
pub struct FaultsPlugin;

/// The systems that apply faults and look after lost vehicles, in three stages. They have work
/// only while [`FaultsInPlay`]: from the first tick when the scenario schedules faults, or
/// once a vehicle is marked `Lost`. A [`crate::sim::Simulation`] keeps them out of its
/// schedule until then and brings them in before the next tick ([`add_fault_systems`]); in an
/// app run by hand the set's run condition skips them (evaluated once a tick, at the set's
/// first system, in the `Events` stage).
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FaultSystems;

impl Plugin for FaultsPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<Messages<SwarmEvent>>()
            .init_resource::<FaultsInPlay>();
        app.add_observer(fail_over);
        app.add_observer(mark_faults_in_play);
        app.configure_sets(SimStep, FaultSystems.run_if(faults_in_play));
        app.edit_schedule(SimStep, add_fault_systems);
        app.add_systems(
            SimStep,
            // Every tick, after the last writer and before the sinks read the log.
            log_events
                .after(FaultSystems)
                .after(crate::systems::monitor::sample_flight_metrics)
                .in_set(SimSystems::Monitor),
        );
    }
}

/// Adds the six [`FaultSystems`] to a [`SimStep`] schedule, in their stages.
///
/// The plugin adds them when it builds the app. A [`crate::sim::Simulation`] takes them out
/// of its schedule again before its first tick when nothing is in play, and puts them back
/// before the first tick that finds [`FaultsInPlay`] set: a skipped system still costs bevy's
/// executor ~175 instructions a tick (a sixteenth of a 3-vehicle run's tick, with the sync
/// point `apply_faults`' commands bring).
pub fn add_fault_systems(schedule: &mut Schedule) {
    schedule
        .add_systems(
            (
                end_reformation,
                // Its commands (a vehicle marked `Lost`) are applied before the next system,
                // which runs `fail_over` on this tick.
                apply_faults,
                inject_solver_failures,
                apply_wind,
            )
                .chain()
                .in_set(FaultSystems)
                .in_set(SimSystems::Events),
        )
        .add_systems(
            ground_lost_vehicles
                .after(crate::systems::dynamics::integrate_rigid_bodies)
                .in_set(FaultSystems)
                .in_set(SimSystems::Integrate),
        )
        .add_systems(
            watch_reformation
                .in_set(LayerTicks::Attitude)
                .in_set(FaultSystems)
                .after(crate::systems::monitor::sample_flight_metrics)
                .in_set(SimSystems::Monitor),
        );
}
