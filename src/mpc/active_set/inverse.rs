//! H's factor inverted once per problem, for scaling many rows: ñ = L⁻¹c as inner products
//! with L⁻¹'s rows. A forward solve per row waits on a division at every entry, each
//! depending on the one before; the products with the explicit inverse wait on nothing but
//! their own sums. A crowded swap QP scales ~225 rows against one inversion of a 15 × 15
//! factor (block diagonal over the axes when the terms are isotropic, so each row of L⁻¹
//! reaches back only to the start of its block).

use super::factor::forward;
use crate::mpc::dense::Mat;

/// L⁻¹, row-major: row i's nonzero entries are lo[i]..=i.
#[derive(Debug, Clone, Default)]
pub(super) struct LowerInverse {
    n: usize,
    lo: Vec<usize>,
    data: Vec<f64>,
    /// One column while it is solved for.
    col: Vec<f64>,
}

impl LowerInverse {
    /// Inverts the lower-triangular `l` (row starts `start`, as `forward` takes them).
    pub(super) fn compute(&mut self, l: &Mat, start: &[usize]) {
        let n = l.rows;
        self.n = n;
        self.data.clear();
        self.data.resize(n * n, 0.0);
        let mut col = std::mem::take(&mut self.col);
        col.resize(n, 0.0);
        for k in 0..n {
            col.fill(0.0);
            col[k] = 1.0;
            forward(l, start, &mut col);
            for (i, v) in col.iter().enumerate().skip(k) {
                self.data[i * n + k] = *v;
            }
        }
        self.col = col;
        self.lo.clear();
        let data = &self.data;
        self.lo
            .extend((0..n).map(|i| (0..i).find(|&k| data[i * n + k] != 0.0).unwrap_or(i)));
    }

    /// `out = L⁻¹c` for the rows of the row-major `c` (stride n), into the rows of `out`,
    /// four rows at a time: each entry is a short inner product, and no entry waits on
    /// another. `norms2` gets each row's ‖L⁻¹c‖², summed in order as `dots::squares_first`
    /// sums it.
    pub(super) fn apply_rows(&self, c: &[f64], out: &mut [f64], norms2: &mut Vec<f64>) {
        let n = self.n;
        norms2.clear();
        let mut groups = c.chunks_exact(4 * n).zip(out.chunks_exact_mut(4 * n));
        for (c4, o4) in &mut groups {
            let (c0, rest) = c4.split_at(n);
            let (c1, rest) = rest.split_at(n);
            let (c2, c3) = rest.split_at(n);
            let mut sq = [-0.0f64; 4];
            for i in 0..n {
                let lo = self.lo[i];
                let row = &self.data[i * n + lo..i * n + i + 1];
                let mut s = [-0.0f64; 4];
                for (k, l) in (lo..=i).zip(row) {
                    s[0] += l * c0[k];
                    s[1] += l * c1[k];
                    s[2] += l * c2[k];
                    s[3] += l * c3[k];
                }
                for r in 0..4 {
                    o4[r * n + i] = s[r];
                    sq[r] += s[r] * s[r];
                }
            }
            norms2.extend(sq);
        }
        let rest_c = c.chunks_exact(4 * n).remainder();
        let done = c.len() - rest_c.len();
        for (c1, o1) in rest_c.chunks_exact(n).zip(out[done..].chunks_exact_mut(n)) {
            self.apply(c1, o1);
            norms2.push(o1.iter().map(|v| v * v).sum());
        }
    }

    /// `out = L⁻¹c` for one row.
    fn apply(&self, c: &[f64], out: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            let lo = self.lo[i];
            let row = &self.data[i * n + lo..i * n + i + 1];
            out[i] = row.iter().zip(&c[lo..=i]).map(|(l, c)| l * c).sum();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::LowerInverse;
    use crate::mpc::active_set::factor::{forward, row_starts};
    use crate::mpc::dense::Mat;

    /// A random lower-triangular factor with a positive diagonal; block diagonal over three
    /// blocks when `blocks`.
    fn factor(n: usize, blocks: bool, next: &mut impl FnMut() -> f64) -> Mat {
        let mut l = Mat::zeros(n, n);
        let block = |i: usize| if blocks { i * 3 / n } else { 0 };
        for i in 0..n {
            for k in 0..i {
                if block(i) == block(k) {
                    l[(i, k)] = next();
                }
            }
            l[(i, i)] = 1.0 + next().abs();
        }
        l
    }

    #[test]
    fn the_inverse_scales_rows_as_the_forward_solve_does() {
        let mut next = super::super::test_numbers(0x51a7_e0c4_93d1_2b6f);
        for n in [1, 2, 6, 15] {
            for blocks in [false, true] {
                let l = factor(n, blocks, &mut next);
                let mut start = Vec::new();
                row_starts(&l, &mut start);
                let mut inv = LowerInverse::default();
                inv.compute(&l, &start);
                for zeros in [0, n / 2, n] {
                    let c: Vec<f64> = (0..n)
                        .map(|k| if k < zeros { 0.0 } else { next() * 10.0 })
                        .collect();
                    let mut want = c.clone();
                    forward(&l, &start, &mut want);
                    let mut got = vec![f64::NAN; n];
                    inv.apply(&c, &mut got);
                    // Four rows at a time give the same bits as one at a time.
                    let many: Vec<f64> = (0..6).flat_map(|_| c.iter().copied()).collect();
                    let mut out = vec![f64::NAN; 6 * n];
                    let mut norms2 = Vec::new();
                    inv.apply_rows(&many, &mut out, &mut norms2);
                    let norm2: f64 = got.iter().map(|v| v * v).sum();
                    for (r, q) in out.chunks_exact(n).zip(&norms2) {
                        let same = r.iter().zip(&got).all(|(a, b)| a.to_bits() == b.to_bits());
                        assert!(same, "n {n}: {r:?} vs {got:?}");
                        assert_eq!(q.to_bits(), norm2.to_bits());
                    }
                    assert_eq!(norms2.len(), 6);
                    let scale = want.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                    for (g, w) in got.iter().zip(&want) {
                        assert!((g - w).abs() <= 1e-12 * scale, "n {n}: {g} vs {w}");
                    }
                    // L (L⁻¹c) = c.
                    for i in 0..n {
                        let lz: f64 = (0..=i).map(|k| l[(i, k)] * got[k]).sum();
                        assert!((lz - c[i]).abs() <= 1e-11 * (1.0 + c[i].abs()) * scale);
                    }
                }
            }
        }
    }
}
