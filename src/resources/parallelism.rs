//! When the per-vehicle stages spread over the vehicle pool.

use bevy_ecs::prelude::*;

/// Default of [`Parallelism::planner_min`].
pub const PLANNER_MIN: usize = 8;

/// Vehicle counts from which the per-vehicle stages run in parallel on the
/// [`crate::parallel::VehiclePool`]; below them, splitting costs more than it saves and the
/// loop runs on the calling thread. Results are the same either way (each vehicle's update
/// reads and writes only its own components).
///
/// The defaults are measured (`quadswarm bench --scaling N --parallel-min CHEAP,MPC`,
/// alternating configurations, tables in BENCHMARKS.md): on the project's 2-core machine,
/// with the claiming pool, both kinds of stage split across the two cores gain from ~96
/// vehicles (96: +3 %, 128: +6 %, 160: +8 %, 256: +17 %, 1000: +50 % real-time factor
/// against one thread) and lose below (64: −5 %, 32: −19 %), where a whole tick takes under
/// 10 µs and a stage a few. The planner (tens of µs a vehicle, every 175 ticks) splits from
/// [`PLANNER_MIN`] vehicles. Machines with more cores may gain earlier: measure with
/// `--parallel-min`.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq)]
pub struct Parallelism {
    /// Rotor map, rigid-body integration and tracking references.
    pub cheap_min: usize,
    /// The position and attitude MPCs.
    pub mpc_min: usize,
    /// The planner.
    pub planner_min: usize,
}

impl Default for Parallelism {
    fn default() -> Self {
        Self {
            cheap_min: 96,
            mpc_min: 96,
            planner_min: PLANNER_MIN,
        }
    }
}
