//! The planner's output and per-vehicle solver.

use bevy_ecs::prelude::*;
use glam::DVec3;

use crate::mpc::planner::{PlanOutcome, PlannerSolver};

/// The plan a vehicle published on its last planner tick (spec §3.10).
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct Plan {
    /// Tick the plan was made on; `None` before the first plan.
    pub tick: Option<u64>,
    /// Measured position it started from [m].
    pub start_position: DVec3,
    /// Measured velocity it started from [m/s].
    pub start_velocity: DVec3,
    /// a(k+m|k), m = 0..N−1 [m/s²].
    pub accelerations: Vec<DVec3>,
    /// Predicted positions p(k+s|k), s = 1..N (eq. 17) [m].
    pub positions: Vec<DVec3>,
    /// Predicted velocities v(k+s|k), s = 1..N [m/s].
    pub velocities: Vec<DVec3>,
    /// How it was obtained.
    pub outcome: Option<PlanOutcome>,
}

/// Each planner term's cost at the plan the vehicle applied (registration order).
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct PlannerTermCosts {
    /// On the last planner tick.
    pub last: Vec<f64>,
    /// Summed over the run.
    pub total: Vec<f64>,
}

/// One vehicle's planner QP solver (built once, updated each tick).
#[derive(Component)]
pub struct PlannerState(pub PlannerSolver);
