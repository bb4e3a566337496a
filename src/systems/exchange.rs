//! The plan exchange (spec §3.10): a Jacobi scheme, so what a vehicle reads never depends on
//! iteration order or thread count.

use bevy_ecs::prelude::*;

use crate::components::{Plan, Quadrotor, RigidBody, VehicleId};
use crate::mpc::planner::{BoardEntry, shift_plan};
use crate::resources::{ActiveFaults, HISTORY_LEN, PlanExchange, PlannerConfig, Published};

/// Copies every vehicle's last published plan, shifted one planner step, onto the board, in
/// vehicle-id order, and rebuilds the neighbour grid over the measured positions.
pub fn publish_plan_board(
    config: Res<PlannerConfig>,
    active: Res<ActiveFaults>,
    mut exchange: ResMut<PlanExchange>,
    vehicles: Query<(Entity, &VehicleId, &RigidBody, &Plan), With<Quadrotor>>,
    mut order: Local<Vec<(u32, Entity)>>,
) {
    let params = &config.0;
    order.clear();
    order.extend(vehicles.iter().map(|(e, id, _, _)| (id.0, e)));
    order.sort_unstable();
    let ex = &mut *exchange;
    ex.board
        .entries
        .resize_with(order.len(), BoardEntry::default);
    ex.entities.clear();
    ex.ids.clear();
    let max_id = order.last().map_or(0, |o| o.0 as usize + 1);
    ex.index_of.clear();
    ex.index_of.resize(max_id, u32::MAX);
    for (k, (id, e)) in order.iter().enumerate() {
        let (_, _, body, plan) = vehicles.get(*e).expect("listed above");
        let entry = &mut ex.board.entries[k];
        entry.position = body.0.position;
        let end_v = plan.velocities.last().copied().unwrap_or_default();
        shift_plan(
            &plan.positions,
            end_v,
            params.dt_s,
            body.0.position,
            &mut entry.plan,
            params.horizon,
        );
        ex.entities.push(*e);
        ex.ids.push(*id);
        ex.index_of[*id as usize] = k as u32;
    }
    // History for delayed and lossy links (only kept once a comm fault is active).
    if active.link.is_some() {
        let max_id = order.last().map_or(0, |o| o.0 as usize + 1);
        if ex.history.len() < max_id {
            ex.history.resize_with(max_id, Default::default);
        }
        for (id, e) in order.iter() {
            let (_, _, _, plan) = vehicles.get(*e).expect("listed above");
            let Some(tick) = plan.tick else { continue };
            let h = &mut ex.history[*id as usize];
            if h.back().is_some_and(|p| p.tick == tick) {
                continue;
            }
            let mut entry = if h.len() >= HISTORY_LEN {
                h.pop_front().unwrap_or_default()
            } else {
                Published::default()
            };
            entry.tick = tick;
            entry.positions.clear();
            entry.positions.extend_from_slice(&plan.positions);
            entry.end_velocity = plan.velocities.last().copied().unwrap_or_default();
            h.push_back(entry);
        }
    }
    let cell = params.neighbour_range_m();
    let PlanExchange { board, grid, .. } = ex;
    grid.rebuild(board.entries.iter().map(|e| e.position), cell);
}
