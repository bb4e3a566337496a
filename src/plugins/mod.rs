//! Bevy plugins: each registers its resources and systems in their sets; none reads files.

mod cost_terms;
mod dynamics;
mod faults;
mod group;
mod lower_layer;
mod monitor;
mod planner;
mod recording;
mod scenario;
mod schedule;

pub use cost_terms::{AppPlannerTermsExt, CostTermPlugin};
pub use dynamics::DynamicsPlugin;
pub use faults::{FaultSystems, FaultsPlugin, add_fault_systems};
pub use group::SimulationPlugins;
pub use lower_layer::LowerLayerPlugin;
pub use monitor::CollisionMonitorPlugin;
pub use planner::{DirectTrackingPlugin, PlannerPlugin, builtin_terms};
pub use recording::SinkPlugin;
pub use scenario::ScenarioPlugin;
pub use schedule::{LayerTicks, PositionControlSystems, SimSchedulePlugin, SimStep, SimSystems};
