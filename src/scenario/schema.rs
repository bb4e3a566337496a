//! The scenario file's schema: typed sections with units in the key names, every key but the
//! formations' and obstacles' defaulted to the spec's values, unknown keys rejected.

use serde::{Deserialize, Serialize};

use crate::mpc::lower::LimitHandling;
use crate::mpc::planner::Avoidance;

/// A whole scenario file.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Optional display name.
    #[serde(default)]
    pub name: Option<String>,
    /// Clock and duration.
    #[serde(default)]
    pub sim: SimSection,
    /// Airframe shared by every vehicle.
    #[serde(default)]
    pub quadrotor: QuadrotorSection,
    /// Translational MPC.
    #[serde(default)]
    pub position_mpc: PositionMpcSection,
    /// Rotational MPC.
    #[serde(default)]
    pub attitude_mpc: AttitudeMpcSection,
    /// Top-layer planner.
    #[serde(default)]
    pub planner: PlannerSection,
    /// Formations (at least one).
    #[serde(default)]
    pub formations: Vec<FormationSection>,
    /// Spherical obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSection>,
    /// Faults and disturbances, each from its time on.
    #[serde(default)]
    pub faults: Vec<FaultSection>,
}

/// A region of space (an axis-aligned box).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RegionSection {
    /// Lower corner \[m\].
    #[serde(deserialize_with = "super::triple::exact")]
    pub min_m: [f64; 3],
    /// Upper corner \[m\].
    #[serde(deserialize_with = "super::triple::exact")]
    pub max_m: [f64; 3],
}

/// `[[faults]]`: what happens, when, to whom.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FaultSection {
    /// The vehicle stops: motors off, it falls and leaves the swarm; its last plan expires.
    VehicleLoss {
        /// When \[s\].
        time_s: f64,
        /// Vehicle id (0-based, formations in file order, slots in order).
        vehicle: u32,
    },
    /// One rotor's highest speed drops to a fraction of Ω_max.
    MotorFailure {
        /// When \[s\].
        time_s: f64,
        /// Vehicle id.
        vehicle: u32,
        /// Rotor 1..4.
        rotor: u32,
        /// Remaining fraction of Ω_max, 0..1.
        fraction: f64,
    },
    /// From `time_s` on, the plan exchange is delayed, lossy and range-limited.
    Comm {
        /// When \[s\].
        time_s: f64,
        /// Extra planner ticks a plan takes to arrive. Default 0.
        #[serde(default)]
        delay_ticks: u32,
        /// Probability that a plan is lost on one link, per planner tick. Default 0.
        #[serde(default)]
        drop_probability: f64,
        /// Plans travel at most this far \[m\]. Default unlimited.
        #[serde(default)]
        range_m: Option<f64>,
    },
    /// Wind from `time_s` on: constant plus periodic gusts plus seeded turbulence, felt as drag
    /// towards the air velocity (the plant's additive disturbance).
    Wind {
        /// When \[s\]. Default 0.
        #[serde(default)]
        time_s: f64,
        /// Mean wind [m/s].
        #[serde(deserialize_with = "super::triple::exact")]
        velocity_mps: [f64; 3],
        /// Gust amplitude along the mean wind [m/s] (1 − cos gusts). Default 0.
        #[serde(default)]
        gust_mps: f64,
        /// Gust period \[s\]. Default 8.
        #[serde(default = "default_gust_period")]
        gust_period_s: f64,
        /// Turbulence intensity σ per axis [m/s] (first-order Gauss-Markov). Default 0.
        #[serde(default)]
        turbulence_mps: f64,
        /// Turbulence correlation time \[s\]. Default 2.
        #[serde(default = "default_turbulence_time")]
        turbulence_time_s: f64,
        /// Only inside this box. Default everywhere.
        #[serde(default)]
        region: Option<RegionSection>,
    },
    /// The planner's QPs fail (test hook for the fallbacks).
    SolverFailure {
        /// When \[s\].
        time_s: f64,
        /// For how long \[s\].
        duration_s: f64,
        /// Only this vehicle. Default all.
        #[serde(default)]
        vehicle: Option<u32>,
    },
}

fn default_gust_period() -> f64 {
    8.0
}

fn default_turbulence_time() -> f64 {
    2.0
}

/// `[sim]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SimSection {
    /// Base tick and RK4 step \[s\]. Default 0.002.
    pub dt_s: f64,
    /// Simulated time \[s\]. Default 80.
    pub duration_s: f64,
    /// Seed for every random choice. Default 0.
    pub seed: u64,
    /// Each vehicle starts displaced by a seeded uniform offset in ±this on every axis \[m\].
    /// Default 0.
    pub perturbation_m: f64,
    /// Solver of the constrained QPs (planner and lower layer): `active_set` (clarabel as its
    /// fallback) or `clarabel`. Default active_set.
    pub qp_solver: crate::mpc::QpSolver,
}

impl Default for SimSection {
    fn default() -> Self {
        Self {
            dt_s: 0.002,
            duration_s: 80.0,
            seed: 0,
            perturbation_m: 0.0,
            qp_solver: crate::mpc::QpSolver::ActiveSet,
        }
    }
}

/// `[quadrotor]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct QuadrotorSection {
    /// Mass \[kg\]. Default 0.74.
    pub mass_kg: f64,
    /// Arm length \[m\]. Default 0.21.
    pub arm_m: f64,
    /// Principal inertias [kg·m²]. Default [0.004, 0.004, 0.0084].
    #[serde(deserialize_with = "super::triple::exact")]
    pub inertia_kgm2: [f64; 3],
    /// Thrust factor b [N·s²]. Default 3.13e-5.
    pub thrust_coeff: f64,
    /// Drag factor d [N·m·s²]. Default 7.5e-7.
    pub drag_coeff: f64,
    /// Rotor inertia Jr [kg·m²]. Default 6e-5.
    pub rotor_inertia_kgm2: f64,
    /// Lowest rotor speed [rad/s]. Default 0.
    pub rotor_speed_min_radps: f64,
    /// Highest rotor speed [rad/s]. Default 340.
    pub rotor_speed_max_radps: f64,
    /// Collision radius (arm + propeller) \[m\]. Default 0.36.
    pub body_radius_m: f64,
}

impl Default for QuadrotorSection {
    fn default() -> Self {
        Self {
            mass_kg: 0.74,
            arm_m: 0.21,
            inertia_kgm2: [0.004, 0.004, 0.0084],
            thrust_coeff: 3.13e-5,
            drag_coeff: 7.5e-7,
            rotor_inertia_kgm2: 6e-5,
            rotor_speed_min_radps: 0.0,
            rotor_speed_max_radps: 340.0,
            body_radius_m: 0.36,
        }
    }
}

/// `[position_mpc]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PositionMpcSection {
    /// Period Δt_l \[s\]. Default 0.09.
    pub period_s: f64,
    /// z horizon. Default 3.
    pub horizon_z: usize,
    /// xy horizon. Default 10.
    pub horizon_xy: usize,
    /// z input weight Q_z. Default 10.
    pub z_input_weight: f64,
    /// z tracking weight R_z. Default 1e4.
    pub z_tracking_weight: f64,
    /// z weight spread over (error, rate, integral). Default [1, 0.1, 0.1].
    #[serde(deserialize_with = "super::triple::exact")]
    pub z_state_weights: [f64; 3],
    /// xy input weight Q_xy. Default 10.
    pub xy_input_weight: f64,
    /// xy tracking weight R_xy. Default 1e4.
    pub xy_tracking_weight: f64,
    /// xy weight spread. Default [1, 0.1, 0.1].
    #[serde(deserialize_with = "super::triple::exact")]
    pub xy_state_weights: [f64; 3],
    /// Tilt limit θ_max \[deg\]. Default 30.
    pub tilt_max_deg: f64,
    /// When a limit would bind: "qp" (exact constrained MPC by clarabel) or "clip". Default "qp".
    pub limits: LimitHandling,
}

impl Default for PositionMpcSection {
    fn default() -> Self {
        Self {
            period_s: 0.09,
            horizon_z: 3,
            horizon_xy: 10,
            z_input_weight: 10.0,
            z_tracking_weight: 1e4,
            z_state_weights: [1.0, 0.1, 0.1],
            xy_input_weight: 10.0,
            xy_tracking_weight: 1e4,
            xy_state_weights: [1.0, 0.1, 0.1],
            tilt_max_deg: 30.0,
            limits: LimitHandling::Qp,
        }
    }
}

/// `[attitude_mpc]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct AttitudeMpcSection {
    /// Period Δt_a \[s\]. Default 0.01.
    pub period_s: f64,
    /// Horizon N_η. Default 10.
    pub horizon: usize,
    /// Input weight Q_η. Default 1.
    pub input_weight: f64,
    /// Tracking weight R_η. Default 1e4.
    pub tracking_weight: f64,
    /// Weight spread over (angle error, rate, integral). Default [1, 0, 1].
    #[serde(deserialize_with = "super::triple::exact")]
    pub state_weights: [f64; 3],
    /// When a rotor limit would bind: "qp" or "clip". Default "qp".
    pub limits: LimitHandling,
}

impl Default for AttitudeMpcSection {
    fn default() -> Self {
        Self {
            period_s: 0.01,
            horizon: 10,
            input_weight: 1.0,
            tracking_weight: 1e4,
            state_weights: [1.0, 0.0, 1.0],
            limits: LimitHandling::Qp,
        }
    }
}

/// `[planner]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSection {
    /// Whether the top layer runs; off, vehicles track leader reference + offset directly.
    pub enabled: bool,
    /// Period Δt_h \[s\]. Default 0.35.
    pub period_s: f64,
    /// Horizon N_P = N_C. Default 5.
    pub horizon: usize,
    /// Tracking weight Q_t. Default 10.
    pub tracking_weight: f64,
    /// Acceleration weight R_a. Default 1.
    pub accel_weight: f64,
    /// Per-axis acceleration bound [m/s²]. Default 2.
    pub max_accel_mps2: f64,
    /// Per-axis speed bound [m/s]. Default 2.
    pub max_speed_mps: f64,
    /// Soft floor \[m\]. Default 0.3.
    pub ground_min_m: f64,
    /// Linear slack price ρ_σ. Default 1e4.
    pub slack_weight: f64,
    /// "penalty" (the paper's) or "constraint". Default "constraint".
    pub avoidance: Avoidance,
    /// SQP iterations per planner tick (1 or more). Default 1.
    pub sqp_iterations: usize,
    /// Obstacle terms.
    pub obstacle: ObstacleTermSection,
    /// Inter-vehicle terms.
    pub vehicle: VehicleTermSection,
    /// The planner's terms by name, in order, each `{ name = "...", params... }`; absent: the
    /// built-ins (leader_tracking, slot_tracking, acceleration_effort, obstacle_avoidance,
    /// vehicle_avoidance).
    pub terms: Option<Vec<toml::Table>>,
}

/// The file's planner defaults are the planner's own (`PlannerParams::default()`, the one place
/// they are written).
impl Default for PlannerSection {
    fn default() -> Self {
        let p = crate::mpc::planner::PlannerParams::default();
        Self {
            enabled: true,
            period_s: p.dt_s,
            horizon: p.horizon,
            tracking_weight: p.tracking_weight,
            accel_weight: p.accel_weight,
            max_accel_mps2: p.max_accel_mps2,
            max_speed_mps: p.max_speed_mps,
            ground_min_m: p.ground_min_m,
            slack_weight: p.slack_weight,
            avoidance: p.avoidance,
            sqp_iterations: p.sqp_iterations,
            obstacle: ObstacleTermSection::default(),
            vehicle: VehicleTermSection::default(),
            terms: None,
        }
    }
}

/// `[planner.obstacle]`: a, l_D, l_M, μ_o.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ObstacleTermSection {
    /// Penalty weight a. Default 1e3.
    pub weight: f64,
    /// Danger distance l_D from the surface \[m\]. Default 4.
    pub danger_m: f64,
    /// Minimum distance l_M from the surface \[m\]. Default 2.
    pub margin_m: f64,
    /// Constraint buffer μ_o \[m\]. Default 0.25.
    pub buffer_m: f64,
    /// Tie-break rotation of the constraint normal \[rad\]. Default 0.2.
    pub tie_break_rad: f64,
}

impl Default for ObstacleTermSection {
    fn default() -> Self {
        let o = crate::mpc::planner::PlannerParams::default().obstacle;
        Self {
            weight: o.weight,
            danger_m: o.danger_m,
            margin_m: o.margin_m,
            buffer_m: o.buffer_m,
            tie_break_rad: o.tie_break_rad,
        }
    }
}

/// `[planner.vehicle]`: b, d_D, d_M, μ_p.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleTermSection {
    /// Penalty weight b. Default 500.
    pub weight: f64,
    /// Danger distance d_D \[m\]. Default 1.25.
    pub danger_m: f64,
    /// Minimum distance d_M \[m\]. Default 0.5.
    pub margin_m: f64,
    /// Constraint buffer μ_p \[m\]. Default 0.5.
    pub buffer_m: f64,
    /// Tie-break rotation of the separating plane \[rad\]. Default 0.4 (the spec: 0.2; see docs/dense.md).
    pub tie_break_rad: f64,
    /// Constraint formulation: what a plan's end must satisfy towards a neighbour whose plan
    /// comes within the danger distance 2 d_D: `"no_closing"` (its end velocity may not point
    /// into the neighbour's half-space), `"stop"` (it ends at rest) or `"none"`. Default
    /// `"no_closing"`.
    pub terminal: crate::mpc::planner::Terminal,
    /// Constraint formulation: a vehicle that is stuck (below 0.25 m/s, its target more than
    /// 1 m away, a neighbour's plan within 2 d_D) also pulls to the right of its target
    /// direction, so that a frozen ring unwinds as a roundabout. Default true.
    pub right_hand_rule: bool,
    /// Constraint formulation: each separating plane also bounds the previous step's planned
    /// position, so that the straight segment between two samples stays on its side.
    /// Default false.
    pub segment_rows: bool,
}

impl Default for VehicleTermSection {
    fn default() -> Self {
        let v = crate::mpc::planner::PlannerParams::default().vehicle;
        Self {
            weight: v.weight,
            danger_m: v.danger_m,
            margin_m: v.margin_m,
            buffer_m: v.buffer_m,
            tie_break_rad: v.tie_break_rad,
            terminal: v.terminal,
            right_hand_rule: v.right_hand_rule,
            segment_rows: v.segment_rows,
        }
    }
}

/// Generated formation shapes.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ShapeKind {
    /// Rows of 1, 2, 3, … behind the leader (3 vehicles: the paper's triangle).
    Triangle,
    /// Abreast, alternating left and right of the leader.
    Line,
    /// Two arms trailing back from the leader.
    V,
    /// Rows behind the leader, ⌈√count⌉ wide.
    Grid,
    /// Evenly on a circle through the leader.
    Ring,
}

/// `shape = { kind, count, spacing_m }`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ShapeSection {
    /// The shape.
    pub kind: ShapeKind,
    /// Vehicles, leader included.
    pub count: usize,
    /// Neighbour spacing \[m\].
    pub spacing_m: f64,
}

/// `[[formations]]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FormationSection {
    /// Slot targets relative to the leader; slot 0 is the leader at [0, 0, 0].
    #[serde(default)]
    #[serde(deserialize_with = "super::triple::exact_opt_vec")]
    pub offsets_m: Option<Vec<[f64; 3]>>,
    /// Or a generated shape.
    #[serde(default)]
    pub shape: Option<ShapeSection>,
    /// Leader start \[m\]; vehicle i spawns at start + offset_i.
    #[serde(deserialize_with = "super::triple::exact")]
    pub start_m: [f64; 3],
    /// Leader reference path after the start \[m\].
    #[serde(default)]
    #[serde(deserialize_with = "super::triple::exact_vec")]
    pub waypoints_m: Vec<[f64; 3]>,
    /// Cruise speed V [m/s]. Default 1.
    #[serde(default = "default_cruise")]
    pub cruise_speed_mps: f64,
    /// Ramp time T_r \[s\]. Default 3.
    #[serde(default = "default_ramp")]
    pub ramp_s: f64,
}

fn default_cruise() -> f64 {
    1.0
}

fn default_ramp() -> f64 {
    3.0
}

/// `[[obstacles]]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSection {
    /// Centre \[m\].
    #[serde(deserialize_with = "super::triple::exact")]
    pub center_m: [f64; 3],
    /// Radius \[m\].
    pub radius_m: f64,
}
