//! The top-layer planner, or direct tracking when there is none.

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;

use super::schedule::{PositionControlSystems, SimStep, SimSystems};
use crate::mpc::planner::PlannerTerm;
use crate::mpc::planner::terms::{
    AccelerationEffort, LeaderTracking, ObstacleAvoidance, SlotTracking, VehicleAvoidance,
};
use crate::resources::{PlanExchange, PlannerTermRegistry, PlannerTerms, SlackUsed};
use crate::systems::exchange::publish_plan_board;
use crate::systems::planner::plan_trajectories;
use crate::systems::reference::{reference_from_path, reference_from_plan};
use crate::systems::slack::report_slack;

/// The paper's terms, in their order: leader tracking, slot tracking, acceleration effort,
/// obstacle avoidance, vehicle avoidance.
pub fn builtin_terms() -> Vec<Box<dyn PlannerTerm>> {
    vec![
        Box::new(LeaderTracking::default()),
        Box::new(SlotTracking::default()),
        Box::new(AccelerationEffort::default()),
        Box::new(ObstacleAvoidance::default()),
        Box::new(VehicleAvoidance::default()),
    ]
}

/// Plan exchange in `Prepare`, the planner in `Plan` (with its relaxed rows as `SlackUsed`
/// messages), and the plan as the position MPC's reference. Needs the [`PlannerConfig`](crate::resources::PlannerConfig) resource.
pub struct PlannerPlugin;

impl Plugin for PlannerPlugin {
    fn build(&self, app: &mut App) {
        if !app.world().contains_resource::<PlannerTerms>() {
            app.insert_resource(PlannerTerms(builtin_terms()));
        }
        app.init_resource::<PlannerTermRegistry>()
            .init_resource::<PlanExchange>()
            .add_systems(SimStep, publish_plan_board.in_set(SimSystems::Prepare))
            .init_resource::<Messages<SlackUsed>>()
            .add_systems(
                SimStep,
                (plan_trajectories, report_slack)
                    .chain()
                    .in_set(SimSystems::Plan),
            )
            .add_systems(
                SimStep,
                reference_from_plan.in_set(PositionControlSystems::Reference),
            );
    }
}

/// Without a planner: vehicles track their formation reference plus offset directly.
pub struct DirectTrackingPlugin;

impl Plugin for DirectTrackingPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(
            SimStep,
            reference_from_path.in_set(PositionControlSystems::Reference),
        );
    }
}
