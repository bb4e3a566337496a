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
//! u ≥ 0 and the primal point y = −ĝ − Σ_A uᵢñᵢ, adds the most violated row, and drops a row
//! whose multiplier would turn negative. Only the Gram matrix of A (via its Cholesky factor)
//! is needed: with unit rows, ‖(I − P_A)ñ‖² = 1 − vᵀG⁻¹v, v = Ñ_Aᵀñ. So a step costs
//! O(n·|A| + |A|²) plus one pass over the rows, and slack coordinates are never stored
//! densely in a factor.
//!
//! Warm start: the rows of a guess that are linearly independent are made tight, rows with a
//! negative multiplier leave one at a time, and the dual method continues from that
//! dual-feasible point — a wrong guess costs iterations, never the answer.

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

/// Index of a slack's non-negativity row `−σⱼ ≤ 0`, for a problem with `hard` hard rows and
/// `soft` soft rows: rows are numbered hard rows, then soft rows, then these.
pub fn slack_row(hard: usize, soft: usize, j: usize) -> usize {
    hard + soft + j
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
    q: Vec<f64>,
    /// ĝ: dense part L⁻¹q, then the slack prices ρ.
    g_hat: Vec<f64>,
    /// Original rows (dense part) and right-hand sides, for the KKT check.
    orig_c: Vec<f64>,
    orig_d: Vec<f64>,
    /// Scaled rows in y: dense part, slack index and coefficient, right-hand side, 1/‖ñ‖.
    a: Vec<f64>,
    slack_of: Vec<u32>,
    coef: Vec<f64>,
    b: Vec<f64>,
    scale: Vec<f64>,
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
    grad: Vec<f64>,
    /// Rows already scaled (see [`ActiveSet::finish_rows`]).
    scaled: usize,
}

impl ActiveSet {
    /// Starts a problem `min ½xᵀHx + qᵀx`; `Err` when H is not positive definite.
    pub fn reset(&mut self, hessian: &Mat, linear: &[f64]) -> Result<(), ActiveSetFailure> {
        let n = hessian.rows;
        self.n = n;
        self.hard = 0;
        self.soft = 0;
        self.h.clear();
        self.h.extend_from_slice(&hessian.data);
        if !hessian.cholesky_into(&mut self.chol) {
            return Err(ActiveSetFailure::NotPositiveDefinite);
        }
        self.q.clear();
        self.q.extend_from_slice(&linear[..n]);
        self.g_hat.clear();
        self.g_hat.extend_from_slice(&linear[..n]);
        forward(&self.chol, &mut self.g_hat[..n]);
        self.clear_rows();
        Ok(())
    }

    /// Drops every row (and slack) but keeps H, q and the factor of H: the next rows form a
    /// new problem with the same cost (the tilt cone's rounds of cuts).
    pub fn clear_rows(&mut self) {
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
        let n = self.n;
        self.orig_c.extend_from_slice(&c[..n]);
        self.orig_d.push(d);
        let start = self.a.len();
        self.a.extend_from_slice(&c[..n]);
        forward(&self.chol, &mut self.a[start..]);
        let (j, coef) = slack.unwrap_or((NO_SLACK, 0.0));
        self.slack_of.push(j);
        self.coef.push(coef);
        self.b.push(d);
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
        self.finish_rows();
        if self.trivially_infeasible {
            return Err(ActiveSetFailure::Infeasible);
        }
        let warm_kept = self.warm_start(warm);
        // Each row of the final set is added at least once; more than a few passes over the
        // dimension means cycling or slow progress, which clarabel then answers.
        let cap = 3 * (self.n + self.soft) + 30;
        let mut iterations = 0u32;
        loop {
            self.primal();
            let Some(p) = self.most_violated() else {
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
        for j in 0..soft {
            self.orig_c.extend(std::iter::repeat_n(0.0, n));
            self.orig_d.push(0.0);
            self.a.extend(std::iter::repeat_n(0.0, n));
            self.slack_of.push(j as u32);
            self.coef.push(-1.0);
            self.b.push(0.0);
        }
        let m = self.rows();
        self.trivial.truncate(self.scaled);
        self.scale.truncate(self.scaled);
        for i in self.scaled..m {
            let row = &mut self.a[i * n..(i + 1) * n];
            let norm =
                (row.iter().map(|v| v * v).sum::<f64>() + self.coef[i] * self.coef[i]).sqrt();
            if !(norm > 1e-300) || !norm.is_finite() {
                self.trivial.push(true);
                self.scale.push(0.0);
                if !(self.b[i] >= 0.0) {
                    self.trivially_infeasible = true;
                }
                continue;
            }
            let s = 1.0 / norm;
            row.iter_mut().for_each(|v| *v *= s);
            self.coef[i] *= s;
            self.b[i] *= s;
            self.trivial.push(false);
            self.scale.push(s);
        }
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
        self.active.clear();
        self.u.clear();
        self.y.resize(n, 0.0);
        self.sigma.resize(soft, 0.0);
        self.x.resize(n, 0.0);
    }

    /// ñᵢᵀñⱼ over the free coordinates (pinned slacks left out).
    fn dot(&self, i: usize, j: usize) -> f64 {
        let n = self.n;
        let (ai, aj) = (&self.a[i * n..(i + 1) * n], &self.a[j * n..(j + 1) * n]);
        let mut s: f64 = ai.iter().zip(aj).map(|(a, b)| a * b).sum();
        let k = self.slack_of[i];
        if k != NO_SLACK && k == self.slack_of[j] && !self.pinned[k as usize] {
            s += self.coef[i] * self.coef[j];
        }
        s
    }

    /// Row i's soft row index and pinned slack, when it is a soft row whose slack is pinned.
    fn pinned_slack_of(&self, i: usize) -> Option<usize> {
        let j = self.slack_of[i];
        (i >= self.hard && i < self.hard + self.soft && self.pinned[j as usize])
            .then_some(j as usize)
    }

    /// μⱼ of a pinned slack j, whose soft row has multiplier `u` (0 when not in A).
    fn slack_multiplier(&self, j: usize, u: f64) -> f64 {
        self.g_hat[self.n + j] + u * self.coef[self.hard + j]
    }

    /// ñᵢᵀ(y, σ) − bᵢ at the current primal point.
    fn residual(&self, i: usize) -> f64 {
        let n = self.n;
        if i >= self.hard + self.soft {
            // A slack's own row −σⱼ ≤ 0 (scaled): no dense part.
            return self.coef[i] * self.sigma[self.slack_of[i] as usize] - self.b[i];
        }
        let a = &self.a[i * n..(i + 1) * n];
        let mut s: f64 = a.iter().zip(&self.y).map(|(a, b)| a * b).sum();
        let j = self.slack_of[i];
        if j != NO_SLACK {
            s += self.coef[i] * self.sigma[j as usize];
        }
        s - self.b[i]
    }

    /// (y, σ) = −ĝ − Σ_A uᵢñᵢ, plus `extra`·ñ_p for the row being added.
    fn primal_with(&mut self, extra: Option<(usize, f64)>) {
        let n = self.n;
        for k in 0..n {
            self.y[k] = -self.g_hat[k];
        }
        for j in 0..self.soft {
            self.sigma[j] = -self.g_hat[n + j];
        }
        let terms = self.active.iter().copied().zip(self.u.iter().copied());
        for (i, ui) in terms.chain(extra) {
            if ui == 0.0 {
                continue;
            }
            let a = &self.a[i * n..(i + 1) * n];
            for (y, a) in self.y.iter_mut().zip(a) {
                *y -= ui * a;
            }
            let j = self.slack_of[i];
            if j != NO_SLACK {
                self.sigma[j as usize] -= ui * self.coef[i];
            }
        }
        for (s, pinned) in self.sigma.iter_mut().zip(&self.pinned) {
            if *pinned {
                *s = 0.0;
            }
        }
    }

    fn primal(&mut self) {
        self.primal_with(None);
    }

    fn most_violated(&self) -> Option<usize> {
        let mut best = (FEAS_TOL, None);
        for i in 0..self.rows() {
            if self.trivial[i] || self.in_active[i] {
                continue;
            }
            if i >= self.hard + self.soft && self.pinned[self.slack_of[i] as usize] {
                continue;
            }
            let r = self.residual(i);
            if r > best.0 {
                best = (r, Some(i));
            }
        }
        best.1
    }

    /// v = Ñ_Aᵀñ_p, w = L_G⁻¹v; returns ‖ñ_p‖² − wᵀw (= ‖(I − P_A)ñ_p‖², free coordinates).
    fn project(&mut self, p: usize) -> f64 {
        let k = self.active.len();
        self.v.clear();
        for idx in 0..k {
            let d = self.dot(self.active[idx], p);
            self.v.push(d);
        }
        self.w.clear();
        self.w.extend_from_slice(&self.v);
        lower_solve(&self.gram, self.cap, &mut self.w);
        // A full set spans every free coordinate (the slacks' only when freed): p depends on it.
        let free = self.n + self.pinned.iter().filter(|p| !**p).count();
        if k >= free.min(self.cap) {
            return 0.0;
        }
        self.dot(p, p) - self.w.iter().map(|v| v * v).sum::<f64>()
    }

    /// r = G⁻¹v = L_G⁻ᵀw.
    fn dual_direction(&mut self) {
        self.r.clear();
        self.r.extend_from_slice(&self.w);
        upper_solve(&self.gram, self.cap, &mut self.r);
    }

    /// Appends p to A with the factor row w and pivot √zz (from [`ActiveSet::project`]).
    fn append(&mut self, p: usize, zz: f64, up: f64) {
        let k = self.active.len();
        let cap = self.cap;
        for j in 0..k {
            self.gram[k * cap + j] = self.w[j];
        }
        self.gram[k * cap + k] = zz.sqrt();
        self.active.push(p);
        self.in_active[p] = true;
        self.u.push(up);
    }

    /// Removes A's entry `idx` and downdates the Gram matrix's factor in O(|A|²): with row
    /// `idx` of L removed, the rows below it reach one column past the diagonal; Givens
    /// rotations of neighbouring columns (orthogonal, so L Lᵀ is kept) clear that entry row by
    /// row.
    fn drop_active(&mut self, idx: usize) {
        let p = self.active.remove(idx);
        self.in_active[p] = false;
        self.u.remove(idx);
        let (k, cap) = (self.active.len(), self.cap);
        let g = &mut self.gram;
        for r in idx..k {
            for c in 0..=r + 1 {
                g[r * cap + c] = g[(r + 1) * cap + c];
            }
        }
        for r in idx..k {
            let (a, b) = (g[r * cap + r], g[r * cap + r + 1]);
            let h = a.hypot(b);
            if h == 0.0 {
                continue;
            }
            let (c, s) = (a / h, b / h);
            for i in r..k {
                let (x, y) = (g[i * cap + r], g[i * cap + r + 1]);
                g[i * cap + r] = c * x + s * y;
                g[i * cap + r + 1] = c * y - s * x;
            }
        }
        for r in 0..k {
            if !(g[r * cap + r] > 0.0) {
                // A dependent set slipped in (rounding): rebuild from the rows.
                self.refactor();
                return;
            }
        }
    }

    fn refactor(&mut self) {
        let k = self.active.len();
        let cap = self.cap;
        for i in 0..k {
            for j in 0..=i {
                let mut s = self.dot(self.active[i], self.active[j]);
                for l in 0..j {
                    s -= self.gram[i * cap + l] * self.gram[j * cap + l];
                }
                self.gram[i * cap + j] = if i == j {
                    s.max(DEPENDENT).sqrt()
                } else {
                    s / self.gram[j * cap + j]
                };
            }
        }
    }

    /// Makes the independent rows of `warm` tight, then restores dual feasibility — a
    /// negative multiplier leaves A, a pinned slack whose μ would be negative is freed — one
    /// at a time. Returns how many rows stayed.
    fn warm_start(&mut self, warm: &[usize]) -> u32 {
        let explicit = self.hard + self.soft;
        for &p in warm {
            if p >= explicit || self.trivial[p] || self.in_active[p] {
                continue;
            }
            if self.active.len() == self.cap {
                break;
            }
            let zz = self.project(p);
            if zz > DEPENDENT {
                self.append(p, zz, 0.0);
            }
        }
        loop {
            if self.active.is_empty() {
                return 0;
            }
            // G u = −(b_A + Ñ_Aᵀĝ) over the free coordinates.
            let k = self.active.len();
            let n = self.n;
            self.tmp.clear();
            for idx in 0..k {
                let i = self.active[idx];
                let a = &self.a[i * n..(i + 1) * n];
                let mut s: f64 = a.iter().zip(&self.g_hat[..n]).map(|(a, g)| a * g).sum();
                let j = self.slack_of[i];
                if j != NO_SLACK && !self.pinned[j as usize] {
                    s += self.coef[i] * self.g_hat[n + j as usize];
                }
                self.tmp.push(-(self.b[i] + s));
            }
            self.w.clear();
            self.w.extend_from_slice(&self.tmp);
            lower_solve(&self.gram, self.cap, &mut self.w);
            self.dual_direction();
            if !self.r.iter().all(|v| v.is_finite()) {
                while !self.active.is_empty() {
                    let last = self.active.len() - 1;
                    self.drop_active(last);
                }
                return 0;
            }
            // The most negative of the multipliers and the pinned slacks' μ.
            let mut worst: (f64, Option<usize>, Option<usize>) = (0.0, None, None);
            for idx in 0..k {
                let ui = self.r[idx];
                if ui < worst.0 {
                    worst = (ui, Some(idx), None);
                }
                if let Some(j) = self.pinned_slack_of(self.active[idx]) {
                    let mu = self.slack_multiplier(j, ui);
                    if mu < worst.0 {
                        worst = (mu, None, Some(j));
                    }
                }
            }
            match worst {
                (_, Some(idx), _) => self.drop_active(idx),
                (_, _, Some(j)) => {
                    self.pinned[j] = false;
                    self.refactor();
                }
                _ => {
                    self.u.clear();
                    self.u.extend_from_slice(&self.r);
                    return k as u32;
                }
            }
        }
    }

    /// Brings row p into A (dropping blocking rows and freeing blocking slacks on the way);
    /// a slack's own row, once reached, pins that slack instead. Returns the steps taken.
    fn add_row(&mut self, p: usize, budget: u32) -> Result<u32, ActiveSetFailure> {
        let mut up = 0.0;
        let mut steps = 0u32;
        let slack_row = p >= self.hard + self.soft;
        loop {
            steps += 1;
            if steps > budget {
                return Err(ActiveSetFailure::IterationCap);
            }
            let zz = self.project(p);
            self.dual_direction();
            self.primal_with(Some((p, up)));
            let s = self.residual(p);
            if s <= FEAS_TOL {
                // Dropping a row already brought p within tolerance: it is not needed.
                if up > 0.0 {
                    if slack_row {
                        self.pin(p);
                        return Ok(steps);
                    }
                    let zz = self.project(p);
                    if zz > DEPENDENT {
                        self.append(p, zz, up);
                        return Ok(steps);
                    }
                }
                self.fold_into_active(p, up);
                return Ok(steps);
            }
            let full = if zz > DEPENDENT {
                s / zz
            } else {
                f64::INFINITY
            };
            // Blocking: a multiplier of A reaching zero, or a pinned slack's μ reaching zero
            // (its soft row in A, or p itself).
            let mut partial = (f64::INFINITY, Blocking::None);
            // A dual direction entry at rounding level is zero (else a dependent, infeasible
            // row would take a step of ~1e15 instead of being reported).
            let r_floor = 1e-11 * self.r.iter().fold(1.0f64, |a, v| a.max(v.abs()));
            for idx in 0..self.active.len() {
                let (ri, ui) = (self.r[idx], self.u[idx]);
                if ri > r_floor && ui / ri < partial.0 {
                    partial = (ui / ri, Blocking::Row(idx));
                }
                if let Some(j) = self.pinned_slack_of(self.active[idx]) {
                    let rate = ri * self.coef[self.active[idx]];
                    if rate > r_floor {
                        let t = self.slack_multiplier(j, ui).max(0.0) / rate;
                        if t < partial.0 {
                            partial = (t, Blocking::Slack(j));
                        }
                    }
                }
            }
            if let Some(j) = self.pinned_slack_of(p) {
                let rate = -self.coef[p];
                let mu = self.g_hat[self.n + j] + up * self.coef[p];
                if rate > 0.0 && mu.max(0.0) / rate < partial.0 {
                    partial = (mu.max(0.0) / rate, Blocking::Slack(j));
                }
            }
            if !full.is_finite() && !partial.0.is_finite() {
                return Err(ActiveSetFailure::Infeasible);
            }
            let t = full.min(partial.0).max(0.0);
            for (u, r) in self.u.iter_mut().zip(&self.r) {
                *u = (*u - t * r).max(0.0);
            }
            up += t;
            if full <= partial.0 {
                if slack_row {
                    self.pin(p);
                } else {
                    self.append(p, zz, up);
                }
                return Ok(steps);
            }
            match partial.1 {
                Blocking::Row(idx) => self.drop_active(idx),
                Blocking::Slack(j) => {
                    self.pinned[j] = false;
                    self.refactor();
                }
                Blocking::None => unreachable!("a finite partial step has a blocking row"),
            }
        }
    }

    /// Pins the slack of slack row p (its multiplier is then μ from stationarity).
    fn pin(&mut self, p: usize) {
        self.pinned[self.slack_of[p] as usize] = true;
        self.refactor();
    }

    /// p's multiplier was positive but p turned out dependent and satisfied: express it
    /// through the active rows (u_A += up·r) so stationarity still holds.
    fn fold_into_active(&mut self, p: usize, up: f64) {
        if up == 0.0 {
            return;
        }
        let _ = self.project(p);
        self.dual_direction();
        for (u, r) in self.u.iter_mut().zip(&self.r) {
            *u += up * r;
        }
    }

    /// Iterative refinement on the final active set: the Gram factor is rebuilt and the
    /// multipliers corrected until the active rows are tight to rounding (G δ = Ñ_Aᵀy − b_A,
    /// u += δ), which removes the drift that rank-one appends and large slack prices leave.
    fn refine(&mut self) {
        if self.active.is_empty() {
            return;
        }
        for _ in 0..3 {
            self.primal();
            self.w.clear();
            for idx in 0..self.active.len() {
                let r = self.residual(self.active[idx]);
                self.w.push(r);
            }
            if self.w.iter().all(|r| r.abs() <= 1e-15) {
                break;
            }
            lower_solve(&self.gram, self.cap, &mut self.w);
            self.dual_direction();
            for (u, d) in self.u.iter_mut().zip(&self.r) {
                *u += d;
            }
        }
        self.primal();
    }

    /// x = L⁻ᵀy.
    fn recover_x(&mut self) {
        self.x.copy_from_slice(&self.y);
        backward(&self.chol, &mut self.x);
    }

    /// Stationarity, primal and dual feasibility and complementarity in the original units.
    fn kkt_check(&mut self) -> Result<(), ActiveSetFailure> {
        let (n, m) = (self.n, self.rows());
        if !self.x.iter().chain(&self.sigma).all(|v| v.is_finite()) {
            return Err(ActiveSetFailure::Kkt);
        }
        // λᵢ = uᵢ·scaleᵢ in the original row's units.
        self.tmp.clear();
        self.tmp.resize(m, 0.0);
        // Dual feasibility to the same tolerance: refinement may leave a multiplier that
        // belongs at zero a rounding error below it.
        let u_floor = -KKT_TOL * self.u.iter().fold(1.0f64, |a, u| a.max(u.abs()));
        for (&i, &ui) in self.active.iter().zip(&self.u) {
            if ui < u_floor {
                return Err(ActiveSetFailure::Kkt);
            }
            self.tmp[i] = ui * self.scale[i];
        }
        for j in 0..self.soft {
            if self.pinned[j] {
                let soft_row = self.hard + j;
                let u = self
                    .active
                    .iter()
                    .position(|&i| i == soft_row)
                    .map_or(0.0, |idx| self.u[idx]);
                let mu = self.slack_multiplier(j, u);
                if mu < u_floor {
                    return Err(ActiveSetFailure::Kkt);
                }
                // The slack row −σⱼ ≤ 0 has unit norm: μ is already in its units.
                self.tmp[self.hard + self.soft + j] = mu;
            }
        }
        let mut grad = std::mem::take(&mut self.grad);
        grad.clear();
        grad.resize(n + self.soft, 0.0);
        let mut mag = 1.0f64;
        for r in 0..n {
            let hx: f64 = (0..n).map(|c| self.h[r * n + c] * self.x[c]).sum();
            grad[r] = hx + self.q[r];
            mag = mag.max(hx.abs()).max(self.q[r].abs());
        }
        for j in 0..self.soft {
            grad[n + j] = self.sigma[j] + self.g_hat[n + j];
            mag = mag.max(self.g_hat[n + j].abs()).max(self.sigma[j].abs());
        }
        let mut worst_primal = 0.0f64;
        let mut worst_comp = 0.0f64;
        for i in 0..m {
            let c = &self.orig_c[i * n..(i + 1) * n];
            let lhs: f64 = c.iter().zip(&self.x).map(|(c, x)| c * x).sum();
            let j = self.slack_of[i];
            let slack = if j == NO_SLACK {
                0.0
            } else {
                -self.sigma[j as usize]
            };
            let row_mag = 1.0 + self.orig_d[i].abs() + lhs.abs();
            let res = lhs + slack - self.orig_d[i];
            worst_primal = worst_primal.max(res / row_mag);
            let lambda = self.tmp[i];
            if lambda != 0.0 {
                worst_comp = worst_comp.max((lambda * res).abs() / (row_mag * mag));
                for (g, c) in grad[..n].iter_mut().zip(c) {
                    *g += lambda * c;
                }
                if j != NO_SLACK {
                    grad[n + j as usize] -= lambda;
                }
                mag = mag.max(lambda * c.iter().map(|v| v.abs()).fold(0.0, f64::max));
            }
        }
        let worst_grad = grad.iter().map(|g| g.abs()).fold(0.0, f64::max) / mag;
        self.grad = grad;
        if worst_grad <= KKT_TOL && worst_primal <= KKT_TOL && worst_comp <= KKT_TOL {
            Ok(())
        } else {
            Err(ActiveSetFailure::Kkt)
        }
    }
}

/// What limits a partial step of the dual method.
#[derive(Debug, Clone, Copy)]
enum Blocking {
    None,
    /// The multiplier of A's entry reaches zero.
    Row(usize),
    /// The multiplier of pinned slack j reaches zero: the slack is freed.
    Slack(usize),
}

/// Solves L z = b in place for the Gram factor (row-major, stride `cap`, size `b.len()`).
fn lower_solve(l: &[f64], cap: usize, b: &mut [f64]) {
    for i in 0..b.len() {
        let row = &l[i * cap..i * cap + i + 1];
        let s: f64 = row[..i].iter().zip(&b[..i]).map(|(l, b)| l * b).sum();
        b[i] = (b[i] - s) / row[i];
    }
}

/// Solves Lᵀ z = b in place for the Gram factor, by rows of L (contiguous): once z_i is known
/// it is removed from every earlier entry.
fn upper_solve(l: &[f64], cap: usize, b: &mut [f64]) {
    for i in (0..b.len()).rev() {
        let row = &l[i * cap..i * cap + i + 1];
        let zi = b[i] / row[i];
        b[i] = zi;
        for (bj, lij) in b[..i].iter_mut().zip(&row[..i]) {
            *bj -= lij * zi;
        }
    }
}

/// Solves L z = b in place (z keeps b's leading zeros, which are skipped: box rows and
/// one-axis rows start with many).
fn forward(l: &Mat, b: &mut [f64]) {
    let n = l.rows;
    let first = b[..n].iter().position(|v| *v != 0.0).unwrap_or(n);
    for i in first..n {
        let row = &l.data[i * n + first..i * n + i];
        let s: f64 = row.iter().zip(&b[first..i]).map(|(l, b)| l * b).sum();
        b[i] = (b[i] - s) / l.data[i * n + i];
    }
}

/// Solves Lᵀ z = b in place.
fn backward(l: &Mat, b: &mut [f64]) {
    let n = l.rows;
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l.data[k * n + i] * b[k];
        }
        b[i] = s / l.data[i * n + i];
    }
}

thread_local! {
    /// One workspace per thread for [`solve_box`]: the lower layer calls it per vehicle and
    /// loop, from the compute pool.
    static BOX_WORKSPACE: std::cell::RefCell<(ActiveSet, Vec<f64>, Vec<usize>)> =
        std::cell::RefCell::new((ActiveSet::default(), Vec::new(), Vec::new()));
}

/// `min ½uᵀHu + gᵀu` with `lo ≤ u_k ≤ hi` for every k; returns u₀ (the move the receding
/// horizon applies). Warm-started from the bounds the unconstrained optimum crosses.
pub fn solve_box(hess: &Mat, g: &[f64], lo: f64, hi: f64) -> Result<f64, ActiveSetFailure> {
    BOX_WORKSPACE.with(|w| {
        let (s, e, warm) = &mut *w.borrow_mut();
        let n = hess.rows;
        s.reset(hess, g)?;
        // The unconstrained optimum x* = −L⁻ᵀĝ; rows 2k (upper) and 2k+1 (lower).
        e.clear();
        e.extend(s.g_hat[..n].iter().map(|v| -v));
        backward(&s.chol, e);
        warm.clear();
        for (k, x) in e.iter().enumerate() {
            if *x > hi {
                warm.push(2 * k);
            } else if *x < lo {
                warm.push(2 * k + 1);
            }
        }
        e.clear();
        e.resize(n, 0.0);
        for k in 0..n {
            e[k] = 1.0;
            s.push_hard(e, hi);
            e[k] = -1.0;
            s.push_hard(e, -lo);
            e[k] = 0.0;
        }
        s.solve(warm)?;
        Ok(s.x()[0])
    })
}
