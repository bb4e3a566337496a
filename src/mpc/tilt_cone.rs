//! The xy loop's tilt cone, `‖(fx + ux_k, fy + uy_k)‖ ≤ limit` per step, solved by outer
//! linearisation over the active-set method: each round adds, for every step whose move lies
//! outside the circle, the tangent row at the circle point in that move's direction, and the
//! warm-started QP is solved again. The cuts only remove points outside the cone, so every
//! round's optimum costs no more than the cone's, and it converges to the cone's minimiser
//! (a move's radial excess shrinks with the square of its angle to the last cut). The loop
//! stops when no move exceeds the limit by more than [`CONE_TOL`] (relative); the caller scales
//! what is left onto the circle. Without convergence within [`MAX_ROUNDS`], it reports failure
//! and the caller asks clarabel.

use super::active_set::{ActiveSet, ActiveSetFailure};
use super::dense::Mat;

/// Relative radial excess accepted at the end.
pub const CONE_TOL: f64 = 1e-10;
/// Rounds of cuts before giving up.
pub const MAX_ROUNDS: usize = 40;

/// `min Σ ½uᵀHu + gᵀu` over `(ux, uy)` with `‖(fx + ux_k, fy + uy_k)‖ ≤ limit` for every k
/// (the problem of [`super::qp::solve_pair_norm`]). Returns `(ux, uy)` and the rounds taken.
pub fn solve_pair_norm(
    hess: &Mat,
    gx: &[f64],
    gy: &[f64],
    feed_forward: (f64, f64),
    limit: f64,
) -> Result<(Vec<f64>, Vec<f64>, usize), ActiveSetFailure> {
    let (p, q) = super::qp::pair_problem(hess, gx, gy);
    // Start from the unconstrained moves' directions.
    let mut x = p
        .cholesky()
        .map(|l| {
            let mut x: Vec<f64> = q.iter().map(|v| -v).collect();
            l.cholesky_solve_in_place(&mut x);
            x
        })
        .ok_or(ActiveSetFailure::NotPositiveDefinite)?;
    let mut cuts: Vec<(usize, f64, f64)> = Vec::new();
    WORKSPACE.with_borrow_mut(|solver| {
        solver.reset(&p, &q)?;
        cut_rounds(solver, &mut x, &mut cuts, feed_forward, limit)
    })
}

thread_local! {
    /// The thread's workspace for the rounds of cuts (nothing carries over between solves).
    static WORKSPACE: std::cell::RefCell<ActiveSet> = std::cell::RefCell::new(ActiveSet::default());
}

/// Adds cuts where the moves leave the disc and solves again, until none does.
fn cut_rounds(
    solver: &mut ActiveSet,
    x: &mut [f64],
    cuts: &mut Vec<(usize, f64, f64)>,
    feed_forward: (f64, f64),
    limit: f64,
) -> Result<(Vec<f64>, Vec<f64>, usize), ActiveSetFailure> {
    let n = x.len() / 2;
    let (fx, fy) = feed_forward;
    let mut row = vec![0.0; 2 * n];
    let mut warm: Vec<usize> = Vec::new();
    let mut pushed = 0;
    for round in 0..MAX_ROUNDS {
        let mut added = false;
        for k in 0..n {
            let (mx, my) = (fx + x[k], fy + x[n + k]);
            let r = mx.hypot(my);
            if r > limit * (1.0 + CONE_TOL) && r.is_finite() {
                cuts.push((k, mx / r, my / r));
                added = true;
            }
        }
        if !added {
            return Ok((x[..n].to_vec(), x[n..].to_vec(), round));
        }
        // Cut (dx, dy) at step k: dx·ux_k + dy·uy_k ≤ limit − dx·fx − dy·fy; the earlier
        // cuts stay in the solver.
        for &(k, dx, dy) in &cuts[pushed..] {
            row.fill(0.0);
            row[k] = dx;
            row[n + k] = dy;
            solver.push_hard(&row, limit - dx * fx - dy * fy);
        }
        pushed = cuts.len();
        solver.solve(&warm)?;
        x.copy_from_slice(solver.x());
        warm.clear();
        warm.extend_from_slice(solver.active());
    }
    Err(ActiveSetFailure::IterationCap)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_cone_solution_of_clarabel() {
        let mut h = Mat::identity(3);
        h[(0, 1)] = 0.3;
        h[(1, 0)] = 0.3;
        let gx = [-3.0, 1.0, -0.5];
        let gy = [-4.0, -2.0, 0.7];
        let ff = (0.2, -0.1);
        let (ux, uy, rounds) = solve_pair_norm(&h, &gx, &gy, ff, 1.0).unwrap();
        let (cx, cy) = crate::mpc::qp::solve_pair_norm(&h, &gx, &gy, ff, 1.0).unwrap();
        for k in 0..3 {
            assert!((ux[k] - cx[k]).abs() < 1e-5, "{ux:?} vs {cx:?}");
            assert!((uy[k] - cy[k]).abs() < 1e-5, "{uy:?} vs {cy:?}");
            assert!((ff.0 + ux[k]).hypot(ff.1 + uy[k]) <= 1.0 + 1e-9);
        }
        assert!(rounds >= 2, "{rounds}");
    }
}
