//! The top-layer planner: one QP per vehicle per planner tick, solved in parallel.

use std::time::Instant;

use bevy_ecs::prelude::*;
use glam::DVec3;

use crate::components::{
    Formation, MemberOf, Plan, PlannerState, PlannerStats, PlannerTermCosts, RigidBody, RowKind,
    Slot, VehicleId,
};
use crate::faults::{LinkModel, dropped};
use crate::mpc::planner::{PlanOutcome, PlannerRole, QpBuilder, TermContext};
use crate::resources::{
    ActiveFaults, ObstacleList, PlanExchange, PlannerConfig, PlannerTerms, SimClock, SimRates,
};

/// Scratch buffers of one worker.
#[derive(Default)]
struct Scratch {
    reference: Vec<DVec3>,
    neighbours: Vec<usize>,
    /// Rebuilds one term at a time to price it at the chosen plan.
    pricing: Option<QpBuilder>,
    x: Vec<f64>,
    /// The linearisation the accepted SQP pass was solved about.
    relinearized: Vec<DVec3>,
    /// The next pass's linearisation.
    candidate: Vec<DVec3>,
    neighbour_plans: Vec<DVec3>,
    leader_plan: Vec<DVec3>,
}

/// Builds and solves every vehicle's planner QP from the registered terms, and publishes the
/// resulting plan (accelerations and the eq. 17 prediction).
pub fn plan_trajectories(
    clock: Res<SimClock>,
    config: Res<PlannerConfig>,
    terms: Res<PlannerTerms>,
    exchange: Res<PlanExchange>,
    obstacles: Res<ObstacleList>,
    active: Res<ActiveFaults>,
    rates: Res<SimRates>,
    formations: Query<&Formation>,
    mut vehicles: Query<(
        &VehicleId,
        &RigidBody,
        &MemberOf,
        &Slot,
        &mut PlannerState,
        &mut Plan,
        &mut PlannerStats,
        &mut PlannerTermCosts,
        Option<&mut crate::components::PlanLinkStats>,
        Option<&mut crate::components::PlannerSlack>,
    )>,
) {
    let params = &config.0;
    let n = params.horizon;
    let kinds: Vec<RowKind> = terms.0.iter().map(|t| RowKind::of_term(t.name())).collect();
    let kinds = &kinds;
    let t_k = clock.time_s();
    let range = params.neighbour_range_m();
    vehicles.par_iter_mut().for_each_init(
        Scratch::default,
        |scratch, (id, body, member, slot, mut solver, mut plan, mut stats, mut costs, links, slack)| {
            let started = Instant::now();
            let Some(&me) = exchange
                .index_of
                .get(id.0 as usize)
                .filter(|i| **i != u32::MAX)
            else {
                return;
            };
            let me = me as usize;
            let Ok(formation) = formations.get(member.formation) else {
                return;
            };
            let (p0, v0) = (body.0.position, body.0.velocity);
            let role = match slot.0 {
                0 => PlannerRole::Leader,
                slot => PlannerRole::Follower {
                    offset: formation.offsets[slot],
                },
            };
            scratch.reference.clear();
            if role == PlannerRole::Leader {
                scratch.reference.extend(
                    (1..=n).map(|s| formation.path.sample(t_k + s as f64 * params.dt_s).position),
                );
            }
            let own_plan = &exchange.board.entries[me].plan;
            let leader_k = exchange
                .index_of
                .get(formation.leader_id as usize)
                .copied()
                .filter(|k| *k != u32::MAX);
            exchange.grid.query(p0, range, &mut scratch.neighbours);
            scratch.neighbours.retain(|j| *j != me);
            scratch.neighbour_plans.clear();
            let link = active.link;
            let received = |j: usize, out: &mut Vec<DVec3>| match &link {
                None => {
                    out.extend_from_slice(&exchange.board.entries[j].plan);
                    Some(1)
                }
                Some(l) => receive_plan(
                    &exchange,
                    l,
                    active.seed,
                    clock.tick,
                    rates.planner_every,
                    id.0,
                    j,
                    n,
                    params.dt_s,
                    out,
                ),
            };
            // Links that lose a plan, or are out of range, leave that neighbour unseen.
            let mut kept = 0;
            let mut age_sum = 0u64;
            for idx in 0..scratch.neighbours.len() {
                let j = scratch.neighbours[idx];
                if let Some(age) = received(j, &mut scratch.neighbour_plans) {
                    scratch.neighbours[kept] = j;
                    kept += 1;
                    age_sum += age as u64;
                }
            }
            if let Some(mut l) = links {
                l.received += kept as u64;
                l.missed += (scratch.neighbours.len() - kept) as u64;
                l.age_ticks_sum += age_sum;
            }
            scratch.neighbours.truncate(kept);
            scratch.leader_plan.clear();
            let leader_plan: &[DVec3] = match leader_k {
                Some(k) if k as usize == me => own_plan,
                Some(k) => {
                    if received(k as usize, &mut scratch.leader_plan).is_none() {
                        // No recent plan from the leader: its measured position, held.
                        scratch.leader_plan.clear();
                        scratch.leader_plan.extend(std::iter::repeat_n(
                            exchange.board.entries[k as usize].position,
                            n,
                        ));
                    }
                    &scratch.leader_plan
                }
                None => own_plan,
            };
            let ctx = TermContext {
                me,
                role,
                position: p0,
                velocity: v0,
                reference: &scratch.reference,
                leader_plan,
                linearization: own_plan,
                board: &exchange.board,
                neighbours: &scratch.neighbours,
                neighbour_plans: &scratch.neighbour_plans,
                obstacles: &obstacles.0,
                params,
            };
            let solver = &mut solver.0;
            let (outcome, refined) = solve_with_sqp(
                solver,
                &terms.0,
                &ctx,
                params,
                &mut scratch.candidate,
                &mut scratch.relinearized,
            );
            write_plan(
                &mut plan,
                clock.tick,
                p0,
                v0,
                &solver.accelerations,
                params.dt_s,
                outcome,
            );

            let us = started.elapsed().as_secs_f64() * 1e6;
            let priced_ctx = TermContext {
                linearization: if refined {
                    &scratch.relinearized
                } else {
                    own_plan
                },
                ..ctx
            };
            price_terms(
                &mut scratch.pricing,
                &mut scratch.x,
                &terms.0,
                &priced_ctx,
                solver,
                params,
                &mut costs,
            );
            // Slack of the applied plan (`scratch.x`, set by `price_terms`) per kind of row,
            // and its closest approach to the neighbours' plans.
            plan.slack_m = slack_by_kind(solver.builder().soft_rows(), &scratch.x, kinds);
            if let Some(mut sl) = slack {
                sl.record(&plan.slack_m);
                let closest = closest_planned(&plan.positions, &scratch.neighbour_plans, n);
                sl.min_planned_separation_m = sl.min_planned_separation_m.min(closest);
            }
            let st = &mut stats.0;
            st.record_time(us);
            let counts = solver.counts;
            st.qp_active_set = counts.active_set;
            st.qp_clarabel = counts.clarabel;
            st.qp_rescued = counts.rescued;
            st.active_set_iterations = counts.active_set_iterations;
            match outcome {
                PlanOutcome::ClosedForm => st.closed_form += 1,
                PlanOutcome::Solved => {
                    st.constrained += 1;
                    st.constrained_time_us.record(us);
                }
                PlanOutcome::ShiftedPrevious | PlanOutcome::Brake => {
                    st.constrained += 1;
                    st.failures += 1;
                    st.fallbacks += 1;
                }
            }
        },
    );
}

/// The newest plan of board entry `j` that has reached `receiver` over a delayed, lossy,
/// range-limited link, moved forward to this tick (spec §3.10's shift, applied once per tick of
/// age; beyond its horizon the plan continues at its end velocity), and its age in planner
/// ticks. `None` when nothing usable arrived (out of range, or every recent plan lost or too
/// old).
#[expect(
    clippy::too_many_arguments,
    reason = "a pure function of the link and the board"
)]
fn receive_plan(
    ex: &PlanExchange,
    link: &LinkModel,
    seed: u64,
    now: u64,
    every: u64,
    receiver: u32,
    j: usize,
    n: usize,
    dt: f64,
    out: &mut Vec<DVec3>,
) -> Option<usize> {
    let Some(&sender) = ex.ids.get(j) else {
        return None;
    };
    let me = ex
        .index_of
        .get(receiver as usize)
        .copied()
        .unwrap_or(u32::MAX) as usize;
    if let Some(mine) = ex.board.entries.get(me) {
        if (mine.position - ex.board.entries[j].position).length() > link.range_m {
            return None;
        }
    }
    let history = ex.history.get(sender as usize)?;
    let travel = every * (1 + link.delay_ticks as u64);
    for p in history.iter().rev() {
        if p.tick + travel > now || dropped(seed, p.tick, sender, receiver, link.drop_probability) {
            continue;
        }
        let age = ((now - p.tick.min(now)) / every.max(1)) as usize;
        if age > n || p.positions.len() != n {
            return None;
        }
        for s in 1..=n {
            let k = age + s - 1;
            if k < n {
                out.push(p.positions[k]);
            } else {
                out.push(p.positions[n - 1] + p.end_velocity * (dt * (k + 1 - n) as f64));
            }
        }
        return Some(age);
    }
    None
}

/// Adds every term to the QP, each row tagged with its term's index.
fn add_terms(
    qp: &mut QpBuilder,
    terms: &[Box<dyn crate::mpc::planner::PlannerTerm>],
    ctx: &TermContext<'_>,
) {
    for (k, term) in terms.iter().enumerate() {
        qp.set_tag(k as u16);
        term.add_to(ctx, qp);
    }
}

/// Solves the vehicle's QP, then the optional SQP refinement passes (spec §3.6): re-linearise
/// about the new plan, solve again. A failed pass keeps the last solved one. Returns the
/// outcome and whether a refinement was accepted (then `relinearized` holds the
/// linearisation it was solved about, for pricing).
fn solve_with_sqp(
    solver: &mut crate::mpc::planner::PlannerSolver,
    terms: &[Box<dyn crate::mpc::planner::PlannerTerm>],
    ctx: &TermContext<'_>,
    params: &crate::mpc::planner::PlannerParams,
    candidate: &mut Vec<DVec3>,
    relinearized: &mut Vec<DVec3>,
) -> (PlanOutcome, bool) {
    add_terms(solver.begin(ctx.position, ctx.velocity), terms, ctx);
    let mut outcome = solver.finish(params);
    let mut refined = false;
    for _ in 1..params.sqp_iterations {
        if !outcome.is_solved() {
            break;
        }
        candidate.clear();
        let (mut p, mut v) = (ctx.position, ctx.velocity);
        for a in &solver.accelerations {
            p += v * params.dt_s;
            v += *a * params.dt_s;
            candidate.push(p);
        }
        let again = TermContext {
            linearization: candidate,
            ..*ctx
        };
        add_terms(solver.begin(ctx.position, ctx.velocity), terms, &again);
        match solver.refine(params) {
            Some(o) => {
                outcome = o;
                refined = true;
                std::mem::swap(relinearized, candidate);
            }
            None => break,
        }
    }
    (outcome, refined)
}

/// The smallest distance between `mine` and any neighbour's plan (chunks of `n`) at the
/// same step [m] (`INFINITY` with no neighbour).
fn closest_planned(mine: &[DVec3], neighbour_plans: &[DVec3], n: usize) -> f64 {
    neighbour_plans
        .chunks(n.max(1))
        .flat_map(|theirs| mine.iter().zip(theirs).map(|(a, b)| (*a - *b).length()))
        .fold(f64::INFINITY, f64::min)
}

/// The largest violation of the soft rows by `x`, per [`RowKind`] [m]; `kinds[tag]` names
/// the kind of a term's rows, the common ones are the ground's.
fn slack_by_kind(rows: &[crate::mpc::planner::Row], x: &[f64], kinds: &[RowKind]) -> [f64; 4] {
    let mut out = [0.0f64; 4];
    for r in rows {
        let v = r.violation(x);
        if v > 0.0 {
            let kind = if r.tag == crate::mpc::planner::builder::TAG_COMMON {
                RowKind::Ground
            } else {
                kinds.get(r.tag as usize).copied().unwrap_or(RowKind::Other)
            };
            out[kind as usize] = out[kind as usize].max(v);
        }
    }
    out
}

/// Each term's cost at the accelerations applied this tick.
fn price_terms(
    pricing: &mut Option<QpBuilder>,
    x: &mut Vec<f64>,
    terms: &[Box<dyn crate::mpc::planner::PlannerTerm>],
    ctx: &TermContext<'_>,
    solver: &crate::mpc::planner::PlannerSolver,
    params: &crate::mpc::planner::PlannerParams,
    costs: &mut PlannerTermCosts,
) {
    let pricing =
        pricing.get_or_insert_with(|| QpBuilder::new(solver.builder().prediction().clone()));
    let n = params.horizon;
    x.clear();
    x.resize(3 * n, 0.0);
    for (m, a) in solver.accelerations.iter().enumerate().take(n) {
        for axis in 0..3 {
            x[axis * n + m] = a[axis];
        }
    }
    costs.last.resize(terms.len(), 0.0);
    costs.total.resize(terms.len(), 0.0);
    for (k, term) in terms.iter().enumerate() {
        pricing.reset(ctx.position, ctx.velocity);
        term.add_to(ctx, pricing);
        let c = pricing.value(x, params.slack_weight);
        costs.last[k] = c;
        costs.total[k] += c;
    }
}

fn write_plan(
    plan: &mut Plan,
    tick: u64,
    p0: DVec3,
    v0: DVec3,
    acc: &[DVec3],
    dt: f64,
    outcome: PlanOutcome,
) {
    plan.tick = Some(tick);
    plan.start_position = p0;
    plan.start_velocity = v0;
    plan.accelerations.clear();
    plan.accelerations.extend_from_slice(acc);
    plan.positions.clear();
    plan.velocities.clear();
    let (mut p, mut v) = (p0, v0);
    for a in acc {
        p += v * dt;
        v += *a * dt;
        plan.positions.push(p);
        plan.velocities.push(v);
    }
    plan.outcome = Some(outcome);
}
