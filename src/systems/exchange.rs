//! The plan exchange (spec §3.10): a Jacobi scheme, so what a vehicle reads never depends on
//! iteration order or thread count.

use bevy_ecs::prelude::*;

use crate::components::{Plan, Quadrotor, RigidBody, VehicleId};
use crate::mpc::planner::{BoardEntry, shift_plan};
use crate::resources::{PlanExchange, PlannerConfig};

/// Copies every vehicle's last published plan, shifted one planner step, onto the board, in
/// vehicle-id order, and rebuilds the neighbour grid over the measured positions.
pub fn publish_plan_board(
    config: Res<PlannerConfig>,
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
        ex.index_of[*id as usize] = k as u32;
    }
    let cell = params.neighbour_range_m();
    let PlanExchange { board, grid, .. } = ex;
    grid.rebuild(board.entries.iter().map(|e| e.position), cell);
}
