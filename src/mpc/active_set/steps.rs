//! The steps of the dual method: inner products over the free coordinates, the primal point
//! from the multipliers, the warm start, adding a row (with partial steps that drop rows or
//! free slacks) and pinning a slack. The choice of the row to add is in `pricing.rs`.

use super::dots::dots;
use super::factor::lower_solve;
use super::{ActiveSet, ActiveSetFailure, DEPENDENT, FEAS_TOL, NO_SLACK};

impl ActiveSet {
    /// Row i's dense part ñᵢ (over y); `None` for a slack's own row, which has none.
    pub(super) fn dense(&self, i: usize) -> Option<&[f64]> {
        let n = self.n;
        (i < self.hard + self.soft).then(|| &self.a[i * n..(i + 1) * n])
    }

    /// ñᵢᵀñⱼ over the free coordinates (pinned slacks left out).
    pub(super) fn dot(&self, i: usize, j: usize) -> f64 {
        let mut s: f64 = match (self.dense(i), self.dense(j)) {
            (Some(ai), Some(aj)) => ai.iter().zip(aj).map(|(a, b)| a * b).sum(),
            _ => 0.0,
        };
        let k = self.slack_of[i];
        if k != NO_SLACK && k == self.slack_of[j] && !self.pinned[k as usize] {
            s += self.coef[i] * self.coef[j];
        }
        s
    }

    /// Row i's soft row index and pinned slack, when it is a soft row whose slack is pinned.
    pub(super) fn pinned_slack_of(&self, i: usize) -> Option<usize> {
        let j = self.slack_of[i];
        (i >= self.hard && i < self.hard + self.soft && self.pinned[j as usize])
            .then_some(j as usize)
    }

    /// Whether explicit row i is a soft row whose slack is free (its residual then moves with
    /// σⱼ too, so pricing evaluates it at every pass).
    pub(super) fn on_free_slack(&self, i: usize) -> bool {
        let j = self.slack_of[i];
        j != NO_SLACK && !self.pinned[j as usize]
    }

    /// μⱼ of a pinned slack j, whose soft row has multiplier `u` (0 when not in A).
    pub(super) fn slack_multiplier(&self, j: usize, u: f64) -> f64 {
        self.g_hat[self.n + j] + u * self.coef[self.hard + j]
    }

    /// ñᵢᵀ(y, σ) − bᵢ at the current primal point.
    pub(super) fn residual(&self, i: usize) -> f64 {
        let n = self.n;
        if i >= self.hard + self.soft {
            // A slack's own row −σⱼ ≤ 0 (scaled): no dense part.
            return self.coef[i] * self.sigma[self.slack_of[i] as usize] - self.b[i];
        }
        let a = &self.a[i * n..(i + 1) * n];
        let s: f64 = a.iter().zip(&self.y).map(|(a, b)| a * b).sum();
        self.residual_from(i, s)
    }

    /// Row i's residual (a hard or soft row) from `dense` = ñᵢᵀy.
    pub(super) fn residual_from(&self, i: usize, dense: f64) -> f64 {
        let mut s = dense;
        let j = self.slack_of[i];
        if j != NO_SLACK {
            s += self.coef[i] * self.sigma[j as usize];
        }
        s - self.b[i]
    }

    /// (y, σ) = −ĝ − Σ_A uᵢñᵢ.
    pub(super) fn primal(&mut self) {
        let n = self.n;
        for k in 0..n {
            self.y[k] = -self.g_hat[k];
        }
        // Pinned slacks are 0 and stay so (`set_pinned`): only the free ones are formed.
        for &j in &self.free {
            self.sigma[j as usize] = -self.g_hat[n + j as usize];
        }
        let terms = self.active.iter().copied().zip(self.u.iter().copied());
        for (i, ui) in terms {
            if ui == 0.0 {
                continue;
            }
            // A slack's own row has no dense part.
            if i < self.hard + self.soft {
                let a = &self.a[i * n..(i + 1) * n];
                for (y, a) in self.y.iter_mut().zip(a) {
                    *y -= ui * a;
                }
            }
            let j = self.slack_of[i];
            if j != NO_SLACK && !self.pinned[j as usize] {
                self.sigma[j as usize] -= ui * self.coef[i];
            }
        }
    }

    /// Makes the independent rows of `warm` tight, then restores dual feasibility — a
    /// negative multiplier leaves A, a pinned slack whose μ would be negative is freed — one
    /// at a time. Returns how many rows stayed.
    pub(super) fn warm_start(&mut self, warm: &[usize]) -> u32 {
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
        // The dense parts' ñᵢᵀĝ, once per row of A (drops below remove their entries).
        let n = self.n;
        let mut g_dots = std::mem::take(&mut self.g_dots);
        dots(&self.a, &self.active, &self.g_hat[..n], &mut g_dots);
        let kept = self.restore_dual_feasibility(&mut g_dots);
        self.g_dots = g_dots;
        kept
    }

    /// The warm start's second half: drops rows with a negative multiplier and frees pinned
    /// slacks with a negative μ, one at a time, until A is dual feasible. `g_dots` holds
    /// ñᵢᵀĝ for A's rows, in A's order.
    fn restore_dual_feasibility(&mut self, g_dots: &mut Vec<f64>) -> u32 {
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
                let mut s = g_dots[idx];
                let j = self.slack_of[i];
                if j != NO_SLACK && !self.pinned[j as usize] {
                    s += self.coef[i] * self.g_hat[n + j as usize];
                }
                self.tmp.push(-(self.b[i] + s));
            }
            self.w.clear();
            self.w.extend_from_slice(&self.tmp);
            lower_solve(&self.gram, self.cap, &mut self.w, &mut self.inv);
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
                (_, Some(idx), _) => {
                    self.drop_active(idx);
                    g_dots.remove(idx);
                }
                (_, _, Some(j)) => self.set_pinned(j, false),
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
    /// (y, σ) must be the primal point of the current multipliers (pricing's); on return it
    /// is stale, and the caller forms it again ([`ActiveSet::primal`]).
    pub(super) fn add_row(&mut self, p: usize, budget: u32) -> Result<u32, ActiveSetFailure> {
        let mut up = 0.0;
        let mut steps = 0u32;
        let slack_row = p >= self.hard + self.soft;
        // Whether A, its factor and the direction are as at the last step (only p's own
        // slack was freed since).
        let mut same_a = false;
        // p's residual at the current point. Along a step the point moves by −t·z, with
        // z = (I − P_A)ñ_p over the free coordinates, so the residual falls by t·ñ_pᵀz = t·zz
        // (continuous where a row drops or a slack is freed, which only turns the direction).
        // The point itself is not formed between the partial steps (that was one product
        // per row of A each time); the solve loop forms it for pricing after the addition.
        let mut s = 0.0;
        // Whether w is L⁻¹v for the current A already (a drop rotated it along).
        let mut w_rotated = false;
        loop {
            steps += 1;
            if steps > budget {
                return Err(ActiveSetFailure::IterationCap);
            }
            let zz = if same_a {
                self.projected_norm(p)
            } else if w_rotated {
                self.dual_direction();
                self.projected_norm(p)
            } else {
                let zz = self.project(p);
                self.dual_direction();
                zz
            };
            // The first time through, (y, σ) is the point pricing chose p at (up = 0); after
            // a partial step of length t, s has fallen by t·zz (below).
            if steps == 1 {
                s = self.residual(p);
            }
            if s <= FEAS_TOL {
                self.settle_satisfied(p, up, slack_row);
                return Ok(steps);
            }
            let full = if zz > DEPENDENT {
                s / zz
            } else {
                f64::INFINITY
            };
            let partial = self.partial_step(p, up);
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
            s -= t * zz;
            same_a = matches!(partial.1, Blocking::Slack(j) if !self.in_active[self.hard + j]);
            w_rotated = false;
            match partial.1 {
                // The drop's rotations carry w along: no new projection.
                Blocking::Row(idx) => w_rotated = self.drop_active_rotating(idx, true),
                Blocking::Slack(j) => self.set_pinned(j, false),
                Blocking::None => unreachable!("a finite partial step has a blocking row"),
            }
        }
    }

    /// Ends an addition whose row p a drop already brought within tolerance (multiplier `up`
    /// so far): with up > 0 its slack is pinned (a slack's own row) or p enters A if
    /// independent; otherwise its multiplier is expressed through A's rows.
    fn settle_satisfied(&mut self, p: usize, up: f64, slack_row: bool) {
        if up > 0.0 {
            if slack_row {
                self.pin(p);
                return;
            }
            let zz = self.project(p);
            if zz > DEPENDENT {
                self.append(p, zz, up);
                return;
            }
        }
        self.fold_into_active(p, up);
    }

    /// The longest step before something blocks: a multiplier of A reaching zero, or a pinned
    /// slack's μ reaching zero (its soft row in A, or p itself). Of equal steps the first in
    /// A's order wins, a row before its own slack.
    pub(super) fn partial_step(&self, p: usize, up: f64) -> (f64, Blocking) {
        // A dual direction entry at rounding level is zero (else a dependent, infeasible
        // row would take a step of ~1e15 instead of being reported).
        let r_floor = 1e-11 * self.r.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        let (hard, explicit) = (self.hard, self.hard + self.soft);
        // The shortest step so far and where: 2·idx for A's row idx, 2·idx + 1 for its slack.
        let mut best = f64::INFINITY;
        let mut at = usize::MAX;
        let k = self.active.len();
        let (r, u, act) = (&self.r[..k], &self.u[..k], &self.active[..k]);
        for idx in 0..k {
            let (ri, ui) = (r[idx], u[idx]);
            let t = if ri > r_floor { ui / ri } else { f64::INFINITY };
            if t < best {
                best = t;
                at = 2 * idx;
            }
            let i = act[idx];
            if i >= hard && i < explicit {
                let j = self.slack_of[i] as usize;
                if self.pinned[j] {
                    let rate = ri * self.coef[i];
                    if rate > r_floor {
                        let t = self.slack_multiplier(j, ui).max(0.0) / rate;
                        if t < best {
                            best = t;
                            at = 2 * idx + 1;
                        }
                    }
                }
            }
        }
        let mut partial = match at {
            usize::MAX => (f64::INFINITY, Blocking::None),
            a if a % 2 == 0 => (best, Blocking::Row(a / 2)),
            a => (best, Blocking::Slack(self.slack_of[act[a / 2]] as usize)),
        };
        if let Some(j) = self.pinned_slack_of(p) {
            let rate = -self.coef[p];
            let mu = self.g_hat[self.n + j] + up * self.coef[p];
            if rate > 0.0 && mu.max(0.0) / rate < partial.0 {
                partial = (mu.max(0.0) / rate, Blocking::Slack(j));
            }
        }
        partial
    }

    /// Pins the slack of slack row p (its multiplier is then μ from stationarity).
    pub(super) fn pin(&mut self, p: usize) {
        self.set_pinned(self.slack_of[p] as usize, true);
    }

    /// Pins or frees slack j. Its coordinate enters or leaves the inner products of its soft
    /// row only (no other row has it, and its own row never enters A), so only that row's
    /// diagonal entry of the Gram matrix moves, by ±coef²: a rank-one update or downdate of
    /// the factor from that row on, and nothing when the row is not in A. A downdate that
    /// would lose the factor's definiteness rebuilds it instead.
    pub(super) fn set_pinned(&mut self, j: usize, pinned: bool) {
        if self.pinned[j] != pinned {
            self.pinned[j] = pinned;
            let row = self.hard + self.soft + j;
            // The free list stays sorted: pricing takes the slacks' rows in row order.
            let at = self.free.partition_point(|&f| (f as usize) < j);
            if pinned {
                self.pricing.hold(row);
                self.free.remove(at);
                self.sigma[j] = 0.0;
            } else {
                self.pricing.release(row);
                self.free.insert(at, j as u32);
                // Its soft row's deadline assumed σⱼ = 0; from now on it is due at every
                // pricing (unless in A, which holds it).
                if !self.in_active[self.hard + j] {
                    self.pricing.release(self.hard + j);
                }
            }
        }
        let soft_row = self.hard + j;
        if !self.in_active[soft_row] {
            return;
        }
        if let Some(idx) = self.active.iter().position(|&i| i == soft_row) {
            let c = self.coef[soft_row];
            if !self.diagonal_rank_one(idx, c, !pinned) {
                self.refactor();
            }
        }
    }

    /// p's multiplier was positive but p turned out dependent and satisfied: express it
    /// through the active rows (u_A += up·r) so stationarity still holds.
    pub(super) fn fold_into_active(&mut self, p: usize, up: f64) {
        if up == 0.0 {
            return;
        }
        let _ = self.project(p);
        self.dual_direction();
        for (u, r) in self.u.iter_mut().zip(&self.r) {
            *u += up * r;
        }
    }
}

/// What limits a partial step of the dual method.
#[derive(Debug, Clone, Copy)]
pub(super) enum Blocking {
    None,
    /// The multiplier of A's entry reaches zero.
    Row(usize),
    /// The multiplier of pinned slack j reaches zero: the slack is freed.
    Slack(usize),
}
