//! The functional core: plant model, MPC formulations and QP plumbing, with no ECS types.
//! Everything here is unit-tested in its own file.

pub mod axis;
pub mod dense;
pub mod lower;
pub mod path;
pub mod planner;
pub mod qp;
pub mod quadrotor;
