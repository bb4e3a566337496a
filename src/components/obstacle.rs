//! Obstacles are entities.

use bevy_ecs::prelude::*;

use crate::mpc::planner::SphereObstacle;

/// A static spherical obstacle.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
#[component(immutable)]
pub struct Obstacle(pub SphereObstacle);
