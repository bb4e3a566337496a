//! Box QPs `min ½xᵀHx + gᵀx` s.t. `lo ≤ xₖ ≤ hi` by active sets on the bounds: the
//! variables at a bound are fixed there and the free ones solve the reduced system
//! `H_FF x_F = −(g_F + H_FW x_W)` (a Cholesky factor of the principal submatrix). First by
//! primal-dual passes, which fix and free many variables at once and usually finish in two to
//! four; if they cycle, by the classical primal method: a step that would leave the box stops
//! at the first bound it meets (which joins the fixed set), and a fixed variable whose
//! multiplier has the wrong sign is freed. No constraint rows are built,
//! so a lower-layer QP of a dozen moves costs a few small factorisations instead of a general
//! active-set solve over 2n rows. Every answer passes a KKT check; anything else (iteration
//! cap, loss of conditioning) is reported, and the caller falls back to the general method.

use super::ActiveSetFailure;
use crate::mpc::dense::Mat;

/// Whether a variable is free or fixed at a bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum At {
    Free,
    Lower,
    Upper,
}

/// Buffers reused between solves.
#[derive(Debug, Default)]
pub struct BoundsWorkspace {
    at: Vec<At>,
    free: Vec<usize>,
    sub: Mat,
    chol: Mat,
    rhs: Vec<f64>,
    grad: Vec<f64>,
    y: Vec<f64>,
    start: Vec<f64>,
}

/// Solves the box QP into `x` (length n). `H` must be symmetric positive definite.
pub fn solve_bounds(
    w: &mut BoundsWorkspace,
    hess: &Mat,
    g: &[f64],
    (lo, hi): (f64, f64),
    x: &mut Vec<f64>,
) -> Result<u32, ActiveSetFailure> {
    let n = g.len();
    if lo > hi || lo.is_nan() || hi.is_nan() {
        return Err(ActiveSetFailure::Infeasible);
    }
    x.clear();
    if lo == hi {
        x.resize(n, lo);
        return Ok(0);
    }
    // Start: the unconstrained optimum.
    w.at.clear();
    w.at.resize(n, At::Free);
    w.free.clear();
    w.free.extend(0..n);
    reduced_solve(w, hess, g, &[], x)?;
    let mut start = std::mem::take(&mut w.start);
    start.clone_from(x);
    let fast = primal_dual(w, hess, g, (lo, hi), x);
    if fast.is_err() {
        x.clone_from(&start);
    }
    w.start = start;
    if let Ok(it) = fast {
        return Ok(it);
    }
    w.at.iter_mut().for_each(|a| *a = At::Free);
    primal(w, hess, g, (lo, hi), x)
}

/// Primal-dual active-set iterations (a semismooth Newton method, Hintermüller, Ito and
/// Kunisch 2002) from the unconstrained optimum in `x`: each pass fixes at a bound every
/// variable whose value or multiplier says so, and solves for the rest; it stops when the
/// sets repeat. Usually two to four passes; it may cycle on some Hessians, hence the cap (the
/// caller then runs [`primal`]).
fn primal_dual(
    w: &mut BoundsWorkspace,
    hess: &Mat,
    g: &[f64],
    (lo, hi): (f64, f64),
    x: &mut Vec<f64>,
) -> Result<u32, ActiveSetFailure> {
    let n = g.len();
    // The multiplier's weight against the bound distance: the Hessian's mean diagonal.
    let c = (0..n).map(|k| hess[(k, k)]).sum::<f64>() / n as f64;
    let mut y = std::mem::take(&mut w.y);
    let mut answer = Err(ActiveSetFailure::IterationCap);
    for it in 0..(n as u32 + 4) {
        gradient(w, hess, g, x);
        let mut changed = false;
        for ((xk, at), gk) in x.iter_mut().zip(w.at.iter_mut()).zip(&w.grad) {
            // λ = −∂f/∂xₖ on a fixed variable (> 0 pushes against the upper bound).
            let lambda = if *at == At::Free { 0.0 } else { -gk };
            let next = if lambda + c * (*xk - hi) > 0.0 {
                At::Upper
            } else if lambda + c * (*xk - lo) < 0.0 {
                At::Lower
            } else {
                At::Free
            };
            changed |= next != *at;
            *at = next;
            match next {
                At::Upper => *xk = hi,
                At::Lower => *xk = lo,
                At::Free => {}
            }
        }
        if !changed {
            answer = kkt_check(w, hess, g, x, (lo, hi)).map(|()| it);
            break;
        }
        w.free.clear();
        w.free.extend((0..n).filter(|&k| w.at[k] == At::Free));
        if let Err(e) = reduced_solve(w, hess, g, x, &mut y) {
            answer = Err(e);
            break;
        }
        std::mem::swap(x, &mut y);
    }
    w.y = y;
    answer
}

/// Primal active-set iterations from the unconstrained optimum in `x`, clamped: robust
/// (each pass lowers the cost or frees a variable) where [`primal_dual`] cycles.
fn primal(
    w: &mut BoundsWorkspace,
    hess: &Mat,
    g: &[f64],
    (lo, hi): (f64, f64),
    x: &mut [f64],
) -> Result<u32, ActiveSetFailure> {
    let n = g.len();
    let mut y = std::mem::take(&mut w.y);
    for (xk, at) in x.iter_mut().zip(w.at.iter_mut()) {
        if *xk > hi {
            (*xk, *at) = (hi, At::Upper);
        } else if *xk < lo {
            (*xk, *at) = (lo, At::Lower);
        }
    }
    let cap = 4 * n as u32 + 8;
    let mut answer = Err(ActiveSetFailure::IterationCap);
    for it in 0..cap {
        w.free.clear();
        w.free.extend((0..n).filter(|&k| w.at[k] == At::Free));
        if let Err(e) = reduced_solve(w, hess, g, x, &mut y) {
            answer = Err(e);
            break;
        }
        if let Some(k) = step_towards(w, x, &y, (lo, hi)) {
            w.at[k] = if y[k] > hi { At::Upper } else { At::Lower };
            x[k] = if w.at[k] == At::Upper { hi } else { lo };
            continue;
        }
        match most_wrong_multiplier(w, hess, g, x) {
            Some(k) => w.at[k] = At::Free,
            None => {
                answer = kkt_check(w, hess, g, x, (lo, hi)).map(|()| it);
                break;
            }
        }
    }
    w.y = y;
    answer
}

/// The free variables' optimum with the fixed ones held at their values in `x` (ignored
/// when every variable is free): the whole vector into `out`, fixed entries copied.
fn reduced_solve(
    w: &mut BoundsWorkspace,
    hess: &Mat,
    g: &[f64],
    x: &[f64],
    out: &mut Vec<f64>,
) -> Result<(), ActiveSetFailure> {
    let n = g.len();
    let m = w.free.len();
    w.sub.rows = m;
    w.sub.cols = m;
    w.sub.data.clear();
    w.rhs.clear();
    for &i in &w.free {
        w.sub.data.extend(w.free.iter().map(|&j| hess[(i, j)]));
        let mut r = -g[i];
        if m < n {
            for j in 0..n {
                if w.at[j] != At::Free {
                    r -= hess[(i, j)] * x[j];
                }
            }
        }
        w.rhs.push(r);
    }
    if !w.sub.cholesky_into(&mut w.chol) {
        return Err(ActiveSetFailure::NotPositiveDefinite);
    }
    w.chol.cholesky_solve_in_place(&mut w.rhs);
    out.clear();
    if m < n {
        out.extend_from_slice(x);
    } else {
        out.resize(n, 0.0);
    }
    for (&i, v) in w.free.iter().zip(&w.rhs) {
        out[i] = *v;
    }
    Ok(())
}

/// Moves the free entries of `x` towards `y`; returns the first free variable that meets a
/// bound before `y` (x then stops there), or `None` when `y` is inside the box (x = y).
fn step_towards(
    w: &BoundsWorkspace,
    x: &mut [f64],
    y: &[f64],
    (lo, hi): (f64, f64),
) -> Option<usize> {
    let mut best: Option<(f64, usize)> = None;
    for &k in &w.free {
        let (from, to) = (x[k], y[k]);
        let bound = if to > hi {
            hi
        } else if to < lo {
            lo
        } else {
            continue;
        };
        let alpha = ((bound - from) / (to - from)).clamp(0.0, 1.0);
        if best.is_none_or(|(a, _)| alpha < a) {
            best = Some((alpha, k));
        }
    }
    let alpha = best.map_or(1.0, |(a, _)| a);
    for &k in &w.free {
        x[k] = if alpha == 1.0 {
            y[k]
        } else {
            x[k] + alpha * (y[k] - x[k])
        };
    }
    best.map(|(_, k)| k)
}

/// The gradient `Hx + g` into the workspace.
fn gradient(w: &mut BoundsWorkspace, hess: &Mat, g: &[f64], x: &[f64]) {
    let n = g.len();
    w.grad.clear();
    w.grad
        .extend((0..n).map(|i| g[i] + (0..n).map(|j| hess[(i, j)] * x[j]).sum::<f64>()));
}

/// Tolerance of the sign and stationarity conditions, relative to the problem's scale.
fn tolerance(hess: &Mat, g: &[f64], x: &[f64]) -> f64 {
    let norm = |v: &[f64]| v.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    1e-10 * (1.0 + norm(g) + norm(&hess.data) * norm(x) * x.len() as f64)
}

/// The fixed variable whose multiplier is most clearly of the wrong sign (pushing it
/// into the box would lower the cost), if any.
fn most_wrong_multiplier(
    w: &mut BoundsWorkspace,
    hess: &Mat,
    g: &[f64],
    x: &[f64],
) -> Option<usize> {
    gradient(w, hess, g, x);
    let tol = tolerance(hess, g, x);
    let mut worst: Option<(f64, usize)> = None;
    for (k, &gk) in w.grad.iter().enumerate() {
        // At the upper bound the cost must not fall inwards: ∂f/∂xₖ ≤ 0; at the lower, ≥ 0.
        let wrong = match w.at[k] {
            At::Free => continue,
            At::Upper => gk,
            At::Lower => -gk,
        };
        if wrong > tol && worst.is_none_or(|(v, _)| wrong > v) {
            worst = Some((wrong, k));
        }
    }
    worst.map(|(_, k)| k)
}

/// The answer's KKT conditions: inside the box, stationary in the free variables, and the
/// fixed ones' multipliers of the right sign (all to [`tolerance`]); finite.
fn kkt_check(
    w: &mut BoundsWorkspace,
    hess: &Mat,
    g: &[f64],
    x: &[f64],
    (lo, hi): (f64, f64),
) -> Result<(), ActiveSetFailure> {
    gradient(w, hess, g, x);
    let tol = tolerance(hess, g, x);
    let ok = x.iter().zip(&w.grad).zip(&w.at).all(|((&xk, &gk), at)| {
        let inside = xk >= lo && xk <= hi;
        let sign = match at {
            At::Free => gk.abs() <= 100.0 * tol,
            At::Upper => gk <= tol,
            At::Lower => gk >= -tol,
        };
        inside && sign && xk.is_finite()
    });
    if ok {
        Ok(())
    } else {
        Err(ActiveSetFailure::Kkt)
    }
}

#[cfg(test)]
mod tests {
    use super::super::ActiveSet;
    use super::*;

    /// A small deterministic generator (no dependency).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// H = AᵀA + εI with a condition number spread by the column scales.
    fn spd(n: usize, r: &mut Lcg, eps: f64) -> Mat {
        let mut a = Mat::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                a[(i, j)] = r.next() * (1.0 + j as f64);
            }
        }
        a.t().mul(&a).add_scaled(&Mat::identity(n), eps)
    }

    fn by_rows(h: &Mat, g: &[f64], lo: f64, hi: f64) -> Vec<f64> {
        let n = g.len();
        let mut s = ActiveSet::default();
        s.reset(h, g).unwrap();
        let mut e = vec![0.0; n];
        for k in 0..n {
            e[k] = 1.0;
            s.push_hard(&e, hi);
            e[k] = -1.0;
            s.push_hard(&e, -lo);
            e[k] = 0.0;
        }
        s.solve(&[]).unwrap();
        s.x().to_vec()
    }

    #[test]
    fn agrees_with_the_general_method_on_random_box_qps() {
        let mut r = Lcg(7);
        let (mut w, mut x) = (BoundsWorkspace::default(), Vec::new());
        let mut constrained = 0;
        for case in 0..3000 {
            let n = 1 + case % 20;
            let h = spd(n, &mut r, [1e-6, 1e-2, 1.0][case % 3]);
            let g: Vec<f64> = (0..n).map(|_| 10.0 * r.next()).collect();
            let (lo, hi) = (-0.2 - r.next().abs(), 0.1 + r.next().abs());
            let iterations = solve_bounds(&mut w, &h, &g, (lo, hi), &mut x).expect("solves");
            let want = by_rows(&h, &g, lo, hi);
            let scale = want.iter().fold(1.0f64, |a, v| a.max(v.abs()));
            let d = x
                .iter()
                .zip(&want)
                .fold(0.0f64, |a, (p, q)| a.max((p - q).abs()));
            assert!(d <= 1e-9 * scale, "case {case} (n {n}): differ by {d:e}");
            assert!(
                x.iter().all(|v| *v >= lo && *v <= hi),
                "case {case}: outside the box"
            );
            constrained += usize::from(iterations > 0 || x.iter().any(|v| *v == lo || *v == hi));
        }
        assert!(constrained > 2000, "{constrained} of 3000 touched a bound");
    }

    #[test]
    fn degenerate_boxes() {
        let h = Mat::from_rows(&[[2.0, 0.5], [0.5, 1.0]]);
        let (mut w, mut x) = (BoundsWorkspace::default(), Vec::new());
        assert_eq!(
            solve_bounds(&mut w, &h, &[1.0, -1.0], (0.3, 0.3), &mut x),
            Ok(0)
        );
        assert_eq!(x, vec![0.3, 0.3]);
        let e = solve_bounds(&mut w, &h, &[1.0, -1.0], (1.0, -1.0), &mut x);
        assert_eq!(e, Err(ActiveSetFailure::Infeasible));
        let e = solve_bounds(&mut w, &h, &[1.0, -1.0], (f64::NAN, 1.0), &mut x);
        assert_eq!(e, Err(ActiveSetFailure::Infeasible));
        let bad = Mat::from_rows(&[[1.0, 2.0], [2.0, 1.0]]);
        let e = solve_bounds(&mut w, &bad, &[5.0, -1.0], (-1.0, 1.0), &mut x);
        assert!(e.is_err(), "{e:?}");
        let e = solve_bounds(&mut w, &h, &[f64::NAN, 0.0], (-1.0, 1.0), &mut x);
        assert!(e.is_err(), "{e:?}");
    }
}
