#![doc = include_str!("../README.md")]

// The versions the engine's API is written against, re-exported (as bevy re-exports its
// math): a plugin crate outside this repository uses `quadswarm::glam::DVec3` and
// `quadswarm::bevy_app::Plugin` and cannot end up with a second, incompatible copy.
pub use bevy_app;
pub use bevy_ecs;
pub use glam;

pub mod bench;
pub mod components;
pub mod dense_bench;
pub mod faults;
#[cfg(feature = "figures")]
pub mod figures;
pub mod generate;
pub mod mpc;
pub mod parallel;
pub mod plugins;
pub mod recording;
pub mod resources;
pub mod scenario;
pub mod signals;
pub mod sim;
pub mod spatial;
pub mod spatial_skin;
pub mod stats;
pub mod summary;
pub mod sweep;
pub mod systems;

/// The types most users need: running a scenario, reading the swarm's state, writing a
/// planner term or a system of one's own. Internals (the plan exchange board, solver state,
/// scratch and per-tick metrics, controller state) stay in their modules.
pub mod prelude {
    pub use crate::components::{
        AttitudeMpcStats, AttitudeSetpoint, Disturbance, Formation, FormationMembers, LayerStats,
        Lost, MemberOf, Obstacle, Plan, PlannerStats, PositionMpcStats, QuadParams, Quadrotor,
        RigidBody, RotorCommand, RotorSpeeds, RowKind, Slot, TrackingReference, VehicleId,
    };
    pub use crate::mpc::planner::{
        PlannerParams, PlannerRole, PlannerTerm, QpBuilder, Quantity, TermContext,
    };
    pub use crate::plugins::{
        AppPlannerTermsExt, CostTermPlugin, LayerTicks, SimStep, SimSystems, SimulationPlugins,
    };
    pub use crate::resources::{
        CollisionStarted, ContactWith, Event, EventLog, ObstacleList, Parallelism, PlannerTerms,
        SimClock, SimRates, SlackUsed, SwarmEvent, SwarmEventKind,
    };
    pub use crate::scenario::{Scenario, ScenarioError, ValidScenario};
    pub use crate::sim::{SimOptions, Simulation};
    pub use crate::summary::Summary;
    pub use glam::DVec3;
}
