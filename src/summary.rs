//! The run summary: what a run measured, as JSON or a short table (and as the `/summary`
//! message of a Foxglove recording, with a schema derived from these types).

use std::time::Duration;

use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

use crate::components::{
    AttitudeMpcStats, Formation, LayerStats, MemberOf, PlannerState, PlannerStats,
    PositionMpcStats, Quadrotor, RigidBody, Slot, VehicleId,
};
use crate::resources::{ContactMetrics, ContactTotals, FlightMetrics, Separation, SimClock};
use crate::scenario::ValidScenario;

/// Tolerance of `goal_reached` \[m\].
pub const GOAL_TOLERANCE_M: f64 = 0.5;

/// Contacts counted on entry.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[cfg_attr(feature = "mcap", derive(foxglove::Encode))]
pub struct Collisions {
    /// Vehicle pairs closer than two body radii.
    pub vehicle_vehicle: u64,
    /// Vehicles closer than one body radius to an obstacle surface.
    pub vehicle_obstacle: u64,
}

/// Solve-time quantiles \[µs\].
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[cfg_attr(feature = "mcap", derive(foxglove::Encode))]
pub struct SolveTimes {
    /// Median.
    pub median: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

/// Planner ticks that needed slack on one kind of row, and the largest violation.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[cfg_attr(feature = "mcap", derive(foxglove::Encode))]
pub struct SlackUse {
    /// Vehicle planner ticks with this kind of row violated (> 1 µm).
    pub ticks: u64,
    /// Largest violation \[m\].
    pub max_m: f64,
}

/// Slack use of the planners over the run: how often, how much, on which kind of row.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[cfg_attr(feature = "mcap", derive(foxglove::Encode))]
pub struct SlackSummary {
    /// Vehicle planner ticks with any soft row violated.
    pub ticks: u64,
    /// Largest violation of any soft row \[m\].
    pub max_m: f64,
    /// Inter-vehicle separation rows.
    pub vehicle: SlackUse,
    /// Obstacle clearance rows.
    pub obstacle: SlackUse,
    /// The soft ground.
    pub ground: SlackUse,
    /// Other terms' soft rows.
    pub other: SlackUse,
}

/// What the planners heard of their neighbours' plans, summed over vehicles.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[cfg_attr(feature = "mcap", derive(foxglove::Encode))]
pub struct PlanExchangeSummary {
    /// Neighbour plans used.
    pub received: u64,
    /// Neighbours within planning range whose plan did not arrive.
    pub missed: u64,
    /// Mean age of the plans used [planner ticks] (1 on a perfect link: last tick's plans;
    /// null when none was used).
    pub mean_age_ticks: Option<f64>,
}

/// One layer's counts and timings, summed over vehicles.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[cfg_attr(feature = "mcap", derive(foxglove::Encode))]
pub struct LayerSummary {
    /// Evaluations (vehicle-ticks).
    pub solves: u64,
    /// Loop evaluations answered in closed form.
    pub closed_form: u64,
    /// Loop evaluations that called clarabel.
    pub constrained: u64,
    /// QPs that failed.
    pub failures: u64,
    /// Fallbacks taken.
    pub fallbacks: u64,
    /// Wall time per evaluation.
    pub solve_time_us: SolveTimes,
    /// Wall time of all evaluations \[s\].
    pub total_time_s: f64,
    /// Wall time of the evaluations that needed a constrained QP.
    pub constrained_solve_time_us: SolveTimes,
    /// Constrained QPs answered by the active-set method (each loop of an evaluation counts).
    #[serde(default)]
    pub qp_active_set: u64,
    /// Constrained QPs answered by clarabel (configured, or the xy tilt cone).
    #[serde(default)]
    pub qp_clarabel: u64,
    /// Constrained QPs the active-set method gave up on and clarabel answered.
    #[serde(default)]
    pub qp_rescued: u64,
    /// Active-set iterations (rows added or dropped) summed over its answers.
    #[serde(default)]
    pub active_set_iterations: u64,
}

impl LayerSummary {
    fn from_stats(s: &LayerStats) -> Self {
        let q = |h: &crate::stats::TimingHistogram| SolveTimes {
            median: h.quantile_us(0.5),
            p99: h.quantile_us(0.99),
            max: h.max_us(),
        };
        Self {
            solves: s.solves,
            closed_form: s.closed_form,
            constrained: s.constrained,
            failures: s.failures,
            fallbacks: s.fallbacks,
            solve_time_us: q(&s.time_us),
            total_time_s: s.total_s,
            constrained_solve_time_us: q(&s.constrained_time_us),
            qp_active_set: s.qp_active_set,
            qp_clarabel: s.qp_clarabel,
            qp_rescued: s.qp_rescued,
            active_set_iterations: s.active_set_iterations,
        }
    }
}

/// One planner term's cost.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[cfg_attr(feature = "mcap", derive(foxglove::Encode))]
pub struct TermCost {
    /// Term name.
    pub name: String,
    /// Sum over vehicles and planner ticks.
    pub total: f64,
    /// Mean per vehicle and planner tick.
    pub mean: f64,
}

/// Everything a run measured. Definitions are in `docs/scenario.md`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[cfg_attr(feature = "mcap", derive(foxglove::Encode))]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Vehicles flown.
    pub vehicles: usize,
    /// Simulated time \[s\].
    pub sim_time_s: f64,
    /// Wall time spent stepping \[s\].
    pub wall_time_s: f64,
    /// sim_time / wall_time.
    pub real_time_factor: f64,
    /// Contacts.
    pub collisions: Collisions,
    /// Smallest vehicle-vehicle centre distance \[m\] (null: no pair ever came within 6 m).
    pub min_vehicle_distance_m: Option<f64>,
    /// Smallest distance from a vehicle centre to an obstacle surface \[m\] (null: no obstacles).
    pub min_obstacle_clearance_m: Option<f64>,
    /// RMS of |p_i − (p_leader + offset_i)| over follower samples \[m\].
    pub formation_error_rms_m: f64,
    /// The same over samples in free flight \[m\].
    pub formation_error_free_rms_m: f64,
    /// Largest formation error in free flight \[m\].
    pub formation_error_free_max_m: f64,
    /// Largest formation error \[m\].
    pub formation_error_max_m: f64,
    /// Largest formation error at the end \[m\].
    pub formation_error_final_m: f64,
    /// Largest |p_i − (last waypoint + offset_i)| at the end \[m\].
    pub goal_error_max_m: f64,
    /// Largest leader distance to its last waypoint at the end \[m\].
    pub leader_goal_error_m: f64,
    /// goal_error_max_m ≤ 0.5 m, and every formation still has a vehicle (lost vehicles
    /// are never at their goal; a run where all are lost has not reached it).
    pub goal_reached: bool,
    /// First time every surviving vehicle was within 0.5 m of its goal \[s\] (the makespan of
    /// the dense benchmarks; null: never).
    #[serde(default)]
    pub all_at_goal_s: Option<f64>,
    /// Surviving vehicles within 0.5 m of their goal (last waypoint + offset) at the end.
    #[serde(default)]
    pub vehicles_at_goal: usize,
    /// First time every formation's leader was within 0.1 m of its last waypoint, stamped
    /// with the time of the measured state \[s\].
    pub time_to_goal_s: Option<f64>,
    /// Largest tilt \[deg\].
    pub max_tilt_deg: f64,
    /// Vehicle samples with a non-finite state.
    pub nonfinite_states: u64,
    /// Top layer.
    pub planner: LayerSummary,
    /// Clarabel solver builds (new row layout) and in-place updates in the planner.
    pub planner_solver_builds: u64,
    /// In-place updates.
    pub planner_solver_updates: u64,
    /// Faults and what followed them (time, what, who, detail), in order.
    pub events: Vec<crate::resources::Event>,
    /// Largest disturbance (wind) acceleration applied to a vehicle [m/s²].
    pub max_disturbance_mps2: f64,
    /// Vehicles lost during the run.
    pub vehicles_lost: usize,
    /// Slack the planners used (rows that could not all hold), by kind of row.
    #[serde(default)]
    pub slack: SlackSummary,
    /// Smallest distance between a vehicle's planned position and a neighbour's plan at the
    /// same step \[m\], next to the flown `min_vehicle_distance_m` (null: no neighbour planned
    /// around).
    #[serde(default)]
    pub min_planned_separation_m: Option<f64>,
    /// Neighbour plans received, missed, and their age.
    #[serde(default)]
    pub plan_exchange: PlanExchangeSummary,
    /// Each planner term's cost at the applied plans, summed over vehicles and ticks, in
    /// registration order.
    pub planner_terms: Vec<TermCost>,
    /// Translational MPC.
    pub position_mpc: LayerSummary,
    /// Rotational MPC.
    pub attitude_mpc: LayerSummary,
}

impl Summary {
    /// Collects the summary from a simulation world.
    pub fn collect(world: &mut World, scenario: &ValidScenario, wall: Duration) -> Self {
        let clock = *world.resource::<SimClock>();
        let c = world.resource::<ContactMetrics>();
        let sep = world.resource::<Separation>();
        // The contact checks see pairs within the contact distance every tick, the separation
        // pass every pair within the monitor range at the attitude rate.
        let min_vehicle_distance_m = c.min_contact_distance_m.min(sep.min_vehicle_distance_m);
        let min_obstacle_clearance_m = c.min_obstacle_clearance_m;
        let totals = *world.resource::<ContactTotals>();
        let m = world.resource::<FlightMetrics>().clone();
        let layers = Layers::collect(world);
        let planner_terms = term_costs(world, layers.planner.solves);
        let goals = Goals::collect(world);
        let sim_time = clock.time_s();
        let wall_s = wall.as_secs_f64();
        let rms = |s: f64, n: u64| if n == 0 { 0.0 } else { (s / n as f64).sqrt() };
        let name = scenario.name.clone();
        Self {
            scenario: name,
            vehicles: layers.vehicles,
            sim_time_s: sim_time,
            wall_time_s: wall_s,
            real_time_factor: if wall_s > 0.0 { sim_time / wall_s } else { 0.0 },
            collisions: Collisions {
                vehicle_vehicle: totals.vehicle_contacts,
                vehicle_obstacle: totals.obstacle_contacts,
            },
            min_vehicle_distance_m: min_vehicle_distance_m
                .is_finite()
                .then_some(min_vehicle_distance_m),
            min_obstacle_clearance_m: min_obstacle_clearance_m
                .is_finite()
                .then_some(min_obstacle_clearance_m),
            formation_error_rms_m: rms(m.formation_sq_sum, m.formation_samples),
            formation_error_free_rms_m: rms(m.formation_free_sq_sum, m.formation_free_samples),
            formation_error_free_max_m: m.formation_free_max_m,
            formation_error_max_m: m.formation_max_m,
            formation_error_final_m: goals.final_formation,
            goal_error_max_m: goals.goal_error,
            leader_goal_error_m: goals.leader_error,
            goal_reached: goals.every_formation_flies && goals.goal_error <= GOAL_TOLERANCE_M,
            vehicles_at_goal: goals.at_goal,
            all_at_goal_s: m.all_at_goal_s,
            time_to_goal_s: m.time_to_goal_s,
            max_tilt_deg: m.max_tilt_rad.to_degrees(),
            nonfinite_states: m.nonfinite_states,
            planner: LayerSummary::from_stats(&layers.planner),
            planner_terms,
            events: world
                .get_resource::<crate::resources::EventLog>()
                .map(|l| l.0.clone())
                .unwrap_or_default(),
            max_disturbance_mps2: world
                .get_resource::<crate::resources::ActiveFaults>()
                .map_or(0.0, |a| a.max_disturbance_mps2),
            slack: slack_summary(world),
            min_planned_separation_m: min_planned_separation(world),
            plan_exchange: plan_exchange_summary(world),
            vehicles_lost: world
                .query::<&crate::components::Lost>()
                .iter(world)
                .count(),
            planner_solver_builds: layers.builds,
            planner_solver_updates: layers.updates,
            position_mpc: LayerSummary::from_stats(&layers.position),
            attitude_mpc: LayerSummary::from_stats(&layers.attitude),
        }
    }

    /// Fields that hold a non-finite value (a diverged vehicle): such a run has failed, and
    /// its JSON shows them as null.
    pub fn nonfinite_fields(&self) -> Vec<&'static str> {
        [
            ("goal_error_max_m", self.goal_error_max_m),
            ("leader_goal_error_m", self.leader_goal_error_m),
            ("formation_error_final_m", self.formation_error_final_m),
            ("formation_error_max_m", self.formation_error_max_m),
            ("formation_error_rms_m", self.formation_error_rms_m),
            ("max_tilt_deg", self.max_tilt_deg),
        ]
        .into_iter()
        .filter(|(_, v)| !v.is_finite())
        .map(|(n, _)| n)
        .collect()
    }

    /// A short human-readable table. A layer's "QP" counts the evaluations that needed one;
    /// the solver paths count per loop (an attitude evaluation runs up to three axis QPs).
    pub fn table(&self) -> String {
        let opt = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
        let layer = |name: &str, l: &LayerSummary| {
            format!(
                "{name:<13} solves {:>9}  closed-form {:>9}  QP {:>7} (per loop: active-set {:>7}, clarabel {:>6}, rescued {:>4})  failures {:>4}  fallbacks {:>4}  median {:>7.1} us  p99 {:>7.1} us\n",
                l.solves,
                l.closed_form,
                l.constrained,
                l.qp_active_set,
                l.qp_clarabel,
                l.qp_rescued,
                l.failures,
                l.fallbacks,
                l.solve_time_us.median,
                l.solve_time_us.p99
            )
        };
        let mut s = String::new();
        s += &format!("scenario            {}\n", self.scenario);
        s += &format!("vehicles            {}\n", self.vehicles);
        s += &format!(
            "sim time            {:.2} s in {:.2} s wall ({:.1}x real time)\n",
            self.sim_time_s, self.wall_time_s, self.real_time_factor
        );
        s += &format!(
            "contacts            vehicle-vehicle {}, vehicle-obstacle {}\n",
            self.collisions.vehicle_vehicle, self.collisions.vehicle_obstacle
        );
        s += &format!(
            "min pair distance   {} m flown, {} m planned\n",
            opt(self.min_vehicle_distance_m),
            opt(self.min_planned_separation_m)
        );
        let sl = &self.slack;
        s += &format!(
            "planner slack       {} ticks, max {:.3} m (vehicle {} / {:.3} m, obstacle {} / {:.3} m, ground {} / {:.3} m, other {} / {:.3} m)\n",
            sl.ticks,
            sl.max_m,
            sl.vehicle.ticks,
            sl.vehicle.max_m,
            sl.obstacle.ticks,
            sl.obstacle.max_m,
            sl.ground.ticks,
            sl.ground.max_m,
            sl.other.ticks,
            sl.other.max_m
        );
        s += &format!(
            "min clearance       {} m\n",
            opt(self.min_obstacle_clearance_m)
        );
        s += &format!(
            "formation error     rms {:.3} m, free-flight rms {:.3} / max {:.3} m, max {:.3} m, final {:.3} m\n",
            self.formation_error_rms_m,
            self.formation_error_free_rms_m,
            self.formation_error_free_max_m,
            self.formation_error_max_m,
            self.formation_error_final_m
        );
        s += &format!(
            "goal                max error {:.3} m, leader {:.3} m, reached {}, leader arrival {} s\n",
            self.goal_error_max_m,
            self.leader_goal_error_m,
            self.goal_reached,
            opt(self.time_to_goal_s)
        );
        s += &format!(
            "max tilt            {:.1} deg, non-finite states {}\n",
            self.max_tilt_deg, self.nonfinite_states
        );
        s += &layer("planner", &self.planner);
        s += &layer("position MPC", &self.position_mpc);
        s += &layer("attitude MPC", &self.attitude_mpc);
        s
    }
}

/// The larger of two, NaN if either is NaN (`f64::max` would drop a diverged value).
fn max_or_nan(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// The planners' slack use over the run, summed over vehicles.
fn slack_summary(world: &mut World) -> SlackSummary {
    let mut x = SlackSummary::default();
    for sl in world
        .query::<&crate::components::PlannerSlack>()
        .iter(world)
    {
        x.ticks += sl.any_ticks;
        for (k, u) in [&mut x.vehicle, &mut x.obstacle, &mut x.ground, &mut x.other]
            .into_iter()
            .enumerate()
        {
            u.ticks += sl.ticks[k];
            u.max_m = u.max_m.max(sl.max_m[k]);
        }
    }
    x.max_m = [
        x.vehicle.max_m,
        x.obstacle.max_m,
        x.ground.max_m,
        x.other.max_m,
    ]
    .into_iter()
    .fold(0.0, f64::max);
    x
}

/// The smallest planned separation of any vehicle (None: no neighbour was planned around).
fn min_planned_separation(world: &mut World) -> Option<f64> {
    let m = world
        .query::<&crate::components::PlannerSlack>()
        .iter(world)
        .map(|s| s.min_planned_separation_m)
        .fold(f64::INFINITY, f64::min);
    m.is_finite().then_some(m)
}

/// What the planners heard of their neighbours, summed over vehicles.
fn plan_exchange_summary(world: &mut World) -> PlanExchangeSummary {
    let mut x = PlanExchangeSummary::default();
    let mut age = 0u64;
    for l in world
        .query::<&crate::components::PlanLinkStats>()
        .iter(world)
    {
        x.received += l.received;
        x.missed += l.missed;
        age += l.age_ticks_sum;
    }
    x.mean_age_ticks = (x.received > 0).then(|| age as f64 / x.received as f64);
    x
}

/// Each layer's stats merged over the vehicles, and the planner solver's builds and updates.
#[derive(Default)]
struct Layers {
    vehicles: usize,
    planner: LayerStats,
    position: LayerStats,
    attitude: LayerStats,
    builds: u64,
    updates: u64,
}

impl Layers {
    fn collect(world: &mut World) -> Self {
        let mut l = Self::default();
        let mut q = world.query::<(
            Option<&PlannerStats>,
            &PositionMpcStats,
            &AttitudeMpcStats,
            Option<&PlannerState>,
        )>();
        for (p, pos, att, st) in q.iter(world) {
            l.vehicles += 1;
            if let Some(p) = p {
                l.planner.merge(&p.0);
            }
            l.position.merge(&pos.0);
            l.attitude.merge(&att.0);
            if let Some(s) = st {
                l.builds += s.0.rebuilds;
                l.updates += s.0.updates;
            }
        }
        l
    }
}

/// Each planner term's cost summed over vehicles and planner ticks, and its mean per priced
/// evaluation.
fn term_costs(world: &mut World, priced: u64) -> Vec<TermCost> {
    let names = world
        .get_resource::<crate::resources::PlannerTerms>()
        .map(|t| t.names())
        .unwrap_or_default();
    let mut totals = vec![0.0; names.len()];
    // Summed in vehicle order, not in the ECS's storage order (which moves with archetype
    // changes such as a vehicle marked lost).
    let mut per_vehicle: Vec<_> = world
        .query::<(&VehicleId, &crate::components::PlannerTermCosts)>()
        .iter(world)
        .collect();
    per_vehicle.sort_unstable_by_key(|(id, _)| id.0);
    for (_, c) in per_vehicle {
        for (t, v) in totals.iter_mut().zip(&c.total) {
            *t += v;
        }
    }
    names
        .into_iter()
        .zip(totals)
        .map(|(name, total)| TermCost {
            name,
            total,
            mean: if priced > 0 {
                total / priced as f64
            } else {
                0.0
            },
        })
        .collect()
}

/// Where the vehicles ended against their goals and their leaders.
struct Goals {
    goal_error: f64,
    leader_error: f64,
    final_formation: f64,
    at_goal: usize,
    /// Every formation still has a vehicle (a lost vehicle is never at its goal).
    every_formation_flies: bool,
}

impl Goals {
    fn collect(world: &mut World) -> Self {
        let mut g = Goals {
            goal_error: 0.0,
            leader_error: 0.0,
            final_formation: 0.0,
            at_goal: 0,
            every_formation_flies: false,
        };
        let mut members =
            world.query_filtered::<(Entity, &RigidBody, &MemberOf, &Slot), With<Quadrotor>>();
        let bodies: Vec<(Entity, glam::DVec3, (Entity, usize))> = members
            .iter(world)
            .map(|(e, b, m, s)| (e, b.0.position, (m.formation, s.0)))
            .collect();
        let formations: Vec<(Entity, Formation)> = world
            .query::<(Entity, &Formation)>()
            .iter(world)
            .map(|(e, f)| (e, f.clone()))
            .collect();
        for &(_, position, (formation, slot)) in &bodies {
            let Some((_, f)) = formations.iter().find(|(e, _)| *e == formation) else {
                continue;
            };
            let Some(offset) = f.offsets.get(slot) else {
                continue;
            };
            let err = (position - (f.path.goal() + *offset)).length();
            g.goal_error = max_or_nan(g.goal_error, err);
            g.at_goal += usize::from(err <= GOAL_TOLERANCE_M);
            if slot == 0 {
                g.leader_error = max_or_nan(g.leader_error, err);
            } else if let Some((_, leader, _)) = bodies.iter().find(|(e, _, _)| *e == f.leader) {
                let e = (position - (*leader + *offset)).length();
                g.final_formation = max_or_nan(g.final_formation, e);
            }
        }
        g.every_formation_flies = !bodies.is_empty()
            && formations
                .iter()
                .all(|(fe, _)| bodies.iter().any(|(_, _, m)| m.0 == *fe));
        g
    }
}
