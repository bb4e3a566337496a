//! Fault state carried by vehicles.

use bevy_ecs::prelude::*;
use glam::DVec3;

/// The vehicle is lost: motors off, out of its formation and off the plan board.
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct Lost;

/// Per-rotor speed ceilings [rad/s] (a motor failure lowers one); `None`: the airframe's.
#[derive(Component, Debug, Clone, Copy, Default, PartialEq)]
pub struct RotorLimits(pub Option<[f64; 4]>);

/// The vehicle's turbulence state [m/s] (first-order Gauss-Markov).
#[derive(Component, Debug, Clone, Copy, Default, PartialEq)]
pub struct Turbulence(pub DVec3);
