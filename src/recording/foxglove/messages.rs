//! Our message types, with protobuf schemas derived by the Foxglove SDK (`foxglove::Encode`):
//! the per-vehicle state, set-point and plan, and the run's scenario. Vectors are Foxglove's
//! `Vector3`, so a plot panel reads `/vehicles/0/state.position_m.z`. The summary message is
//! [`crate::summary::Summary`] itself.
//!
//! Field numbers follow declaration order (the derive's rule): a field is only ever added at
//! the end of its struct, so older recordings still decode.

use foxglove::messages::Vector3;
use glam::DVec3;

use crate::mpc::planner::PlanOutcome;
use crate::recording::RunContext;
use crate::recording::sample::{PlanSnapshot, VehicleSnapshot};

/// A glam vector as Foxglove's `Vector3`.
pub fn v3(v: DVec3) -> Vector3 {
    Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

/// `/vehicles/N/state`: the rigid body at a sample.
#[derive(Debug, Clone, Default, foxglove::Encode)]
pub struct VehicleState {
    /// Sample time \[s\].
    pub t_s: f64,
    /// Vehicle id.
    pub vehicle: u32,
    /// Position \[m\].
    pub position_m: Vector3,
    /// Velocity [m/s].
    pub velocity_mps: Vector3,
    /// Roll, pitch, yaw (ZYX) \[rad\].
    pub attitude_rad: Vector3,
    /// Body rates [rad/s].
    pub rates_radps: Vector3,
    /// Rotor speeds [rad/s].
    pub rotor_speeds_radps: Vec<f64>,
    /// Index into `/scenario`'s formations (4294967295: none).
    pub formation: u32,
    /// Slot in the formation, 0 = leader (4294967295: none).
    pub slot: u32,
    /// The slot's current offset from the leader \[m\] (NaN: no formation).
    pub slot_offset_m: Vector3,
}

/// `/vehicles/N/setpoint`: what the lower layers were asked for at a sample.
#[derive(Debug, Clone, foxglove::Encode)]
pub struct Setpoint {
    /// Sample time \[s\].
    pub t_s: f64,
    /// Vehicle id.
    pub vehicle: u32,
    /// Position reference \[m\].
    pub reference_position_m: Vector3,
    /// Velocity reference [m/s].
    pub reference_velocity_mps: Vector3,
    /// Acceleration reference [m/s²].
    pub reference_acceleration_mps2: Vector3,
    /// Thrust U1 \[N\].
    pub thrust_n: f64,
    /// Attitude set-point \[rad\].
    pub attitude_setpoint_rad: Vector3,
    /// Commanded U2 \[N\], U3 \[N\], U4 [N m].
    pub torques: Vector3,
}

/// How a plan was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, foxglove::Encode)]
pub enum Outcome {
    /// The unconstrained optimum held every row.
    ClosedForm,
    /// A QP solver answered.
    Solved,
    /// The solve failed; the previous plan, shifted.
    ShiftedPrevious,
    /// Braking.
    Brake,
}

impl Outcome {
    /// Every outcome, in field-number order (the protobuf enum's values are 0, 1, 2, 3).
    pub const ALL: [Outcome; 4] = [
        Outcome::ClosedForm,
        Outcome::Solved,
        Outcome::ShiftedPrevious,
        Outcome::Brake,
    ];

    /// The recorded form of a planner outcome (none: closed form, the first tick's answer).
    pub fn of(o: Option<PlanOutcome>) -> Self {
        match o {
            Some(PlanOutcome::ClosedForm) | None => Self::ClosedForm,
            Some(PlanOutcome::Solved) => Self::Solved,
            Some(PlanOutcome::ShiftedPrevious) => Self::ShiftedPrevious,
            Some(PlanOutcome::Brake) => Self::Brake,
        }
    }

    /// The planner outcome again.
    pub fn outcome(self) -> PlanOutcome {
        match self {
            Self::ClosedForm => PlanOutcome::ClosedForm,
            Self::Solved => PlanOutcome::Solved,
            Self::ShiftedPrevious => PlanOutcome::ShiftedPrevious,
            Self::Brake => PlanOutcome::Brake,
        }
    }
}

/// Largest violation of a plan's soft rows by kind of row \[m\] (0 where every row held).
#[derive(Debug, Clone, Copy, Default, foxglove::Encode)]
pub struct SlackByKind {
    /// Inter-vehicle separation rows.
    pub vehicle: f64,
    /// Obstacle clearance rows.
    pub obstacle: f64,
    /// The soft ground.
    pub ground: f64,
    /// Other terms' rows.
    pub other: f64,
}

/// One planner term's cost at a plan.
#[derive(Debug, Clone, foxglove::Encode)]
pub struct TermCost {
    /// Term name.
    pub name: String,
    /// Its cost.
    pub cost: f64,
}

/// `/vehicles/N/plan`: a plan, when one was made.
#[derive(Debug, Clone, foxglove::Encode)]
pub struct Plan {
    /// When it was made \[s\].
    pub t_s: f64,
    /// Vehicle id.
    pub vehicle: u32,
    /// How it was obtained.
    pub outcome: Outcome,
    /// Wall time of the solve \[µs\] (absent: unknown).
    pub solve_time_us: Option<f64>,
    /// Start position \[m\].
    pub start_position_m: Vector3,
    /// Predicted positions, one per step \[m\].
    pub positions_m: Vec<Vector3>,
    /// Planned accelerations, one per step [m/s²].
    pub accelerations_mps2: Vec<Vector3>,
    /// Slack by kind of row \[m\].
    pub slack_m: SlackByKind,
    /// Each planner term's cost at this plan, in registration order.
    pub term_costs: Vec<TermCost>,
}

/// A static obstacle.
#[derive(Debug, Clone, foxglove::Encode)]
pub struct Obstacle {
    /// Centre \[m\].
    pub center_m: Vector3,
    /// Radius \[m\].
    pub radius_m: f64,
}

/// A formation's slots and path.
#[derive(Debug, Clone, foxglove::Encode)]
pub struct FormationSlots {
    /// Slot offsets from the leader, slot 0 = leader = zero \[m\].
    pub offsets_m: Vec<Vector3>,
    /// The leader reference's start and waypoints \[m\].
    pub path_m: Vec<Vector3>,
}

/// `/scenario`: what the samples need to be read on their own (written once, at t = 0).
#[derive(Debug, Clone, foxglove::Encode)]
pub struct Scenario {
    /// Scenario name.
    pub name: String,
    /// Static obstacles.
    pub obstacles: Vec<Obstacle>,
    /// l_M: minimum distance from an obstacle's surface \[m\].
    pub obstacle_min_m: f64,
    /// l_D: danger distance from an obstacle's surface \[m\].
    pub obstacle_danger_m: f64,
    /// d_M: pairs keep 2 d_M \[m\].
    pub vehicle_min_m: f64,
    /// d_D: the pair penalty acts below 2 d_D \[m\].
    pub vehicle_danger_m: f64,
    /// Formations, in scenario order.
    pub formations: Vec<FormationSlots>,
}

impl Scenario {
    /// The message of a run context.
    pub fn of(c: &RunContext) -> Self {
        Self {
            name: c.name.clone(),
            obstacles: c
                .obstacles
                .iter()
                .map(|o| Obstacle {
                    center_m: v3(o.center_m),
                    radius_m: o.radius_m,
                })
                .collect(),
            obstacle_min_m: c.obstacle_min_m,
            obstacle_danger_m: c.obstacle_danger_m,
            vehicle_min_m: c.vehicle_min_m,
            vehicle_danger_m: c.vehicle_danger_m,
            formations: c
                .formations
                .iter()
                .map(|f| FormationSlots {
                    offsets_m: f.offsets_m.iter().copied().map(v3).collect(),
                    path_m: f.path_m.iter().copied().map(v3).collect(),
                })
                .collect(),
        }
    }
}

impl VehicleState {
    /// Writes the state message of a vehicle snapshot at `t_s` over this one (the writer
    /// keeps one, so the rotor speeds' vector is not allocated per message).
    pub fn fill(&mut self, v: &VehicleSnapshot, t_s: f64) {
        let s = &v.state;
        self.t_s = t_s;
        self.vehicle = v.id;
        self.position_m = v3(s.position);
        self.velocity_mps = v3(s.velocity);
        self.attitude_rad = v3(s.attitude);
        self.rates_radps = v3(s.rates);
        self.rotor_speeds_radps.clear();
        self.rotor_speeds_radps.extend_from_slice(&v.rotors);
        self.formation = u32::try_from(v.formation).unwrap_or(u32::MAX);
        self.slot = u32::try_from(v.slot).unwrap_or(u32::MAX);
        self.slot_offset_m = v3(v.slot_offset);
    }
}

impl Setpoint {
    /// The set-point message of a vehicle snapshot at `t_s`.
    pub fn of(v: &VehicleSnapshot, t_s: f64) -> Self {
        Self {
            t_s,
            vehicle: v.id,
            reference_position_m: v3(v.reference.position),
            reference_velocity_mps: v3(v.reference.velocity),
            reference_acceleration_mps2: v3(v.reference.acceleration),
            thrust_n: v.thrust_n,
            attitude_setpoint_rad: v3(v.attitude_setpoint),
            torques: v3(v.torques),
        }
    }
}

impl Plan {
    /// The plan message of vehicle `id`'s new plan; `names` are the planner terms.
    pub fn of(id: u32, p: &PlanSnapshot, names: &[String]) -> Self {
        let [vehicle, obstacle, ground, other] = p.slack_m;
        Self {
            t_s: p.made_s,
            vehicle: id,
            outcome: Outcome::of(p.outcome),
            solve_time_us: p.solve_time_us.is_finite().then_some(p.solve_time_us),
            start_position_m: v3(p.start_position),
            positions_m: p.positions.iter().copied().map(v3).collect(),
            accelerations_mps2: p.accelerations.iter().copied().map(v3).collect(),
            slack_m: SlackByKind {
                vehicle,
                obstacle,
                ground,
                other,
            },
            term_costs: names
                .iter()
                .zip(&p.term_costs)
                .map(|(name, &cost)| TermCost {
                    name: name.clone(),
                    cost,
                })
                .collect(),
        }
    }
}
