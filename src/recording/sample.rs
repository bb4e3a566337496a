//! What the simulation hands a writer thread at each sample: a copy of every vehicle's state,
//! set-points and new plans, so the formatting happens off the simulation thread.

use std::sync::Arc;

use glam::DVec3;

use crate::mpc::lower::TranslationalReference;
use crate::mpc::planner::PlanOutcome;
use crate::mpc::quadrotor::QuadState;

/// A plan made since the last sample.
#[derive(Debug, Clone)]
pub struct PlanSnapshot {
    /// When it was made [s].
    pub made_s: f64,
    /// How it was obtained.
    pub outcome: Option<PlanOutcome>,
    /// Start position [m].
    pub start_position: DVec3,
    /// Predicted positions [m].
    pub positions: Vec<DVec3>,
    /// Planned accelerations [m/s²].
    pub accelerations: Vec<DVec3>,
    /// Each term's cost, in `Sample::term_names` order.
    pub term_costs: Vec<f64>,
    /// Wall time of the solve [µs] (NaN: unknown).
    pub solve_time_us: f64,
    /// Largest violation of its soft rows per kind (vehicle, obstacle, ground, other) [m].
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
    /// Thrust U1 [N].
    pub thrust_n: f64,
    /// Attitude set-point [rad].
    pub attitude_setpoint: DVec3,
    /// Commanded U2, U3 [N], U4 [N m].
    pub torques: DVec3,
    /// Formation index.
    pub formation: usize,
    /// Slot (0 = leader).
    pub slot: usize,
    /// The slot's current offset from the leader [m].
    pub slot_offset: DVec3,
    /// A new plan, if one was made since the last sample.
    pub plan: Option<PlanSnapshot>,
}

/// Everything one sample writes.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Sample time [ns].
    pub ns: u64,
    /// Sample time [s].
    pub t_s: f64,
    /// Planner term names (for the plans' `term_costs`).
    pub term_names: Arc<[String]>,
    /// Vehicles, sorted by id.
    pub vehicles: Vec<VehicleSnapshot>,
}
