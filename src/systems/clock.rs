//! Advancing the simulation clock.

use bevy_ecs::prelude::*;

use crate::resources::SimClock;

/// Advances the tick counter; runs last, so tick 0 is planned, controlled and integrated.
pub fn advance_clock(mut clock: ResMut<SimClock>) {
    clock.tick += 1;
}
