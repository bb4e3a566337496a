//! Controller and monitor configuration as resources.

use bevy_ecs::prelude::*;

use crate::mpc::lower::LowerLayerModel;
use crate::mpc::planner::{PlannerParams, PlannerTerm, SphereObstacle};

/// Lower-layer gains, precomputed once for the scenario's airframe.
#[derive(Resource, Debug, Clone)]
pub struct LowerLayer(pub LowerLayerModel);

/// Planner parameters.
#[derive(Resource, Debug, Clone, Copy)]
pub struct PlannerConfig(pub PlannerParams);

/// The terms every vehicle's planner QP is built from, in order.
#[derive(Resource, Default)]
pub struct PlannerTerms(pub Vec<Box<dyn PlannerTerm>>);

impl PlannerTerms {
    /// Names of the registered terms, in order.
    pub fn names(&self) -> Vec<String> {
        self.0.iter().map(|t| t.name().to_string()).collect()
    }
}

/// Term factories by name, for `[[planner.terms]]`.
#[derive(Resource, Default)]
pub struct PlannerTermRegistry(pub crate::mpc::planner::TermRegistry);

/// Term instances added in code (`App::add_planner_term`), run after the scenario's list.
#[derive(Resource, Default)]
pub struct ExtraPlannerTerms(pub Vec<Box<dyn PlannerTerm>>);

/// Collision geometry for the monitor.
#[derive(Resource, Debug, Clone, Copy)]
pub struct CollisionConfig {
    /// Vehicle collision radius \[m\].
    pub body_radius_m: f64,
    /// Obstacle danger distance l_D, for the "free flight" formation-error samples \[m\].
    pub obstacle_danger_m: f64,
    /// Vehicle danger distance 2 d_D \[m\].
    pub vehicle_danger_m: f64,
    /// Check every pair on a contact grid every tick instead of the candidate pairs found at
    /// the attitude rate. Slower; the reference the candidate check is tested against.
    pub exhaustive_contacts: bool,
}

/// Obstacles, copied once at spawn for systems that scan them all.
#[derive(Resource, Debug, Clone, Default)]
pub struct ObstacleList(pub Vec<SphereObstacle>);
