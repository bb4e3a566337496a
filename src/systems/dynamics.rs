//! Actuators and rigid-body integration.

use bevy_ecs::prelude::*;

use crate::components::{
    Disturbance, QuadParams, RigidBody, RotorCommand, RotorLimits, RotorSpeeds,
};
use crate::mpc::plant_batch::{PlantCoeffs, PlantInput, rk4_step_batch};
use crate::mpc::quadrotor::{
    QuadState, actuation_from_rotor_speeds, rk4_step, rotor_speeds_from_commands,
};
use crate::resources::{Parallelism, SimClock};

/// Inverse rotor map with clamping (spec §1.2): commanded U1..U4 → rotor speeds → the
/// actuation the rotors really produce (U recomputed, Ωr derived).
pub fn map_rotor_commands(
    par: Res<Parallelism>,
    mut vehicles: Query<(&QuadParams, &RotorCommand, &RotorLimits, &mut RotorSpeeds)>,
) {
    super::for_each_vehicle!(vehicles, par.cheap_min, |(
        params,
        cmd,
        limits,
        mut speeds,
    )| {
        let mut omega =
            rotor_speeds_from_commands(&params.0, cmd.u1_n, cmd.u2_n, cmd.u3_n, cmd.u4_nm);
        if let Some(max) = limits.0 {
            for (w, m) in omega.iter_mut().zip(max) {
                *w = w.min(m);
            }
        }
        speeds.omega_radps = omega;
        speeds.actuation = actuation_from_rotor_speeds(&params.0, omega);
    });
}

/// Per-thread buffers of the batched plant step.
#[derive(Default)]
pub struct PlantScratch {
    inputs: Vec<PlantInput>,
    states: Vec<QuadState>,
}

/// One RK4 step of the nonlinear plant per vehicle, inputs held over the step: batched over
/// [`crate::mpc::plant_batch::LANES`] vehicles at a time on one thread, or one vehicle per
/// task in parallel for large swarms; both give the same bits.
pub fn integrate_rigid_bodies(
    clock: Res<SimClock>,
    par: Res<Parallelism>,
    mut vehicles: Query<(&QuadParams, &RotorSpeeds, &Disturbance, &mut RigidBody)>,
    mut scratch: Local<PlantScratch>,
) {
    let h = clock.dt_s;
    if vehicles.iter().len() >= par.cheap_min {
        vehicles
            .par_iter_mut()
            .for_each(|(params, speeds, dist, mut body)| {
                let (p, u, d) = (&params.0, &speeds.actuation, dist);
                body.0 = rk4_step(p, &body.0, u, d.linear_mps2, d.angular_radps2, h);
            });
        return;
    }
    let PlantScratch { inputs, states } = &mut *scratch;
    inputs.clear();
    inputs.extend(vehicles.iter().map(|(params, speeds, dist, body)| {
        let (u, c) = (&speeds.actuation, &PlantCoeffs::of(&params.0));
        PlantInput::new(&body.0, u, dist.linear_mps2, dist.angular_radps2, c)
    }));
    rk4_step_batch(inputs, h, states);
    // Same query, same order: nothing was spawned or removed in between.
    for ((_, _, _, mut body), next) in vehicles.iter_mut().zip(states.iter()) {
        body.0 = *next;
    }
}
