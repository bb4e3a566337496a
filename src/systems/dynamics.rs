//! Actuators and rigid-body integration.

use bevy_ecs::prelude::*;

use crate::components::{
    Disturbance, QuadParams, RigidBody, RotorCommand, RotorLimits, RotorSpeeds,
};
use crate::mpc::plant_batch::{LANES, PlantCoeffs, PlantInput, rk4_step_four};
use crate::mpc::quadrotor::{QuadState, actuation_from_rotor_speeds, rotor_speeds_from_commands};
use crate::resources::{Parallelism, SimClock};

/// Inverse rotor map with clamping (spec §1.2): commanded U1..U4 → rotor speeds → the
/// actuation the rotors really produce (U recomputed, Ωr derived). A vehicle whose command,
/// limits, airframe and rotor speeds nobody has written since this system's last run keeps
/// its rotor speeds, which are then what the map would give again (the command changes on
/// attitude ticks only).
pub fn map_rotor_commands(
    par: Res<Parallelism>,
    mut vehicles: Query<(
        Ref<QuadParams>,
        Ref<RotorCommand>,
        Ref<RotorLimits>,
        Mut<RotorSpeeds>,
    )>,
) {
    super::for_each_vehicle!(vehicles, par.cheap_min, |(
        params,
        cmd,
        limits,
        mut speeds,
    )| {
        let touched =
            params.is_changed() || cmd.is_changed() || limits.is_changed() || speeds.is_changed();
        if !touched {
            return;
        }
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

type PlantQuery<'w, 's> = Query<
    'w,
    's,
    (
        &'static QuadParams,
        &'static RotorSpeeds,
        &'static Disturbance,
        &'static mut RigidBody,
    ),
>;

/// One RK4 step of the nonlinear plant per vehicle, inputs held over the step, batched over
/// [`LANES`] vehicles at a time: on one thread, or (large swarms) each thread of the vehicle
/// pool on its own part; both give the same bits.
pub fn integrate_rigid_bodies(
    clock: Res<SimClock>,
    par: Res<Parallelism>,
    mut vehicles: PlantQuery,
) {
    let h = clock.dt_s;
    if vehicles.iter().len() >= par.cheap_min {
        super::for_each_part(&mut vehicles, |items| step_part(items, h));
    } else {
        step_part(vehicles.iter_mut(), h);
    }
}

/// One thread's part of the plant step, four vehicles at a time: each batch's inputs are
/// written straight into its slots, stepped, and the states written back to the bodies (no
/// buffer of the part's inputs, which cost a copy of 256 bytes a vehicle per step).
fn step_part<'a>(
    items: impl Iterator<
        Item = (
            &'a QuadParams,
            &'a RotorSpeeds,
            &'a Disturbance,
            Mut<'a, RigidBody>,
        ),
    >,
    h: f64,
) {
    let mut inputs = [PlantInput::ZERO; LANES];
    let mut bodies: [Option<Mut<'a, RigidBody>>; LANES] = std::array::from_fn(|_| None);
    // The batches' next states, reused: each batch writes and reads only its own entries.
    let mut next = [QuadState::default(); LANES];
    let mut len = 0;
    for (p, speeds, dist, body) in items {
        let c = PlantCoeffs::of(&p.0);
        let (lin, ang) = (dist.linear_mps2, dist.angular_radps2);
        inputs[len].set(&body.0, &speeds.actuation, lin, ang, &c);
        bodies[len] = Some(body);
        len += 1;
        if len == LANES {
            step_batch(&inputs, &mut bodies, h, &mut next);
            len = 0;
        }
    }
    step_batch(&inputs[..len], &mut bodies[..len], h, &mut next);
}

/// Steps the vehicles of one batch (none: nothing) through `next` and writes their states
/// back.
fn step_batch(
    inputs: &[PlantInput],
    bodies: &mut [Option<Mut<'_, RigidBody>>],
    h: f64,
    next: &mut [QuadState; LANES],
) {
    if inputs.is_empty() {
        return;
    }
    rk4_step_four(inputs, h, next);
    for (body, state) in bodies.iter_mut().zip(next.iter()) {
        if let Some(mut b) = body.take() {
            b.0 = *state;
        }
    }
}
