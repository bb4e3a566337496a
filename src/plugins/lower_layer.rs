//! The lower layer: translational and rotational MPC.

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;

use super::schedule::{PositionControlSystems, SimStep, SimSystems};
use crate::systems::lower_layer::{solve_attitude_mpc, solve_position_mpc};

/// Position MPC in `PositionControl`, attitude MPC in `AttitudeControl`. Needs the
/// [`LowerLayer`](crate::resources::LowerLayer) resource.
pub struct LowerLayerPlugin;

impl Plugin for LowerLayerPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(
            SimStep,
            solve_position_mpc.in_set(PositionControlSystems::Solve),
        )
        .add_systems(
            SimStep,
            solve_attitude_mpc.in_set(SimSystems::AttitudeControl),
        );
    }
}
