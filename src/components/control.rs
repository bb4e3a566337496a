//! Lower-layer components: the reference, controller states, set-points, rotor commands.

use bevy_ecs::prelude::*;

use crate::mpc::lower::{
    AttitudeTarget, RotationalState, SolvePath, TranslationalReference, TranslationalState,
};
use crate::mpc::quadrotor::Actuation;
use crate::stats::TimingHistogram;

/// What the position MPC tracks now: p_r, v_r, a_r.
#[derive(Component, Debug, Clone, Copy, Default, PartialEq)]
pub struct TrackingReference(pub TranslationalReference);

/// Translational MPC state: integrators and the cached xy gain.
#[derive(Component, Debug, Clone, Default)]
pub struct PositionController(pub TranslationalState);

/// Output of the position MPC: thrust and roll/pitch/yaw references.
#[derive(Component, Debug, Clone, Copy, Default, PartialEq)]
pub struct AttitudeSetpoint(pub AttitudeTarget);

/// Rotational MPC state: integrators.
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct AttitudeController(pub RotationalState);

/// Commanded actuator vector U1..U4 (before the rotor limits).
#[derive(Component, Debug, Clone, Copy, Default, PartialEq)]
pub struct RotorCommand {
    /// U1 \[N\].
    pub u1_n: f64,
    /// U2 \[N\].
    pub u2_n: f64,
    /// U3 \[N\].
    pub u3_n: f64,
    /// U4 [N·m].
    pub u4_nm: f64,
}

/// Rotor speeds after clamping and the actuation they produce: what reaches the plant.
#[derive(Component, Debug, Clone, Copy, Default, PartialEq)]
pub struct RotorSpeeds {
    /// Ω1..Ω4 [rad/s].
    pub omega_radps: [f64; 4],
    /// U1..U4 and Ωr recomputed from the clamped speeds.
    pub actuation: Actuation,
}

/// Position-MPC solve counts and timings of one vehicle (merged into the summary).
#[derive(Component, Debug, Clone, Default)]
pub struct PositionMpcStats(pub LayerStats);

/// Attitude-MPC solve counts and timings of one vehicle.
#[derive(Component, Debug, Clone, Default)]
pub struct AttitudeMpcStats(pub LayerStats);

/// Planner solve counts and timings of one vehicle.
#[derive(Component, Debug, Clone, Default)]
pub struct PlannerStats(pub LayerStats);

/// What one vehicle's planner heard of its neighbours' plans (merged into the summary's
/// `plan_exchange`): a lossy, delayed or range-limited link shows here.
#[derive(Component, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PlanLinkStats {
    /// Neighbour plans used (a neighbour within planning range whose plan arrived).
    pub received: u64,
    /// Neighbours within planning range whose plan did not arrive (lost, out of range, or
    /// older than the horizon): planned around as unseen.
    pub missed: u64,
    /// Sum of the received plans' ages [planner ticks] (1 = last tick's, the Jacobi exchange).
    pub age_ticks_sum: u64,
}

/// Counts and timings of one layer.
#[derive(Debug, Clone, Default)]
pub struct LayerStats {
    /// Controller evaluations.
    pub solves: u64,
    /// Loop evaluations answered in closed form.
    pub closed_form: u64,
    /// Loop evaluations that needed clarabel.
    pub constrained: u64,
    /// Failed QPs.
    pub failures: u64,
    /// Fallbacks taken.
    pub fallbacks: u64,
    /// Wall time per evaluation \[µs\].
    pub time_us: TimingHistogram,
    /// Total wall time of all evaluations \[s\].
    pub total_s: f64,
    /// Wall time of the last evaluation \[µs\].
    pub last_us: f64,
    /// Wall time of the evaluations that needed a constrained QP \[µs\].
    pub constrained_time_us: TimingHistogram,
    /// Constrained QPs answered by the active-set method (each loop counts).
    pub qp_active_set: u64,
    /// Constrained QPs answered by clarabel, as the configured solver or for the tilt cone.
    pub qp_clarabel: u64,
    /// Constrained QPs the active-set method gave up on that clarabel then answered.
    pub qp_rescued: u64,
    /// Active-set iterations (rows added or dropped) summed over its answers.
    pub active_set_iterations: u64,
}

impl LayerStats {
    /// Records one evaluation's wall time \[µs\].
    pub fn record_time(&mut self, us: f64) {
        self.solves += 1;
        self.last_us = us;
        self.time_us.record(us);
        self.total_s += us * 1e-6;
    }

    /// Records one planner evaluation: its wall time \[µs\], how its plan was obtained, and the
    /// solver's running QP counts.
    pub fn record_plan(
        &mut self,
        outcome: crate::mpc::planner::PlanOutcome,
        us: f64,
        counts: &crate::mpc::planner::QpCounts,
    ) {
        use crate::mpc::planner::PlanOutcome;
        self.record_time(us);
        self.qp_active_set = counts.active_set;
        self.qp_clarabel = counts.clarabel;
        self.qp_rescued = counts.rescued;
        self.active_set_iterations = counts.active_set_iterations;
        match outcome {
            PlanOutcome::ClosedForm => self.closed_form += 1,
            PlanOutcome::Solved => {
                self.constrained += 1;
                self.constrained_time_us.record(us);
            }
            PlanOutcome::ShiftedPrevious | PlanOutcome::Brake => {
                self.constrained += 1;
                self.failures += 1;
                self.fallbacks += 1;
            }
        }
    }

    /// Counts one loop's path.
    pub fn count_path(&mut self, path: SolvePath) {
        match path {
            SolvePath::ClosedForm => self.closed_form += 1,
            SolvePath::ActiveSet | SolvePath::Clarabel | SolvePath::Rescued => {
                self.constrained += 1
            }
            SolvePath::Fallback => {
                self.constrained += 1;
                self.failures += 1;
                self.fallbacks += 1;
            }
        }
    }

    /// Counts which solver answered each loop's QP.
    pub fn count_qps(&mut self, paths: &[SolvePath]) {
        for p in paths {
            match p {
                SolvePath::ActiveSet => self.qp_active_set += 1,
                SolvePath::Clarabel => self.qp_clarabel += 1,
                SolvePath::Rescued => self.qp_rescued += 1,
                SolvePath::ClosedForm | SolvePath::Fallback => {}
            }
        }
    }

    /// Adds another vehicle's stats.
    pub fn merge(&mut self, o: &Self) {
        self.solves += o.solves;
        self.closed_form += o.closed_form;
        self.constrained += o.constrained;
        self.failures += o.failures;
        self.fallbacks += o.fallbacks;
        self.time_us.merge(&o.time_us);
        self.total_s += o.total_s;
        self.constrained_time_us.merge(&o.constrained_time_us);
        self.qp_active_set += o.qp_active_set;
        self.qp_clarabel += o.qp_clarabel;
        self.qp_rescued += o.qp_rescued;
        self.active_set_iterations += o.active_set_iterations;
    }
}
