//! After the last step: iterative refinement of the multipliers, x from y, and the KKT check
//! every answer passes before it is used.

use super::dots::dots_first;
use super::factor::{backward, lower_solve};
use super::{ActiveSet, ActiveSetFailure, KKT_TOL, NO_SLACK};

impl ActiveSet {
    /// Iterative refinement on the final active set: the multipliers are corrected, with
    /// the Gram factor the steps kept up to date, until the active rows are tight to
    /// rounding (G δ = Ñ_Aᵀy − b_A, u += δ), which removes the drift that rank-one appends
    /// and large slack prices leave. A drop that loses the factor's definiteness has
    /// rebuilt it already ([`ActiveSet::drop_active`]); the KKT check judges the result.
    /// (y, σ) must be the point of A and u (the solve loop forms it before every pricing).
    pub(super) fn refine(&mut self) {
        if self.active.is_empty() {
            return;
        }
        for pass in 0..3 {
            // The solve loop formed the point for its last pricing: the first pass reads it.
            if pass > 0 {
                self.primal();
            }
            self.w.clear();
            for idx in 0..self.active.len() {
                let r = self.residual(self.active[idx]);
                self.w.push(r);
            }
            if self.w.iter().all(|r| r.abs() <= 1e-15) {
                break;
            }
            lower_solve(&self.gram, self.cap, &mut self.w, &mut self.inv);
            self.dual_direction();
            for (u, d) in self.u.iter_mut().zip(&self.r) {
                *u += d;
            }
        }
        self.primal();
    }

    /// x = L⁻ᵀy.
    pub(super) fn recover_x(&mut self) {
        self.x.copy_from_slice(&self.y);
        backward(&self.chol, &mut self.x);
    }

    /// Every row's multiplier in its original units into `tmp` (λᵢ = uᵢ·scaleᵢ; a pinned
    /// slack's μⱼ on its own row); false when one is negative beyond rounding.
    fn original_multipliers(&mut self) -> bool {
        let m = self.rows();
        self.tmp.clear();
        self.tmp.resize(m, 0.0);
        // Dual feasibility to the same tolerance: refinement may leave a multiplier that
        // belongs at zero a rounding error below it.
        let u_floor = -KKT_TOL * self.u.iter().fold(1.0f64, |a, u| a.max(u.abs()));
        for (&i, &ui) in self.active.iter().zip(&self.u) {
            if ui < u_floor {
                return false;
            }
            self.tmp[i] = ui * self.scale[i];
        }
        // Each soft row's multiplier (0 when not in A), found in one pass over A.
        let (hard, soft) = (self.hard, self.soft);
        self.v.clear();
        self.v.resize(soft, 0.0);
        for (&i, &ui) in self.active.iter().zip(&self.u) {
            if (hard..hard + soft).contains(&i) {
                self.v[i - hard] = ui;
            }
        }
        for j in 0..soft {
            if self.pinned[j] {
                let mu = self.slack_multiplier(j, self.v[j]);
                if mu < u_floor {
                    return false;
                }
                // The slack row −σⱼ ≤ 0 has unit norm: μ is already in its units.
                self.tmp[self.hard + self.soft + j] = mu;
            }
        }
        true
    }

    /// Stationarity, primal and dual feasibility and complementarity in the original units.
    pub(super) fn kkt_check(&mut self) -> Result<(), ActiveSetFailure> {
        let (n, m) = (self.n, self.rows());
        if !self.x.iter().chain(&self.sigma).all(|v| v.is_finite()) {
            return Err(ActiveSetFailure::Kkt);
        }
        // λᵢ = uᵢ·scaleᵢ in the original row's units.
        if !self.original_multipliers() {
            return Err(ActiveSetFailure::Kkt);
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
        // The explicit rows' left sides, four rows at a time; the slacks' own rows have no
        // dense part (their zero coefficients would add only zeros, to the gradient too).
        let explicit = self.hard + self.soft;
        let mut lhs_all = std::mem::take(&mut self.lhs);
        if self.blocks.on {
            let x = std::mem::take(&mut self.x);
            self.lhs_of_rows(&x, &mut lhs_all);
            self.x = x;
        } else {
            dots_first(&self.orig_c, explicit, &self.x, &mut lhs_all);
        }
        for i in 0..explicit {
            let lhs = lhs_all[i];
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
                let c_max = self.add_row_times(i, lambda, &mut grad[..n]);
                if j != NO_SLACK {
                    grad[n + j as usize] -= lambda;
                }
                mag = mag.max(lambda * c_max);
            }
        }
        // After the explicit rows, as they come in the numbering (`mag` has grown by then).
        for i in explicit..m {
            let j = self.slack_of[i] as usize;
            let res = -self.sigma[j];
            worst_primal = worst_primal.max(res);
            let lambda = self.tmp[i];
            if lambda != 0.0 {
                worst_comp = worst_comp.max((lambda * res).abs() / mag);
                grad[n + j] -= lambda;
            }
        }
        let worst_grad = grad.iter().map(|g| g.abs()).fold(0.0, f64::max) / mag;
        self.grad = grad;
        self.lhs = lhs_all;
        if worst_grad <= KKT_TOL && worst_primal <= KKT_TOL && worst_comp <= KKT_TOL {
            Ok(())
        } else {
            Err(ActiveSetFailure::Kkt)
        }
    }
}
