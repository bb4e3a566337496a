//! Condensed Euler double-integrator prediction of the top layer (spec §3.1, eq. 17).
//!
//! Decision vector, axis-major: `x[axis·N + m] = a_axis(k+m|k)`, m = 0..N−1.
//! `p(k+s) = p(k) + sΔt v(k) + Γ_s A`, `v(k+s) = v(k) + Λ_s A`, s = 1..N.

use glam::DVec3;

use crate::mpc::dense::Mat;

/// The per-axis prediction matrices Γ (positions) and Λ (velocities), rows s = 1..N.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Planner step Δt_h \[s\].
    pub dt_s: f64,
    /// Horizon N (N_P = N_C).
    pub horizon: usize,
    /// Γ (N×N): row s−1, column m.
    pub gamma: Mat,
    /// Λ (N×N): row s−1, column m.
    pub lambda: Mat,
}

impl Prediction {
    /// Builds Γ and Λ for step `dt_s` and horizon `horizon`.
    pub fn new(dt_s: f64, horizon: usize) -> Self {
        let mut gamma = Mat::zeros(horizon, horizon);
        let mut lambda = Mat::zeros(horizon, horizon);
        for s in 1..=horizon {
            for m in 0..horizon {
                if m + 2 <= s {
                    gamma[(s - 1, m)] = dt_s * dt_s * (s - 1 - m) as f64;
                }
                if m < s {
                    lambda[(s - 1, m)] = dt_s;
                }
            }
        }
        Self {
            dt_s,
            horizon,
            gamma,
            lambda,
        }
    }

    /// Number of decision variables (3N).
    pub fn vars(&self) -> usize {
        3 * self.horizon
    }

    /// Free position response `p(k) + sΔt v(k)` at step s (1-based).
    pub fn free_position(&self, p0: DVec3, v0: DVec3, s: usize) -> DVec3 {
        p0 + v0 * (s as f64 * self.dt_s)
    }

    /// Predicted position at step s (1-based) for the decision `x`.
    pub fn position(&self, p0: DVec3, v0: DVec3, x: &[f64], s: usize) -> DVec3 {
        self.free_position(p0, v0, s) + self.row_times(&self.gamma, x, s)
    }

    /// Predicted velocity at step s (1-based) for the decision `x`.
    pub fn velocity(&self, v0: DVec3, x: &[f64], s: usize) -> DVec3 {
        v0 + self.row_times(&self.lambda, x, s)
    }

    /// Acceleration move m (0-based) of `x`.
    pub fn acceleration(&self, x: &[f64], m: usize) -> DVec3 {
        let n = self.horizon;
        DVec3::new(x[m], x[n + m], x[2 * n + m])
    }

    fn row_times(&self, mat: &Mat, x: &[f64], s: usize) -> DVec3 {
        let n = self.horizon;
        let mut out = DVec3::ZERO;
        for m in 0..n {
            let g = mat[(s - 1, m)];
            if g != 0.0 {
                out += DVec3::new(x[m], x[n + m], x[2 * n + m]) * g;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_matches_spec_table() {
        let p = Prediction::new(0.35, 5);
        let want = [
            [0.0, 0.0, 0.0, 0.0, 0.0],
            [0.1225, 0.0, 0.0, 0.0, 0.0],
            [0.245, 0.1225, 0.0, 0.0, 0.0],
            [0.3675, 0.245, 0.1225, 0.0, 0.0],
            [0.49, 0.3675, 0.245, 0.1225, 0.0],
        ];
        for s in 0..5 {
            for m in 0..5 {
                assert!((p.gamma[(s, m)] - want[s][m]).abs() < 1e-12, "Γ[{s}][{m}]");
            }
        }
        assert_eq!(p.lambda[(0, 0)], 0.35);
        assert_eq!(p.lambda[(0, 1)], 0.0);
        assert_eq!(p.lambda[(4, 4)], 0.35);
    }

    #[test]
    fn prediction_matches_stepwise_euler() {
        let p = Prediction::new(0.35, 5);
        let x: Vec<f64> = (0..15).map(|i| (i as f64 * 0.37).sin()).collect();
        let (mut pos, mut vel) = (DVec3::new(1.0, 2.0, 3.0), DVec3::new(0.5, -0.2, 0.1));
        let (p0, v0) = (pos, vel);
        for s in 1..=5 {
            pos += vel * 0.35;
            vel += p.acceleration(&x, s - 1) * 0.35;
            assert!((p.position(p0, v0, &x, s) - pos).length() < 1e-12);
            assert!((p.velocity(v0, &x, s) - vel).length() < 1e-12);
        }
    }
}
