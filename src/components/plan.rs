//! The planner's output and per-vehicle solver.

use bevy_ecs::prelude::*;
use glam::DVec3;

use crate::mpc::planner::{PlanOutcome, PlannerSolver};

/// The plan a vehicle published on its last planner tick (spec §3.10).
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct Plan {
    /// Tick the plan was made on; `None` before the first plan.
    pub tick: Option<u64>,
    /// Measured position it started from \[m\].
    pub start_position: DVec3,
    /// Measured velocity it started from [m/s].
    pub start_velocity: DVec3,
    /// a(k+m|k), m = 0..N−1 [m/s²].
    pub accelerations: Vec<DVec3>,
    /// Predicted positions p(k+s|k), s = 1..N (eq. 17) \[m\].
    pub positions: Vec<DVec3>,
    /// Predicted velocities v(k+s|k), s = 1..N [m/s].
    pub velocities: Vec<DVec3>,
    /// How it was obtained.
    pub outcome: Option<PlanOutcome>,
    /// The largest violation of this tick's soft rows by the applied plan, per kind of row
    /// ([`RowKind`] order) \[m\]: 0 where every row held.
    pub slack_m: [f64; 4],
}

/// The kinds of soft rows whose slack the summary reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowKind {
    /// Inter-vehicle separation (`vehicle_avoidance`).
    Vehicle = 0,
    /// Obstacle clearance (`obstacle_avoidance`).
    Obstacle = 1,
    /// The soft ground of §3.8.
    Ground = 2,
    /// Any other term's soft rows (`altitude_band`, plugin terms).
    Other = 3,
}

impl RowKind {
    /// Names, in index order.
    pub const NAMES: [&'static str; 4] = ["vehicle", "obstacle", "ground", "other"];

    /// The kind of the rows a term of this name adds.
    pub fn of_term(name: &str) -> Self {
        match name {
            "vehicle_avoidance" => Self::Vehicle,
            "obstacle_avoidance" => Self::Obstacle,
            _ => Self::Other,
        }
    }
}

/// Slack one vehicle's planner needed over the run, and the closest its plans came to the
/// neighbours' plans (merged into the summary's `slack` and `min_planned_separation_m`).
#[derive(Component, Debug, Clone, PartialEq)]
pub struct PlannerSlack {
    /// Planner ticks on which some soft row was violated by more than [`SLACK_EPS_M`].
    pub ticks: [u64; 4],
    /// Planner ticks with any slack.
    pub any_ticks: u64,
    /// Largest violation per kind \[m\].
    pub max_m: [f64; 4],
    /// Smallest distance between a planned position and a neighbour's plan at the same step
    /// \[m\] (`INFINITY` until a neighbour was planned around).
    pub min_planned_separation_m: f64,
}

/// Violations below this are solver rounding, not slack \[m\].
pub const SLACK_EPS_M: f64 = 1e-6;

impl Default for PlannerSlack {
    fn default() -> Self {
        Self {
            ticks: [0; 4],
            any_ticks: 0,
            max_m: [0.0; 4],
            min_planned_separation_m: f64::INFINITY,
        }
    }
}

impl PlannerSlack {
    /// Adds one planner tick's slack per kind.
    pub fn record(&mut self, slack_m: &[f64; 4]) {
        let mut any = false;
        for k in 0..4 {
            if slack_m[k] > SLACK_EPS_M {
                any = true;
                self.ticks[k] += 1;
                self.max_m[k] = self.max_m[k].max(slack_m[k]);
            }
        }
        self.any_ticks += u64::from(any);
    }
}

/// Each planner term's cost at the plan the vehicle applied (registration order).
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct PlannerTermCosts {
    /// On the last planner tick.
    pub last: Vec<f64>,
    /// Summed over the run.
    pub total: Vec<f64>,
}

impl PlannerTermCosts {
    /// Adds the last tick's costs to the run's totals.
    pub fn add_last_to_total(&mut self) {
        self.total.resize(self.last.len(), 0.0);
        for (t, c) in self.total.iter_mut().zip(&self.last) {
            *t += c;
        }
    }
}

/// One vehicle's planner QP solver (built once, updated each tick).
#[derive(Component)]
pub struct PlannerState(pub PlannerSolver);
