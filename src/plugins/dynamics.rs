//! Actuators and the plant.

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;

use super::schedule::{SimStep, SimSystems};
use crate::systems::dynamics::{integrate_rigid_bodies, map_rotor_commands};

/// Rotor map then RK4 integration, every base tick.
pub struct DynamicsPlugin;

impl Plugin for DynamicsPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(
            SimStep,
            (map_rotor_commands, integrate_rigid_bodies)
                .chain()
                .in_set(SimSystems::Integrate),
        );
    }
}
