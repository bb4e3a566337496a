//! The top-layer planner: one QP per vehicle per planner tick, solved in parallel.

use std::time::Instant;

use bevy_ecs::prelude::*;
use bevy_ecs::query::QueryItem;
use glam::DVec3;

use crate::components::{
    Formation, MemberOf, Plan, PlannerState, PlannerStats, PlannerTermCosts, RigidBody, RowKind,
    Slot, VehicleId,
};
use crate::faults::{LinkModel, dropped};
use crate::mpc::planner::{
    PlanOutcome, PlannerParams, PlannerRole, PlannerTerm, QpBuilder, SqpScratch, TermContext,
    price_terms, solve_with_sqp,
};
use crate::resources::{
    ActiveFaults, ObstacleList, Parallelism, PlanExchange, PlannerConfig, PlannerTerms, SimClock,
    SimRates,
};

/// Scratch buffers of one worker.
#[derive(Default)]
struct Scratch {
    reference: Vec<DVec3>,
    neighbours: Vec<usize>,
    neighbour_plans: Vec<DVec3>,
    leader_plan: Vec<DVec3>,
    sqp: SqpScratch,
    /// The row builder the thread lends each vehicle's solver for its tick.
    rows: Option<QpBuilder>,
}

thread_local! {
    /// Each pool thread's planner buffers.
    static SCRATCH: std::cell::RefCell<Scratch> = Default::default();
}

/// What every vehicle's planning reads this tick.
struct Inputs<'a> {
    clock: &'a SimClock,
    params: &'a PlannerParams,
    terms: &'a [Box<dyn PlannerTerm>],
    kinds: &'a [RowKind],
    exchange: &'a PlanExchange,
    obstacles: &'a [crate::mpc::planner::SphereObstacle],
    active: &'a ActiveFaults,
    planner_every: u64,
}

type PlannerRow = (
    &'static VehicleId,
    &'static RigidBody,
    &'static MemberOf,
    &'static Slot,
    &'static mut PlannerState,
    &'static mut Plan,
    &'static mut PlannerStats,
    &'static mut PlannerTermCosts,
    Option<&'static mut crate::components::PlanLinkStats>,
    Option<&'static mut crate::components::PlannerSlack>,
);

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
    par: Res<Parallelism>,
    formations: Query<&Formation>,
    mut vehicles: Query<PlannerRow>,
) {
    let kinds: Vec<RowKind> = terms.0.iter().map(|t| RowKind::of_term(t.name())).collect();
    let inputs = Inputs {
        clock: &clock,
        params: &config.0,
        terms: &terms.0,
        kinds: &kinds,
        exchange: &exchange,
        obstacles: &obstacles.0,
        active: &active,
        planner_every: rates.planner_every,
    };
    let plan_all = |rows: &mut dyn Iterator<Item = QueryItem<'_, '_, PlannerRow>>| {
        SCRATCH.with_borrow_mut(|scratch| {
            for row in rows {
                if let Ok(formation) = formations.get(row.2.formation) {
                    plan_vehicle(&inputs, formation, scratch, row);
                }
            }
        });
    };
    if vehicles.iter().len() < par.planner_min {
        plan_all(&mut vehicles.iter_mut());
    } else {
        super::for_each_part(&mut vehicles, |mut rows| plan_all(&mut rows));
    }
}

/// One vehicle's planner tick: what it hears, its QP (with SQP passes), the plan it
/// publishes, the terms' costs, its slack and stats.
fn plan_vehicle(
    inputs: &Inputs,
    formation: &Formation,
    scratch: &mut Scratch,
    row: bevy_ecs::query::QueryItem<'_, '_, PlannerRow>,
) {
    let (id, body, _, slot, mut solver, mut plan, mut stats, mut costs, links, slack) = row;
    let started = Instant::now();
    let Inputs {
        clock,
        params,
        exchange,
        ..
    } = *inputs;
    let Some(me) = exchange.point_of(id.0) else {
        return;
    };
    let (p0, v0) = (body.0.position, body.0.velocity);
    let t_k = clock.time_s();
    let role = role_and_reference(formation, slot.0, t_k, params, &mut scratch.reference);
    let own_plan = &exchange.board.entries[me].plan;
    exchange
        .grid
        .query(p0, params.neighbour_range_m(), &mut scratch.neighbours);
    scratch.neighbours.retain(|j| *j != me);
    let comms = Comms::to(id.0, inputs);
    let heard = comms.hear(&mut scratch.neighbours, &mut scratch.neighbour_plans);
    heard.count(links);
    let leader_k = exchange.point_of(formation.leader_id);
    let leader_plan = comms.leader_plan(leader_k, me, own_plan, &mut scratch.leader_plan);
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
        obstacles: inputs.obstacles,
        params,
    };
    let solver = &mut solver.0;
    solver.swap_builder(&mut scratch.rows);
    let (outcome, refined) = solve_with_sqp(solver, inputs.terms, &ctx, params, &mut scratch.sqp);
    let acc = &solver.accelerations;
    write_plan(&mut plan, clock.tick, p0, v0, acc, params.dt_s, outcome);
    let us = started.elapsed().as_secs_f64() * 1e6;
    let sqp = &mut scratch.sqp;
    price_terms(
        inputs.terms,
        &ctx,
        refined,
        solver,
        params,
        sqp,
        &mut costs.last,
    );
    costs.add_last_to_total();
    let x = sqp.priced_solution();
    let n = params.horizon;
    record_slack(
        &mut plan,
        slack,
        solver,
        x,
        inputs.kinds,
        &scratch.neighbour_plans,
        n,
    );
    stats.0.record_plan(outcome, us, &solver.counts);
    solver.swap_builder(&mut scratch.rows);
}

/// The vehicle's role from its slot, and (for a leader) its reference over the horizon.
fn role_and_reference(
    formation: &Formation,
    slot: usize,
    t_k: f64,
    params: &crate::mpc::planner::PlannerParams,
    reference: &mut Vec<DVec3>,
) -> PlannerRole {
    let role = match slot {
        0 => PlannerRole::Leader,
        slot => PlannerRole::Follower {
            offset: formation.offsets[slot],
        },
    };
    reference.clear();
    if role == PlannerRole::Leader {
        let at = |s: usize| formation.path.sample(t_k + s as f64 * params.dt_s).position;
        reference.extend((1..=params.horizon).map(at));
    }
    role
}

/// The applied plan's slack per kind of row (`x`, the priced solution) and its closest
/// approach to the neighbours' plans.
fn record_slack(
    plan: &mut Plan,
    slack: Option<Mut<crate::components::PlannerSlack>>,
    solver: &crate::mpc::planner::PlannerSolver,
    x: &[f64],
    kinds: &[RowKind],
    neighbour_plans: &[DVec3],
    n: usize,
) {
    plan.slack_m = slack_by_kind(solver.builder().soft_rows(), x, kinds);
    if let Some(mut sl) = slack {
        sl.record(&plan.slack_m);
        let closest = closest_planned(&plan.positions, neighbour_plans, n);
        sl.min_planned_separation_m = sl.min_planned_separation_m.min(closest);
    }
}

impl<'a> Comms<'a> {
    /// What vehicle `receiver` hears this tick.
    fn to(receiver: u32, inputs: &Inputs<'a>) -> Self {
        Self {
            exchange: inputs.exchange,
            link: inputs.active.link,
            seed: inputs.active.seed,
            tick: inputs.clock.tick,
            every: inputs.planner_every,
            receiver,
            horizon: inputs.params.horizon,
            dt_s: inputs.params.dt_s,
        }
    }
}

/// What one vehicle hears of the others' plans this planner tick: the board, over the comm
/// link of the active faults (none: every plan of last tick arrives).
struct Comms<'a> {
    exchange: &'a PlanExchange,
    link: Option<LinkModel>,
    seed: u64,
    tick: u64,
    /// Base ticks per planner tick.
    every: u64,
    receiver: u32,
    horizon: usize,
    dt_s: f64,
}

/// Neighbour plans heard and missed this tick, and the summed age of those heard.
struct Heard {
    received: u64,
    missed: u64,
    age_sum: u64,
}

impl Heard {
    /// Adds this tick's counts to the vehicle's link statistics (when it keeps them).
    fn count(&self, links: Option<Mut<crate::components::PlanLinkStats>>) {
        if let Some(mut l) = links {
            l.received += self.received;
            l.missed += self.missed;
            l.age_ticks_sum += self.age_sum;
        }
    }
}

impl<'a> Comms<'a> {
    /// Appends board entry `j`'s plan as received to `out`, with its age in planner ticks.
    fn receive(&self, j: usize, out: &mut Vec<DVec3>) -> Option<usize> {
        match &self.link {
            None => {
                out.extend_from_slice(&self.exchange.board.entries[j].plan);
                Some(1)
            }
            Some(l) => self.receive_over(l, j, out),
        }
    }

    /// Keeps the `neighbours` whose plan arrived (their plans into `plans`, in order): links
    /// that lose a plan, or are out of range, leave that neighbour unseen.
    fn hear(&self, neighbours: &mut Vec<usize>, plans: &mut Vec<DVec3>) -> Heard {
        plans.clear();
        let (mut kept, mut age_sum) = (0, 0u64);
        for idx in 0..neighbours.len() {
            let j = neighbours[idx];
            if let Some(age) = self.receive(j, plans) {
                neighbours[kept] = j;
                kept += 1;
                age_sum += age as u64;
            }
        }
        let missed = (neighbours.len() - kept) as u64;
        neighbours.truncate(kept);
        Heard {
            received: kept as u64,
            missed,
            age_sum,
        }
    }

    /// The leader's plan as this vehicle knows it: its own plan when it leads (or has no
    /// leader), else the leader's plan as received, else the leader's measured position, held.
    fn leader_plan<'s>(
        &self,
        leader_k: Option<usize>,
        me: usize,
        own_plan: &'a [DVec3],
        buffer: &'s mut Vec<DVec3>,
    ) -> &'s [DVec3]
    where
        'a: 's,
    {
        buffer.clear();
        match leader_k {
            Some(k) if k == me => own_plan,
            Some(k) => {
                if self.receive(k, buffer).is_none() {
                    buffer.clear();
                    let held = self.exchange.board.entries[k].position;
                    buffer.extend(std::iter::repeat_n(held, self.horizon));
                }
                buffer
            }
            None => own_plan,
        }
    }

    /// The newest plan of board entry `j` that has reached the receiver over a delayed, lossy,
    /// range-limited link, moved forward to this tick (spec §3.10's shift, applied once per
    /// tick of age; beyond its horizon the plan continues at its end velocity), and its age in
    /// planner ticks. `None` when nothing usable arrived (out of range, or every recent plan
    /// lost or too old).
    fn receive_over(&self, link: &LinkModel, j: usize, out: &mut Vec<DVec3>) -> Option<usize> {
        let (ex, n, every, now) = (self.exchange, self.horizon, self.every, self.tick);
        let sender = *ex.ids.get(j)?;
        let me = ex
            .index_of
            .get(self.receiver as usize)
            .copied()
            .unwrap_or(u32::MAX) as usize;
        if let Some(mine) = ex.board.entries.get(me)
            && (mine.position - ex.board.entries[j].position).length() > link.range_m
        {
            return None;
        }
        let history = ex.history.get(sender as usize)?;
        let travel = every * (1 + link.delay_ticks as u64);
        for p in history.iter().rev() {
            let lost = dropped(
                self.seed,
                p.tick,
                sender,
                self.receiver,
                link.drop_probability,
            );
            if p.tick + travel > now || lost {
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
                    let beyond = self.dt_s * (k + 1 - n) as f64;
                    out.push(p.positions[n - 1] + p.end_velocity * beyond);
                }
            }
            return Some(age);
        }
        None
    }
}

/// The smallest distance between `mine` and any neighbour's plan (chunks of `n`) at the
/// same step \[m\] (`INFINITY` with no neighbour).
fn closest_planned(mine: &[DVec3], neighbour_plans: &[DVec3], n: usize) -> f64 {
    neighbour_plans
        .chunks(n.max(1))
        .flat_map(|theirs| mine.iter().zip(theirs).map(|(a, b)| (*a - *b).length()))
        .fold(f64::INFINITY, f64::min)
}

/// The largest violation of the soft rows by `x`, per [`RowKind`] \[m\]; `kinds[tag]` names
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

/// The plan the vehicle publishes: the accelerations and their rollout from `p0`, `v0`.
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
