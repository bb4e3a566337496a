//! Applying scheduled faults, leader failover, wind, and solver-failure injection.

use bevy_ecs::prelude::*;

use crate::components::{
    Disturbance, Formation, FormationMembers, Lost, MemberOf, Plan, PlannerState, QuadParams,
    Quadrotor, RigidBody, RotorLimits, Slot, Turbulence, VehicleId,
};
use crate::faults::{Fault, normals, wind_acceleration};
use crate::resources::{ActiveFaults, FaultSchedule, SimClock, SwarmEvent, SwarmEventKind};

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

/// Leader failover: a formation whose leader is lost makes its lowest remaining slot the
/// leader on the same tick. Slots are re-based on the new leader so the shape is kept with one
/// vehicle fewer, and the reference path moves with it (every survivor keeps its goal).
pub fn elect_leaders(
    clock: Res<SimClock>,
    mut log: MessageWriter<SwarmEvent>,
    mut formations: Query<(&mut Formation, Option<&FormationMembers>)>,
    mut members: Query<(&VehicleId, &mut Slot), Without<Lost>>,
) {
    for (mut f, roster) in formations.iter_mut() {
        if members.get(f.leader).is_ok() {
            continue;
        }
        // The surviving member with the lowest slot (a lost vehicle has left the roster).
        let next = roster
            .map_or(&[][..], FormationMembers::vehicles)
            .iter()
            .filter_map(|&e| members.get(e).ok().map(|(id, s)| (e, id.0, s.0)))
            .min_by_key(|m| m.2);
        let Some((e, id, slot)) = next else {
            if f.reforming_since.is_none() {
                let kind = SwarmEventKind::FormationLost { formation: f.index };
                log.write(event(&clock, kind));
                f.reforming_since = Some(f64::INFINITY);
            }
            continue;
        };
        let shift = f.offsets[slot];
        for o in &mut f.offsets {
            *o -= shift;
        }
        // The new leader moves to slot 0 (offset zero); its old slot stays empty.
        f.offsets[0] = glam::DVec3::ZERO;
        f.path = f.path.shifted(shift);
        f.leader = e;
        f.leader_id = id;
        f.reforming_since = Some(clock.time_s());
        if let Ok((_, mut s)) = members.get_mut(e) {
            s.0 = 0;
        }
        let kind = SwarmEventKind::LeaderChanged {
            formation: f.index,
            vehicle: id,
            slot,
        };
        log.write(event(&clock, kind));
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

/// Logs when a formation that lost its leader is back in shape: every follower within
/// 0.25 m of its slot.
pub fn track_reformation(
    clock: Res<SimClock>,
    mut log: MessageWriter<SwarmEvent>,
    mut formations: Query<(&mut Formation, Option<&FormationMembers>)>,
    members: Query<(&RigidBody, &Slot), Without<Lost>>,
) {
    for (mut f, roster) in formations.iter_mut() {
        let Some(since) = f.reforming_since.filter(|s| s.is_finite()) else {
            continue;
        };
        let Ok((leader, _)) = members.get(f.leader) else {
            continue;
        };
        let worst = roster
            .map_or(&[][..], FormationMembers::vehicles)
            .iter()
            .filter_map(|&e| members.get(e).ok())
            .filter(|(_, s)| s.0 != 0)
            .map(|(b, s)| (b.0.position - (leader.0.position + f.offsets[s.0])).length())
            .fold(0.0, f64::max);
        if worst < 0.25 {
            let kind = SwarmEventKind::Reformed {
                formation: f.index,
                after_s: clock.time_s() - since,
            };
            log.write(event(&clock, kind));
            f.reforming_since = None;
        }
    }
}
