//! The terms a planner QP is made of: the [`PlannerTerm`] trait, the read-only
//! [`TermContext`] a term sees, and the built-in terms of the paper (spec §3.2-3.7).

use glam::DVec3;

use super::builder::{NO_SUBJECT, QpBuilder, Quantity};
use super::{Avoidance, PlanBoard, PlannerParams, SphereObstacle, Terminal};

/// The vehicle's role in its formation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlannerRole {
    /// Tracks the formation's reference path.
    Leader,
    /// Tracks the leader's predicted trajectory plus its slot offset.
    Follower {
        /// Slot target relative to the leader \[m\] (the paper's −D_j).
        offset: DVec3,
    },
}

/// Everything a term may read while it adds to one vehicle's QP on one planner tick.
#[derive(Debug, Clone, Copy)]
pub struct TermContext<'a> {
    /// This vehicle's index in the board.
    pub me: usize,
    /// Role in the formation.
    pub role: PlannerRole,
    /// Measured position \[m\].
    pub position: DVec3,
    /// Measured velocity [m/s].
    pub velocity: DVec3,
    /// The leader reference r(t_k + sΔt), s = 1..N (leaders only; empty for followers).
    pub reference: &'a [DVec3],
    /// The formation leader's shifted previous plan p̂_0(k+s), s = 1..N.
    pub leader_plan: &'a [DVec3],
    /// The vehicle's own shifted previous plan p̄(k+s): where distances are linearised.
    pub linearization: &'a [DVec3],
    /// Plans published on the previous planner tick by every vehicle, shifted one step.
    pub board: &'a PlanBoard,
    /// Board indices of the neighbours that may matter this tick (never `me`), ascending.
    pub neighbours: &'a [usize],
    /// Their plans as this vehicle received them (shifted to this tick; older plans when links
    /// are delayed or lossy), N points per neighbour in the order of `neighbours`.
    pub neighbour_plans: &'a [DVec3],
    /// Obstacles in the world.
    pub obstacles: &'a [SphereObstacle],
    /// Planner parameters of the scenario.
    pub params: &'a PlannerParams,
}

impl TermContext<'_> {
    /// The plan of `neighbours[k]` as received: p̂_j(k+s), s = 1..N.
    pub fn neighbour_plan(&self, k: usize) -> &[DVec3] {
        let n = self.params.horizon;
        &self.neighbour_plans[k * n..(k + 1) * n]
    }
}

/// One unit of the planner's objective or constraints. The planner runs every registered term
/// in order on every vehicle each planner tick; the paper's costs are terms like any other.
///
/// A term speaks about predicted positions, velocities and accelerations at horizon steps
/// s = 1..N through the [`QpBuilder`]: quadratic costs (`add_quadratic`, `add_tracking`),
/// linear costs (`add_linear`) and inequality rows, hard or with slack (`add_lower_bound`,
/// `add_upper_bound`, `add_soft_lower_bound`). It never touches solver matrices. Units are SI;
/// the QP minimises its cost; see `docs/cost-terms.md` for the conventions.
///
/// ```
/// use glam::DVec3;
/// use quadswarm::prelude::*;
///
/// /// Pulls every predicted position towards +y with a constant force-like gradient.
/// #[derive(Clone)]
/// struct DriftLeft { weight: f64 }
///
/// impl PlannerTerm for DriftLeft {
///     fn name(&self) -> &str { "drift_left" }
///     fn add_to(&self, _ctx: &TermContext<'_>, qp: &mut QpBuilder) {
///         for s in 1..=qp.horizon() {
///             // cost −weight·y(k+s): lower when further left.
///             qp.add_linear(Quantity::Position, s, DVec3::new(0.0, -self.weight, 0.0));
///         }
///     }
/// }
///
/// // Registered like any bevy plugin, before the first step:
/// let scenario = Scenario::from_toml(r#"
///     [[formations]]
///     offsets_m = [[0.0, 0.0, 0.0]]
///     start_m = [0.0, 0.0, 2.0]
///     waypoints_m = [[10.0, 0.0, 2.0]]
/// "#).unwrap().validate().unwrap();
/// let sim = Simulation::with_plugins(&scenario, &SimOptions::default(), |app| {
///     app.add_plugins(CostTermPlugin(DriftLeft { weight: 5.0 }));
/// }).unwrap();
/// let names = sim.world().resource::<PlannerTerms>().names();
/// assert_eq!(names.last().map(String::as_str), Some("drift_left"));
/// ```
pub trait PlannerTerm: Send + Sync + 'static {
    /// Stable name used in scenario files, diagnostics and logs.
    fn name(&self) -> &str;
    /// Adds this tick's contribution (costs and rows) to the vehicle's QP.
    fn add_to(&self, ctx: &TermContext<'_>, qp: &mut QpBuilder);
}

/// Leader tracking, eq. 18: `Σ_s Q_t ‖p(k+s) − r(t_k + sΔt)‖²`.
#[derive(Debug, Clone, Copy, Default)]
pub struct LeaderTracking {
    /// Q_t; `None`: the scenario's `planner.tracking_weight`.
    pub weight: Option<f64>,
}

impl PlannerTerm for LeaderTracking {
    fn name(&self) -> &str {
        "leader_tracking"
    }
    fn add_to(&self, ctx: &TermContext<'_>, qp: &mut QpBuilder) {
        if ctx.role != PlannerRole::Leader {
            return;
        }
        for (s, target) in ctx.reference.iter().enumerate() {
            qp.add_tracking(
                Quantity::Position,
                s + 1,
                self.weight.unwrap_or(ctx.params.tracking_weight),
                *target,
            );
        }
    }
}

/// Follower slot tracking, eq. 18: `Σ_s Q_t ‖p(k+s) − (p̂_0(k+s) + offset)‖²`.
#[derive(Debug, Clone, Copy, Default)]
pub struct SlotTracking {
    /// Q_t; `None`: the scenario's `planner.tracking_weight`.
    pub weight: Option<f64>,
}

impl PlannerTerm for SlotTracking {
    fn name(&self) -> &str {
        "slot_tracking"
    }
    fn add_to(&self, ctx: &TermContext<'_>, qp: &mut QpBuilder) {
        let PlannerRole::Follower { offset } = ctx.role else {
            return;
        };
        for (s, leader) in ctx.leader_plan.iter().enumerate() {
            qp.add_tracking(
                Quantity::Position,
                s + 1,
                self.weight.unwrap_or(ctx.params.tracking_weight),
                *leader + offset,
            );
        }
    }
}

/// Acceleration effort, eq. 18: `Σ_m R_a ‖a(k+m)‖²`.
#[derive(Debug, Clone, Copy, Default)]
pub struct AccelerationEffort {
    /// R_a; `None`: the scenario's `planner.accel_weight`.
    pub weight: Option<f64>,
}

impl PlannerTerm for AccelerationEffort {
    fn name(&self) -> &str {
        "acceleration_effort"
    }
    fn add_to(&self, ctx: &TermContext<'_>, qp: &mut QpBuilder) {
        for s in 1..=qp.horizon() {
            qp.add_tracking(
                Quantity::Acceleration,
                s,
                self.weight.unwrap_or(ctx.params.accel_weight),
                DVec3::ZERO,
            );
        }
    }
}

fn unit_or(v: DVec3, fallback: DVec3) -> DVec3 {
    length_and_unit_or(v, fallback).1
}

/// `v`'s length and its direction (`fallback` when `v` is shorter than 1e-6).
fn length_and_unit_or(v: DVec3, fallback: DVec3) -> (f64, DVec3) {
    let len = v.length();
    (len, if len < 1e-6 { fallback } else { v / len })
}

/// The separating row's normal from `d` = (own linearisation − neighbour's plan) at one
/// step, turned by the tie-break angle (cosine and sine in `cos_sin`) when `turned`, and
/// `d`'s length (for the closing test). The same normal as [`tie_break`] of `d`'s
/// direction, formed from `d` itself: the turn's tangent ẑ × n points along (−d_y, d_x, 0),
/// so its length comes from d's horizontal part, and neither square root waits on the
/// other. (x̂ when d is shorter than 1e-6, and the tangent x̂ × n when n is vertical, as
/// there.)
fn separating_normal(d: DVec3, turned: bool, cos_sin: (f64, f64)) -> (f64, DVec3) {
    let len2 = d.length_squared();
    let len = len2.sqrt();
    if len < 1e-6 {
        let n = DVec3::X;
        let m = if turned {
            turn(n, cos_sin.0, cos_sin.1)
        } else {
            n
        };
        return (len, m);
    }
    let inv = 1.0 / len;
    let n = d * inv;
    if !turned {
        return (len, n);
    }
    let flat2 = d.x * d.x + d.y * d.y;
    // ‖ẑ × n‖² = flat2 / len2: below 1e-12 the tangent is taken about x̂ instead.
    if flat2 < 1e-12 * len2 {
        return (len, turn(n, cos_sin.0, cos_sin.1));
    }
    let t = DVec3::new(-d.y, d.x, 0.0) * (1.0 / flat2.sqrt());
    (len, n * cos_sin.0 + t * cos_sin.1)
}

/// Rotates a unit normal by `angle` towards a fixed tangent (ẑ × n, or x̂ × n when n is
/// vertical): the deterministic tie-break that makes head-on encounters pass on one side.
pub fn tie_break(n: DVec3, angle: f64) -> DVec3 {
    if angle == 0.0 {
        return n;
    }
    turn(n, angle.cos(), angle.sin())
}

/// [`tie_break`] with the angle's cosine and sine computed once by the caller (a term turns
/// every row by the same angle).
fn turn(n: DVec3, cos: f64, sin: f64) -> DVec3 {
    let mut t = DVec3::Z.cross(n);
    if t.length_squared() < 1e-12 {
        t = DVec3::X.cross(n);
    }
    let t = t.normalize();
    n * cos + t * sin
}

/// Obstacle avoidance, in the formulation the scenario selects: the paper's linearised
/// penalty (§3.3, §3.6) or half-space constraints with slack (§3.7).
#[derive(Debug, Clone, Copy, Default)]
pub struct ObstacleAvoidance {
    /// Penalty weight a; `None`: the scenario's `planner.obstacle.weight`.
    pub weight: Option<f64>,
}

impl PlannerTerm for ObstacleAvoidance {
    fn name(&self) -> &str {
        "obstacle_avoidance"
    }
    fn add_to(&self, ctx: &TermContext<'_>, qp: &mut QpBuilder) {
        let p = ctx.params;
        let o = &p.obstacle;
        let reach = p.max_speed_mps * qp.horizon() as f64 * p.dt_s;
        for (k, obs) in ctx.obstacles.iter().enumerate() {
            qp.set_subject(k as u32);
            let clearance = (ctx.position - obs.center).length() - obs.radius;
            match p.avoidance {
                Avoidance::Penalty => {
                    if clearance >= o.danger_m {
                        continue;
                    }
                    for (s, lin) in ctx.linearization.iter().enumerate() {
                        let n = unit_or(*lin - obs.center, DVec3::Z);
                        qp.add_linear(
                            Quantity::Position,
                            s + 1,
                            -self.weight.unwrap_or(o.weight) * n,
                        );
                    }
                }
                Avoidance::Constraint => {
                    // Rows only: nothing to add when they are not stored.
                    if clearance >= o.danger_m + reach || !qp.stores_rows() {
                        continue;
                    }
                    let bound = obs.radius + o.margin_m + o.buffer_m;
                    let angle = o.tie_break_rad * head_on_weight(ctx, obs.center);
                    for (s, lin) in ctx.linearization.iter().enumerate() {
                        let n = tie_break(unit_or(*lin - obs.center, DVec3::Z), angle);
                        qp.add_lower_bound(
                            Quantity::Position,
                            s + 1,
                            n,
                            bound + n.dot(obs.center),
                            true,
                        );
                    }
                }
            }
        }
    }
}

/// Cosine of the cone (3°) inside which an approach counts as head-on.
const HEAD_ON_COS: f64 = 0.998_629_534_754_573_8;

/// 0 when the vehicle's goal over the horizon is clearly to one side of the obstacle centre,
/// rising to 1 when it lies straight behind it (within 3°): there the half-space alone has no
/// sideways pull and the vehicle would stall, so the normal is turned by the tie-break angle.
pub fn head_on_weight(ctx: &TermContext<'_>, center: DVec3) -> f64 {
    let goal = match ctx.role {
        PlannerRole::Leader => ctx.reference.last().copied(),
        PlannerRole::Follower { offset } => ctx.leader_plan.last().map(|p| *p + offset),
    };
    let Some(goal) = goal else { return 0.0 };
    let (to_goal, to_center) = (goal - ctx.position, center - ctx.position);
    if to_goal.length() < 1e-3 || to_center.length() < 1e-9 {
        return 0.0;
    }
    let c = to_goal.normalize().dot(to_center.normalize());
    ((c - HEAD_ON_COS) / (1.0 - HEAD_ON_COS)).clamp(0.0, 1.0)
}

/// Inter-vehicle avoidance: the paper's linearised penalty (§3.4, §3.6) or buffered
/// separating half-spaces with slack and a tie-break rotation (§3.7).
#[derive(Debug, Clone, Copy, Default)]
pub struct VehicleAvoidance {
    /// Penalty weight b; `None`: the scenario's `planner.vehicle.weight`.
    pub weight: Option<f64>,
}

impl PlannerTerm for VehicleAvoidance {
    fn name(&self) -> &str {
        "vehicle_avoidance"
    }
    fn add_to(&self, ctx: &TermContext<'_>, qp: &mut QpBuilder) {
        let p = ctx.params;
        let v = &p.vehicle;
        let reach = 2.0 * p.max_speed_mps * qp.horizon() as f64 * p.dt_s;
        let cos_sin = (v.tie_break_rad.cos(), v.tie_break_rad.sin());
        let mut any_closing = false;
        for (k, &j) in ctx.neighbours.iter().enumerate() {
            qp.set_subject(j as u32);
            let other = &ctx.board.entries[j];
            let plan = ctx.neighbour_plan(k);
            let d = (ctx.position - other.position).length();
            match p.avoidance {
                Avoidance::Penalty => {
                    if d >= 2.0 * v.danger_m {
                        continue;
                    }
                    for (s, lin) in ctx.linearization.iter().enumerate() {
                        let m = unit_or(*lin - plan[s], DVec3::X);
                        qp.add_linear(
                            Quantity::Position,
                            s + 1,
                            -self.weight.unwrap_or(v.weight) * m,
                        );
                    }
                }
                Avoidance::Constraint => {
                    if d >= 2.0 * v.danger_m + reach {
                        continue;
                    }
                    any_closing |= separating_rows(ctx, qp, plan, cos_sin);
                }
            }
        }
        qp.set_subject(NO_SUBJECT);
        if any_closing && v.terminal == Terminal::Stop {
            // End at rest: the shifted plan (holding still) stays a feasible, safe answer.
            let n = qp.horizon();
            for e in DVec3::AXES {
                qp.add_lower_bound(Quantity::Velocity, n, e, 0.0, true);
                qp.add_lower_bound(Quantity::Velocity, n, -e, 0.0, true);
            }
        }
        if any_closing && v.right_hand_rule {
            right_hand_push(ctx, qp);
        }
    }
}

/// The buffered separating half-spaces (§3.7) against one neighbour's plan, soft, with the
/// tie-break turn, the segment rows and the no-closing terminal row as configured. Returns
/// whether the neighbour is closing (its plan comes within the danger distance 2 d_D).
/// `cos_sin`: cosine and sine of the tie-break angle.
fn separating_rows(
    ctx: &TermContext<'_>,
    qp: &mut QpBuilder,
    plan: &[DVec3],
    cos_sin: (f64, f64),
) -> bool {
    let v = &ctx.params.vehicle;
    if !qp.stores_rows() {
        // Only whether j is closing adds anything then (the right-hand rule's costs).
        let near = |(lin, q): (&DVec3, &DVec3)| (*lin - *q).length() < 2.0 * v.danger_m;
        return ctx.linearization.iter().zip(plan).any(near);
    }
    let mut closing = false;
    let mut last_normal = DVec3::ZERO;
    for (s, lin) in ctx.linearization.iter().enumerate() {
        // One length for the closing test and the normal.
        let (len, m) = separating_normal(*lin - plan[s], v.tie_break_rad != 0.0, cos_sin);
        closing |= len < 2.0 * v.danger_m;
        let mid = 0.5 * (*lin + plan[s]);
        let bound = m.dot(mid) + v.margin_m + 0.5 * v.buffer_m;
        qp.add_lower_bound(Quantity::Position, s + 1, m, bound, true);
        last_normal = m;
        if v.segment_rows && s > 0 {
            qp.add_lower_bound(Quantity::Position, s, m, bound, true);
        }
    }
    if closing && v.terminal == Terminal::NoClosing {
        // The shifted plan continues at the end velocity: not towards j.
        qp.add_lower_bound(Quantity::Velocity, qp.horizon(), last_normal, 0.0, true);
    }
    closing
}

/// Speed below which a vehicle with closing neighbours and a distant target counts as stuck
/// [m/s].
const STUCK_SPEED_MPS: f64 = 0.5;
/// Target distance beyond which a slow vehicle is stuck rather than arriving \[m\].
const STUCK_DISTANCE_M: f64 = 1.0;

/// The right-hand rule of the buffered-Voronoi literature (Zhou et al. 2017): a vehicle that
/// is stuck (slow, its target more than 1 m away, a neighbour closing) also pulls to the
/// right of its target direction, as if the target were 1 m to its right. Every vehicle turns
/// the same way, so a frozen ring starts to rotate and unwinds as a roundabout; the rows are
/// untouched, so safety is not traded.
fn right_hand_push(ctx: &TermContext<'_>, qp: &mut QpBuilder) {
    if ctx.velocity.length() >= STUCK_SPEED_MPS {
        return;
    }
    let n = qp.horizon();
    let target = match ctx.role {
        PlannerRole::Leader => ctx.reference.get(n - 1).copied(),
        PlannerRole::Follower { offset } => ctx.leader_plan.get(n - 1).map(|p| *p + offset),
    };
    let Some(target) = target else { return };
    let d = (target - ctx.position).truncate();
    if d.length() < STUCK_DISTANCE_M {
        return;
    }
    let d = d.normalize();
    // Right of the heading, in the horizontal plane.
    let right = DVec3::new(d.y, -d.x, 0.0);
    let w = 6.0 * ctx.params.tracking_weight;
    for s in 1..=n {
        qp.add_linear(Quantity::Position, s, -w * right);
    }
}

/// Keeps every predicted altitude within `[min_m, max_m]` as soft rows whose violation σ
/// costs `weight·σ + ½σ²` (an exact penalty: no violation when the band can be held).
#[derive(Debug, Clone, Copy)]
pub struct AltitudeBand {
    /// Lowest altitude \[m\] (−∞: none).
    pub min_m: f64,
    /// Highest altitude \[m\] (+∞: none).
    pub max_m: f64,
    /// Linear price of a violation.
    pub weight: f64,
}

impl PlannerTerm for AltitudeBand {
    fn name(&self) -> &str {
        "altitude_band"
    }
    fn add_to(&self, _ctx: &TermContext<'_>, qp: &mut QpBuilder) {
        for s in 1..=qp.horizon() {
            if self.min_m.is_finite() {
                qp.add_soft_lower_bound(Quantity::Position, s, DVec3::Z, self.min_m, self.weight);
            }
            if self.max_m.is_finite() {
                qp.add_soft_lower_bound(Quantity::Position, s, -DVec3::Z, -self.max_m, self.weight);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::planner::prediction::Prediction;

    #[test]
    fn obstacle_penalty_linear_term_matches_spec() {
        // An obstacle at +x: n̄ = (−1, 0, 0) at every s gives q_x = [1225, 735, 367.5, 122.5, 0].
        let params = PlannerParams {
            avoidance: Avoidance::Penalty,
            ..Default::default()
        };
        let lin = vec![DVec3::ZERO; 5];
        let obstacles = [SphereObstacle {
            center: DVec3::new(4.0, 0.0, 0.0),
            radius: 3.0,
        }];
        let board = PlanBoard::default();
        let ctx = TermContext {
            me: 0,
            role: PlannerRole::Leader,
            position: DVec3::ZERO,
            velocity: DVec3::ZERO,
            reference: &[],
            leader_plan: &lin,
            linearization: &lin,
            board: &board,
            neighbours: &[],
            neighbour_plans: &[],
            obstacles: &obstacles,
            params: &params,
        };
        let mut qp = QpBuilder::new(Prediction::new(0.35, 5));
        qp.reset(DVec3::ZERO, DVec3::ZERO);
        ObstacleAvoidance::default().add_to(&ctx, &mut qp);
        let want = [1225.0, 735.0, 367.5, 122.5, 0.0];
        for m in 0..5 {
            assert!(
                (qp.linear[m] - want[m]).abs() < 1e-9,
                "q = {:?}",
                &qp.linear[..5]
            );
            assert_eq!(qp.linear[5 + m], 0.0);
        }
    }

    /// The terminal rows are added only when a neighbour's plan comes within the danger
    /// distance 2 d_D, not for a neighbour flying alongside: one row (no closing at the end)
    /// per closing neighbour, or six (v(k+N) = 0) for the stop rule.
    #[test]
    fn terminal_rows_only_for_a_closing_neighbour() {
        use crate::mpc::planner::BoardEntry;
        assert_eq!(
            PlannerParams::default().vehicle.terminal,
            Terminal::NoClosing
        );
        let rows_with = |neighbour_plan: Vec<DVec3>, terminal: Terminal| {
            let mut params = PlannerParams::default();
            params.vehicle.terminal = terminal;
            let lin: Vec<DVec3> = (1..=5)
                .map(|s| DVec3::new(s as f64 * 0.35, 0.0, 3.0))
                .collect();
            let board = PlanBoard {
                entries: vec![
                    BoardEntry {
                        position: DVec3::new(0.0, 0.0, 3.0),
                        plan: lin.clone(),
                    },
                    BoardEntry {
                        position: neighbour_plan[0],
                        plan: neighbour_plan.clone(),
                    },
                ],
            };
            let ctx = TermContext {
                me: 0,
                role: PlannerRole::Leader,
                position: DVec3::new(0.0, 0.0, 3.0),
                velocity: DVec3::new(1.0, 0.0, 0.0),
                reference: &[],
                leader_plan: &lin,
                linearization: &lin,
                board: &board,
                neighbours: &[1],
                neighbour_plans: &neighbour_plan,
                obstacles: &[],
                params: &params,
            };
            let mut qp = QpBuilder::new(Prediction::new(0.35, 5));
            qp.reset(ctx.position, ctx.velocity);
            VehicleAvoidance::default().add_to(&ctx, &mut qp);
            qp.soft_rows().len()
        };
        // Alongside, 3 m to the side, same speed; head-on from 4 m (within 2.5 m soon).
        let alongside: Vec<DVec3> = (1..=5)
            .map(|s| DVec3::new(s as f64 * 0.35, 3.0, 3.0))
            .collect();
        let head_on: Vec<DVec3> = (1..=5)
            .map(|s| DVec3::new(4.0 - s as f64 * 0.35, 0.3, 3.0))
            .collect();
        let extra = |plan: &Vec<DVec3>, t| {
            rows_with(plan.clone(), t) - rows_with(plan.clone(), Terminal::None)
        };
        assert_eq!(extra(&alongside, Terminal::NoClosing), 0);
        assert_eq!(extra(&alongside, Terminal::Stop), 0);
        assert_eq!(extra(&head_on, Terminal::NoClosing), 1);
        assert_eq!(extra(&head_on, Terminal::Stop), 6);
    }

    #[test]
    fn tie_break_keeps_unit_length_and_turns_left() {
        let n = tie_break(DVec3::X, 0.2);
        assert!((n.length() - 1.0).abs() < 1e-12);
        assert!(n.y > 0.0 && (n.x - 0.2f64.cos()).abs() < 1e-12);
        let v = tie_break(DVec3::Z, 0.2);
        assert!((v.length() - 1.0).abs() < 1e-12 && v.z < 1.0);
    }

    #[test]
    fn separating_normal_is_the_tie_break_of_the_direction() {
        let mut seed = 0x2f6b_93c1_5e0d_a7b3u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut ds: Vec<DVec3> = (0..2000)
            .map(|k| DVec3::new(next(), next(), next()) * 10f64.powi(k % 9 - 4))
            .collect();
        // Vertical, nearly vertical, tiny and zero differences take the fallbacks.
        ds.extend([
            DVec3::Z * 3.0,
            -DVec3::Z,
            DVec3::new(1e-9, 0.0, 2.0),
            DVec3::new(1e-7, 1e-7, 0.0),
            DVec3::ZERO,
        ]);
        for angle in [0.0, 0.2, -0.5] {
            let cs = (f64::cos(angle), f64::sin(angle));
            for d in &ds {
                let (len, m) = separating_normal(*d, angle != 0.0, cs);
                let (want_len, n) = length_and_unit_or(*d, DVec3::X);
                let want = if angle == 0.0 { n } else { turn(n, cs.0, cs.1) };
                assert_eq!(len.to_bits(), want_len.to_bits());
                assert!((m - want).length() <= 1e-14, "{d:?}: {m:?} vs {want:?}");
                assert!((m.length() - 1.0).abs() < 1e-14, "{d:?}: {m:?}");
            }
        }
    }
}
