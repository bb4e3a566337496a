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
    /// Vehicle id of each board entry.
    pub ids: Vec<u32>,
    /// Board index of each vehicle id (`u32::MAX` if absent).
    pub index_of: Vec<u32>,
    /// Recent publications of each vehicle id, newest last (kept for delayed and lossy links).
    pub history: Vec<std::collections::VecDeque<Published>>,
}

impl PlanExchange {
    /// The board entry of vehicle `id`, if it is on the board.
    pub fn point_of(&self, id: u32) -> Option<usize> {
        self.index_of
            .get(id as usize)
            .filter(|k| **k != u32::MAX)
            .map(|&k| k as usize)
    }
}

/// One published plan, as sent.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Published {
    /// Base tick it was made on.
    pub tick: u64,
    /// p(k+s|k), s = 1..N.
    pub positions: Vec<glam::DVec3>,
    /// v(k+N|k).
    pub end_velocity: glam::DVec3,
}

/// Publications kept per vehicle.
pub const HISTORY_LEN: usize = 32;
