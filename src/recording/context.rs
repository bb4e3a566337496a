//! What a recording needs besides the samples to be read on its own: the obstacles, the
//! avoidance distances and the formations' slots. Written once to MCAP (`/scenario`) and used
//! by the figures.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::mpc::planner::SphereObstacle;
use crate::scenario::ValidScenario;

/// One obstacle as recorded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObstacleInfo {
    /// Centre \[m\].
    pub center_m: DVec3,
    /// Radius \[m\].
    pub radius_m: f64,
}

/// One formation as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FormationInfo {
    /// Slot offsets from the leader, slot 0 = leader = zero \[m\].
    pub offsets_m: Vec<DVec3>,
    /// The leader reference's start and waypoints \[m\].
    pub path_m: Vec<DVec3>,
}

/// The scenario facts a recording carries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunContext {
    /// Scenario name ("unnamed" when the file has none).
    pub name: String,
    /// Static obstacles.
    pub obstacles: Vec<ObstacleInfo>,
    /// l_M: minimum distance from an obstacle's surface \[m\].
    pub obstacle_min_m: f64,
    /// l_D: danger distance from an obstacle's surface \[m\].
    pub obstacle_danger_m: f64,
    /// d_M: pairs keep 2 d_M \[m\].
    pub vehicle_min_m: f64,
    /// d_D: the pair penalty acts below 2 d_D \[m\].
    pub vehicle_danger_m: f64,
    /// Formations, in scenario order (a vehicle's `formation` field indexes this).
    pub formations: Vec<FormationInfo>,
}

impl RunContext {
    /// The context of a validated scenario.
    pub fn from_scenario(v: &ValidScenario) -> Self {
        Self {
            name: v.name.clone(),
            obstacles: v
                .obstacles
                .iter()
                .map(|o| ObstacleInfo {
                    center_m: o.center,
                    radius_m: o.radius,
                })
                .collect(),
            obstacle_min_m: v.planner.obstacle.margin_m,
            obstacle_danger_m: v.planner.obstacle.danger_m,
            vehicle_min_m: v.planner.vehicle.margin_m,
            vehicle_danger_m: v.planner.vehicle.danger_m,
            formations: v
                .formations
                .iter()
                .map(|f| FormationInfo {
                    offsets_m: f.offsets.clone(),
                    path_m: f.path.points().to_vec(),
                })
                .collect(),
        }
    }

    /// The obstacles as planner spheres.
    pub fn spheres(&self) -> Vec<SphereObstacle> {
        self.obstacles
            .iter()
            .map(|o| SphereObstacle {
                center: o.center_m,
                radius: o.radius_m,
            })
            .collect()
    }
}
