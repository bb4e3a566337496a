//! One sample of the swarm, taken once per record tick by the snapshot system and shared by
//! every sink (`Arc<Sample>`): each vehicle's state, set-points and plan, and the run-wide
//! counters. Sinks format it on their own threads, so the simulation pays for one copy.

use std::sync::Arc;

use glam::DVec3;

use crate::mpc::lower::TranslationalReference;
use crate::mpc::planner::PlanOutcome;
use crate::mpc::quadrotor::QuadState;
use crate::resources::Event;

/// A vehicle's current plan, at a sample where some vehicle made a new one.
#[derive(Debug, Clone)]
pub struct PlanSnapshot {
    /// Made since the last sample (otherwise it is this vehicle's earlier plan, included
    /// because another vehicle's plan is new).
    pub new: bool,
    /// When it was made \[s\].
    pub made_s: f64,
    /// How it was obtained.
    pub outcome: Option<PlanOutcome>,
    /// Start position \[m\].
    pub start_position: DVec3,
    /// Predicted positions \[m\].
    pub positions: Vec<DVec3>,
    /// Planned accelerations [m/s²].
    pub accelerations: Vec<DVec3>,
    /// Each term's cost, in `Sample::term_names` order.
    pub term_costs: Vec<f64>,
    /// Wall time of the solve \[µs\] (NaN: unknown).
    pub solve_time_us: f64,
    /// Largest violation of its soft rows per kind (vehicle, obstacle, ground, other) \[m\].
    pub slack_m: [f64; 4],
}

/// One vehicle at one sample.
#[derive(Debug, Clone)]
pub struct VehicleSnapshot {
    /// Vehicle id.
    pub id: u32,
    /// Rigid-body state.
    pub state: QuadState,
    /// Rotor speeds [rad/s].
    pub rotors: [f64; 4],
    /// Position reference.
    pub reference: TranslationalReference,
    /// Thrust U1 \[N\].
    pub thrust_n: f64,
    /// Attitude set-point \[rad\].
    pub attitude_setpoint: DVec3,
    /// Commanded U2, U3 \[N\], U4 [N m].
    pub torques: DVec3,
    /// Formation index (`usize::MAX`: none).
    pub formation: usize,
    /// Slot (0 = leader).
    pub slot: usize,
    /// The slot's current offset from the leader \[m\].
    pub slot_offset: DVec3,
    /// Distance to the nearest vehicle within the monitor range \[m\] (infinite: none).
    pub nearest_m: f64,
    /// The vehicle's plan, when some vehicle made a new plan since the last sample.
    pub plan: Option<PlanSnapshot>,
}

/// Everything one sample holds.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Sample time \[ns\].
    pub ns: u64,
    /// Sample time \[s\].
    pub t_s: f64,
    /// Planner term names (for the plans' `term_costs`).
    pub term_names: Arc<[String]>,
    /// Vehicles, sorted by id.
    pub vehicles: Vec<VehicleSnapshot>,
    /// Number of formations.
    pub formations: usize,
    /// Whether some vehicle made a new plan since the last sample.
    pub plans_changed: bool,
    /// Planner solves, their total wall time \[s\] and fallbacks so far, summed over the swarm.
    pub planner: (u64, f64, u64),
    /// Each planner term's cost at the current plans, summed over vehicles (when plans
    /// changed), in `term_names` order.
    pub term_cost_sums: Option<Vec<f64>>,
    /// The largest slack of the current plans per kind of row \[m\] (when plans changed).
    pub slack_m: Option<[f64; 4]>,
    /// Vehicle-vehicle and vehicle-obstacle contacts so far.
    pub contacts: (u64, u64),
    /// The run's events logged since the last sample.
    pub new_events: Vec<Event>,
    /// The contacts that began since the last sample.
    pub new_contacts: Vec<crate::resources::CollisionStarted>,
    /// The plans made since the last sample that relaxed rows by more than 1 cm.
    pub new_slack: Vec<crate::resources::SlackUsed>,
}
