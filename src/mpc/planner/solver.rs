//! Solving one vehicle's planner QP: closed form when no row binds; otherwise the dense
//! active-set method warm-started from this vehicle's previous active set, with clarabel (one
//! solver per vehicle, built once per row layout and updated in place) when it gives no
//! answer or is configured instead; and the fallback of spec §3.11 when a solve fails.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSolver, IPSolver, SupportedConeT};
use glam::DVec3;

use super::builder::{QpBuilder, Quantity, carry_keys};
use super::{PlannerParams, Prediction};
use crate::mpc::QpSolver;
use crate::mpc::active_set::{ActiveSet, ActiveSetFailure};
use crate::mpc::dense::Mat;
use crate::mpc::qp::{self, QpFailure};
use crate::mpc::qp_capture::{self, QpOrigin, QpSnapshot};

/// How this tick's accelerations were obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanOutcome {
    /// The unconstrained optimum satisfied every row: it is the exact answer.
    ClosedForm,
    /// A QP solver answered (see [`PlannerSolver::counts`] for which).
    Solved,
    /// The solve failed; the previous plan, shifted, was used (§3.11 step 1).
    ShiftedPrevious,
    /// The solve failed with no usable previous plan, or too often in a row: braking.
    Brake,
}

impl PlanOutcome {
    /// Whether the QP itself produced the answer.
    pub fn is_solved(self) -> bool {
        matches!(self, Self::ClosedForm | Self::Solved)
    }
}

/// A CSC sparsity pattern (column pointers and row indices).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
struct Pattern {
    colptr: Vec<usize>,
    rowval: Vec<usize>,
}

impl Pattern {
    fn clear(&mut self) {
        self.colptr.clear();
        self.rowval.clear();
    }
}

struct CachedSolver {
    m: usize,
    p: Pattern,
    a: Pattern,
    solver: DefaultSolver<f64>,
}

/// Which solver answered this vehicle's constrained QPs, summed over its ticks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QpCounts {
    /// Answered by the active-set method.
    pub active_set: u64,
    /// Answered by clarabel as the configured solver.
    pub clarabel: u64,
    /// The active-set method gave no answer; clarabel answered.
    pub rescued: u64,
    /// Active-set iterations (rows added or dropped after the warm start).
    pub active_set_iterations: u64,
    /// Rows of the warm-start guess that were kept.
    pub warm_rows_kept: u64,
}

thread_local! {
    /// The active-set method's workspace, one per thread and shared by the vehicles it
    /// plans for. A solve reads nothing a previous one left (every buffer is rebuilt or
    /// written before it is read), so sharing changes no answer; it keeps ~100 KB of row,
    /// factor and pricing buffers warm in the cache instead of one cold copy per vehicle
    /// (64 vehicles' copies are ~8 MB).
    static WORKSPACE: std::cell::RefCell<ActiveSet> = std::cell::RefCell::new(ActiveSet::default());
}

/// The planner solver state of one vehicle.
pub struct PlannerSolver {
    builder: QpBuilder,
    /// The Cholesky factor of this pass's Hessian (from the closed-form try), which the
    /// active-set method then starts from; `None` when H is not positive definite.
    h_factor: Option<Mat>,
    /// The H that `h_factor` factors.
    h_factored: Mat,
    /// Keys of the rows tight at the last active-set answer (sorted).
    warm_keys: Vec<u64>,
    /// Keys of the soft rows whose slack was free at the last active-set answer (sorted).
    warm_free_keys: Vec<u64>,
    /// Ticks begun since the warm keys were stored (each moves the horizon one step).
    warm_age: usize,
    warm: Vec<usize>,
    warm_free: Vec<usize>,
    /// Which solver answered, summed.
    pub counts: QpCounts,
    cached: Option<CachedSolver>,
    p_nz: Vec<f64>,
    a_nz: Vec<f64>,
    p_pattern: Pattern,
    a_pattern: Pattern,
    q: Vec<f64>,
    b: Vec<f64>,
    x: Vec<f64>,
    consecutive_failures: u32,
    /// Accelerations chosen on the last tick, a(k+m|k), m = 0..N−1.
    pub accelerations: Vec<DVec3>,
    /// Force the next clarabel solves to fail (a test hook for the fallback path).
    pub inject_failure: bool,
    /// Clarabel solvers built (a new row layout) and updated in place.
    pub rebuilds: u64,
    /// Solves that reused the solver with `update_*`.
    pub updates: u64,
    /// Interior-point iterations summed over clarabel solves.
    pub iterations: u64,
}

// The ECS stores one solver per vehicle in a component.
const _: () = {
    const fn assert_send<T: Send>() {}
    assert_send::<PlannerSolver>();
};

impl PlannerSolver {
    /// A solver for this planner configuration.
    pub fn new(params: &PlannerParams) -> Self {
        let pred = Prediction::new(params.dt_s, params.horizon);
        let n = pred.vars();
        let mut builder = QpBuilder::new(pred);
        builder.skip_redundant_rows(params.max_accel_mps2);
        Self {
            builder,
            h_factor: None,
            h_factored: Mat::zeros(0, 0),
            warm_keys: Vec::new(),
            warm_free_keys: Vec::new(),
            warm_age: 0,
            warm_free: Vec::new(),
            warm: Vec::new(),
            counts: QpCounts::default(),
            cached: None,
            p_nz: Vec::new(),
            a_nz: Vec::new(),
            p_pattern: Pattern::default(),
            a_pattern: Pattern::default(),
            q: Vec::new(),
            b: Vec::new(),
            x: vec![0.0; n],
            consecutive_failures: 0,
            accelerations: Vec::new(),
            inject_failure: false,
            rebuilds: 0,
            updates: 0,
            iterations: 0,
        }
    }

    /// Starts this tick's QP from the measured state; terms then add to the returned builder.
    pub fn begin(&mut self, p0: DVec3, v0: DVec3) -> &mut QpBuilder {
        self.builder.reset(p0, v0);
        &mut self.builder
    }

    /// Exchanges this solver's row builder with a thread's `spare`. Called before and after
    /// a vehicle's tick, it lets every vehicle a thread plans for build its rows in the same
    /// memory, which stays in the cache, rather than each in its own (a 64-vehicle swap's
    /// rows are ~40 KB a vehicle). A builder keeps nothing from one tick to the next but its
    /// configuration, so this changes no answer. `spare` becomes a copy of this solver's
    /// builder when it holds none or one of another configuration.
    pub fn swap_builder(&mut self, spare: &mut Option<QpBuilder>) {
        let spare = match spare {
            Some(b) if b.same_configuration(&self.builder) => b,
            _ => spare.insert(self.builder.clone()),
        };
        std::mem::swap(&mut self.builder, spare);
    }

    /// The QP as assembled so far.
    pub fn builder(&self) -> &QpBuilder {
        &self.builder
    }

    /// The decision vector of the last solve (accelerations, axis-major).
    pub fn solution(&self) -> &[f64] {
        &self.x
    }

    /// Adds the common rows of §3.8 (acceleration box, feasibility-preserving velocity bound,
    /// soft ground), solves, and stores the accelerations. Never panics; never leaves NaN.
    pub fn finish(&mut self, params: &PlannerParams) -> PlanOutcome {
        self.warm_age += 1;
        self.finish_pass(params)
    }

    /// [`PlannerSolver::finish`] within the tick (the horizon has not moved).
    fn finish_pass(&mut self, params: &PlannerParams) -> PlanOutcome {
        self.add_common_rows(params);
        self.builder.prune_redundant(params.max_accel_mps2);
        self.builder.settle();
        let n = self.builder.prediction().vars();
        let outcome = match self.closed_form() {
            true => PlanOutcome::ClosedForm,
            false => match self.solve_qp(params) {
                Ok(()) => PlanOutcome::Solved,
                Err(_) => self.fallback(params),
            },
        };
        if outcome.is_solved() {
            self.consecutive_failures = 0;
            let a_max = params.max_accel_mps2;
            for v in &mut self.x[..n] {
                *v = v.clamp(-a_max, a_max);
            }
            let pred = self.builder.prediction();
            self.accelerations.clear();
            for m in 0..pred.horizon {
                self.accelerations.push(pred.acceleration(&self.x, m));
            }
        }
        outcome
    }

    /// An SQP refinement pass (spec §3.6): like [`PlannerSolver::finish`], but when it fails
    /// the pass before it — this tick's solved plan — is kept, not the fallback (which would
    /// shift this tick's plan as if it were last tick's). `None` when the pass failed.
    pub fn refine(&mut self, params: &PlannerParams) -> Option<PlanOutcome> {
        let kept = self.accelerations.clone();
        let kept_x = self.x.clone();
        let failures = self.consecutive_failures;
        let outcome = self.finish_pass(params);
        if outcome.is_solved() {
            return Some(outcome);
        }
        self.accelerations = kept;
        self.x = kept_x;
        self.consecutive_failures = failures;
        None
    }

    fn add_common_rows(&mut self, params: &PlannerParams) {
        let b = &mut self.builder;
        b.set_tag(super::builder::TAG_COMMON);
        let (n, dt) = (b.horizon(), params.dt_s);
        let v0 = b.initial_velocity();
        for s in 1..=n {
            for axis in 0..3 {
                let e = DVec3::AXES[axis];
                b.add_lower_bound(Quantity::Acceleration, s, e, -params.max_accel_mps2, false);
                b.add_lower_bound(Quantity::Acceleration, s, -e, -params.max_accel_mps2, false);
                let vbar = params
                    .max_speed_mps
                    .max(v0[axis].abs() - s as f64 * dt * params.max_accel_mps2);
                b.add_lower_bound(Quantity::Velocity, s, e, -vbar, false);
                b.add_lower_bound(Quantity::Velocity, s, -e, -vbar, false);
            }
            b.add_lower_bound(Quantity::Position, s, DVec3::Z, params.ground_min_m, true);
        }
    }

    /// Tries the unconstrained optimum; true if it satisfies every row (then it is exact).
    fn closed_form(&mut self) -> bool {
        let b = &mut self.builder;
        let h = b.hessian();
        // H is the same every tick unless a term's weights move: factored once then.
        let same = |a: &Mat| {
            let (x, y) = (&a.data, &h.data);
            a.rows == h.rows && x.iter().zip(y).all(|(x, y)| x.to_bits() == y.to_bits())
        };
        if self.h_factor.is_none() || !same(&self.h_factored) {
            let mut l = self.h_factor.take().unwrap_or_default();
            if !h.cholesky_into(&mut l) {
                return false;
            }
            self.h_factor = Some(l);
            self.h_factored.clone_from(h);
        }
        let l = self.h_factor.as_ref().expect("factored above");
        for (x, q) in self.x.iter_mut().zip(&b.linear) {
            *x = -q;
        }
        l.cholesky_solve_in_place(&mut self.x);
        if !self.x.iter().all(|v| v.is_finite()) {
            return false;
        }
        b.rows_hold(&self.x, 1e-9)
    }

    /// The constrained QP: the active-set method first (unless clarabel is configured), then
    /// clarabel. The test hook `inject_failure` fails both.
    fn solve_qp(&mut self, params: &PlannerParams) -> Result<(), QpFailure> {
        if self.inject_failure {
            return Err(QpFailure::Setup);
        }
        if params.qp_solver == QpSolver::Clarabel {
            self.solve_clarabel(params)?;
            self.counts.clarabel += 1;
            return Ok(());
        }
        match self.solve_active_set(params) {
            Ok(()) => {
                self.counts.active_set += 1;
                Ok(())
            }
            Err(_) => {
                self.warm_keys.clear();
                self.warm_free_keys.clear();
                self.solve_clarabel(params)?;
                self.counts.rescued += 1;
                Ok(())
            }
        }
    }

    /// The active-set method on the slack formulation, warm-started from the rows (by
    /// [`Row::key`](super::Row::key)) that were tight at this vehicle's last answer.
    fn solve_active_set(&mut self, params: &PlannerParams) -> Result<(), ActiveSetFailure> {
        WORKSPACE.with_borrow_mut(|s| self.solve_active_set_in(s, params))
    }

    /// [`PlannerSolver::solve_active_set`] in the thread's workspace `s`.
    fn solve_active_set_in(
        &mut self,
        s: &mut ActiveSet,
        params: &PlannerParams,
    ) -> Result<(), ActiveSetFailure> {
        let b = &self.builder;
        let nv = b.prediction().vars();
        let (hard, soft) = (b.hard_rows(), b.soft_rows());
        let nh = hard.len();
        let price = |r: &super::Row| r.price.unwrap_or(params.slack_weight);
        let factor = self
            .h_factor
            .as_ref()
            .filter(|l| l.rows == b.hessian().rows);
        let factor = factor.ok_or(ActiveSetFailure::NotPositiveDefinite)?;
        s.reset_factored(b.hessian(), factor, &b.linear);
        let blocks = load_rows(s, b, params.slack_weight);
        let horizon = b.prediction().horizon;
        for _ in 0..self.warm_age.min(horizon) {
            carry_keys(&mut self.warm_keys);
            carry_keys(&mut self.warm_free_keys);
        }
        self.warm_age = 0;
        self.warm.clear();
        // Most rows were not tight: the filter turns them away before a binary search.
        let filter = KeyFilter::of(&self.warm_keys);
        let was_tight =
            |r: &super::Row| filter.may_hold(r.key) && self.warm_keys.binary_search(&r.key).is_ok();
        for (i, r) in hard.iter().enumerate() {
            if was_tight(r) {
                self.warm.push(i);
            }
        }
        self.warm_free.clear();
        for (j, r) in soft.iter().enumerate() {
            if was_tight(r) {
                self.warm.push(nh + j);
                if self.warm_free_keys.binary_search(&r.key).is_ok() {
                    self.warm_free.push(j);
                }
            }
        }
        qp_capture::record(|| QpSnapshot {
            origin: QpOrigin::Planner,
            hessian: b.hessian().clone(),
            linear: b.linear[..nv].to_vec(),
            hard: hard.iter().map(|r| (r.g.clone(), r.h)).collect(),
            soft: soft.iter().map(|r| (r.g.clone(), r.h, price(r))).collect(),
            warm: self.warm.clone(),
            warm_free: self.warm_free.clone(),
            along: blocks.then(|| qp_capture::Along {
                blocks: 3,
                bases: b.bases().clone(),
                rows: (hard.iter().chain(soft))
                    .map(|r| (r.basis, r.along.to_array().to_vec()))
                    .collect(),
            }),
        });
        let stats = s.solve_warm(&self.warm, &self.warm_free)?;
        self.x.copy_from_slice(s.x());
        self.warm_keys.clear();
        // `active()` lists hard and soft rows only.
        for &i in s.active() {
            let key = match i {
                i if i < nh => hard[i].key,
                i => soft[i - nh].key,
            };
            self.warm_keys.push(key);
        }
        self.warm_keys.sort_unstable();
        self.warm_free_keys.clear();
        self.warm_free_keys
            .extend(s.free_slacks().map(|j| soft[j].key));
        self.warm_free_keys.sort_unstable();
        self.counts.active_set_iterations += stats.iterations as u64;
        self.counts.warm_rows_kept += stats.warm_kept as u64;
        Ok(())
    }

    fn solve_clarabel(&mut self, params: &PlannerParams) -> Result<(), QpFailure> {
        let (n, m) = self.clarabel_data(params);
        self.clarabel_setup(n, m)?;
        let nv = self.builder.prediction().vars();
        let solver = &mut self.cached.as_mut().expect("set up above").solver;
        solver.solve();
        self.iterations += solver.solution.iterations as u64;
        let status = solver.solution.status;
        if !qp::accepted(status) {
            return Err(QpFailure::Status(status));
        }
        let x = &solver.solution.x[..nv];
        if !x.iter().all(|v| v.is_finite()) {
            return Err(QpFailure::NonFinite);
        }
        debug_assert_eq!(solver.solution.x.len(), n);
        self.x.copy_from_slice(x);
        Ok(())
    }

    /// The QP in clarabel's form (variables: accelerations, then one slack per soft row;
    /// rows: hard, soft, slack non-negativity): the sparsity patterns, their values, q and b.
    /// Returns (variables, rows).
    fn clarabel_data(&mut self, params: &PlannerParams) -> (usize, usize) {
        let b = &self.builder;
        let nv = b.prediction().vars();
        let (hard, soft) = (b.hard_rows(), b.soft_rows());
        let (nh, ns) = (hard.len(), soft.len());
        // Only structural nonzeros: dense columns with explicit zeros (the box rows would
        // otherwise look full) make the KKT factor fill in completely.
        let (p_pat, a_pat) = (&mut self.p_pattern, &mut self.a_pattern);
        p_pat.clear();
        a_pat.clear();
        self.p_nz.clear();
        self.a_nz.clear();
        // P: upper triangle of the Hessian's nonzeros, identity on the slacks.
        p_pat.colptr.push(0);
        let h = b.hessian();
        for c in 0..nv {
            for r in 0..=c {
                let v = h[(r, c)];
                if v != 0.0 || r == c {
                    p_pat.rowval.push(r);
                    self.p_nz.push(v);
                }
            }
            p_pat.colptr.push(p_pat.rowval.len());
        }
        for j in 0..ns {
            p_pat.rowval.push(nv + j);
            self.p_nz.push(1.0);
            p_pat.colptr.push(p_pat.rowval.len());
        }
        // A: each acceleration column over the rows that use it; slack j at its soft row and
        // at its non-negativity row.
        a_pat.colptr.push(0);
        for c in 0..nv {
            for (r, row) in hard.iter().chain(soft).enumerate() {
                if row.g[c] != 0.0 {
                    a_pat.rowval.push(r);
                    self.a_nz.push(row.g[c]);
                }
            }
            a_pat.colptr.push(a_pat.rowval.len());
        }
        for j in 0..ns {
            a_pat.rowval.push(nh + j);
            a_pat.rowval.push(nh + ns + j);
            self.a_nz.extend([-1.0, -1.0]);
            a_pat.colptr.push(a_pat.rowval.len());
        }
        self.q.clear();
        self.q.extend_from_slice(&b.linear);
        self.q
            .extend(soft.iter().map(|r| r.price.unwrap_or(params.slack_weight)));
        self.b.clear();
        self.b.extend(hard.iter().chain(soft).map(|r| r.h));
        self.b.extend(std::iter::repeat_n(0.0, ns));
        (nv + ns, nh + 2 * ns)
    }

    /// The cached clarabel solver updated with this QP's values when its patterns are the
    /// same, or a new one.
    fn clarabel_setup(&mut self, n: usize, m: usize) -> Result<(), QpFailure> {
        let (p_pat, a_pat) = (&self.p_pattern, &self.a_pattern);
        let reuse = self
            .cached
            .as_ref()
            .is_some_and(|c| c.m == m && c.p == *p_pat && c.a == *a_pat);
        if reuse {
            let cached = self.cached.as_mut().expect("checked above");
            let s = &mut cached.solver;
            let ok = s.update_P(&self.p_nz).is_ok()
                && s.update_q(&self.q).is_ok()
                && s.update_A(&self.a_nz).is_ok()
                && s.update_b(&self.b).is_ok();
            if !ok {
                self.cached = None;
                return Err(QpFailure::Setup);
            }
            self.updates += 1;
            return Ok(());
        }
        let pm = CscMatrix::new(
            n,
            n,
            p_pat.colptr.clone(),
            p_pat.rowval.clone(),
            self.p_nz.clone(),
        );
        let am = CscMatrix::new(
            m,
            n,
            a_pat.colptr.clone(),
            a_pat.rowval.clone(),
            self.a_nz.clone(),
        );
        let cones = [SupportedConeT::NonnegativeConeT(m)];
        let solver = DefaultSolver::new(&pm, &self.q, &am, &self.b, &cones, qp::settings())
            .map_err(|_| QpFailure::Setup)?;
        self.cached = Some(CachedSolver {
            m,
            p: p_pat.clone(),
            a: a_pat.clone(),
            solver,
        });
        self.rebuilds += 1;
        Ok(())
    }

    /// §3.11: shifted previous accelerations, or braking.
    fn fallback(&mut self, params: &PlannerParams) -> PlanOutcome {
        self.consecutive_failures += 1;
        let n = self.builder.horizon();
        let a_max = params.max_accel_mps2;
        let clip = |a: DVec3| a.clamp(DVec3::splat(-a_max), DVec3::splat(a_max));
        let usable = self.accelerations.len() == n
            && self.accelerations.iter().all(|a| a.is_finite())
            && self.consecutive_failures <= 3;
        if usable {
            self.accelerations.remove(0);
            self.accelerations.push(DVec3::ZERO);
            for a in &mut self.accelerations {
                *a = clip(*a);
            }
            PlanOutcome::ShiftedPrevious
        } else {
            let v0 = self.builder.initial_velocity();
            let brake = clip(-v0 / params.dt_s);
            self.accelerations.clear();
            self.accelerations.push(if brake.is_finite() {
                brake
            } else {
                DVec3::ZERO
            });
            self.accelerations
                .extend(std::iter::repeat_n(DVec3::ZERO, n - 1));
            PlanOutcome::Brake
        }
    }
}

/// A 256-bit filter of a key list: a key whose bit is clear is surely not in the list.
struct KeyFilter([u64; 4]);

impl KeyFilter {
    fn of(keys: &[u64]) -> Self {
        let mut bits = [0u64; 4];
        for &k in keys {
            let b = Self::bit(k);
            bits[b >> 6] |= 1 << (b & 63);
        }
        Self(bits)
    }

    fn may_hold(&self, key: u64) -> bool {
        let b = Self::bit(key);
        (self.0[b >> 6] >> (b & 63)) & 1 == 1
    }

    /// The key's bit: the top 8 bits of a multiplicative hash (row keys pack term, subject,
    /// step and count into fields, so nearby keys differ in few bits).
    fn bit(key: u64) -> usize {
        (key.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 56) as usize
    }
}

/// Pushes the builder's rows into `s` (reset for its H), soft rows priced at their own price
/// or `slack_weight`. Isotropic terms make H three equal blocks over the axes: then every
/// row is scaled from its direction and basis row alone (`active_set/blocks.rs`), and the
/// return value says so.
fn load_rows(s: &mut ActiveSet, b: &QpBuilder, slack_weight: f64) -> bool {
    let price = |r: &super::Row| r.price.unwrap_or(slack_weight);
    let blocks = s.use_blocks(3, b.bases());
    if blocks {
        let hard = b.hard_rows().iter();
        s.push_hard_along_all(hard.map(|r| (r.basis, r.along.to_array(), r.h)));
        let soft = b.soft_rows().iter();
        s.push_soft_along_all(soft.map(|r| (r.basis, r.along.to_array(), r.h, price(r))));
    } else {
        for r in b.hard_rows() {
            s.push_hard(&r.g, r.h);
        }
        for r in b.soft_rows() {
            s.push_soft(&r.g, r.h, price(r));
        }
    }
    blocks
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::planner::PlanBoard;
    use crate::mpc::planner::terms::{
        AccelerationEffort, LeaderTracking, PlannerRole, PlannerTerm, TermContext,
    };

    fn leader_solve(params: &PlannerParams, bounded: bool) -> (PlanOutcome, Vec<f64>) {
        solve_with(
            params,
            bounded,
            PlannerRole::Leader,
            &[&LeaderTracking::default(), &AccelerationEffort::default()],
        )
    }

    fn solve_with(
        params: &PlannerParams,
        bounded: bool,
        role: PlannerRole,
        terms: &[&dyn PlannerTerm],
    ) -> (PlanOutcome, Vec<f64>) {
        let mut p = *params;
        if !bounded {
            p.max_accel_mps2 = 1e6;
            p.max_speed_mps = 1e6;
        }
        let mut s = PlannerSolver::new(&p);
        let reference = vec![DVec3::new(1.0, 0.0, 1.0); 5];
        let lin = vec![DVec3::new(0.0, 0.0, 1.0); 5];
        let board = PlanBoard::default();
        let ctx = TermContext {
            me: 0,
            role,
            position: DVec3::new(0.0, 0.0, 1.0),
            velocity: DVec3::ZERO,
            reference: &reference,
            leader_plan: &lin,
            linearization: &lin,
            board: &board,
            neighbours: &[],
            neighbour_plans: &[],
            obstacles: &[],
            params: &p,
        };
        let qp = s.begin(ctx.position, ctx.velocity);
        for t in terms {
            t.add_to(&ctx, qp);
        }
        let out = s.finish(&p);
        (out, s.solution()[..5].to_vec())
    }

    #[test]
    fn the_key_filter_never_turns_a_listed_key_away() {
        // Row keys as the builder makes them (fields packed), and many keys not listed.
        let keys: Vec<u64> = (0..60u64)
            .map(|k| (k % 7) << 48 | (k / 7) << 16 | k)
            .collect();
        let filter = KeyFilter::of(&keys);
        assert!(keys.iter().all(|&k| filter.may_hold(k)));
        let turned_away = (0..10_000u64)
            .map(|k| k.wrapping_mul(0x1234_5678_9abc_def1) | 1 << 63)
            .filter(|&k| !filter.may_hold(k))
            .count();
        // With 60 keys in 256 bits, most unlisted keys are turned away (the filter's point).
        assert!(turned_away > 6_000, "{turned_away} of 10 000 turned away");
    }

    /// Spec §3.2's unit test: unconstrained a_x sequences for both weight readings.
    #[test]
    fn reproduces_unconstrained_acceleration_sequences() {
        let (out, ax) = leader_solve(&PlannerParams::default(), false);
        assert_eq!(out, PlanOutcome::ClosedForm);
        let want = [2.00641, 0.48963, -0.10324, -0.14676, 0.0];
        for m in 0..5 {
            assert!((ax[m] - want[m]).abs() < 1e-4, "{ax:?}");
        }
        let literal = PlannerParams {
            tracking_weight: 1.0,
            accel_weight: 10.0,
            ..Default::default()
        };
        let (_, ax) = leader_solve(&literal, false);
        let want = [0.11467, 0.06817, 0.03375, 0.01114, 0.0];
        for m in 0..5 {
            assert!((ax[m] - want[m]).abs() < 1e-4, "{ax:?}");
        }
    }

    /// A term's own `weight` overrides the scenario's: leader tracking 1 and effort 10 under
    /// the default (10, 1) parameters give the literal reading's sequence exactly; slot
    /// tracking (leader plan 1 m ahead, zero offset) follows its weight the same way.
    #[test]
    fn term_weights_override_the_scenario_weights() {
        use crate::mpc::planner::terms::SlotTracking;
        let p = PlannerParams::default();
        let literal = PlannerParams {
            tracking_weight: 1.0,
            accel_weight: 10.0,
            ..Default::default()
        };
        let overridden = solve_with(
            &p,
            false,
            PlannerRole::Leader,
            &[
                &LeaderTracking { weight: Some(1.0) },
                &AccelerationEffort { weight: Some(10.0) },
            ],
        );
        let reference = leader_solve(&literal, false);
        assert_eq!(overridden, reference);
        assert_ne!(overridden, leader_solve(&p, false));
        // Slot tracking: the follower's target is the leader plan (here the linearisation,
        // 1 m below the reference) plus a zero offset; a larger weight pulls harder.
        let follower = PlannerRole::Follower { offset: DVec3::X };
        let first_ax = |w: f64| {
            solve_with(
                &p,
                false,
                follower,
                &[
                    &SlotTracking { weight: Some(w) },
                    &AccelerationEffort::default(),
                ],
            )
            .1[0]
        };
        let (weak, strong) = (first_ax(0.5), first_ax(50.0));
        assert!(
            weak > 0.0 && strong > weak,
            "a_x(k|k): weight 0.5 → {weak}, 50 → {strong}"
        );
        // Effort: a larger weight moves less.
        let effort_ax = |w: f64| {
            solve_with(
                &p,
                false,
                PlannerRole::Leader,
                &[
                    &LeaderTracking::default(),
                    &AccelerationEffort { weight: Some(w) },
                ],
            )
            .1[0]
        };
        assert!(effort_ax(50.0) < effort_ax(1.0));
    }

    #[test]
    fn bound_binds_and_clarabel_respects_it() {
        let (out, ax) = leader_solve(&PlannerParams::default(), true);
        assert_eq!(out, PlanOutcome::Solved);
        assert!((ax[0] - 2.0).abs() < 1e-4, "a(k|k) = {}", ax[0]);
        assert!(ax.iter().all(|a| a.abs() <= 2.0 + 1e-9));
    }

    /// A failed SQP refinement pass keeps this tick's solved plan (before: the fallback shifted
    /// it as if it were last tick's, dropping its first acceleration).
    #[test]
    fn a_failed_refinement_keeps_the_first_pass() {
        let p = PlannerParams::default();
        let mut s = PlannerSolver::new(&p);
        // Track 3 m ahead at the end, but stay behind x = 0.3 m at step 2: a binding row, so
        // clarabel answers and the accelerations differ step to step.
        let build = |s: &mut PlannerSolver| {
            let qp = s.begin(DVec3::ZERO, DVec3::ZERO);
            qp.add_tracking(Quantity::Position, 5, 10.0, DVec3::new(3.0, 0.0, 0.0));
            qp.add_upper_bound(Quantity::Position, 2, DVec3::X, 0.3, false);
        };
        build(&mut s);
        assert_eq!(s.finish(&p), PlanOutcome::Solved);
        let first = s.accelerations.clone();
        assert!((first[0] - first[1]).length() > 1e-3, "{first:?}");
        s.inject_failure = true;
        build(&mut s);
        assert_eq!(s.refine(&p), None);
        assert_eq!(s.accelerations, first);
        // And it is not counted as a failure: the next real failure still shifts first.
        assert_eq!(s.finish(&p), PlanOutcome::ShiftedPrevious);
        assert_eq!(s.accelerations[0], first[1]);
    }

    #[test]
    fn injected_failure_falls_back_without_nan() {
        let p = PlannerParams::default();
        let mut s = PlannerSolver::new(&p);
        s.inject_failure = true;
        let qp = s.begin(DVec3::ZERO, DVec3::new(3.0, 0.0, 0.0));
        qp.add_tracking(Quantity::Position, 5, 10.0, DVec3::new(100.0, 0.0, 0.0));
        assert_eq!(s.finish(&p), PlanOutcome::Brake);
        assert!(s.accelerations[0].is_finite());
        assert_eq!(s.accelerations[0].x, -2.0);
    }
}
