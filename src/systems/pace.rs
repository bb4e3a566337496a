//! Real-time pacing (`run --realtime`): simulated time is kept from running ahead of the wall
//! clock, so a live view plays the run at its own speed.

use std::time::{Duration, Instant};

use bevy_ecs::prelude::*;

use crate::resources::SimClock;

/// Shortest lead over the wall clock worth a sleep \[s\]: below it the next tick waits instead.
const MIN_SLEEP_S: f64 = 1e-3;

/// Pacing to the wall clock from the first paced tick on.
#[derive(Resource, Debug, Default)]
pub struct RealtimePace {
    /// Wall time and tick of the first paced tick.
    origin: Option<(Instant, u64)>,
}

/// Sleeps while the state this tick produces (its end time) is ahead of the wall clock.
pub fn pace_realtime(clock: Res<SimClock>, mut pace: ResMut<RealtimePace>) {
    let now = Instant::now();
    let (t0, tick0) = *pace.origin.get_or_insert((now, clock.tick));
    let ahead_s = (clock.tick + 1 - tick0) as f64 * clock.dt_s - (now - t0).as_secs_f64();
    if ahead_s >= MIN_SLEEP_S {
        std::thread::sleep(Duration::from_secs_f64(ahead_s));
    }
}
