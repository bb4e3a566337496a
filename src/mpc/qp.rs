//! Thin wrapper over clarabel: dense problem data in, a status value out. Never panics.
//!
//! Clarabel solves `min ½xᵀPx + qᵀx  s.t.  Ax + s = b, s ∈ K`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use super::dense::Mat;

/// Why a QP produced no usable answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpFailure {
    /// Clarabel rejected the problem data when the solver was built or updated.
    Setup,
    /// The solve ended with a status other than Solved / AlmostSolved.
    Status(SolverStatus),
    /// The solver reported success but the answer was not finite.
    NonFinite,
}

/// Settings for every solver we build: quiet, no presolve and no zero dropping, so that the
/// sparsity pattern is fixed and `update_*` applies.
pub fn settings() -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        max_iter: 100,
        ..DefaultSettings::default()
    }
}

/// Upper triangle of a dense symmetric matrix as CSC, keeping every entry of the triangle
/// (zeros included) so the pattern depends only on the size.
pub fn upper_csc(p: &Mat) -> CscMatrix<f64> {
    let n = p.cols;
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for c in 0..n {
        for r in 0..=c {
            rowval.push(r);
            nzval.push(p[(r, c)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

/// A dense matrix as CSC with every entry stored.
pub fn dense_csc(a: &Mat) -> CscMatrix<f64> {
    let (m, n) = (a.rows, a.cols);
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::with_capacity(m * n);
    let mut nzval = Vec::with_capacity(m * n);
    colptr.push(0);
    for c in 0..n {
        for r in 0..m {
            rowval.push(r);
            nzval.push(a[(r, c)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// Whether a finished solver holds an accepted answer.
pub fn accepted(status: SolverStatus) -> bool {
    matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved)
}

/// Builds a solver for one dense problem, solves it once, and returns x.
pub fn solve_dense(
    p: &Mat,
    q: &[f64],
    a: &Mat,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
) -> Result<Vec<f64>, QpFailure> {
    solve_dense_with(p, q, a, b, cones, settings())
}

/// [`solve_dense`] with other settings (the reference tests tighten the tolerances).
pub fn solve_dense_with(
    p: &Mat,
    q: &[f64],
    a: &Mat,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    settings: DefaultSettings<f64>,
) -> Result<Vec<f64>, QpFailure> {
    let pm = upper_csc(p);
    let am = dense_csc(a);
    let mut solver =
        DefaultSolver::new(&pm, q, &am, b, cones, settings).map_err(|_| QpFailure::Setup)?;
    solver.solve();
    let status = solver.solution.status;
    if !accepted(status) {
        return Err(QpFailure::Status(status));
    }
    let x = solver.solution.x.clone();
    if x.iter().all(|v| v.is_finite()) {
        Ok(x)
    } else {
        Err(QpFailure::NonFinite)
    }
}

/// `min ½uᵀHu + gᵀu` with `lo ≤ u_k ≤ hi` for every k.
pub fn solve_box(hess: &Mat, g: &[f64], lo: f64, hi: f64) -> Result<Vec<f64>, QpFailure> {
    let n = hess.rows;
    let mut a = Mat::zeros(2 * n, n);
    let mut b = vec![0.0; 2 * n];
    for k in 0..n {
        a[(k, k)] = 1.0;
        b[k] = hi;
        a[(n + k, k)] = -1.0;
        b[n + k] = -lo;
    }
    solve_dense(hess, g, &a, &b, &[SupportedConeT::NonnegativeConeT(2 * n)])
}

/// Two decoupled axes with the same Hessian and a joint norm limit per step:
/// `min Σ ½uᵀHu + gᵀu` over `(ux, uy)` with `‖(fx + ux_k, fy + uy_k)‖ ≤ limit` for every k.
/// Returns `(ux, uy)`.
pub fn solve_pair_norm(
    hess: &Mat,
    gx: &[f64],
    gy: &[f64],
    feed_forward: (f64, f64),
    limit: f64,
) -> Result<(Vec<f64>, Vec<f64>), QpFailure> {
    solve_pair_norm_with(hess, gx, gy, feed_forward, limit, settings())
}

/// The two axes' joint cost: block-diagonal `(H, H)` and `(gx, gy)` over `(ux, uy)`.
pub fn pair_problem(hess: &Mat, gx: &[f64], gy: &[f64]) -> (Mat, Vec<f64>) {
    let n = hess.rows;
    let mut p = Mat::zeros(2 * n, 2 * n);
    for r in 0..n {
        for c in 0..n {
            p[(r, c)] = hess[(r, c)];
            p[(n + r, n + c)] = hess[(r, c)];
        }
    }
    (p, gx.iter().chain(gy).copied().collect())
}

/// [`solve_pair_norm`] with other settings (the reference tests tighten the tolerances).
pub fn solve_pair_norm_with(
    hess: &Mat,
    gx: &[f64],
    gy: &[f64],
    feed_forward: (f64, f64),
    limit: f64,
    settings: DefaultSettings<f64>,
) -> Result<(Vec<f64>, Vec<f64>), QpFailure> {
    let n = hess.rows;
    let (p, q) = pair_problem(hess, gx, gy);
    // s = b − A x ∈ SOC(3): (limit, fx + ux_k, fy + uy_k).
    let mut a = Mat::zeros(3 * n, 2 * n);
    let mut b = vec![0.0; 3 * n];
    let mut cones = Vec::with_capacity(n);
    for k in 0..n {
        b[3 * k] = limit;
        a[(3 * k + 1, k)] = -1.0;
        b[3 * k + 1] = feed_forward.0;
        a[(3 * k + 2, n + k)] = -1.0;
        b[3 * k + 2] = feed_forward.1;
        cones.push(SupportedConeT::SecondOrderConeT(3));
    }
    let x = solve_dense_with(&p, &q, &a, &b, &cones, settings)?;
    Ok((x[..n].to_vec(), x[n..].to_vec()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_qp_clips_like_projection_for_diagonal_hessian() {
        let h = Mat::identity(3);
        let x = solve_box(&h, &[-5.0, 0.5, 0.0], -1.0, 1.0).unwrap();
        assert!((x[0] - 1.0).abs() < 1e-6 && (x[1] + 0.5).abs() < 1e-6 && x[2].abs() < 1e-6);
    }

    #[test]
    fn norm_qp_holds_the_limit() {
        let h = Mat::identity(2);
        let (ux, uy) = solve_pair_norm(&h, &[-3.0, 0.0], &[-4.0, 0.0], (0.0, 0.0), 1.0).unwrap();
        assert!(((ux[0] * ux[0] + uy[0] * uy[0]).sqrt() - 1.0).abs() < 1e-5);
        assert!((ux[0] - 0.6).abs() < 1e-4 && (uy[0] - 0.8).abs() < 1e-4);
    }
}
