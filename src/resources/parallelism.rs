//! When the per-vehicle stages spread over the vehicle pool.

use bevy_ecs::prelude::*;

/// Default of [`Parallelism::mpc_min`].
pub const MPC_MIN: usize = 32;

/// Default of [`Parallelism::planner_min`].
pub const PLANNER_MIN: usize = 8;

/// Vehicle counts from which the per-vehicle stages run in parallel on the
/// [`crate::parallel::VehiclePool`]; below them, splitting costs more than it saves and the
/// loop runs on the calling thread. Results are the same either way (each vehicle's update
/// reads and writes only its own components).
///
/// The defaults are measured (`quadswarm bench --scaling N --parallel-min CHEAP,MPC`,
/// alternating configurations, per-round ratios, tables in BENCHMARKS.md) on the project's
/// 2-core machine with the claiming pool. The cheap stages split across the two cores gain
/// from ~96 vehicles (96: +3 %, 128: +6 %, 160: +8 %, 256: +17 %) and lose below (at 50:
/// −7 %, where a whole stage takes a few µs and the bodies it writes are read next on the
/// calling thread). The MPCs gain from ~32 (median per-round ratios of two
/// measurements each: 32: +1 %, +11 %; 50: +5 %, +8 %; 64: +8 %, +9 %; 24: +4 %, inside
/// the noise; 16: −5 %). The planner (tens of µs a vehicle, every 175 ticks) splits from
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
            mpc_min: MPC_MIN,
            planner_min: PLANNER_MIN,
        }
    }
}
