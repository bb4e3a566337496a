//! The collision monitor and run metrics (read-only on the simulation state).

use bevy_ecs::prelude::*;

use crate::components::{Formation, MemberOf, Quadrotor, RigidBody, Slot, VehicleId};
use crate::resources::{
    CollisionConfig, CollisionStarted, ContactMetrics, ContactTotals, ContactWith, FlightMetrics,
    LastAttitudeTick, MONITOR_RANGE_M, ObstacleList, Separation, SimClock, SwarmIndex,
};

/// Extra acceleration allowed for in the closing bound [m/s²]: covers the change of a wind
/// disturbance within one attitude period and rounding.
const ACCEL_MARGIN_MPS2: f64 = 1.0;

/// The largest acceleration any vehicle can have until the next attitude tick [m/s²]: full
/// thrust over its mass plus gravity (a vehicle thrusting down-wards at full tilt cannot
/// exceed it), plus twice the largest disturbance now or so far in the run.
pub fn max_acceleration_mps2<'a>(
    vehicles: impl Iterator<Item = (&'a crate::mpc::quadrotor::Airframe, f64)>,
    peak_disturbance_mps2: f64,
) -> f64 {
    let (mut thrust, mut disturbance) = (0.0f64, peak_disturbance_mps2);
    for (frame, d) in vehicles {
        thrust = thrust.max(frame.max_thrust_n() / frame.mass_kg);
        disturbance = disturbance.max(d);
    }
    thrust + crate::mpc::quadrotor::GRAVITY + 2.0 * disturbance + ACCEL_MARGIN_MPS2
}

/// Indexes every live vehicle's id and position for this tick's monitor systems.
pub fn index_positions(
    mut index: ResMut<SwarmIndex>,
    vehicles: Query<(&VehicleId, &RigidBody), (With<Quadrotor>, Without<crate::components::Lost>)>,
) {
    let m = &mut *index;
    // The usual tick: the same vehicles as on the last, in the same order; only the points
    // move, and the ids and their index stay.
    if vehicles.iter().len() == m.ids.len() && m.points.len() == m.ids.len() {
        let mut same = true;
        for ((id, b), (known, point)) in vehicles.iter().zip(m.ids.iter().zip(&mut m.points)) {
            if id.0 != *known {
                same = false;
                break;
            }
            *point = b.0.position;
        }
        if same {
            return;
        }
    }
    m.ids.clear();
    m.ids.extend(vehicles.iter().map(|(id, _)| id.0));
    let max_id = m.ids.iter().max().map_or(0, |i| *i as usize + 1);
    m.index_of.clear();
    m.index_of.resize(max_id, u32::MAX);
    for (k, id) in m.ids.iter().enumerate() {
        m.index_of[*id as usize] = k as u32;
    }
    m.points.clear();
    m.points.extend(vehicles.iter().map(|(_, b)| b.0.position));
}

/// Vehicle-vehicle (centre distance < 2 body radii) and vehicle-obstacle (distance to the
/// surface < body radius) contacts, counted on entry. Runs every base tick so no contact is
/// missed: vehicle pairs are checked among the candidates `measure_separation` found at the
/// last attitude tick (every pair that can close to contact before the next one), or, when
/// there are none valid (first ticks, the swarm changed, extreme speeds, or
/// `exhaustive_contacts`), on a grid of contact-distance cells over every vehicle.
pub fn detect_collisions(
    config: Res<CollisionConfig>,
    obstacles: Res<ObstacleList>,
    index: Res<SwarmIndex>,
    last: Res<LastAttitudeTick>,
    clock: Res<SimClock>,
    mut metrics: ResMut<ContactMetrics>,
    mut started: MessageWriter<CollisionStarted>,
    mut touching: Local<Vec<(u32, u32)>>,
) {
    let time_s = clock.integrated_time_s();
    let m = &mut *metrics;
    let SwarmIndex { ids, points, .. } = &*index;
    let contact = 2.0 * config.body_radius_m;
    touching.clear();
    let ContactMetrics {
        grid,
        min_contact_distance_m,
        ..
    } = m;
    let mut visit = |i: usize, j: usize, d: f64| {
        if d <= contact {
            *min_contact_distance_m = min_contact_distance_m.min(d);
        }
        if d < contact {
            touching.push((ids[i].min(ids[j]), ids[i].max(ids[j])));
        }
    };
    if !config.exhaustive_contacts && last.candidates_for.as_ref() == Some(ids) {
        for &(i, j) in last.contact_candidates.iter() {
            let (i, j) = (i as usize, j as usize);
            visit(i, j, (points[i] - points[j]).length());
        }
    } else {
        grid.rebuild(points.iter().copied(), contact);
        grid.for_each_pair(contact, visit);
    }
    let began = new_contacts(&mut touching, &mut m.touching_pairs);
    started.write_batch(began.into_iter().map(|(a, b)| CollisionStarted {
        time_s,
        vehicle: a,
        with: ContactWith::Vehicle(b),
    }));

    obstacle_contacts(
        &index,
        &obstacles.0,
        &last,
        config.body_radius_m,
        m,
        &mut touching,
    );
    let began = new_contacts(&mut touching, &mut m.touching_obstacles);
    started.write_batch(began.into_iter().map(|(v, k)| CollisionStarted {
        time_s,
        vehicle: v,
        with: ContactWith::Obstacle(k),
    }));
}

/// Counts the contacts that began this tick into the [`ContactTotals`].
pub fn count_contacts(
    mut started: MessageReader<CollisionStarted>,
    mut totals: ResMut<ContactTotals>,
) {
    for c in started.read() {
        match c.with {
            ContactWith::Vehicle(_) => totals.vehicle_contacts += 1,
            ContactWith::Obstacle(_) => totals.obstacle_contacts += 1,
        }
    }
}

/// This tick's vehicle-obstacle contacts into `touching` (vehicle id, obstacle index), and
/// the closest clearance. Obstacles near each vehicle as of the last attitude tick are the
/// candidates: in 5 ticks a vehicle moves centimetres, far less than the 6 m margin, so no
/// contact can be missed.
fn obstacle_contacts(
    index: &SwarmIndex,
    obstacles: &[crate::mpc::planner::SphereObstacle],
    last: &LastAttitudeTick,
    body_radius_m: f64,
    m: &mut ContactMetrics,
    touching: &mut Vec<(u32, u32)>,
) {
    touching.clear();
    let SwarmIndex { ids, points, .. } = index;
    let n = points.len();
    // Before the first attitude tick (or after the swarm changed) every obstacle is a
    // candidate; that list is not materialised (n × obstacles entries).
    let near_ready = last.near_offsets.len() == n + 1;
    let every: Vec<u32> = if near_ready {
        Vec::new()
    } else {
        (0..u32::try_from(obstacles.len()).unwrap_or(u32::MAX)).collect()
    };
    for (i, p) in points.iter().enumerate() {
        let candidates = if near_ready {
            &last.near_obstacles[last.near_offsets[i] as usize..last.near_offsets[i + 1] as usize]
        } else {
            &every[..]
        };
        for &k in candidates {
            let o = &obstacles[k as usize];
            let clearance = (*p - o.center).length() - o.radius;
            if clearance.is_finite() {
                m.min_obstacle_clearance_m = m.min_obstacle_clearance_m.min(clearance);
            }
            if clearance < body_radius_m {
                touching.push((ids[i], k));
            }
        }
    }
}

/// Sorts this tick's contacts, returns the ones that were not in contact on the last check
/// (contacts count on entry), and makes them the new "last check".
fn new_contacts(now: &mut Vec<(u32, u32)>, before: &mut Vec<(u32, u32)>) -> Vec<(u32, u32)> {
    now.sort_unstable();
    let new = now
        .iter()
        .filter(|p| before.binary_search(p).is_err())
        .copied()
        .collect();
    std::mem::swap(before, now);
    new
}

/// The obstacles within the monitor range of each point (CSR: `near_offsets` into
/// `near_obstacles`), for the contact checks until the next attitude tick: from the skin
/// lists (`spatial_skin`), filtered by the exact range.
fn index_near_obstacles(
    m: &mut LastAttitudeTick,
    obstacles: &[crate::mpc::planner::SphereObstacle],
    index: &SwarmIndex,
) {
    let LastAttitudeTick {
        near_obstacles,
        near_offsets,
        obstacle_skin,
        ..
    } = m;
    obstacle_skin.near(
        obstacles,
        &index.ids,
        &index.points,
        MONITOR_RANGE_M,
        (near_offsets, near_obstacles),
    );
}

/// Pair distances up to the monitor range (6 m): the run's minimum and each vehicle's nearest
/// neighbour, at the attitude rate, on the positions `detect_collisions` indexed this tick;
/// and the contact candidates for the ticks until the next attitude tick.
pub fn measure_separation(
    config: Res<CollisionConfig>,
    clock: Res<SimClock>,
    rates: Res<crate::resources::SimRates>,
    obstacles: Res<ObstacleList>,
    index: Res<SwarmIndex>,
    mut separation: ResMut<Separation>,
    mut last: ResMut<LastAttitudeTick>,
    faults: Option<Res<crate::resources::ActiveFaults>>,
    vehicles: Query<
        (
            &RigidBody,
            &crate::components::QuadParams,
            Option<&crate::components::Disturbance>,
        ),
        (With<Quadrotor>, Without<crate::components::Lost>),
    >,
) {
    let (m, sep) = (&mut *last, &mut *separation);
    if obstacles.is_changed() {
        // A user's system changed the obstacles: the cached grid and lists are for others.
        m.obstacle_skin = Default::default();
    }
    index_near_obstacles(m, &obstacles.0, &index);
    sep.nearest_m.clear();
    sep.nearest_m.resize(index.ids.len(), f64::INFINITY);
    // Until the next attitude tick a pair closes by at most twice (v_max + a_max·T)·T; pairs
    // farther than contact + that cannot touch before then. (A small extra margin covers
    // rounding.) When that reach exceeds the monitor range, the contact grid runs every tick.
    let horizon_s = rates.attitude_every as f64 * clock.dt_s;
    let max_speed = vehicles
        .iter()
        .map(|(b, _, _)| b.0.velocity.length())
        .fold(0.0, f64::max);
    let max_accel = max_acceleration_mps2(
        vehicles
            .iter()
            .map(|(_, q, d)| (&q.0, d.map_or(0.0, |d| d.linear_mps2.length()))),
        faults.map_or(0.0, |f| f.max_disturbance_mps2),
    );
    let contact = 2.0 * config.body_radius_m;
    let candidate_reach = contact + 2.0 * (max_speed + max_accel * horizon_s) * horizon_s + 0.05;
    // A non-finite reach (a diverged vehicle) falls back to the exhaustive check every tick.
    let collect = candidate_reach <= MONITOR_RANGE_M;
    let Separation {
        range_pairs,
        nearest_m,
        min_vehicle_distance_m,
    } = sep;
    let contact_candidates = &mut m.contact_candidates;
    contact_candidates.clear();
    // The minima and each vehicle's nearest are the same in any order; the candidates are
    // a set (`detect_collisions` sorts what it finds).
    let (ids, points) = (&index.ids, &index.points);
    range_pairs.for_each_pair(ids, points, MONITOR_RANGE_M, |i, j, d| {
        *min_vehicle_distance_m = min_vehicle_distance_m.min(d);
        nearest_m[i] = nearest_m[i].min(d);
        nearest_m[j] = nearest_m[j].min(d);
        if collect && d < candidate_reach {
            contact_candidates.push((i as u32, j as u32));
        }
    });
    m.candidates_for = collect.then(|| index.ids.clone());
}

/// Whether point `k` (at `p`) is within the danger distance of an obstacle (among those near
/// it at the last attitude tick) or of its nearest vehicle.
fn in_danger_zone(
    p: glam::DVec3,
    k: usize,
    last: &LastAttitudeTick,
    separation: &Separation,
    obstacles: &[crate::mpc::planner::SphereObstacle],
    config: &CollisionConfig,
) -> bool {
    let near_obstacle = last
        .near_offsets
        .get(k..k + 2)
        .map(|r| &last.near_obstacles[r[0] as usize..r[1] as usize])
        .unwrap_or(&[])
        .iter()
        .any(|&o| {
            let o = &obstacles[o as usize];
            (p - o.center).length() - o.radius < config.obstacle_danger_m
        });
    let near_vehicle = separation
        .nearest_m
        .get(k)
        .is_some_and(|d| *d < config.vehicle_danger_m);
    near_obstacle || near_vehicle
}

/// Formation error (overall and in free flight), tilt, non-finite states and goal arrival.
pub fn sample_flight_metrics(
    clock: Res<SimClock>,
    config: Res<CollisionConfig>,
    obstacles: Res<ObstacleList>,
    index: Res<SwarmIndex>,
    separation: Res<Separation>,
    last: Res<LastAttitudeTick>,
    mut metrics: ResMut<FlightMetrics>,
    formations: Query<(Entity, &Formation)>,
    vehicles: Query<(&VehicleId, &RigidBody, &MemberOf, &Slot), With<Quadrotor>>,
    mut in_danger: Local<Vec<(Entity, bool)>>,
) {
    let m = &mut *metrics;
    in_danger.clear();
    in_danger.extend(formations.iter().map(|(e, _)| (e, false)));
    in_danger.sort_unstable_by_key(|x| x.0);
    // `nearest_m` comes from `measure_separation`, which runs just before (same tick, same
    // positions).
    for (id, body, member, _) in vehicles.iter() {
        let s = &body.0;
        if !s.is_finite() {
            m.nonfinite_states += 1;
            continue;
        }
        // A vehicle whose tilt cannot beat the largest so far needs no trigonometry.
        if s.tilt_bound_rad().is_none_or(|b| b >= m.max_tilt_rad) {
            m.max_tilt_rad = m.max_tilt_rad.max(s.tilt_rad());
        }
        // A vehicle the index does not hold (lost) is near nothing.
        let Some(k) = index.point_of(id.0) else {
            continue;
        };
        if in_danger_zone(s.position, k, &last, &separation, &obstacles.0, &config)
            && let Ok(k) = in_danger.binary_search_by_key(&member.formation, |x| x.0)
        {
            in_danger[k].1 = true;
        }
    }
    // Every formation needs a surviving leader at its goal: a formation lost entirely never
    // arrives, and no vehicles at all is not an arrival.
    let mut leaders_home = 0usize;
    let (mut flying, mut at_goal) = (0usize, 0usize);
    for (_, body, member, slot) in vehicles.iter() {
        let Ok((_, f)) = formations.get(member.formation) else {
            continue;
        };
        if let Some(offset) = f.offsets.get(slot.0) {
            flying += 1;
            let err = (body.0.position - (f.path.goal() + *offset)).length();
            at_goal += usize::from(err <= crate::summary::GOAL_TOLERANCE_M);
        }
        if slot.0 == 0 {
            leaders_home += usize::from((body.0.position - f.path.goal()).length() < 0.1);
            continue;
        }
        let Ok((_, leader, _, _)) = vehicles.get(f.leader) else {
            continue;
        };
        let e = (body.0.position - (leader.0.position + f.offsets[slot.0])).length();
        if !e.is_finite() {
            continue;
        }
        let danger = in_danger
            .binary_search_by_key(&member.formation, |x| x.0)
            .map(|k| in_danger[k].1)
            .unwrap_or(false);
        m.add_formation_error(e, !danger);
    }
    if flying > 0 && at_goal == flying && m.all_at_goal_s.is_none() {
        m.all_at_goal_s = Some(clock.integrated_time_s());
    }
    let all_leaders_home = leaders_home > 0 && leaders_home == formations.iter().count();
    if all_leaders_home && m.time_to_goal_s.is_none() {
        // The state measured here is the one after this tick's integration.
        m.time_to_goal_s = Some(clock.integrated_time_s());
    }
}

#[cfg(test)]
mod tests {
    use crate::mpc::quadrotor::{Airframe, GRAVITY};

    /// The closing bound follows the airframe: a light, strong vehicle (thrust-to-weight 41)
    /// can accelerate at ~400 m/s², far above the 10 g the monitor used to assume.
    #[test]
    fn the_contact_bound_covers_a_light_airframe_and_the_wind() {
        let light = Airframe {
            mass_kg: 0.036,
            ..Airframe::default()
        };
        let thrust = light.max_thrust_n() / light.mass_kg;
        assert!(thrust > 300.0, "{thrust}");
        let a = super::max_acceleration_mps2([(&light, 0.0)].into_iter(), 0.0);
        assert!(a >= thrust + GRAVITY && a > 100.0, "{a}");
        // A disturbance now or earlier in the run widens it.
        let d = Airframe::default();
        let calm = super::max_acceleration_mps2([(&d, 0.0)].into_iter(), 0.0);
        assert!(super::max_acceleration_mps2([(&d, 3.0)].into_iter(), 0.0) >= calm + 6.0);
        assert!(super::max_acceleration_mps2([(&d, 0.0)].into_iter(), 3.0) >= calm + 6.0);
    }
}
