//! When the per-vehicle stages spread over the vehicle pool.

use bevy_ecs::prelude::*;

/// Default of [`Parallelism::cheap_min`].
pub const CHEAP_MIN: usize = 24;

/// Default of [`Parallelism::mpc_min`].
pub const MPC_MIN: usize = 24;

/// Default of [`Parallelism::planner_min`].
pub const PLANNER_MIN: usize = 8;

/// Vehicle counts from which the per-vehicle stages run in parallel on the
/// [`crate::parallel::VehiclePool`]; below them, splitting costs more than it saves and the
/// loop runs on the calling thread. Results are the same either way (each vehicle's update
/// reads and writes only its own components).
///
/// The defaults are measured (`quadswarm bench --scaling N --parallel-min CHEAP,MPC`,
/// alternating configurations, median per-round ratios, tables in BENCHMARKS.md) on the
/// project's 2-core machine with the claiming pool, whose split costs ~220 ns there. Both
/// kinds of stage gain from ~24 vehicles. Splitting both against neither: +6 to +11 % at
/// 24 in three of four measurements (−5 % in the fourth), +15 % at 32, +7 to +23 % at 50,
/// +6 to +7 % at 64 (the cheap stages); at 16 it loses in four of five (−7 % to +4 %), so
/// nothing splits there. The planner (tens of µs a vehicle, every 175 ticks) splits from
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
            cheap_min: CHEAP_MIN,
            mpc_min: MPC_MIN,
            planner_min: PLANNER_MIN,
        }
    }
}
