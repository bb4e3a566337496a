//! Actuators and rigid-body integration.

use bevy_ecs::prelude::*;

use crate::components::{
    Disturbance, QuadParams, RigidBody, RotorCommand, RotorLimits, RotorSpeeds,
};
use crate::mpc::quadrotor::{actuation_from_rotor_speeds, rk4_step, rotor_speeds_from_commands};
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

/// One RK4 step of the nonlinear plant per vehicle, inputs held over the step.
pub fn integrate_rigid_bodies(
    clock: Res<SimClock>,
    par: Res<Parallelism>,
    mut vehicles: Query<(&QuadParams, &RotorSpeeds, &Disturbance, &mut RigidBody)>,
) {
    let h = clock.dt_s;
    super::for_each_vehicle!(vehicles, par.cheap_min, |(
        params,
        speeds,
        dist,
        mut body,
    )| {
        let next = rk4_step(
            &params.0,
            &body.0,
            &speeds.actuation,
            dist.linear_mps2,
            dist.angular_radps2,
            h,
        );
        body.0 = next;
    });
}
