//! Actuators and rigid-body integration.

use bevy_ecs::prelude::*;

use crate::components::{
    Disturbance, QuadParams, RigidBody, RotorCommand, RotorLimits, RotorSpeeds,
};
use crate::mpc::plant_batch::{PlantCoeffs, PlantInput, rk4_step_batch};
use crate::mpc::quadrotor::{QuadState, actuation_from_rotor_speeds, rotor_speeds_from_commands};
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

thread_local! {
    /// Each pool thread's buffers for its part of the vehicles.
    static PART_SCRATCH: std::cell::RefCell<PlantScratch> = Default::default();
}

/// One RK4 step of the nonlinear plant per vehicle, inputs held over the step, batched over
/// [`crate::mpc::plant_batch::LANES`] vehicles at a time: on one thread, or (large swarms)
/// each thread of the vehicle pool on its own part; both give the same bits.
pub fn integrate_rigid_bodies(
    clock: Res<SimClock>,
    par: Res<Parallelism>,
    mut vehicles: PlantQuery,
    mut scratch: Local<PlantScratch>,
) {
    let h = clock.dt_s;
    if vehicles.iter().len() >= par.cheap_min {
        super::for_each_part(&mut vehicles, |items| {
            PART_SCRATCH.with_borrow_mut(|s| step_part(items, h, s));
        });
        return;
    }
    let PlantScratch { inputs, states } = &mut *scratch;
    inputs.clear();
    inputs.extend(
        vehicles
            .iter()
            .map(|(p, speeds, dist, body)| plant_input(p, speeds, dist, body)),
    );
    rk4_step_batch(inputs, h, states);
    // Same query, same order: nothing was spawned or removed in between.
    for ((_, _, _, mut body), next) in vehicles.iter_mut().zip(states.iter()) {
        body.0 = *next;
    }
}

fn plant_input(
    p: &QuadParams,
    speeds: &RotorSpeeds,
    dist: &Disturbance,
    body: &RigidBody,
) -> PlantInput {
    let (u, c) = (&speeds.actuation, &PlantCoeffs::of(&p.0));
    PlantInput::new(&body.0, u, dist.linear_mps2, dist.angular_radps2, c)
}

/// One thread's part of the plant step: gather, step, write back.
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
    s: &mut PlantScratch,
) {
    let PlantScratch { inputs, states } = s;
    inputs.clear();
    let mut bodies = Vec::with_capacity(items.size_hint().0);
    inputs.extend(items.map(|(p, speeds, dist, body)| {
        let input = plant_input(p, speeds, dist, &body);
        bodies.push(body);
        input
    }));
    rk4_step_batch(inputs, h, states);
    for (mut body, next) in bodies.into_iter().zip(states.iter()) {
        body.0 = *next;
    }
}
