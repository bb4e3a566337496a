//! The lower layer's box-limited QPs on a per-thread workspace.

use super::bounds::{BoundsWorkspace, BoxWarm, solve_bounds};
use super::factor::backward;
use super::{ActiveSet, ActiveSetFailure};
use crate::mpc::dense::Mat;

thread_local! {
    /// One workspace per thread for [`solve_box`]: the lower layer calls it per vehicle and
    /// loop, from the vehicle pool.
    static BOX_WORKSPACE: std::cell::RefCell<(ActiveSet, Vec<f64>, Vec<usize>)> =
        std::cell::RefCell::new((ActiveSet::default(), Vec::new(), Vec::new()));
    static BOUNDS_WORKSPACE: std::cell::RefCell<(BoundsWorkspace, Vec<f64>)> =
        std::cell::RefCell::new((BoundsWorkspace::default(), Vec::new()));
}

/// `min ½uᵀHu + gᵀu` with `lo ≤ u_k ≤ hi` for every k; returns u₀ (the move the receding
/// horizon applies): by the bounds method ([`solve_bounds`]), or, when that declines, by the
/// general active-set method over the 2n rows.
/// `warm` carries the bounds fixed at this loop's last answer (see [`BoxWarm`]).
pub fn solve_box(
    hess: &Mat,
    g: &[f64],
    lo: f64,
    hi: f64,
    warm: &mut BoxWarm,
) -> Result<f64, ActiveSetFailure> {
    let by_bounds = BOUNDS_WORKSPACE
        .with_borrow_mut(|(w, x)| solve_bounds(w, hess, g, (lo, hi), warm, x).map(|_| x[0]));
    match by_bounds {
        Ok(u0) => Ok(u0),
        Err(ActiveSetFailure::Infeasible) => Err(ActiveSetFailure::Infeasible),
        Err(_) => solve_box_by_rows(hess, g, lo, hi),
    }
}

/// [`solve_box`] by the general method: 2n hard rows, warm-started from the bounds the
/// unconstrained optimum crosses.
fn solve_box_by_rows(hess: &Mat, g: &[f64], lo: f64, hi: f64) -> Result<f64, ActiveSetFailure> {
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
