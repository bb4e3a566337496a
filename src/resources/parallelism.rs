//! When the per-vehicle stages spread over the compute pool.

use bevy_ecs::prelude::*;

/// Vehicle counts from which the per-vehicle stages run in parallel; below them, dispatching
/// tasks costs more than the work and the loop runs on the calling thread. Results are the
/// same either way (each vehicle's update reads and writes only its own components).
///
/// The defaults are measured (`quadswarm bench --scaling N --parallel-min CHEAP,MPC`, table in
/// BENCHMARKS.md): the cheap stages (rotor map, integration, references) and the lower-layer
/// MPCs, whose closed-form answers take ~0.1-0.3 µs a vehicle, pay for a dispatch only at
/// larger counts than the planner, which is always parallel.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq)]
pub struct Parallelism {
    /// Rotor map, rigid-body integration and tracking references.
    pub cheap_min: usize,
    /// The position and attitude MPCs.
    pub mpc_min: usize,
}

impl Default for Parallelism {
    fn default() -> Self {
        Self {
            cheap_min: 256,
            mpc_min: 64,
        }
    }
}
