//! The quadrotor entity's physical components.

use bevy_ecs::prelude::*;
use glam::DVec3;

use crate::mpc::quadrotor::{Airframe, QuadState};

use super::{
    AttitudeController, AttitudeMpcStats, AttitudeSetpoint, PositionController, PositionMpcStats,
    RotorCommand, RotorSpeeds, TrackingReference,
};

/// Marks a quadrotor; requiring the components every vehicle needs.
#[derive(Component, Debug, Clone, Copy, Default)]
#[require(
    RigidBody,
    Disturbance,
    TrackingReference,
    PositionController,
    AttitudeSetpoint,
    AttitudeController,
    RotorCommand,
    RotorSpeeds,
    super::RotorLimits,
    super::Turbulence,
    PositionMpcStats,
    AttitudeMpcStats
)]
pub struct Quadrotor;

/// The 12-state rigid body of the plant (spec §1.1).
#[derive(Component, Debug, Clone, Copy, Default, PartialEq)]
pub struct RigidBody(pub QuadState);

/// The vehicle's airframe parameters.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
#[component(immutable)]
pub struct QuadParams(pub Airframe);

/// Stable vehicle number: its order on the plan board and in logs.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[component(immutable)]
pub struct VehicleId(pub u32);

/// Additive disturbance accelerations on the translational and rotational rows (eq. 1's w̃).
#[derive(Component, Debug, Clone, Copy, Default, PartialEq)]
pub struct Disturbance {
    /// On ẍ, ÿ, z̈ [m/s²].
    pub linear_mps2: DVec3,
    /// On φ̈, θ̈, ψ̈ [rad/s²].
    pub angular_radps2: DVec3,
}
