//! The whole simulation as one plugin group, in the order the engine adds it.

use bevy_app::{PluginGroup, PluginGroupBuilder};

use super::{
    CollisionMonitorPlugin, DirectTrackingPlugin, DynamicsPlugin, FaultsPlugin, LowerLayerPlugin,
    PlannerPlugin, ScenarioPlugin, SimSchedulePlugin,
};
use crate::resources::SimRates;
use crate::scenario::ValidScenario;

/// Every plugin a scenario needs: the schedule, the scenario's entities and resources, the
/// lower layers, the plant, the collision monitor, faults, and the planner (or direct tracking
/// of the path when the scenario turns the planner off). `Simulation::new` adds this group;
/// an app of one's own can add it and `.set(..)` or `.disable::<..>()` members as with any
/// bevy plugin group. Sinks are added separately (`Simulation::record`).
pub struct SimulationPlugins {
    /// The validated scenario.
    pub scenario: ValidScenario,
}

impl PluginGroup for SimulationPlugins {
    fn build(self) -> PluginGroupBuilder {
        let v = self.scenario;
        let r = v.rates;
        let schedule = SimSchedulePlugin {
            dt_s: v.dt_s,
            rates: SimRates {
                attitude_every: r.attitude_every,
                position_every: r.position_every,
                planner_every: r.planner_every,
            },
        };
        let planner = v.planner_enabled;
        let group = PluginGroupBuilder::start::<Self>()
            .add(schedule)
            .add(ScenarioPlugin(v))
            .add(LowerLayerPlugin)
            .add(DynamicsPlugin)
            .add(CollisionMonitorPlugin)
            .add(FaultsPlugin);
        if planner {
            group.add(PlannerPlugin)
        } else {
            group.add(DirectTrackingPlugin)
        }
    }
}
