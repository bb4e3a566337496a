//! The integer simulation clock and each layer's tick divisor.

use bevy_ecs::prelude::*;

/// Simulation time as a tick count of the base step (no float drift).
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct SimClock {
    /// Ticks completed.
    pub tick: u64,
    /// Base step \[s\].
    pub dt_s: f64,
}

impl SimClock {
    /// Time at the current tick \[s\].
    pub fn time_s(&self) -> f64 {
        self.tick as f64 * self.dt_s
    }

    /// Time of the state this tick's integration produced \[s\]: systems after `Integrate`
    /// (the monitor, the recorders) see the state at (tick + 1)·dt, since the clock
    /// advances last.
    pub fn integrated_time_s(&self) -> f64 {
        self.tick.saturating_add(1) as f64 * self.dt_s
    }
}

/// How many base ticks each layer's period spans.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimRates {
    /// Attitude MPC (0.01 s → 5).
    pub attitude_every: u64,
    /// Position MPC (0.09 s → 45).
    pub position_every: u64,
    /// Planner (0.35 s → 175).
    pub planner_every: u64,
}

/// A run condition: true on ticks that are multiples of `n` (at least 1). It reads only the
/// clock, so bevy fetches one resource to evaluate it, every tick.
pub fn every_n(n: u64) -> impl FnMut(Res<SimClock>) -> bool + Clone {
    let n = n.max(1);
    move |clock: Res<SimClock>| clock.tick.is_multiple_of(n)
}
