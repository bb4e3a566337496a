//! The per-axis integral error-model MPC of spec §2.1, shared by all six lower-layer loops.
//!
//! Error state `e = [q − q_r, q̇ − q̇_r, ξ]`, Euler model `A = [[1,Δt,0],[0,1,0],[Δt,0,1]]`,
//! `B = [0, βΔt, 0]ᵀ`, prediction `X̂ = F e + H û` over `N` steps with `N` moves, cost
//! `(Hû + Fe)ᵀ R̄ (Hû + Fe) + ûᵀ Q̄ û`. The unconstrained optimum is `û = −G e`; its first row
//! is the constant gain `K`.

use super::dense::Mat;
use super::move_fit::GainColumns;

/// Weights and horizon of one axis loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisWeights {
    /// Sample time Δt \[s\].
    pub dt_s: f64,
    /// Prediction and control horizon N (N2 = N3).
    pub horizon: usize,
    /// Input weight Q (Q̄ = Q·I).
    pub input_weight: f64,
    /// Tracking weight R (R̄ = I ⊗ R·diag(w)).
    pub tracking_weight: f64,
    /// Per-state spread w = (error, rate, integral) of the tracking weight.
    pub state_weights: [f64; 3],
}

/// The precomputed condensed problem of one axis loop for one input gain β.
#[derive(Debug, Clone)]
pub struct AxisMpc {
    /// Input gain β the matrices were built for.
    pub beta: f64,
    /// Sample time Δt \[s\].
    pub dt_s: f64,
    /// Horizon N.
    pub horizon: usize,
    /// Hessian `HᵀR̄H + Q̄` (N×N).
    pub hessian: Mat,
    /// `HᵀR̄F` (N×3): the linear term is `HᵀR̄F e`.
    pub cross: Mat,
    /// `G = hessian⁻¹ · cross` (N×3): the unconstrained moves are `−G e`.
    pub gain_sequence: Mat,
    /// `G`'s columns, for [`AxisMpc::first_move_and_fit`].
    gain_columns: GainColumns,
}

/// Prediction matrices `(F, H)` of the Euler error model (spec §2.1, eq. 6).
pub fn prediction_matrices(dt: f64, beta: f64, n: usize) -> (Mat, Mat) {
    let a = [[1.0, dt, 0.0], [0.0, 1.0, 0.0], [dt, 0.0, 1.0]];
    // A·v, summed as `Mat::mul` sums it (from zero, zero coefficients skipped, in order), so
    // the matrices are the same to the bit as products of `Mat`s, without an allocation each.
    let times_a = |v: [f64; 3]| -> [f64; 3] {
        std::array::from_fn(|r| {
            let mut o = 0.0;
            for (k, &ark) in a[r].iter().enumerate() {
                if ark != 0.0 {
                    o += ark * v[k];
                }
            }
            o
        })
    };
    let mut f = Mat::zeros(3 * n, 3);
    let mut h = Mat::zeros(3 * n, n);
    // powers[p] = A^p · B
    let mut apb = Vec::with_capacity(n);
    apb.push([0.0, beta * dt, 0.0]);
    for p in 1..n {
        apb.push(times_a(apb[p - 1]));
    }
    // Columns of A^(j+1).
    let mut ap_cols = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for j in 0..n {
        ap_cols = ap_cols.map(times_a);
        for r in 0..3 {
            for c in 0..3 {
                f[(3 * j + r, c)] = ap_cols[c][r];
            }
        }
        for i in 0..=j {
            for r in 0..3 {
                h[(3 * j + r, i)] = apb[j - i][r];
            }
        }
    }
    (f, h)
}

impl AxisMpc {
    /// Builds the condensed problem; `None` if the Hessian is not positive definite (a weight
    /// or gain that makes no sense).
    pub fn new(w: &AxisWeights, beta: f64) -> Option<Self> {
        let n = w.horizon;
        let (f, h) = prediction_matrices(w.dt_s, beta, n);
        let mut rbar_h = h.clone();
        for (k, row) in rbar_h.data.chunks_exact_mut(n.max(1)).enumerate() {
            let wr = w.tracking_weight * w.state_weights[k % 3];
            for v in row {
                *v *= wr;
            }
        }
        // Hᵀ R̄ H = (R̄H)ᵀ H and Hᵀ R̄ F = (R̄H)ᵀ F. Row k = 3j + r of H (and of R̄H) is zero
        // past column j.
        let lower = |k: usize| k / 3 + 1;
        let hessian =
            t_mul(&rbar_h, lower, &h, lower).add_scaled(&Mat::identity(n), w.input_weight);
        let cross = t_mul(&rbar_h, lower, &f, |_| 3);
        let gain_sequence = hessian.spd_solve(&cross)?;
        let gain_columns = GainColumns::new(&gain_sequence);
        Some(Self {
            beta,
            dt_s: w.dt_s,
            horizon: n,
            hessian,
            cross,
            gain_sequence,
            gain_columns,
        })
    }

    /// The receding-horizon gain K (first row of G): `δ = −K e`.
    pub fn gain(&self) -> [f64; 3] {
        [
            self.gain_sequence[(0, 0)],
            self.gain_sequence[(0, 1)],
            self.gain_sequence[(0, 2)],
        ]
    }

    /// Unconstrained optimal move sequence `−G e` written into `out` (length N).
    pub fn unconstrained_moves(&self, e: [f64; 3], out: &mut [f64]) {
        times_e(&self.gain_sequence, e, out);
        for v in out.iter_mut() {
            *v = -*v;
        }
    }

    /// The first unconstrained move `(−G e)₀`, and whether every move of `−G e` lies in
    /// `[lo, hi]` (a NaN does not; zero and true for no moves): what
    /// [`AxisMpc::unconstrained_moves`] and a check of each
    /// move give, each move the same sum of the same products (the same bits), without
    /// writing the sequence (four moves at a time, [`GainColumns::all_within`]).
    pub fn first_move_and_fit(&self, e: [f64; 3], lo: f64, hi: f64) -> (f64, bool) {
        let first = match self.gain_sequence.data.get(..3) {
            Some(row) => -[row[0] * e[0], row[1] * e[1], row[2] * e[2]]
                .into_iter()
                .sum::<f64>(),
            // No moves (a horizon of zero): no move, as the sequence would give none.
            None => 0.0,
        };
        (first, self.gain_columns.all_within(e, lo, hi))
    }

    /// Linear term `HᵀR̄F e` of the QP `½ûᵀ(2·hessian)û + 2(HᵀR̄Fe)ᵀû` (scaled by ½).
    pub fn linear_term(&self, e: [f64; 3], out: &mut [f64]) {
        times_e(&self.cross, e, out);
    }
}

/// `Aᵀ · B` for matrices of as many rows, row k of `A` zero from column `a_width(k)` on and
/// row k of `B` from column `b_width(k)` on. Each entry is the sum `A.t().mul(B)`
/// forms, of the same products in the same order: over k ascending, a zero `A[k, r]`
/// skipped. The products with `B`'s zeros that it also adds change no sum (the sums start at
/// +0 and are never −0), so they are left out, and so is the transpose.
fn t_mul(
    a: &Mat,
    a_width: impl Fn(usize) -> usize,
    b: &Mat,
    b_width: impl Fn(usize) -> usize,
) -> Mat {
    let cols = b.cols;
    let mut out = Mat::zeros(a.cols, cols);
    if cols == 0 || a.cols == 0 {
        return out;
    }
    // Row k of both adds its products to every entry; k ascending keeps each entry's order.
    for (k, (a_row, b_row)) in a
        .data
        .chunks_exact(a.cols)
        .zip(b.data.chunks_exact(cols))
        .enumerate()
    {
        let wa = a_width(k).min(a.cols);
        let wb = b_width(k).min(cols);
        for (&av, out_row) in a_row[..wa].iter().zip(out.data.chunks_exact_mut(cols)) {
            if av == 0.0 {
                continue;
            }
            for (o, &bv) in out_row[..wb].iter_mut().zip(&b_row[..wb]) {
                *o += av * bv;
            }
        }
    }
    out
}

/// `m · e` for an N×3 matrix, written into `out`: `Mat::mul_vec` with the row length known,
/// each entry the same sum of the same three products in the same order.
fn times_e(m: &Mat, e: [f64; 3], out: &mut [f64]) {
    debug_assert_eq!(m.cols, 3);
    for (o, row) in out.iter_mut().zip(m.data.chunks_exact(3)) {
        *o = [row[0] * e[0], row[1] * e[1], row[2] * e[2]]
            .into_iter()
            .sum();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weights(dt: f64, n: usize, q: f64, r: f64, w: [f64; 3]) -> AxisWeights {
        AxisWeights {
            dt_s: dt,
            horizon: n,
            input_weight: q,
            tracking_weight: r,
            state_weights: w,
        }
    }

    fn assert_gain(k: [f64; 3], want: [f64; 3]) {
        for i in 0..3 {
            assert!((k[i] - want[i]).abs() < 1e-4, "K = {k:?}, want {want:?}");
        }
    }

    /// The reference gains of spec §2.6's table.
    #[test]
    fn reproduces_spec_gain_table() {
        let m = 0.74;
        let z = AxisMpc::new(&weights(0.09, 3, 10.0, 1e4, [1.0, 0.1, 0.1]), 1.0 / m).unwrap();
        assert_gain(z.gain(), [7.17203, 6.50237, 0.02834]);
        let z_lit = AxisMpc::new(&weights(0.09, 3, 10.0, 1e4, [1.0; 3]), 1.0 / m).unwrap();
        assert_gain(z_lit.gain(), [1.33811, 7.85814, 0.05800]);
        let xy = AxisMpc::new(&weights(0.09, 10, 10.0, 1e4, [1.0, 0.1, 0.1]), 9.81).unwrap();
        assert_gain(xy.gain(), [3.09508, 1.39931, 0.14774]);
        let xy_lit = AxisMpc::new(&weights(0.09, 10, 10.0, 1e4, [1.0; 3]), 9.81).unwrap();
        assert_gain(xy_lit.gain(), [0.89786, 1.20988, 0.27262]);
        let rp = AxisMpc::new(&weights(0.01, 10, 1.0, 1e4, [1.0, 0.0, 1.0]), 52.5).unwrap();
        assert_gain(rp.gain(), [59.4139, 1.82942, 4.09273]);
        let yaw =
            AxisMpc::new(&weights(0.01, 10, 1.0, 1e4, [1.0, 0.0, 1.0]), 1.0 / 0.0084).unwrap();
        assert_gain(yaw.gain(), [44.83935, 1.11993, 3.34869]);
        let roll_lit = AxisMpc::new(&weights(0.09, 10, 1.0, 1e4, [1.0; 3]), 52.5).unwrap();
        assert_gain(roll_lit.gain(), [0.16800, 0.22635, 0.05102]);
    }

    #[test]
    fn prediction_matrices_shape_and_values() {
        let (f, h) = prediction_matrices(0.09, 1.0 / 0.74, 3);
        assert_eq!((f.rows, f.cols, h.rows, h.cols), (9, 3, 9, 3));
        // F's first block is A; B_z = [0, 0.121622, 0].
        assert_eq!(f[(0, 1)], 0.09);
        assert_eq!(f[(2, 0)], 0.09);
        assert!((h[(1, 0)] - 0.121622).abs() < 1e-6);
        // Block lower triangular: no effect of move 2 on step 1.
        assert_eq!(h[(1, 2)], 0.0);
        // A² rows: x(2) = x + 2Δt ẋ.
        assert!((f[(3, 1)] - 0.18).abs() < 1e-12);
        // Step 2, position from move 0: A B = [Δt·βΔt, βΔt, 0].
        assert!((h[(3, 0)] - 0.09 * 0.121622).abs() < 1e-6);
    }

    #[test]
    fn prediction_matrices_equal_the_products_of_mats_bit_for_bit() {
        // The definition with `Mat` products (A^p·B and A^(j+1)), as it was written before.
        for (dt, beta, n) in [(0.09, 1.0 / 0.74, 3), (0.09, 9.81, 10), (0.01, 52.5, 10)] {
            let a = Mat::from_rows(&[[1.0, dt, 0.0], [0.0, 1.0, 0.0], [dt, 0.0, 1.0]]);
            let b = Mat::from_rows(&[[0.0], [beta * dt], [0.0]]);
            let mut apb = vec![b];
            for p in 1..n {
                apb.push(a.mul(&apb[p - 1]));
            }
            let mut ap = Mat::identity(3);
            let (f, h) = prediction_matrices(dt, beta, n);
            for j in 0..n {
                ap = a.mul(&ap);
                for r in 0..3 {
                    for c in 0..3 {
                        assert_eq!(f[(3 * j + r, c)].to_bits(), ap[(r, c)].to_bits());
                    }
                    for i in 0..n {
                        let want = if i <= j { apb[j - i][(r, 0)] } else { 0.0 };
                        assert_eq!(h[(3 * j + r, i)].to_bits(), want.to_bits());
                    }
                }
            }
        }
    }

    #[test]
    fn moves_and_linear_terms_equal_mul_vec_bit_for_bit() {
        let m = AxisMpc::new(&weights(0.09, 10, 10.0, 1e4, [1.0, 0.1, 0.1]), 9.81).unwrap();
        for e in [[0.3, -1.2, 0.05], [0.0, -0.0, 0.0], [-2.0, 0.0, 1e-9]] {
            let (mut got, mut want) = (vec![0.0; 10], vec![0.0; 10]);
            m.unconstrained_moves(e, &mut got);
            m.gain_sequence.mul_vec(&e, &mut want);
            assert!(
                got.iter()
                    .zip(&want)
                    .all(|(g, w)| g.to_bits() == (-w).to_bits())
            );
            m.linear_term(e, &mut got);
            m.cross.mul_vec(&e, &mut want);
            assert!(
                got.iter()
                    .zip(&want)
                    .all(|(g, w)| g.to_bits() == w.to_bits())
            );
        }
    }

    #[test]
    fn condensed_matrices_equal_the_plain_products_bit_for_bit() {
        let bits = |m: &Mat| m.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        for (n, w) in [(10, [1.0, 0.1, 0.1]), (3, [1.0; 3]), (7, [0.0, 2.5, 1e-3])] {
            for beta in [0.0, 1.0 / 0.74, 3.217, 9.81, -4.5] {
                let wt = weights(0.09, n, 10.0, 1e4, w);
                let m = AxisMpc::new(&wt, beta).unwrap();
                // The products as `Mat` forms them: R̄H scaled in place, transposed, multiplied.
                let (f, h) = prediction_matrices(0.09, beta, n);
                let mut rbar_h = h.clone();
                for k in 0..3 * n {
                    for c in 0..n {
                        rbar_h[(k, c)] *= 1e4 * w[k % 3];
                    }
                }
                let rht = rbar_h.t();
                let hessian = rht.mul(&h).add_scaled(&Mat::identity(n), 10.0);
                assert_eq!(bits(&m.hessian), bits(&hessian), "N {n}, β {beta}");
                assert_eq!(bits(&m.cross), bits(&rht.mul(&f)), "N {n}, β {beta}");
            }
        }
    }

    #[test]
    fn no_moves_fit_and_give_no_move() {
        let m = AxisMpc::new(&weights(0.01, 0, 1.0, 1e3, [1.0, 0.1, 0.1]), 41.7).unwrap();
        assert_eq!(
            m.first_move_and_fit([1.0, 2.0, 3.0], -1.0, 1.0),
            (0.0, true)
        );
    }

    #[test]
    fn first_move_and_fit_equal_the_moves_bit_for_bit() {
        let m = AxisMpc::new(&weights(0.01, 8, 1.0, 1e3, [1.0, 0.1, 0.1]), 41.7).unwrap();
        let mut moves = vec![0.0; 8];
        for e in [
            [0.3, -1.2, 0.05],
            [0.0, -0.0, 0.0],
            [-2.0, 0.0, 1e-9],
            [f64::NAN, 0.0, 0.0],
        ] {
            m.unconstrained_moves(e, &mut moves);
            for (lo, hi) in [(-1.0, 1.0), (-1e-3, 1e-3), (-50.0, 0.0), (0.0, 0.0)] {
                let (first, fits) = m.first_move_and_fit(e, lo, hi);
                assert_eq!(first.to_bits(), moves[0].to_bits(), "{e:?}");
                assert_eq!(
                    fits,
                    moves.iter().all(|v| *v >= lo && *v <= hi),
                    "{e:?} {lo} {hi}"
                );
            }
        }
    }
}
