//! The functional core: plant model, MPC formulations and QP plumbing, with no ECS types.
//! Everything here is unit-tested in its own file.

pub mod active_set;
pub mod axis;
pub mod dense;
pub mod lanes;
pub mod lower;
pub mod move_fit;
pub mod path;
pub mod planner;
pub mod plant_batch;
pub mod qp;
pub mod qp_capture;
pub mod quadrotor;
pub mod sincos;
pub mod tilt_cone;

#[cfg(test)]
pub(crate) mod test_numbers;

/// Which solver answers the QPs whose unconstrained optimum violates a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum QpSolver {
    /// The dense active-set method ([`active_set`]), with clarabel as its fallback.
    #[default]
    ActiveSet,
    /// Clarabel's interior-point method for every QP (the reference path).
    Clarabel,
}
