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

/// The bounds fixed at a box QP's last answer (bit k: variable k), kept by the caller per
/// vehicle and loop as the warm start of its next QP; empty for more than 64 variables.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BoxWarm {
    /// Variables at their upper bound.
    pub upper: u64,
    /// Variables at their lower bound.
    pub lower: u64,
}

impl BoxWarm {
    fn of(at: &[At]) -> Self {
        let mut w = Self::default();
        if at.len() <= 64 {
            for (k, a) in at.iter().enumerate() {
                match a {
                    At::Upper => w.upper |= 1 << k,
                    At::Lower => w.lower |= 1 << k,
                    At::Free => {}
                }
            }
        }
        w
    }

    /// The set one horizon step later for `n` variables: bit k + 1 becomes bit k, and the
    /// last variable keeps its own.
    pub fn shifted(self, n: usize) -> Self {
        if n == 0 || n > 64 {
            return Self::default();
        }
        let last = 1u64 << (n - 1);
        let shift = |m: u64| (m >> 1) | (m & last);
        Self {
            upper: shift(self.upper),
            lower: shift(self.lower),
        }
    }

    /// The same set as rows of the general method's numbering (2k: `xₖ ≤ hi`, 2k + 1:
    /// `−xₖ ≤ −lo`), ascending.
    pub fn rows(&self) -> Vec<usize> {
        (0..64)
            .flat_map(|k| {
                let up = (self.upper >> k & 1 == 1).then_some(2 * k);
                let low = (self.lower >> k & 1 == 1).then_some(2 * k + 1);
                up.into_iter().chain(low)
            })
            .collect()
    }

    /// The set given as rows of the general method's numbering (see [`BoxWarm::rows`]).
    pub fn from_rows(rows: &[usize]) -> Self {
        let mut w = Self::default();
        for &r in rows.iter().filter(|&&r| r < 128) {
            if r % 2 == 0 {
                w.upper |= 1 << (r / 2);
            } else {
                w.lower |= 1 << (r / 2);
            }
        }
        w
    }
}

/// Solves the box QP into `x` (length n), starting from the bounds `warm` fixes (or from the
/// unconstrained optimum when it is empty), and leaves in `warm` the bounds fixed at the
/// answer (empty on failure). `H` must be symmetric positive definite.
pub fn solve_bounds(
    w: &mut BoundsWorkspace,
    hess: &Mat,
    g: &[f64],
    (lo, hi): (f64, f64),
    warm: &mut BoxWarm,
    x: &mut Vec<f64>,
) -> Result<u32, ActiveSetFailure> {
    let n = g.len();
    let guess = std::mem::take(warm);
    if lo > hi || lo.is_nan() || hi.is_nan() {
        return Err(ActiveSetFailure::Infeasible);
    }
    x.clear();
    if lo == hi {
        x.resize(n, lo);
        return Ok(0);
    }
    // The receding horizon moved on by one step since: the last answer's move k + 1 is
    // this QP's move k (the last move keeps its bound).
    let guess = guess.shifted(n);
    let warm_start = n <= 64 && guess != BoxWarm::default();
    if warm_start
        && start_from(w, hess, g, (lo, hi), guess, x).is_ok()
        && let Ok(it) = primal_dual(w, hess, g, (lo, hi), x)
    {
        *warm = BoxWarm::of(&w.at);
        return Ok(it);
    }
    start_from(w, hess, g, (lo, hi), BoxWarm::default(), x)?;
    let answer = match primal_dual(w, hess, g, (lo, hi), x) {
        Ok(it) => Ok(it),
        Err(_) => {
            // Cycled: the primal method, from the unconstrained optimum again.
            start_from(w, hess, g, (lo, hi), BoxWarm::default(), x)?;
            primal(w, hess, g, (lo, hi), x)
        }
    };
    if answer.is_ok() {
        *warm = BoxWarm::of(&w.at);
    }
    answer
}

/// The optimum over the variables `guess` leaves free, the others at their bounds, into `x`
/// (with the sets in the workspace).
fn start_from(
    w: &mut BoundsWorkspace,
    hess: &Mat,
    g: &[f64],
    (lo, hi): (f64, f64),
    guess: BoxWarm,
    x: &mut Vec<f64>,
) -> Result<(), ActiveSetFailure> {
    let n = g.len();
    let mut held = std::mem::take(&mut w.start);
    held.clear();
    held.resize(n, 0.0);
    w.at.clear();
    w.free.clear();
    for (k, h) in held.iter_mut().enumerate() {
        let bit = |m: u64| k < 64 && m >> k & 1 == 1;
        let at = if bit(guess.upper) {
            *h = hi;
            At::Upper
        } else if bit(guess.lower) {
            *h = lo;
            At::Lower
        } else {
            w.free.push(k);
            At::Free
        };
        w.at.push(at);
    }
    let solved = reduced_solve(w, hess, g, &held, x);
    w.start = held;
    solved
}

/// Primal-dual active-set iterations (a semismooth Newton method, Hintermüller, Ito and
/// Kunisch 2002) from the point and sets [`start_from`] left: each pass fixes at a bound every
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

/// Primal active-set iterations from the unconstrained optimum in `x` (all free), clamped: robust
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
/// fixed ones' multipliers of the right sign (all to [`tolerance`]); finite. Reads the
/// gradient at `x` that both callers have just computed (`w.grad`; they stop when the last
/// pass changed nothing, so `x` is the point it was computed at).
fn kkt_check(
    w: &BoundsWorkspace,
    hess: &Mat,
    g: &[f64],
    x: &[f64],
    (lo, hi): (f64, f64),
) -> Result<(), ActiveSetFailure> {
    debug_assert_eq!(w.grad.len(), x.len());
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
    use crate::mpc::test_numbers::Lcg;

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
            let iterations =
                solve_bounds(&mut w, &h, &g, (lo, hi), &mut BoxWarm::default(), &mut x)
                    .expect("solves");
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
            // Any warm start, good or bad, gives the same minimiser.
            let bits = |r: &mut Lcg| (r.next().to_bits() >> 7) & ((1u64 << n) - 1);
            let (upper, lower) = (bits(&mut r), bits(&mut r));
            let mut warm = BoxWarm {
                upper,
                lower: lower & !upper,
            };
            let mut xw = Vec::new();
            solve_bounds(&mut w, &h, &g, (lo, hi), &mut warm, &mut xw).expect("solves warm");
            let dw = x
                .iter()
                .zip(&xw)
                .fold(0.0f64, |a, (p, q)| a.max((p - q).abs()));
            assert!(dw <= 1e-9 * scale, "case {case}: warm differs by {dw:e}");
            constrained += usize::from(iterations > 0 || x.iter().any(|v| *v == lo || *v == hi));
        }
        assert!(constrained > 2000, "{constrained} of 3000 touched a bound");
    }

    #[test]
    fn warm_sets_as_rows_and_one_step_later() {
        let w = BoxWarm {
            upper: 0b1001,
            lower: 0b0100,
        };
        assert_eq!(w.rows(), vec![0, 5, 6]);
        assert_eq!(BoxWarm::from_rows(&w.rows()), w);
        // Four variables: bit 3 (the last) keeps its bound, the others move down by one.
        let later = w.shifted(4);
        assert_eq!((later.upper, later.lower), (0b1100, 0b0010));
        assert_eq!(w.shifted(65), BoxWarm::default());
    }

    #[test]
    fn degenerate_boxes() {
        let h = Mat::from_rows(&[[2.0, 0.5], [0.5, 1.0]]);
        let (mut w, mut x) = (BoundsWorkspace::default(), Vec::new());
        assert_eq!(
            solve_bounds(
                &mut w,
                &h,
                &[1.0, -1.0],
                (0.3, 0.3),
                &mut BoxWarm::default(),
                &mut x
            ),
            Ok(0)
        );
        assert_eq!(x, vec![0.3, 0.3]);
        let e = solve_bounds(
            &mut w,
            &h,
            &[1.0, -1.0],
            (1.0, -1.0),
            &mut BoxWarm::default(),
            &mut x,
        );
        assert_eq!(e, Err(ActiveSetFailure::Infeasible));
        let e = solve_bounds(
            &mut w,
            &h,
            &[1.0, -1.0],
            (f64::NAN, 1.0),
            &mut BoxWarm::default(),
            &mut x,
        );
        assert_eq!(e, Err(ActiveSetFailure::Infeasible));
        let bad = Mat::from_rows(&[[1.0, 2.0], [2.0, 1.0]]);
        let e = solve_bounds(
            &mut w,
            &bad,
            &[5.0, -1.0],
            (-1.0, 1.0),
            &mut BoxWarm::default(),
            &mut x,
        );
        assert!(e.is_err(), "{e:?}");
        let e = solve_bounds(
            &mut w,
            &h,
            &[f64::NAN, 0.0],
            (-1.0, 1.0),
            &mut BoxWarm::default(),
            &mut x,
        );
        assert!(e.is_err(), "{e:?}");
    }
}
