//! Rows along one basis vector in every block, for a problem whose H is k identical
//! diagonal blocks (the planner's is I₃ ⊗ H₁ over the axes when its terms are isotropic, and
//! every row it builds is a direction times a row of Γ, of Λ or of the identity).
//!
//! H's factor is then I_k ⊗ L₁, and a row c = d ⊗ b (c[k·m + j] = d_k·b_j) scales as
//! ñ = L⁻¹c = d ⊗ (L₁⁻¹b), with ‖ñ‖² = ‖d‖²·‖L₁⁻¹b‖². With L₁⁻¹b formed once per basis vector
//! (a few dozen short forward solves per problem), a row costs n products — its scaled
//! coefficients, already divided by its norm — instead of a copy, a solve over the whole
//! factor and a second pass to scale it. Its original coefficients are never written out:
//! the KKT check forms cᵀx as Σ_k d_k·(bᵀx_k) from each basis vector's products with x's
//! blocks, and c itself only for the rows with a multiplier.

use super::factor::{forward, row_starts};
use super::{ActiveSet, NO_SLACK};
use crate::mpc::dense::Mat;

/// The basis vectors of the rows and what H's factor makes of them.
#[derive(Debug, Clone, Default)]
pub(super) struct Blocks {
    /// Whether rows may be pushed along the bases (see [`ActiveSet::use_blocks`]).
    pub(super) on: bool,
    /// Number of blocks k and their size m.
    count: usize,
    size: usize,
    /// The basis vectors b (row-major, m entries each) and L₁⁻¹b for each.
    basis: Vec<f64>,
    scaled: Vec<f64>,
    /// ‖L₁⁻¹b‖² per basis vector.
    norm2: Vec<f64>,
    /// L₁ while the bases are solved against it, and its rows' first nonzero columns.
    l1: Mat,
    start: Vec<usize>,
    /// Per explicit row, where its original coefficients are.
    pub(super) rows: Vec<Coefs>,
    /// The directions of the rows along the bases, `count` entries each.
    dirs: Vec<f64>,
    /// Each basis vector's inner products with x's blocks (the KKT check).
    bx: Vec<f64>,
}

/// Where a row's original coefficients c are, while rows come along the bases.
#[derive(Debug, Clone, Copy)]
pub(super) enum Coefs {
    /// Pushed plain: c is row `p` of `orig_c`.
    Plain(u32),
    /// c = d ⊗ b: the basis vector's index and d's offset in [`Blocks::dirs`].
    Along(u32, u32),
}

impl Blocks {
    /// Whether `l` is I_count ⊗ L₁ to the bit (every block below the diagonal zero, every
    /// diagonal block the first one); copies L₁ when it is.
    fn fit(&mut self, l: &Mat, count: usize) -> bool {
        let n = l.rows;
        if count == 0 || !n.is_multiple_of(count) {
            return false;
        }
        let m = n / count;
        // Block by block (no division per entry): those below the diagonal zero, those on it
        // the first one's lower triangle.
        for bi in 0..count {
            for ii in 0..m {
                let row = &l.data[(bi * m + ii) * n..(bi * m + ii + 1) * n];
                let first = &l.data[ii * n..ii * n + ii + 1];
                let on_diagonal = &row[bi * m..bi * m + ii + 1];
                if !row[..bi * m].iter().all(|v| *v == 0.0) || !same_bits(on_diagonal, first) {
                    return false;
                }
            }
        }
        let same = self.size == m
            && (0..m).all(|i| {
                let (old, new) = (&self.l1.data[i * m..(i + 1) * m], &l.data[i * n..i * n + m]);
                same_bits(old, new)
            });
        if !same {
            self.l1 = Mat::zeros(m, m);
            for i in 0..m {
                self.l1.data[i * m..(i + 1) * m].copy_from_slice(&l.data[i * n..i * n + m]);
            }
            row_starts(&self.l1, &mut self.start);
            // The bases were solved against another L₁.
            self.basis.clear();
        }
        self.count = count;
        self.size = m;
        true
    }

    /// Forgets the rows (not the bases).
    pub(super) fn clear_rows(&mut self) {
        self.rows.clear();
        self.dirs.clear();
    }

    /// Takes the rows of `bases` as the basis vectors and solves each against L₁ — unless
    /// they are the ones already solved against this L₁ (the planner's H and bases are the
    /// same from one QP to the next).
    fn set_bases(&mut self, bases: &Mat) {
        let m = self.size;
        let given = &bases.data[..bases.rows * m];
        if self.basis.len() == given.len() && same_bits(&self.basis, given) {
            return;
        }
        self.basis.clear();
        self.basis.extend_from_slice(&bases.data[..bases.rows * m]);
        self.scaled.clone_from(&self.basis);
        self.norm2.clear();
        for w in self.scaled.chunks_exact_mut(m) {
            forward(&self.l1, &self.start, w);
            self.norm2.push(w.iter().map(|v| v * v).sum());
        }
    }
}

/// Whether `a` and `b` hold the same numbers to the bit.
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// 1/‖(ñ, coef)‖ for a row whose dense part has squared norm `dense2` and whose slack
/// coefficient is `coef`; `None` for a zero (or not finite) row.
pub(super) fn row_scale(dense2: f64, coef: f64) -> Option<f64> {
    let norm = (dense2 + coef * coef).sqrt();
    (norm > 1e-300 && norm.is_finite()).then(|| 1.0 / norm)
}

impl ActiveSet {
    /// Declares the rows to come as directions along basis vectors: `count` blocks of H of
    /// m = n/count variables each, and the basis vectors as the rows of `bases` (m columns).
    /// Call after [`ActiveSet::reset`] (or `reset_factored`) and before the first row; then
    /// [`ActiveSet::push_hard_along`] and [`ActiveSet::push_soft_along`] may be used (the
    /// plain pushes still work). False, and only the plain pushes may be used, when H's
    /// factor is not `count` identical diagonal blocks to the bit (a term that is not
    /// isotropic) or `bases` has not m columns.
    pub fn use_blocks(&mut self, count: usize, bases: &Mat) -> bool {
        debug_assert_eq!(self.hard + self.soft, 0, "before the first row");
        self.blocks.on = false;
        if !self.blocks.fit(&self.chol, count) || bases.cols != self.blocks.size {
            return false;
        }
        self.blocks.set_bases(bases);
        self.blocks.on = true;
        true
    }

    /// Adds the hard row `cᵀx ≤ d` with c = `dir` ⊗ (row `basis` of the bases): c's block k
    /// is `dir[k]` times the basis vector. As [`ActiveSet::push_hard`] otherwise.
    pub fn push_hard_along(&mut self, basis: usize, dir: &[f64], d: f64) {
        debug_assert_eq!(self.soft, 0, "hard rows come first");
        self.push_row_along(basis, dir, d, None);
        self.hard += 1;
    }

    /// Adds the soft row `cᵀx − σ ≤ d` with c = `dir` ⊗ (row `basis` of the bases), its new
    /// slack σ ≥ 0 priced `ρσ + ½σ²`. As [`ActiveSet::push_soft`] otherwise.
    pub fn push_soft_along(&mut self, basis: usize, dir: &[f64], d: f64, price: f64) {
        let j = self.soft;
        self.push_row_along(basis, dir, d, Some((j as u32, -1.0)));
        self.g_hat.push(price);
        self.soft += 1;
    }

    /// [`ActiveSet::push_hard_along`] for every `(basis, dir, d)` of `rows`, in order, with
    /// the buffers grown once for them all (the same rows, to the bit).
    pub fn push_hard_along_all<const K: usize>(
        &mut self,
        rows: impl ExactSizeIterator<Item = (usize, [f64; K], f64)>,
    ) {
        debug_assert_eq!(self.soft, 0, "hard rows come first");
        let count = rows.len();
        self.reserve_along(count, K);
        for (basis, dir, d) in rows {
            self.push_row_along(basis, &dir, d, None);
        }
        self.hard += count;
    }

    /// [`ActiveSet::push_soft_along`] for every `(basis, dir, d, price)` of `rows`, in
    /// order, with the buffers grown once for them all (the same rows, to the bit).
    pub fn push_soft_along_all<const K: usize>(
        &mut self,
        rows: impl ExactSizeIterator<Item = (usize, [f64; K], f64, f64)>,
    ) {
        let count = rows.len();
        self.reserve_along(count, K);
        self.g_hat.reserve(count);
        for (basis, dir, d, price) in rows {
            let j = self.soft;
            self.push_row_along(basis, &dir, d, Some((j as u32, -1.0)));
            self.g_hat.push(price);
            self.soft += 1;
        }
    }

    /// Room for `count` more rows along the bases with `k` direction entries each.
    fn reserve_along(&mut self, count: usize, k: usize) {
        self.a.reserve(count * self.n);
        self.blocks.rows.reserve(count);
        self.blocks.dirs.reserve(count * k);
        self.dense2.reserve(count);
        for v in [&mut self.orig_d, &mut self.coef, &mut self.b] {
            v.reserve(count);
        }
        self.slack_of.reserve(count);
    }

    #[inline(always)]
    fn push_row_along(&mut self, basis: usize, dir: &[f64], d: f64, slack: Option<(u32, f64)>) {
        let bl = &self.blocks;
        assert!(bl.on, "use_blocks first");
        assert_eq!(dir.len(), bl.count, "one direction entry per block");
        let m = bl.size;
        let w = &bl.scaled[basis * m..(basis + 1) * m];
        let d2: f64 = dir.iter().map(|v| v * v).sum();
        let dense2 = d2 * bl.norm2[basis];
        let coef = slack.map_or(0.0, |s| s.1);
        let s = row_scale(dense2, coef).unwrap_or(0.0);
        self.a.reserve(self.n);
        for &dk in dir {
            let sk = s * dk;
            self.a.extend(w.iter().map(|v| sk * v));
        }
        let bl = &mut self.blocks;
        bl.rows
            .push(Coefs::Along(basis as u32, bl.dirs.len() as u32));
        bl.dirs.extend_from_slice(dir);
        self.dense2.push(dense2);
        self.push_rest(d, slack);
    }

    /// A plain row's scaled dense part while rows come along the bases: its forward solve
    /// now, so that every row is scaled by the time the solve starts (`finish_rows`).
    pub(super) fn scale_plain_row(&mut self, coef: f64) {
        let n = self.n;
        let start = self.a.len();
        let row = self.orig_c.len() - n;
        self.a.extend_from_slice(&self.orig_c[row..]);
        let a = &mut self.a[start..];
        forward(&self.chol, &self.chol_start, a);
        let dense2: f64 = a.iter().map(|v| v * v).sum();
        let s = row_scale(dense2, coef).unwrap_or(0.0);
        a.iter_mut().for_each(|v| *v *= s);
        self.dense2.push(dense2);
        let p = self.orig_c.len() / n - 1;
        self.blocks.rows.push(Coefs::Plain(p as u32));
    }

    /// Every explicit row's left side cᵀx at `x`, into `out`, while rows come along the
    /// bases: Σ_k d_k·(bᵀx_k) from the basis vectors' products with x's blocks.
    pub(super) fn lhs_of_rows(&mut self, x: &[f64], out: &mut Vec<f64>) {
        let (n, bl) = (self.n, &mut self.blocks);
        let (m, k) = (bl.size, bl.count);
        bl.bx.clear();
        for b in bl.basis.chunks_exact(m) {
            for xk in x[..n].chunks_exact(m) {
                bl.bx.push(b.iter().zip(xk).map(|(b, x)| b * x).sum());
            }
        }
        out.clear();
        for row in &bl.rows {
            out.push(match *row {
                Coefs::Plain(p) => {
                    let c = &self.orig_c[p as usize * n..(p as usize + 1) * n];
                    c.iter().zip(x).map(|(c, x)| c * x).sum()
                }
                Coefs::Along(b, off) => {
                    let (b, off) = (b as usize, off as usize);
                    let d = &bl.dirs[off..off + k];
                    d.iter()
                        .zip(&bl.bx[b * k..(b + 1) * k])
                        .map(|(d, p)| d * p)
                        .sum()
                }
            });
        }
    }

    /// Adds λ·c of explicit row `i` to `grad` (its dense part) and returns max |cⱼ|; each
    /// cⱼ formed as a stored row holds it (d_k·b_j along the bases).
    pub(super) fn add_row_times(&self, i: usize, lambda: f64, grad: &mut [f64]) -> f64 {
        let n = self.n;
        let plain = |p: usize, grad: &mut [f64]| {
            let c = &self.orig_c[p * n..(p + 1) * n];
            for (g, c) in grad.iter_mut().zip(c) {
                *g += lambda * c;
            }
            c.iter().map(|v| v.abs()).fold(0.0, f64::max)
        };
        if !self.blocks.on {
            return plain(i, grad);
        }
        match self.blocks.rows[i] {
            Coefs::Plain(p) => plain(p as usize, grad),
            Coefs::Along(b, off) => {
                let bl = &self.blocks;
                let (m, k) = (bl.size, bl.count);
                let b = &bl.basis[b as usize * m..(b as usize + 1) * m];
                let d = &bl.dirs[off as usize..off as usize + k];
                let mut top = 0.0f64;
                for (gk, &dk) in grad.chunks_exact_mut(m).zip(d) {
                    for (g, bj) in gk.iter_mut().zip(b) {
                        let c = dk * bj;
                        *g += lambda * c;
                        top = top.max(c.abs());
                    }
                }
                top
            }
        }
    }

    /// The right-hand side and slack of a new row (its coefficients are stored already).
    pub(super) fn push_rest(&mut self, d: f64, slack: Option<(u32, f64)>) {
        self.orig_d.push(d);
        let (j, coef) = slack.unwrap_or((NO_SLACK, 0.0));
        self.slack_of.push(j);
        self.coef.push(coef);
        self.b.push(d);
    }
}

#[cfg(test)]
mod tests {
    use super::super::{ActiveSet, test_numbers, test_spd};
    use crate::mpc::dense::Mat;

    /// H = I₃ ⊗ H₁ with a random positive definite H₁ of size m.
    fn block_hessian(m: usize, next: &mut impl FnMut() -> f64) -> Mat {
        let h1 = test_spd(m, next);
        let mut h = Mat::zeros(3 * m, 3 * m);
        for k in 0..3 {
            for i in 0..m {
                for j in 0..m {
                    h[(k * m + i, k * m + j)] = h1[(i, j)];
                }
            }
        }
        h
    }

    #[test]
    fn rows_along_bases_give_the_plain_rows_answer() {
        let mut next = test_numbers(0x2b7e_1516_28ae_d2a6);
        let m = 5;
        let mut shared = ActiveSet::default();
        let mut bases = Mat::zeros(2 * m, m);
        for seed in 0..20 {
            let h = block_hessian(m, &mut next);
            let q: Vec<f64> = (0..3 * m).map(|_| 4.0 * next()).collect();
            // Every other problem keeps the bases and changes only H.
            if seed % 2 == 0 {
                bases.data = (0..2 * m * m).map(|_| next()).collect();
            }
            // (basis, direction, d, price): hard rows first; one all-zero row holds always.
            let rows: Vec<(usize, [f64; 3], f64, Option<f64>)> = (0..40)
                .map(|k| {
                    let dir = if k == 7 {
                        [0.0; 3]
                    } else {
                        [next(), next(), next()]
                    };
                    let d = if k % 5 == 0 {
                        -0.3 + next()
                    } else {
                        1.0 + next().abs()
                    };
                    (
                        k % bases.rows,
                        dir,
                        d,
                        (k >= 12).then(|| 1.0 + next().abs()),
                    )
                })
                .collect();
            // One workspace for every problem: the bases solved for one H must not serve the
            // next (each problem has its own H), and serve the same H again.
            let solve = |along: bool, s: &mut ActiveSet| {
                s.reset(&h, &q).expect("positive definite");
                // The reference scales its rows in `finish_rows`, as without blocks.
                assert!(!along || s.use_blocks(3, &bases));
                for (k, &(b, dir, d, price)) in rows.iter().enumerate() {
                    let c: Vec<f64> = dir
                        .iter()
                        .flat_map(|dk| bases.data[b * m..(b + 1) * m].iter().map(move |v| dk * v))
                        .collect();
                    // Every third row plain (scaled as it comes): the two kinds mix.
                    match (price, along && k % 3 != 0) {
                        (None, true) => s.push_hard_along(b, &dir, d),
                        (None, false) => s.push_hard(&c, d),
                        (Some(p), true) => s.push_soft_along(b, &dir, d, p),
                        (Some(p), false) => s.push_soft(&c, d, p),
                    }
                }
                s.solve(&[]).expect("feasible with slack");
                s.x()
                    .iter()
                    .chain(s.slacks())
                    .copied()
                    .collect::<Vec<f64>>()
            };
            let plain = solve(false, &mut ActiveSet::default());
            for _ in 0..2 {
                let along = solve(true, &mut shared);
                for (a, p) in along.iter().zip(&plain) {
                    assert!(
                        (a - p).abs() <= 1e-9 * (1.0 + p.abs()),
                        "seed {seed}: {a} vs {p}"
                    );
                }
            }
        }
    }

    #[test]
    fn rows_pushed_all_at_once_are_the_rows_pushed_one_by_one() {
        let mut next = test_numbers(0x1f83_d9ab_fb41_bd6b);
        let m = 4;
        let mut bases = Mat::zeros(3 * m, m);
        bases.data = (0..3 * m * m).map(|_| next()).collect();
        let (mut one, mut all) = (ActiveSet::default(), ActiveSet::default());
        for seed in 0..6 {
            let h = block_hessian(m, &mut next);
            let q: Vec<f64> = (0..3 * m).map(|_| 4.0 * next()).collect();
            let mut row = |k: usize| {
                let d = if k.is_multiple_of(4) {
                    -0.2 + next()
                } else {
                    1.0 + next().abs()
                };
                (k % bases.rows, [next(), next(), next()], d)
            };
            let hard: Vec<_> = (0..5 + seed).map(&mut row).collect();
            let soft: Vec<_> = (0..30 - seed)
                .map(|k| {
                    let (b, dir, d) = row(k);
                    (b, dir, d, 1.0 + (3.0 * d).abs())
                })
                .collect();
            for s in [&mut one, &mut all] {
                s.reset(&h, &q).expect("positive definite");
                assert!(s.use_blocks(3, &bases));
            }
            for &(b, dir, d) in &hard {
                one.push_hard_along(b, &dir, d);
            }
            for &(b, dir, d, p) in &soft {
                one.push_soft_along(b, &dir, d, p);
            }
            all.push_hard_along_all(hard.iter().copied());
            all.push_soft_along_all(soft.iter().copied());
            let answer = |s: &mut ActiveSet| {
                s.solve(&[]).expect("feasible with slack");
                let v: Vec<u64> = s
                    .x()
                    .iter()
                    .chain(s.slacks())
                    .map(|v| v.to_bits())
                    .collect();
                (v, s.active().to_vec())
            };
            assert_eq!(answer(&mut one), answer(&mut all), "seed {seed}");
            assert_eq!(one.a, all.a, "seed {seed}");
        }
    }

    #[test]
    fn blocks_are_refused_when_h_is_not_three_equal_blocks() {
        let mut next = test_numbers(0x7f4a_7c15_9e37_79b9);
        let m = 4;
        let mut h = block_hessian(m, &mut next);
        let bases = Mat::identity(m);
        let mut s = ActiveSet::default();
        s.reset(&h, &vec![0.0; 3 * m]).expect("positive definite");
        assert!(s.use_blocks(3, &bases));
        assert!(
            !s.use_blocks(2, &bases),
            "blocks of 6 do not match the bases"
        );
        // A heavier z axis, or a coupling between the axes: not three equal blocks.
        h[(2 * m, 2 * m)] += 1.0;
        s.reset(&h, &vec![0.0; 3 * m]).expect("positive definite");
        assert!(!s.use_blocks(3, &bases));
        h[(2 * m, 2 * m)] -= 1.0;
        h[(0, m)] = 0.1;
        h[(m, 0)] = 0.1;
        s.reset(&h, &vec![0.0; 3 * m]).expect("positive definite");
        assert!(!s.use_blocks(3, &bases));
    }
}
