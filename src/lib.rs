#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod bench;
pub mod components;
pub mod dense_bench;
pub mod faults;
#[cfg(feature = "figures")]
pub mod figures;
pub mod generate;
pub mod mpc;
pub mod plugins;
pub mod recording;
pub mod resources;
pub mod scenario;
pub mod signals;
pub mod sim;
pub mod spatial;
pub mod stats;
pub mod summary;
pub mod sweep;
pub mod systems;

/// The types most users need.
pub mod prelude {
    pub use crate::components::*;
    pub use crate::mpc::planner::{
        PlannerParams, PlannerRole, PlannerTerm, QpBuilder, Quantity, TermContext,
    };
    pub use crate::plugins::*;
    pub use crate::resources::*;
    pub use crate::scenario::{Scenario, ScenarioError, ValidScenario};
    pub use crate::sim::{SimOptions, Simulation};
    pub use crate::summary::Summary;
}
