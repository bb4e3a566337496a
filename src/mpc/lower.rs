//! The lower layer of spec §2 as pure functions: the translational MPC (z, then xy with a
//! time-varying input gain), the roll/pitch reference extraction (§2.4), and the rotational MPC.
//!
//! Each loop takes the closed-form optimum when its whole move sequence satisfies the loop's
//! limits (then it *is* the constrained optimum) and solves the constrained QP with clarabel
//! otherwise (§2.7). A failed QP falls back to the closed-form move clipped to the limits.

use std::sync::{Arc, OnceLock};

use glam::DVec3;

use super::active_set;
use super::axis::{AxisMpc, AxisWeights};
use super::qp;
use super::qp_capture::{self, ConeSnapshot, QpOrigin, QpSnapshot};
use super::quadrotor::{Airframe, GRAVITY, QuadState};
use super::tilt_cone;

/// How one loop's command was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolvePath {
    /// The unconstrained optimum satisfied every limit.
    ClosedForm,
    /// A limit would bind: the active-set method solved the constrained QP.
    ActiveSet,
    /// A limit would bind: clarabel solved the constrained QP (the configured solver, or the
    /// xy loop's tilt cone).
    Clarabel,
    /// The active-set method gave no answer; clarabel solved the QP.
    Rescued,
    /// The constrained QP failed; the closed-form move was clipped instead.
    Fallback,
}

impl SolvePath {
    /// Whether a constrained QP was solved (by either solver).
    pub fn is_constrained(self) -> bool {
        !matches!(self, Self::ClosedForm)
    }
}

/// What a loop does when its closed-form move sequence would violate a limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitHandling {
    /// Solve the constrained QP with clarabel: the exact constrained MPC.
    #[default]
    Qp,
    /// Clip the closed-form first move (the paper's unconstrained law plus saturation).
    Clip,
}

/// A reference point for the translational loops: position, velocity, acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TranslationalReference {
    /// Position \[m\].
    pub position: DVec3,
    /// Velocity [m/s].
    pub velocity: DVec3,
    /// Acceleration feed-forward [m/s²].
    pub acceleration: DVec3,
}

/// Output of the translational MPC: thrust and attitude references.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttitudeTarget {
    /// Total thrust U1 \[N\].
    pub thrust_n: f64,
    /// Roll, pitch, yaw references \[rad\].
    pub attitude_rad: DVec3,
}

/// Most β cells a shared xy table holds; an airframe whose U1_max/m needs more falls back to
/// each vehicle's own last-β cache.
const MAX_BETA_CELLS: usize = 100_000;

/// The xy loop's condensed problem per β cell (β = k · resolution), built on first use and
/// shared by every vehicle of the model: a swarm computes each cell once, not once per
/// vehicle each time its thrust crosses a cell. A cell is a pure function of the weights and
/// β, so who builds it first does not change the result.
#[derive(Debug, Default)]
pub struct XyGainTable {
    resolution: f64,
    cells: Vec<OnceLock<Option<AxisMpc>>>,
}

impl XyGainTable {
    /// Cells of `resolution` up to `beta_max` (empty when that would exceed the cap).
    pub fn new(resolution: f64, beta_max: f64) -> Self {
        let k = (beta_max / resolution).ceil() + 1.0;
        let n = if k.is_finite() && k >= 0.0 && (k as usize) <= MAX_BETA_CELLS {
            k as usize + 1
        } else {
            0
        };
        Self {
            resolution,
            cells: (0..n).map(|_| OnceLock::new()).collect(),
        }
    }

    /// Cell `k` (β = `beta`), building it on first use; `None` when the table does not cover
    /// it (then the caller builds its own).
    fn get(&self, weights: &AxisWeights, k: f64, beta: f64) -> Option<Option<&AxisMpc>> {
        let cell = self.cells.get(k as usize)?;
        Some(cell.get_or_init(|| AxisMpc::new(weights, beta)).as_ref())
    }
}

/// Precomputed lower-layer gains that do not depend on the vehicle's state.
#[derive(Debug, Clone)]
pub struct LowerLayerModel {
    /// Airframe the gains were built for.
    pub frame: Airframe,
    /// z loop (β = 1/m).
    pub z: AxisMpc,
    /// xy loop weights (β varies with U1).
    pub xy_weights: AxisWeights,
    /// Roll, pitch and yaw loops.
    pub attitude: [AxisMpc; 3],
    /// Tilt limit θ_max \[rad\].
    pub tilt_max_rad: f64,
    /// Grid on which the xy gain is cached [m/s²].
    pub beta_resolution: f64,
    /// The xy gains per β cell, shared by all vehicles (used while its resolution is
    /// `beta_resolution`).
    pub xy_table: Arc<XyGainTable>,
    /// Limit handling of the translational loops.
    pub position_limits: LimitHandling,
    /// Limit handling of the rotational loops.
    pub attitude_limits: LimitHandling,
    /// Solver of the constrained QPs (box-limited loops, and the xy loop's tilt cone by
    /// cutting planes, [`tilt_cone`]).
    pub qp_solver: super::QpSolver,
}

impl LowerLayerModel {
    /// Builds every gain once; `None` if a weight set gives a non-positive-definite Hessian.
    pub fn new(
        frame: Airframe,
        z: AxisWeights,
        xy: AxisWeights,
        attitude: AxisWeights,
        tilt_max_rad: f64,
    ) -> Option<Self> {
        let i = frame.inertia_kgm2;
        Some(Self {
            z: AxisMpc::new(&z, 1.0 / frame.mass_kg)?,
            xy_weights: xy,
            attitude: [
                AxisMpc::new(&attitude, frame.arm_m / i.x)?,
                AxisMpc::new(&attitude, frame.arm_m / i.y)?,
                AxisMpc::new(&attitude, 1.0 / i.z)?,
            ],
            xy_table: Arc::new(XyGainTable::new(0.01, frame.max_thrust_n() / frame.mass_kg)),
            frame,
            tilt_max_rad,
            beta_resolution: 0.01,
            position_limits: LimitHandling::Qp,
            attitude_limits: LimitHandling::Qp,
            qp_solver: super::QpSolver::ActiveSet,
        })
    }
}

/// Per-vehicle translational controller state: integrators and the cached xy gain.
#[derive(Debug, Clone, Default)]
pub struct TranslationalState {
    /// Integral of the position error ξ [m·s].
    pub integral: DVec3,
    /// xy condensed problem for the last quantised β, when the model's shared table does not
    /// cover it.
    pub xy_cache: Option<AxisMpc>,
    /// The z loop's bounds at its last box QP (the next one's warm start).
    pub z_warm: active_set::BoxWarm,
}

/// Per-vehicle rotational controller state.
#[derive(Debug, Clone, Copy, Default)]
pub struct RotationalState {
    /// Integral of the angle error ξ [rad·s].
    pub integral: DVec3,
    /// Each axis loop's bounds at its last box QP (the next one's warm start).
    pub box_warm: [active_set::BoxWarm; 3],
}

/// How far an unconstrained move may pass its bound and still count as inside.
const WITHIN_TOL: f64 = 1e-9;

/// The box and how it is handled, with the loop's warm start (updated by the solve).
struct BoxSpec<'a> {
    lo: f64,
    hi: f64,
    limits: LimitHandling,
    solver: super::QpSolver,
    warm: &'a mut active_set::BoxWarm,
}

/// One box-limited axis move: closed form when it fits, else the active-set method
/// (warm-started from the loop's last bounds), else clarabel.
fn box_limited_move(mpc: &AxisMpc, e: [f64; 3], spec: BoxSpec<'_>) -> (f64, SolvePath) {
    let BoxSpec {
        lo,
        hi,
        limits,
        solver,
        warm,
    } = spec;
    let n = mpc.horizon;
    let (first, fits) = mpc.first_move_and_fit(e, lo - WITHIN_TOL, hi + WITHIN_TOL);
    if fits {
        *warm = active_set::BoxWarm::default();
        return (first, SolvePath::ClosedForm);
    }
    if limits == LimitHandling::Clip {
        return (first.clamp(lo, hi), SolvePath::ClosedForm);
    }
    // Only here is a buffer needed (horizons are at most 50 moves).
    let mut buf = [0.0; 64];
    mpc.linear_term(e, &mut buf[..n]);
    let g = &buf[..n];
    let mut rescued = false;
    if solver == super::QpSolver::ActiveSet {
        qp_capture::record(|| box_snapshot(&mpc.hessian, g, lo, hi, *warm));
        match active_set::solve_box(&mpc.hessian, g, lo, hi, warm) {
            Ok(u0) => return (u0.clamp(lo, hi), SolvePath::ActiveSet),
            Err(_) => rescued = true,
        }
    }
    match qp::solve_box(&mpc.hessian, g, lo, hi) {
        Ok(x) if rescued => (x[0].clamp(lo, hi), SolvePath::Rescued),
        Ok(x) => (x[0].clamp(lo, hi), SolvePath::Clarabel),
        Err(_) => (first.clamp(lo, hi), SolvePath::Fallback),
    }
}

/// The box QP as a recorded problem (rows as [`active_set::solve_box`] builds them), with
/// the warm start it was given.
fn box_snapshot(
    hess: &super::dense::Mat,
    g: &[f64],
    lo: f64,
    hi: f64,
    warm: active_set::BoxWarm,
) -> QpSnapshot {
    let n = g.len();
    let mut hard = Vec::with_capacity(2 * n);
    for k in 0..n {
        let mut e = vec![0.0; n];
        e[k] = 1.0;
        hard.push((e.clone(), hi));
        e[k] = -1.0;
        hard.push((e, -lo));
    }
    QpSnapshot {
        origin: QpOrigin::LowerBox,
        hessian: hess.clone(),
        linear: g.to_vec(),
        hard,
        soft: Vec::new(),
        warm: warm.rows(),
        warm_free: Vec::new(),
        along: None,
    }
}

/// The translational MPC of §2.2-2.4: altitude loop, then the xy loop with β = U1/m.
/// Updates the integrators after the command (forward Euler). Returns the target and the
/// paths taken by the z and xy loops.
pub fn translational_step(
    model: &LowerLayerModel,
    state: &mut TranslationalState,
    s: &QuadState,
    r: &TranslationalReference,
) -> (AttitudeTarget, [SolvePath; 2]) {
    let frame = &model.frame;
    let m = frame.mass_kg;
    let dt = model.xy_weights.dt_s;
    let err = s.position - r.position;
    let derr = s.velocity - r.velocity;

    // z loop (§2.2): U1 = (m(g + z̈_r) + δ) / max(cos θmax, cφcθ), U1 ∈ [0, U1_max].
    let tilt_cos = (s.attitude.x.cos() * s.attitude.y.cos()).max(model.tilt_max_rad.cos());
    let ff = m * (GRAVITY + r.acceleration.z);
    let u1_max = frame.max_thrust_n();
    let e_z = [err.z, derr.z, state.integral.z];
    let z_box = BoxSpec {
        lo: -ff,
        hi: u1_max * tilt_cos - ff,
        limits: model.position_limits,
        solver: model.qp_solver,
        warm: &mut state.z_warm,
    };
    let (dz, z_path) = box_limited_move(&model.z, e_z, z_box);
    let u1 = ((ff + dz) / tilt_cos).clamp(0.0, u1_max);

    // xy loop (§2.3): β = U1/m, gain cached on a β grid.
    let xy = xy_gain(model, &mut state.xy_cache, u1 / m);
    let limit = model.tilt_max_rad.sin();
    let u1_safe = u1.max(1e-3);
    let ffx = (m * r.acceleration.x / u1_safe).clamp(-1.0, 1.0);
    let ffy = (m * r.acceleration.y / u1_safe).clamp(-1.0, 1.0);
    let (ux, uy, xy_path) = match xy {
        Some(xy) => xy_moves(
            xy,
            [err.x, derr.x, state.integral.x],
            [err.y, derr.y, state.integral.y],
            (ffx, ffy),
            limit,
            model.position_limits,
            model.qp_solver,
        ),
        None => (ffx, ffy, SolvePath::Fallback),
    };
    // Final guard: the tilt limit holds whatever path was taken.
    let norm = (ux * ux + uy * uy).sqrt();
    let scale = if norm > limit { limit / norm } else { 1.0 };
    let (ux, uy) = (ux * scale, uy * scale);

    // §2.4: exact inverse of the thrust direction for the current yaw.
    let (spsi, cpsi) = s.attitude.z.sin_cos();
    let roll = (ux * spsi - uy * cpsi).clamp(-1.0, 1.0).asin();
    let pitch = ((ux * cpsi + uy * spsi) / roll.cos())
        .clamp(-1.0, 1.0)
        .asin();

    state.integral += err * dt;
    let target = AttitudeTarget {
        thrust_n: u1,
        attitude_rad: DVec3::new(roll, pitch, 0.0),
    };
    (target, [z_path, xy_path])
}

/// The xy loop's MPC for thrust over mass `beta`, on the model's β grid: from the shared
/// table, or built into the vehicle's own cache (None when it cannot be built).
fn xy_gain<'a>(
    model: &'a LowerLayerModel,
    xy_cache: &'a mut Option<AxisMpc>,
    beta: f64,
) -> Option<&'a AxisMpc> {
    let k = (beta / model.beta_resolution).round().max(1.0);
    let beta_q = k * model.beta_resolution;
    let table = &model.xy_table;
    let shared = (table.resolution == model.beta_resolution)
        .then(|| table.get(&model.xy_weights, k, beta_q))
        .flatten();
    match shared {
        Some(xy) => xy,
        None => {
            let cached = xy_cache.as_ref().is_some_and(|c| c.beta == beta_q);
            if !cached {
                *xy_cache = AxisMpc::new(&model.xy_weights, beta_q);
            }
            xy_cache.as_ref()
        }
    }
}

/// `hypot(a, b) ≤ r`, the same verdict, mostly without the `hypot`: the computed
/// `|a| + |b|` is at least the exact sum less half an ulp, the exact hypot at most the exact
/// sum, and the computed hypot within an ulp of the exact, so a computed sum within
/// `r / (1 + 1e-15)` puts the computed hypot within `r` as well.
fn in_disc(a: f64, b: f64, r: f64) -> bool {
    a.abs() + b.abs() <= r / (1.0 + 1e-15) || a.hypot(b) <= r
}

fn xy_moves(
    xy: &AxisMpc,
    ex: [f64; 3],
    ey: [f64; 3],
    ff: (f64, f64),
    limit: f64,
    limits: LimitHandling,
    solver: super::QpSolver,
) -> (f64, f64, SolvePath) {
    let n = xy.horizon;
    let mut mx = [0.0; 32];
    let mut my = [0.0; 32];
    xy.unconstrained_moves(ex, &mut mx[..n]);
    xy.unconstrained_moves(ey, &mut my[..n]);
    let fits = (0..n).all(|k| in_disc(ff.0 + mx[k], ff.1 + my[k], limit + 1e-9));
    if fits || limits == LimitHandling::Clip {
        return (ff.0 + mx[0], ff.1 + my[0], SolvePath::ClosedForm);
    }
    let mut gx = [0.0; 32];
    let mut gy = [0.0; 32];
    xy.linear_term(ex, &mut gx[..n]);
    xy.linear_term(ey, &mut gy[..n]);
    let (gx, gy) = (&gx[..n], &gy[..n]);
    let mut rescued = false;
    if solver == super::QpSolver::ActiveSet {
        qp_capture::record_cone(|| ConeSnapshot {
            hessian: xy.hessian.clone(),
            gx: gx.to_vec(),
            gy: gy.to_vec(),
            feed_forward: ff,
            limit,
        });
        match tilt_cone::solve_pair_norm(&xy.hessian, gx, gy, ff, limit) {
            Ok((dx, dy, _)) => return (ff.0 + dx[0], ff.1 + dy[0], SolvePath::ActiveSet),
            Err(_) => rescued = true,
        }
    }
    match qp::solve_pair_norm(&xy.hessian, gx, gy, ff, limit) {
        Ok((dx, dy)) if rescued => (ff.0 + dx[0], ff.1 + dy[0], SolvePath::Rescued),
        Ok((dx, dy)) => (ff.0 + dx[0], ff.1 + dy[0], SolvePath::Clarabel),
        Err(_) => (ff.0 + mx[0], ff.1 + my[0], SolvePath::Fallback),
    }
}

/// Rotational command: U2, U3 \[N\], U4 [N·m] and the paths of the three loops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueCommand {
    /// Roll force difference U2 \[N\].
    pub u2_n: f64,
    /// Pitch force difference U3 \[N\].
    pub u3_n: f64,
    /// Yaw torque U4 [N·m].
    pub u4_nm: f64,
}

/// Bounds on U2/U3 and U4 that the rotors can deliver at thrust `u1` (with the other torques
/// zero): keeps every Ωᵢ² within [0, Ω_max²].
pub fn torque_limits(frame: &Airframe, u1: f64) -> (f64, f64) {
    let b = frame.thrust_coeff;
    let w2max = frame.rotor_speed_max_radps.powi(2);
    let base = u1 / (4.0 * b);
    let force = (u1 / 2.0).min(2.0 * b * w2max - u1 / 2.0).max(0.0);
    let yaw = (4.0 * frame.drag_coeff * base.min(w2max - base)).max(0.0);
    (force, yaw)
}

/// The rotational MPC of §2.5 for one vehicle. Updates the integrators after the command.
pub fn rotational_step(
    model: &LowerLayerModel,
    state: &mut RotationalState,
    s: &QuadState,
    target: &AttitudeTarget,
    dt: f64,
) -> (TorqueCommand, [SolvePath; 3]) {
    let (force_lim, yaw_lim) = torque_limits(&model.frame, target.thrust_n);
    let err = s.attitude - target.attitude_rad;
    let mut out = [0.0; 3];
    let mut paths = [SolvePath::ClosedForm; 3];
    for axis in 0..3 {
        let e = [err[axis], s.rates[axis], state.integral[axis]];
        let lim = if axis == 2 { yaw_lim } else { force_lim };
        let spec = BoxSpec {
            lo: -lim,
            hi: lim,
            limits: model.attitude_limits,
            solver: model.qp_solver,
            warm: &mut state.box_warm[axis],
        };
        let (u, path) = box_limited_move(&model.attitude[axis], e, spec);
        out[axis] = u;
        paths[axis] = path;
    }
    state.integral += err * dt;
    (
        TorqueCommand {
            u2_n: out[0],
            u3_n: out[1],
            u4_nm: out[2],
        },
        paths,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_disc_check_gives_hypots_verdict() {
        let mut r = crate::mpc::test_numbers::Lcg(5);
        let mut next = move || r.next();
        let mut cases = vec![
            (f64::NAN, 0.1),
            (f64::INFINITY, f64::NAN),
            (0.0, -0.0),
            (0.3, 0.4),
        ];
        cases.extend((0..20_000).map(|_| (next() * 0.6, next() * 0.6)));
        // One component near zero: the sum and the hypot almost agree.
        cases.extend((0..5_000).map(|_| (next() * 0.5, next() * 1e-9)));
        for (a, b) in cases {
            let h = a.hypot(b);
            for r in [
                0.5,
                h,
                h.next_down(),
                h.next_up(),
                a.abs() + b.abs(),
                (a.abs() + b.abs()).next_down(),
            ] {
                assert_eq!(in_disc(a, b, r), h <= r, "a {a}, b {b}, r {r}");
            }
        }
    }

    fn model() -> LowerLayerModel {
        let t = |dt, n, q, r, w| AxisWeights {
            dt_s: dt,
            horizon: n,
            input_weight: q,
            tracking_weight: r,
            state_weights: w,
        };
        LowerLayerModel::new(
            Airframe::default(),
            t(0.09, 3, 10.0, 1e4, [1.0, 0.1, 0.1]),
            t(0.09, 10, 10.0, 1e4, [1.0, 0.1, 0.1]),
            t(0.01, 10, 1.0, 1e4, [1.0, 0.0, 1.0]),
            30f64.to_radians(),
        )
        .unwrap()
    }

    #[test]
    fn hover_on_reference_commands_hover() {
        let m = model();
        let mut st = TranslationalState::default();
        let s = QuadState::at_rest(DVec3::new(0.0, 0.0, 1.0));
        let r = TranslationalReference {
            position: s.position,
            ..Default::default()
        };
        let (t, paths) = translational_step(&m, &mut st, &s, &r);
        assert!((t.thrust_n - 0.74 * GRAVITY).abs() < 1e-9);
        assert_eq!(t.attitude_rad, DVec3::ZERO);
        assert_eq!(paths, [SolvePath::ClosedForm; 2]);
    }

    #[test]
    fn large_error_takes_the_constrained_path_and_respects_limits() {
        let m = model();
        let mut st = TranslationalState::default();
        let s = QuadState::at_rest(DVec3::new(0.0, 0.0, 1.0));
        let r = TranslationalReference {
            position: DVec3::new(5.0, 5.0, 3.0),
            ..Default::default()
        };
        let (t, paths) = translational_step(&m, &mut st, &s, &r);
        assert!(t.thrust_n <= m.frame.max_thrust_n() + 1e-9);
        let tilt = (t.attitude_rad.x.cos() * t.attitude_rad.y.cos()).acos();
        assert!(tilt <= 30f64.to_radians() + 1e-6, "tilt {tilt}");
        assert_eq!(paths[1], SolvePath::ActiveSet);
        // The reference path agrees: clarabel's cone.
        let mut c = m.clone();
        c.qp_solver = crate::mpc::QpSolver::Clarabel;
        let (tc, pc) = translational_step(&c, &mut TranslationalState::default(), &s, &r);
        assert_eq!(pc[1], SolvePath::Clarabel);
        assert!((tc.attitude_rad - t.attitude_rad).abs().max_element() < 1e-5);
        // Heading for +x,+y: pitch forward (+θ) and roll towards +y (−φ).
        assert!(t.attitude_rad.y > 0.0 && t.attitude_rad.x < 0.0);
    }

    #[test]
    fn torque_limits_keep_rotors_in_range() {
        let m = model();
        let u1 = 0.74 * GRAVITY;
        let (f, y) = torque_limits(&m.frame, u1);
        assert!(f > 0.0 && y > 0.0);
        // The squared rotor speeds the inverse map asks for *before* its clamp: at the limit
        // every one is inside [0, Ω_max²] and one touches a bound (the limit is tight); 1 %
        // beyond it, one leaves the range.
        let (b, d) = (m.frame.thrust_coeff, m.frame.drag_coeff);
        let w2max = m.frame.rotor_speed_max_radps.powi(2);
        let base = u1 / (4.0 * b);
        let unclamped = |u2: f64, u4: f64| {
            let yaw = u4 / (4.0 * d);
            [
                base - yaw,
                base - u2 / (2.0 * b) + yaw,
                base - yaw,
                base + u2 / (2.0 * b) + yaw,
            ]
        };
        let tol = 1e-9 * w2max;
        let inside = |sq: [f64; 4]| sq.iter().all(|s| *s >= -tol && *s <= w2max + tol);
        let touches = |sq: [f64; 4]| sq.iter().any(|s| s.abs() < tol || (s - w2max).abs() < tol);
        for sq in [
            unclamped(f, 0.0),
            unclamped(-f, 0.0),
            unclamped(0.0, y),
            unclamped(0.0, -y),
        ] {
            assert!(
                inside(sq) && touches(sq),
                "{sq:?} in [0, {w2max}] and tight"
            );
        }
        for sq in [unclamped(1.01 * f, 0.0), unclamped(0.0, 1.01 * y)] {
            assert!(!inside(sq), "beyond the limit leaves the range: {sq:?}");
        }
        // And the map's own output at the limit needs no clamping: it reproduces the command.
        let w = super::super::quadrotor::rotor_speeds_from_commands(&m.frame, u1, f, 0.0, 0.0);
        let back = super::super::quadrotor::actuation_from_rotor_speeds(&m.frame, w);
        assert!(
            (back.u1_n - u1).abs() < 1e-9 && (back.u2_n - f).abs() < 1e-9,
            "{back:?}"
        );
    }
}
