//! What vehicles share on a planner tick: the plan board and the neighbour grid.

use bevy_ecs::prelude::*;

use crate::mpc::planner::PlanBoard;
use crate::spatial::SpatialGrid;

/// Plans published on the previous planner tick, shifted; with the grid over their positions.
#[derive(Resource, Debug, Clone, Default)]
pub struct PlanExchange {
    /// One entry per vehicle, in [`VehicleId`](crate::components::VehicleId) order.
    pub board: PlanBoard,
    /// Grid over `board` positions (cell = the planner's neighbour range).
    pub grid: SpatialGrid,
    /// Entity of each board entry.
    pub entities: Vec<Entity>,
    /// Board index of each vehicle id (`u32::MAX` if absent).
    pub index_of: Vec<u32>,
}
