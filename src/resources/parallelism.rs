//! When the per-vehicle stages spread over the compute pool.

use bevy_ecs::prelude::*;

/// Vehicle counts from which the per-vehicle stages run in parallel; below them, dispatching
/// tasks costs more than the work and the loop runs on the calling thread. Results are the
/// same either way (each vehicle's update reads and writes only its own components).
///
/// The defaults are measured (`quadswarm bench --scaling N --parallel-min CHEAP,MPC`, table in
/// BENCHMARKS.md): on the project's 2-core machine no per-tick stage ran faster in parallel
/// at any measured size (16 to 1000 vehicles) — at 16 to 256 the cheap stages ran about
/// twice as fast on one thread, because a dispatch on the compute pool every 2 ms tick costs
/// more than the rotor map or an RK4 step of a few hundred vehicles, and the lower-layer
/// MPCs (closed form ~0.1-0.3 µs a vehicle) were even within noise at 1000. So both stay on
/// one thread below 2048 vehicles; the planner (tens of µs a vehicle, every 175 ticks) is
/// always parallel. Machines with more cores may gain: measure with `--parallel-min`.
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
            cheap_min: 2048,
            mpc_min: 2048,
        }
    }
}
