//! A dense dual active-set solver (Goldfarb & Idnani, Math. Programming 27, 1983) for the
//! small strictly convex QPs of the planner and the lower layer, warm-started from a guessed
//! active set, with a KKT check on every answer.
//!
//! The problem, over x ∈ ℝⁿ and one slack σⱼ per soft row:
//!
//! ```text
//! min ½xᵀHx + qᵀx + Σⱼ (ρⱼσⱼ + ½σⱼ²)
//! s.t. cᵢᵀx ≤ dᵢ                    hard rows
//!      cⱼᵀx − σⱼ ≤ dⱼ,  −σⱼ ≤ 0      soft rows and their slacks
//! ```
//!
//! With H = LLᵀ and y = Lᵀx it is a least-distance problem, `min ½‖y + ĝ‖²` over rows
//! ñᵀ(y, σ) ≤ b scaled to unit norm, where every row touches the dense part y and at most one
//! slack coordinate. The method keeps a dual-feasible set A of tight rows with multipliers
//! u ≥ 0 and the primal point y = −ĝ − Σ_A uᵢñᵢ, adds a violated row (slack rows, then
//! soft, then hard: `pricing.rs`), and drops a row whose multiplier would turn negative.
//! Only the Gram matrix of A (via its Cholesky factor) is needed: ‖(I − P_A)ñ‖² = ‖ñ‖² − vᵀG⁻¹v, v = Ñ_Aᵀñ. Slacks held at zero are left out of
//! every inner product (their multipliers follow from stationarity), so a step costs
//! O(n·|A| + |A|²) plus one pass over the rows however many soft rows there are.
//!
//! Files: this one holds the problem and the solve loop; `steps.rs` the dual method's steps,
//! `pricing.rs` the choice of the row to add, `factor.rs` the Gram factor, `kkt.rs`
//! refinement and the KKT check, `box_qp.rs` the box QPs of the lower layer.
//!
//! Warm start: the rows of a guess that are linearly independent are made tight, rows with a
//! negative multiplier leave one at a time, and the dual method continues from that
//! dual-feasible point — a wrong guess costs iterations, never the answer.

mod blocks;
mod bounds;
mod box_qp;
mod dots;
mod factor;
mod inverse;
mod kkt;
mod pricing;
mod steps;

pub use bounds::{BoundsWorkspace, BoxWarm, solve_bounds};
pub use box_qp::solve_box;
use factor::{forward, forward_rows, row_starts};

use super::dense::Mat;

/// Why the active-set method gave no answer (then the caller asks clarabel).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActiveSetFailure {
    /// H is not positive definite (its Cholesky factor does not exist).
    NotPositiveDefinite,
    /// The dual became unbounded: no x satisfies the rows.
    Infeasible,
    /// More add/drop steps than the cap (cycling or slow progress).
    IterationCap,
    /// The answer failed the KKT check (loss of conditioning) or was not finite.
    Kkt,
}

/// The answer of one solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveSetStats {
    /// Rows added or dropped after the warm start.
    pub iterations: u32,
    /// Rows of the guess kept tight by the warm start.
    pub warm_kept: u32,
    /// Size of the final active set.
    pub active: u32,
}

/// Rows are scaled with H's factor inverted once ([`inverse`]) when a solve has at least
/// this many new rows per variable, and by a forward solve each otherwise.
const INVERT_FROM: usize = 2;

/// Index of a slack's non-negativity row `−σⱼ ≤ 0`, for a problem with `hard` hard rows and
/// `soft` soft rows: rows are numbered hard rows, then soft rows, then these.
pub fn slack_row(hard: usize, soft: usize, j: usize) -> usize {
    hard + soft + j
}

/// Tests' numbers: uniform in [−1, 1) from a xorshift generator seeded with `seed` (≠ 0).
#[cfg(test)]
pub(crate) fn test_numbers(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// Tests' matrices: MᵀM + ½I for an n×n M of `next()`'s numbers (row by row), positive
/// definite.
#[cfg(test)]
pub(super) fn test_spd(n: usize, next: &mut impl FnMut() -> f64) -> Mat {
    let m = Mat {
        rows: n,
        cols: n,
        data: (0..n * n).map(|_| next()).collect(),
    };
    let mut h = m.t().mul(&m);
    for i in 0..n {
        h[(i, i)] += 0.5;
    }
    h
}

const NO_SLACK: u32 = u32::MAX;
/// A step shorter than this relative to the row norm counts as linearly dependent.
const DEPENDENT: f64 = 1e-12;
/// Row violation (unit rows, in y units) that counts as satisfied.
const FEAS_TOL: f64 = 1e-10;
/// KKT check tolerances, relative to the problem's scale.
const KKT_TOL: f64 = 1e-8;

/// Reusable workspace: build a problem with [`ActiveSet::reset`] and the `push_*` methods,
/// then [`ActiveSet::solve`]. Buffers are kept between solves.
#[derive(Debug, Clone, Default)]
pub struct ActiveSet {
    n: usize,
    hard: usize,
    soft: usize,
    h: Vec<f64>,
    chol: Mat,
    /// First nonzero column of each row of `chol`.
    chol_start: Vec<usize>,
    q: Vec<f64>,
    /// ĝ: dense part L⁻¹q, then the slack prices ρ.
    g_hat: Vec<f64>,
    /// Original rows (dense part; rows pushed along the bases are not written out, see
    /// `blocks.rs`) and right-hand sides, for the KKT check.
    orig_c: Vec<f64>,
    orig_d: Vec<f64>,
    /// Scaled rows in y: dense part, slack index and coefficient, right-hand side, 1/‖ñ‖.
    a: Vec<f64>,
    slack_of: Vec<u32>,
    coef: Vec<f64>,
    b: Vec<f64>,
    scale: Vec<f64>,
    /// Per explicit row, 1/(‖ñ's dense part‖ + pricing's margin): how far y may move per unit
    /// of the row's room before it could be violated (`pricing.rs`).
    reach: Vec<f64>,
    /// Rows that hold for every x (zero rows with d ≥ 0) are never candidates.
    trivial: Vec<bool>,
    trivially_infeasible: bool,
    /// Active set, its multipliers and the Cholesky factor of its Gram matrix (row-major,
    /// stride `cap`).
    active: Vec<usize>,
    in_active: Vec<bool>,
    /// Slacks held at zero (their row −σⱼ ≤ 0 tight). They are not in the factor: a pinned
    /// coordinate is simply left out of every inner product, and its multiplier follows from
    /// stationarity, μⱼ = ρⱼ + u_j·c_j (see [`ActiveSet::slack_multiplier`]).
    pinned: Vec<bool>,
    /// The slacks that are not pinned, in increasing order. Only they can be nonzero: a
    /// pinned slack's σⱼ is kept at 0, so the per-step work over the slacks (the primal
    /// point, pricing) runs over this list rather than over every soft row.
    free: Vec<u32>,
    u: Vec<f64>,
    gram: Vec<f64>,
    cap: usize,
    y: Vec<f64>,
    sigma: Vec<f64>,
    x: Vec<f64>,
    v: Vec<f64>,
    w: Vec<f64>,
    r: Vec<f64>,
    tmp: Vec<f64>,
    /// The Gram factor's diagonal reciprocals, for the triangular solves.
    inv: Vec<f64>,
    grad: Vec<f64>,
    /// The explicit rows' left sides cᵢᵀx at the answer (the KKT check).
    lhs: Vec<f64>,
    /// The warm start's ñᵢᵀĝ for the rows of A, in A's order (`steps.rs`).
    g_dots: Vec<f64>,
    /// H's factor inverted, when a solve scales many rows (see [`ActiveSet::finish_rows`]).
    l_inv: inverse::LowerInverse,
    /// Rows already scaled (see [`ActiveSet::finish_rows`]).
    scaled: usize,
    /// Residuals remembered between pricings (`pricing.rs`).
    pricing: pricing::Pricing,
    /// The basis vectors rows may come along (`blocks.rs`).
    blocks: blocks::Blocks,
    /// With [`blocks::Blocks::on`]: each explicit row's ‖ñ‖² (its dense part), as pushed.
    dense2: Vec<f64>,
}

impl ActiveSet {
    /// Starts a problem `min ½xᵀHx + qᵀx`; `Err` when H is not positive definite.
    pub fn reset(&mut self, hessian: &Mat, linear: &[f64]) -> Result<(), ActiveSetFailure> {
        if !hessian.cholesky_into(&mut self.chol) {
            return Err(ActiveSetFailure::NotPositiveDefinite);
        }
        self.start(hessian, linear);
        Ok(())
    }

    /// [`ActiveSet::reset`] with H's Cholesky factor already known (`factor`, as
    /// [`Mat::cholesky_into`] gives it): the planner has factored H for its closed-form try.
    pub fn reset_factored(&mut self, hessian: &Mat, factor: &Mat, linear: &[f64]) {
        self.chol.clone_from(factor);
        self.start(hessian, linear);
    }

    /// The rest of a reset once `chol` holds H's factor.
    fn start(&mut self, hessian: &Mat, linear: &[f64]) {
        let n = hessian.rows;
        self.n = n;
        self.hard = 0;
        self.soft = 0;
        self.h.clear();
        self.h.extend_from_slice(&hessian.data);
        self.q.clear();
        self.q.extend_from_slice(&linear[..n]);
        self.g_hat.clear();
        self.g_hat.extend_from_slice(&linear[..n]);
        row_starts(&self.chol, &mut self.chol_start);
        forward(&self.chol, &self.chol_start, &mut self.g_hat[..n]);
        self.blocks.on = false;
        self.clear_rows();
    }

    /// Drops every row (and slack) but keeps H, q and the factor of H.
    fn clear_rows(&mut self) {
        let n = self.n;
        self.hard = 0;
        self.soft = 0;
        self.g_hat.truncate(n);
        for buf in [&mut self.orig_c, &mut self.a] {
            buf.clear();
        }
        for buf in [
            &mut self.orig_d,
            &mut self.coef,
            &mut self.b,
            &mut self.scale,
        ] {
            buf.clear();
        }
        self.slack_of.clear();
        self.dense2.clear();
        self.blocks.clear_rows();
        self.trivial.clear();
        self.trivially_infeasible = false;
        self.scaled = 0;
    }

    /// Adds the hard row `cᵀx ≤ d`. Every hard row must come before the first soft row. A
    /// problem without soft rows may get more hard rows after a solve and be solved again.
    pub fn push_hard(&mut self, c: &[f64], d: f64) {
        debug_assert_eq!(self.soft, 0, "hard rows come first");
        self.push_row(c, d, None);
        self.hard += 1;
    }

    /// Adds the soft row `cᵀx − σ ≤ d` with a new slack σ ≥ 0 priced `ρσ + ½σ²`.
    pub fn push_soft(&mut self, c: &[f64], d: f64, price: f64) {
        let j = self.soft;
        self.push_row(c, d, Some((j as u32, -1.0)));
        self.g_hat.push(price);
        self.soft += 1;
    }

    fn push_row(&mut self, c: &[f64], d: f64, slack: Option<(u32, f64)>) {
        // ñ = L⁻¹c comes in `finish_rows`, into `a` (as the row comes, when rows come along
        // basis vectors); c stays in `orig_c` for the KKT check.
        self.orig_c.extend_from_slice(&c[..self.n]);
        if self.blocks.on {
            self.scale_plain_row(slack.map_or(0.0, |s| s.1));
        }
        self.push_rest(d, slack);
    }

    /// Number of rows so far, slack rows included.
    pub fn rows(&self) -> usize {
        self.hard + 2 * self.soft
    }

    /// The dense part of the minimiser of the last successful solve.
    pub fn x(&self) -> &[f64] {
        &self.x
    }

    /// The slacks of the last successful solve.
    pub fn slacks(&self) -> &[f64] {
        &self.sigma
    }

    /// The hard and soft rows tight at the last answer (in the numbering of [`slack_row`]);
    /// slacks at zero are not listed (see [`ActiveSet::slacks`]).
    pub fn active(&self) -> &[usize] {
        &self.active
    }

    /// The soft rows (numbered j = 0.. in the order pushed) whose slack was free at the last
    /// answer (it may be zero all the same).
    pub fn free_slacks(&self) -> impl Iterator<Item = usize> + '_ {
        self.pinned
            .iter()
            .enumerate()
            .filter(|(_, p)| !**p)
            .map(|(j, _)| j)
    }

    /// Multipliers of [`ActiveSet::active`]'s rows, in the original rows' units.
    pub fn multipliers(&self) -> Vec<f64> {
        self.active
            .iter()
            .zip(&self.u)
            .map(|(&i, u)| u * self.scale[i])
            .collect()
    }

    /// Solves, starting from the rows of `warm` (indices as in [`slack_row`]; out-of-range and
    /// repeated indices are ignored). On success [`ActiveSet::x`] holds the minimiser.
    pub fn solve(&mut self, warm: &[usize]) -> Result<ActiveSetStats, ActiveSetFailure> {
        self.solve_warm(warm, &[])
    }

    /// [`ActiveSet::solve`] with the slacks of the soft rows `free` (soft-row numbers j, as
    /// [`ActiveSet::free_slacks`] lists them) starting free instead of at zero: a soft row
    /// that needed slack at the last answer comes back tight with its slack in the factor,
    /// so that the guess's rows stay independent (with every slack at zero, at most n of
    /// them can be). Like the rows, a wrong guess costs iterations, never the answer.
    pub fn solve_warm(
        &mut self,
        warm: &[usize],
        free: &[usize],
    ) -> Result<ActiveSetStats, ActiveSetFailure> {
        self.finish_rows();
        if self.trivially_infeasible {
            return Err(ActiveSetFailure::Infeasible);
        }
        for &j in free {
            if j < self.soft {
                self.set_pinned(j, false);
            }
        }
        let warm_kept = self.warm_start(warm);
        self.pricing.start(self.rows());
        // Rows that are no candidates now wait at one comparison each: the active rows, the
        // rows that hold for every x, the rows of pinned slacks (most of a dense swap's).
        let explicit = self.hard + self.soft;
        for i in 0..self.rows() {
            let pinned_slack = i >= explicit && self.pinned[i - explicit];
            if self.trivial[i] || self.in_active[i] || pinned_slack {
                self.pricing.hold(i);
            }
        }
        // Each row of the final set is added at least once; more than a few passes over the
        // dimension means cycling or slow progress, which clarabel then answers.
        let cap = 3 * (self.n + self.soft) + 30;
        let mut iterations = 0u32;
        loop {
            self.primal();
            let by_class = (iterations as usize) < self.n + self.soft;
            let Some(p) = self.most_violated(by_class) else {
                break;
            };
            iterations += self.add_row(p, cap as u32 - iterations.min(cap as u32))?;
            if iterations as usize >= cap {
                return Err(ActiveSetFailure::IterationCap);
            }
        }
        self.refine();
        self.recover_x();
        self.kkt_check()?;
        Ok(ActiveSetStats {
            iterations,
            warm_kept,
            active: self.active.len() as u32,
        })
    }

    /// Appends the slack rows, scales every row to unit norm and sizes the buffers.
    /// Rows of a problem without soft rows stay scaled between solves, so a solve after more
    /// `push_hard` calls scales only the new ones (the tilt cone's rounds of cuts).
    fn finish_rows(&mut self) {
        let (n, soft) = (self.n, self.soft);
        debug_assert!(
            soft == 0 || self.scaled == 0,
            "soft problems are solved once"
        );
        let explicit = self.hard + soft;
        let first = self.scaled.min(explicit);
        let mut dense2_all = std::mem::take(&mut self.tmp);
        let prescaled = self.blocks.on;
        if prescaled {
            // Scaled as they came (`blocks.rs`): only their norms are needed here.
            dense2_all.clear();
            dense2_all.extend_from_slice(&self.dense2[first..explicit]);
        } else {
            self.scale_rows(first, explicit, &mut dense2_all);
        }
        // The slacks' own rows −σⱼ ≤ 0: no dense part is stored (`dense` has none for them).
        for j in 0..soft {
            self.orig_d.push(0.0);
            self.slack_of.push(j as u32);
            self.coef.push(-1.0);
            self.b.push(0.0);
        }
        let m = self.rows();
        self.trivial.truncate(self.scaled);
        self.scale.truncate(self.scaled);
        self.reach.truncate(self.scaled.min(self.hard + soft));
        for i in self.scaled..m {
            if i >= self.hard + soft {
                // A slack's own row −σⱼ ≤ 0 already has unit norm (zeros and −1).
                self.trivial.push(false);
                self.scale.push(1.0);
                continue;
            }
            let dense2 = dense2_all[i - first];
            let Some(s) = blocks::row_scale(dense2, self.coef[i]) else {
                self.trivial.push(true);
                self.scale.push(0.0);
                self.reach.push(0.0);
                if !(self.b[i] >= 0.0) {
                    self.trivially_infeasible = true;
                }
                continue;
            };
            if !prescaled {
                self.a[i * n..(i + 1) * n].iter_mut().for_each(|v| *v *= s);
            }
            self.coef[i] *= s;
            self.b[i] *= s;
            self.trivial.push(false);
            self.scale.push(s);
            self.reach.push(1.0 / (dense2.sqrt() * s + pricing::MARGIN));
        }
        self.tmp = dense2_all;
        self.scaled = if soft == 0 { m } else { 0 };
        self.cap = n + soft;
        // Only entries written since are read: no need to clear (a swap QP's is 230² wide).
        if self.gram.len() < self.cap * self.cap {
            self.gram.resize(self.cap * self.cap, 0.0);
        }
        self.in_active.clear();
        self.in_active.resize(m, false);
        // Every slack starts at zero: with ρ > 0 that point is dual feasible (μ = ρ), and the
        // hundreds of soft rows a dense swap has never enter the factor unless they bind.
        self.pinned.clear();
        self.pinned.resize(soft, true);
        self.free.clear();
        self.active.clear();
        self.u.clear();
        self.y.resize(n, 0.0);
        // Pinned slacks stay at zero from here on; only free ones are written.
        self.sigma.clear();
        self.sigma.resize(soft, 0.0);
        self.x.resize(n, 0.0);
    }

    /// ñ = L⁻¹c for the rows `first..explicit` of `orig_c`, into `a` (unscaled), and their
    /// squared norms into `dense2_all`.
    fn scale_rows(&mut self, first: usize, explicit: usize, dense2_all: &mut Vec<f64>) {
        let n = self.n;
        let new_c = &self.orig_c[first * n..explicit * n];
        self.a.truncate(first * n);
        if explicit - first >= INVERT_FROM * n.max(1) {
            // The new rows' squared norms come with them, each summed in order.
            self.a.resize(explicit * n, 0.0);
            self.l_inv.compute(&self.chol, &self.chol_start);
            self.l_inv
                .apply_rows(new_c, &mut self.a[first * n..], dense2_all);
        } else {
            self.a.extend_from_slice(new_c);
            forward_rows(&self.chol, &self.chol_start, &mut self.a[first * n..]);
            // The new rows' squared norms four rows at a time (each summed in order).
            dots::squares_first(&self.a[first * n..], explicit - first, n, dense2_all);
        }
    }
}
