//! Applying scheduled faults, leader failover, wind, and solver-failure injection.

use bevy_ecs::prelude::*;

use crate::components::{
    Disturbance, Lost, MemberOf, Plan, PlannerState, QuadParams, Quadrotor, RigidBody, RotorLimits,
    Turbulence, VehicleId,
};
use crate::faults::{Fault, normals, wind_acceleration};
use crate::resources::{
    ActiveFaults, FaultSchedule, FaultsInPlay, SimClock, SwarmEvent, SwarmEventKind,
};

fn event(clock: &SimClock, kind: SwarmEventKind) -> SwarmEvent {
    SwarmEvent {
        time_s: clock.time_s(),
        kind,
    }
}

/// Applies every fault whose tick has come: losses and motor failures on their vehicle, comm,
/// wind and solver-failure conditions into [`ActiveFaults`]; a [`SwarmEvent`] for each.
pub fn apply_faults(
    mut commands: Commands,
    clock: Res<SimClock>,
    mut schedule: ResMut<FaultSchedule>,
    mut active: ResMut<ActiveFaults>,
    mut log: MessageWriter<SwarmEvent>,
    mut vehicles: Query<(Entity, &VehicleId, &QuadParams, &mut RotorLimits), With<Quadrotor>>,
) {
    while let Some(fault) = schedule
        .faults
        .get(schedule.next)
        .filter(|f| f.tick() <= clock.tick)
        .cloned()
    {
        schedule.next += 1;
        match fault {
            Fault::VehicleLoss { vehicle, .. } => {
                if let Some((e, _, _, mut limits)) = vehicles.iter_mut().find(|v| v.1.0 == vehicle)
                {
                    limits.0 = Some([0.0; 4]);
                    commands.entity(e).insert(Lost).remove::<(MemberOf, Plan)>();
                    log.write(event(&clock, SwarmEventKind::VehicleLost { vehicle }));
                }
            }
            Fault::MotorFailure {
                vehicle,
                rotor,
                fraction,
                ..
            } => {
                if let Some((_, _, params, mut limits)) =
                    vehicles.iter_mut().find(|v| v.1.0 == vehicle)
                {
                    let mut l = limits.0.unwrap_or([params.0.rotor_speed_max_radps; 4]);
                    l[rotor] = params.0.rotor_speed_max_radps * fraction;
                    limits.0 = Some(l);
                    let kind = SwarmEventKind::MotorFailure {
                        vehicle,
                        rotor,
                        fraction,
                    };
                    log.write(event(&clock, kind));
                }
            }
            Fault::Comm { link, .. } => {
                active.link = Some(link);
                log.write(event(&clock, SwarmEventKind::CommDegraded { link }));
            }
            Fault::Wind { tick, wind } => {
                active.winds.push((tick, wind));
                log.write(event(&clock, SwarmEventKind::WindStarted { wind }));
            }
            Fault::SolverFailure {
                tick,
                until,
                vehicle,
            } => {
                active.solver_failures.push((tick, until, vehicle));
                let ticks = until.saturating_sub(tick);
                log.write(event(
                    &clock,
                    SwarmEventKind::SolverFailure { vehicle, ticks },
                ));
            }
        }
    }
}

/// Marks the planner solvers of the vehicles inside a solver-failure window.
pub fn inject_solver_failures(
    clock: Res<SimClock>,
    active: Res<ActiveFaults>,
    mut solvers: Query<(&VehicleId, &mut PlannerState)>,
) {
    if active.solver_failures.is_empty() {
        return;
    }
    for (id, mut s) in solvers.iter_mut() {
        let fail = active.solver_failures.iter().any(|(from, until, v)| {
            (*from..*until).contains(&clock.tick) && v.is_none_or(|v| v == id.0)
        });
        if s.0.inject_failure != fail {
            s.0.inject_failure = fail;
        }
    }
}

/// Wind as the plant's additive disturbance: drag towards the local air velocity (mean, gusts
/// and per-vehicle seeded turbulence), every tick.
pub fn apply_wind(
    clock: Res<SimClock>,
    mut active: ResMut<ActiveFaults>,
    mut vehicles: Query<(&VehicleId, &RigidBody, &mut Disturbance, &mut Turbulence)>,
) {
    if active.winds.is_empty() {
        return;
    }
    let seed = active.seed;
    let mut peak: f64 = 0.0;
    for (id, body, mut dist, mut turb) in vehicles.iter_mut() {
        let p = body.0.position;
        let mut air = glam::DVec3::ZERO;
        let mut covered = None;
        for (start, w) in &active.winds {
            if w.covers(p) {
                air += w.mean_and_gust(clock.tick.saturating_sub(*start) as f64 * clock.dt_s);
                covered.get_or_insert(*w);
            }
        }
        if let Some(w) = covered {
            turb.0 = w.turbulence_step(turb.0, normals(seed, id.0 as u64, clock.tick), clock.dt_s);
            air += turb.0;
            dist.linear_mps2 = wind_acceleration(air, body.0.velocity);
        } else {
            dist.linear_mps2 = glam::DVec3::ZERO;
        }
        peak = peak.max(dist.linear_mps2.length());
    }
    active.max_disturbance_mps2 = active.max_disturbance_mps2.max(peak);
}

/// Puts the fault systems in play once any vehicle is marked [`Lost`], by a fault or by
/// anyone's system (an observer).
pub fn mark_faults_in_play(_lost: On<Add<Lost>>, mut in_play: ResMut<FaultsInPlay>) {
    if !in_play.0 {
        in_play.0 = true;
    }
}

/// A lost vehicle that reaches the ground stays there.
pub fn ground_lost_vehicles(mut lost: Query<&mut RigidBody, With<Lost>>) {
    for mut body in lost.iter_mut() {
        if body.0.position.z <= 0.0 {
            body.0.position.z = 0.0;
            body.0.velocity = glam::DVec3::ZERO;
            body.0.rates = glam::DVec3::ZERO;
        }
    }
}
