//! The top-layer cooperative planner of spec §3: a condensed double-integrator QP per vehicle
//! per planner tick, built from a list of [`PlannerTerm`]s and solved in closed form when no
//! row binds, by clarabel otherwise.

pub mod builder;
pub mod prediction;
mod quadratics;
pub mod registry;
pub mod solver;
pub mod sqp;
pub mod terms;

use glam::DVec3;

pub use builder::{NO_SUBJECT, QpBuilder, Quantity, Row};
pub use prediction::Prediction;
pub use registry::{TermFactory, TermParams, TermRegistry};
pub use solver::{PlanOutcome, PlannerSolver, QpCounts};
pub use sqp::{SqpScratch, price_terms, solve_with_sqp};
pub use terms::{PlannerRole, PlannerTerm, TermContext};

/// Which avoidance formulation the planner uses (spec §3.6 / §3.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Avoidance {
    /// The paper's linear penalties, linearised about the previous plan (formulation a).
    Penalty,
    /// Linearised half-space constraints with slack (formulation b).
    #[default]
    Constraint,
}

/// What the constraint formulation asks of a plan's end when a neighbour's plan comes
/// within the danger distance 2 d_D: the condition that keeps the shifted plan feasible on
/// the next tick (docs/dense.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Terminal {
    /// Nothing (the spec's rows alone).
    None,
    /// The end velocity may not point into that neighbour's half-space (m̃ᵀ v(k+N) ≥ 0):
    /// the shifted plan, continued at its end velocity, stays on its side.
    #[default]
    NoClosing,
    /// The plan ends at rest (v(k+N) = 0).
    Stop,
}

/// Obstacle-avoidance parameters: a, l_D, l_M and the constraint buffer μ_o.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleParams {
    /// Penalty weight a_o. Default 1e3.
    pub weight: f64,
    /// Danger distance l_D from the surface \[m\]. Default 4.
    pub danger_m: f64,
    /// Minimum distance l_M from the surface \[m\]. Default 2.
    pub margin_m: f64,
    /// Extra buffer μ_o of the constraint formulation \[m\]. Default 0.25.
    pub buffer_m: f64,
    /// Tie-break rotation of the constraint normal \[rad\]. Default 0.2.
    pub tie_break_rad: f64,
}

/// Inter-vehicle parameters: b, d_D, d_M and the constraint buffer μ_p.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleParams {
    /// Penalty weight b. Default 500.
    pub weight: f64,
    /// Danger distance d_D \[m\] (the penalty acts below 2 d_D). Default 1.25.
    pub danger_m: f64,
    /// Minimum distance d_M \[m\] (pairs keep 2 d_M). Default 0.5.
    pub margin_m: f64,
    /// Extra buffer μ_p of the constraint formulation \[m\]. Default 0.5.
    pub buffer_m: f64,
    /// Tie-break rotation of the separating plane's normal \[rad\]. Default 0.4 (the spec: 0.2; see docs/dense.md).
    pub tie_break_rad: f64,
    /// The terminal condition towards closing neighbours (constraint formulation).
    pub terminal: Terminal,
    /// A stuck vehicle with closing neighbours also pulls to its right (constraint
    /// formulation).
    pub right_hand_rule: bool,
    /// Separating planes also bound the previous step (constraint formulation).
    pub segment_rows: bool,
}

/// Planner parameters (spec §3). Defaults are the spec's default reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerParams {
    /// Planner period Δt_h \[s\]. Default 0.35.
    pub dt_s: f64,
    /// Horizon N (N_P = N_C). Default 5.
    pub horizon: usize,
    /// Tracking weight Q_t. Default 10.
    pub tracking_weight: f64,
    /// Acceleration weight R_a. Default 1.
    pub accel_weight: f64,
    /// Per-axis acceleration bound a_max [m/s²]. Default 2.
    pub max_accel_mps2: f64,
    /// Per-axis speed bound v_max [m/s]. Default 2.
    pub max_speed_mps: f64,
    /// Soft floor z_min \[m\]. Default 0.3.
    pub ground_min_m: f64,
    /// Linear slack price ρ_σ. Default 1e4.
    pub slack_weight: f64,
    /// Avoidance formulation. Default constraint.
    pub avoidance: Avoidance,
    /// SQP iterations per planner tick: 1 = one linearisation about the previous plan (the
    /// spec's default); 2 re-linearises about the new plan and solves again. Default 1.
    pub sqp_iterations: usize,
    /// Solver of the constrained QPs. Default active set.
    pub qp_solver: crate::mpc::QpSolver,
    /// Obstacle terms.
    pub obstacle: ObstacleParams,
    /// Inter-vehicle terms.
    pub vehicle: VehicleParams,
}

impl Default for PlannerParams {
    fn default() -> Self {
        Self {
            dt_s: 0.35,
            horizon: 5,
            tracking_weight: 10.0,
            accel_weight: 1.0,
            max_accel_mps2: 2.0,
            max_speed_mps: 2.0,
            ground_min_m: 0.3,
            slack_weight: 1e4,
            avoidance: Avoidance::Constraint,
            sqp_iterations: 1,
            qp_solver: crate::mpc::QpSolver::ActiveSet,
            obstacle: ObstacleParams {
                weight: 1e3,
                danger_m: 4.0,
                margin_m: 2.0,
                buffer_m: 0.25,
                tie_break_rad: 0.2,
            },
            vehicle: VehicleParams {
                weight: 500.0,
                danger_m: 1.25,
                margin_m: 0.5,
                buffer_m: 0.5,
                tie_break_rad: 0.4,
                terminal: Terminal::NoClosing,
                right_hand_rule: true,
                segment_rows: false,
            },
        }
    }
}

impl PlannerParams {
    /// Largest distance at which a neighbour can enter a vehicle's QP \[m\].
    pub fn neighbour_range_m(&self) -> f64 {
        match self.avoidance {
            Avoidance::Penalty => 2.0 * self.vehicle.danger_m,
            Avoidance::Constraint => {
                2.0 * self.vehicle.danger_m
                    + 2.0 * self.max_speed_mps * self.horizon as f64 * self.dt_s
            }
        }
    }
}

/// A spherical obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereObstacle {
    /// Centre \[m\].
    pub center: DVec3,
    /// Radius \[m\].
    pub radius: f64,
}

/// One vehicle's entry on the plan board: what it published on the previous planner tick.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BoardEntry {
    /// Measured position when the board was built \[m\].
    pub position: DVec3,
    /// Its previous plan shifted one step: p̂(k+s), s = 1..N \[m\].
    pub plan: Vec<DVec3>,
}

/// The plans every vehicle published on the previous planner tick (Jacobi exchange, §3.10).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlanBoard {
    /// One entry per vehicle, in a fixed order.
    pub entries: Vec<BoardEntry>,
}

/// Shifts a published plan one planner step (spec §3.10): `p̂(k+s) = p(k+s|k−1)` for
/// s < N and `p̂(k+N) = p(k+N−1|k−1) + Δt·v(k+N−1|k−1)`. With no plan yet, the current
/// position repeated. Writes into `out` (length N).
pub fn shift_plan(
    positions: &[DVec3],
    end_velocity: DVec3,
    dt: f64,
    current: DVec3,
    out: &mut Vec<DVec3>,
    n: usize,
) {
    out.clear();
    if positions.len() != n {
        out.extend(std::iter::repeat_n(current, n));
        return;
    }
    out.extend_from_slice(&positions[1..]);
    out.push(positions[n - 1] + end_velocity * dt);
}
