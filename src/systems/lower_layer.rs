//! The lower layer's two MPCs, each over all vehicles in parallel.

use std::time::Instant;

use bevy_ecs::prelude::*;

use crate::components::{
    AttitudeController, AttitudeMpcStats, AttitudeSetpoint, PositionController, PositionMpcStats,
    RigidBody, RotorCommand, TrackingReference,
};
use crate::mpc::lower::{SolvePath, rotational_step, translational_step};
use crate::resources::{LowerLayer, Parallelism};

/// The evaluation's path: a fallback if any loop fell back, else a solved QP if any loop
/// needed one.
fn slowest(paths: &[SolvePath]) -> SolvePath {
    let rank = |p: &SolvePath| match p {
        SolvePath::ClosedForm => 0,
        SolvePath::ActiveSet => 1,
        SolvePath::Clarabel => 2,
        SolvePath::Rescued => 3,
        SolvePath::Fallback => 4,
    };
    paths
        .iter()
        .copied()
        .max_by_key(rank)
        .unwrap_or(SolvePath::ClosedForm)
}

/// Translational MPC (z then xy) → thrust and roll/pitch references.
pub fn solve_position_mpc(
    model: Res<LowerLayer>,
    par: Res<Parallelism>,
    mut vehicles: Query<(
        &RigidBody,
        &TrackingReference,
        &mut PositionController,
        &mut AttitudeSetpoint,
        &mut PositionMpcStats,
    )>,
) {
    let model = &model.0;
    super::for_each_vehicle!(vehicles, par.mpc_min, |(
        body,
        reference,
        mut ctrl,
        mut setpoint,
        mut stats,
    )| {
        let started = Instant::now();
        let (target, paths) = translational_step(model, &mut ctrl.0, &body.0, &reference.0);
        setpoint.0 = target;
        let us = started.elapsed().as_secs_f64() * 1e6;
        let st = &mut stats.0;
        st.record_time(us);
        let path = slowest(&paths);
        st.count_path(path);
        st.count_qps(&paths);
        if path.is_constrained() {
            st.constrained_time_us.record(us);
        }
    });
}

/// Rotational MPC → U2..U4, with U1 passed through from the position MPC.
pub fn solve_attitude_mpc(
    model: Res<LowerLayer>,
    par: Res<Parallelism>,
    mut vehicles: Query<(
        &RigidBody,
        &AttitudeSetpoint,
        &mut AttitudeController,
        &mut RotorCommand,
        &mut AttitudeMpcStats,
    )>,
) {
    let model = &model.0;
    let dt = model.attitude[0].dt_s;
    super::for_each_vehicle!(vehicles, par.mpc_min, |(
        body,
        setpoint,
        mut ctrl,
        mut command,
        mut stats,
    )| {
        let started = Instant::now();
        let (torque, paths) = rotational_step(model, &mut ctrl.0, &body.0, &setpoint.0, dt);
        *command = RotorCommand {
            u1_n: setpoint.0.thrust_n,
            u2_n: torque.u2_n,
            u3_n: torque.u3_n,
            u4_nm: torque.u4_nm,
        };
        let us = started.elapsed().as_secs_f64() * 1e6;
        let st = &mut stats.0;
        st.record_time(us);
        let path = slowest(&paths);
        st.count_path(path);
        st.count_qps(&paths);
        if path.is_constrained() {
            st.constrained_time_us.record(us);
        }
    });
}
