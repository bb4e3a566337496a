//! Small dense row-major matrices: just what condensing and gain computation need.

/// A dense row-major matrix of f64.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mat {
    /// Row count.
    pub rows: usize,
    /// Column count.
    pub cols: usize,
    /// Entries, row-major.
    pub data: Vec<f64>,
}

impl Mat {
    /// All zeros.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    /// Row r's entries.
    pub fn row(&self, r: usize) -> &[f64] {
        &self.data[r * self.cols..(r + 1) * self.cols]
    }

    /// The identity.
    pub fn identity(n: usize) -> Self {
        let mut m = Self::zeros(n, n);
        for i in 0..n {
            m[(i, i)] = 1.0;
        }
        m
    }

    /// Builds from nested rows.
    pub fn from_rows<const C: usize>(rows: &[[f64; C]]) -> Self {
        Self {
            rows: rows.len(),
            cols: C,
            data: rows.iter().flatten().copied().collect(),
        }
    }

    /// The transpose.
    pub fn t(&self) -> Self {
        let mut out = Self::zeros(self.cols, self.rows);
        for r in 0..self.rows {
            for c in 0..self.cols {
                out[(c, r)] = self[(r, c)];
            }
        }
        out
    }

    /// Matrix product `self · rhs`.
    pub fn mul(&self, rhs: &Mat) -> Mat {
        assert_eq!(self.cols, rhs.rows, "matrix shapes do not match");
        let mut out = Mat::zeros(self.rows, rhs.cols);
        let n = rhs.cols;
        if n == 0 {
            return out;
        }
        // Row r of the product accumulates a·(row k of rhs) over the nonzero a = self[r, k];
        // each entry is its own sum in the same order, so the slices only let it vectorise.
        for (row, out_row) in self
            .data
            .chunks_exact(self.cols.max(1))
            .zip(out.data.chunks_exact_mut(n))
        {
            for (&a, rhs_row) in row.iter().zip(rhs.data.chunks_exact(n)) {
                if a == 0.0 {
                    continue;
                }
                for (o, &b) in out_row.iter_mut().zip(rhs_row) {
                    *o += a * b;
                }
            }
        }
        out
    }

    /// Matrix-vector product.
    pub fn mul_vec(&self, v: &[f64], out: &mut [f64]) {
        for r in 0..self.rows {
            let row = &self.data[r * self.cols..(r + 1) * self.cols];
            out[r] = row.iter().zip(v).map(|(a, b)| a * b).sum();
        }
    }

    /// Sum of `self` and `rhs`, scaled: `self + s·rhs`.
    pub fn add_scaled(&self, rhs: &Mat, s: f64) -> Mat {
        let mut out = self.clone();
        for (a, b) in out.data.iter_mut().zip(&rhs.data) {
            *a += s * b;
        }
        out
    }

    /// Cholesky factor L (lower) of a symmetric positive-definite matrix, or `None`.
    pub fn cholesky(&self) -> Option<Mat> {
        let mut l = Mat::default();
        self.cholesky_into(&mut l).then_some(l)
    }

    /// [`Mat::cholesky`] into `l`'s storage (reused); false when not positive definite.
    ///
    /// The sums skip the columns before each row's first nonzero entry: L is zero there too
    /// (a Cholesky factor keeps its matrix's envelope), so only products with zero are left
    /// out and every entry comes out the same. The planner's Hessian is block diagonal over
    /// the three axes, which leaves a ninth of the work.
    pub fn cholesky_into(&self, l: &mut Mat) -> bool {
        let n = self.rows;
        l.rows = n;
        l.cols = n;
        l.data.clear();
        l.data.resize(n * n, 0.0);
        let mut on_stack = [0usize; 64];
        let mut on_heap = Vec::new();
        let first = if n <= on_stack.len() {
            &mut on_stack[..n]
        } else {
            on_heap.resize(n, 0);
            &mut on_heap[..]
        };
        for (i, f) in first.iter_mut().enumerate() {
            *f = (0..i).find(|&k| self[(i, k)] != 0.0).unwrap_or(i);
        }
        for j in 0..n {
            let mut d = self[(j, j)];
            for k in first[j]..j {
                d -= l[(j, k)] * l[(j, k)];
            }
            if !(d > 0.0) {
                return false;
            }
            let d = d.sqrt();
            l[(j, j)] = d;
            for i in j + 1..n {
                if first[i] > j {
                    continue;
                }
                let mut s = self[(i, j)];
                for k in first[i].max(first[j])..j {
                    s -= l[(i, k)] * l[(j, k)];
                }
                l[(i, j)] = s / d;
            }
        }
        true
    }

    /// Solves `L Lᵀ x = b` in place, with `self` the Cholesky factor L.
    pub fn cholesky_solve_in_place(&self, b: &mut [f64]) {
        let n = self.rows;
        for i in 0..n {
            let mut s = b[i];
            for k in 0..i {
                s -= self[(i, k)] * b[k];
            }
            b[i] = s / self[(i, i)];
        }
        for i in (0..n).rev() {
            let mut s = b[i];
            for k in i + 1..n {
                s -= self[(k, i)] * b[k];
            }
            b[i] = s / self[(i, i)];
        }
    }

    /// Solves `self · X = rhs` for symmetric positive-definite `self`, or `None`.
    pub fn spd_solve(&self, rhs: &Mat) -> Option<Mat> {
        let l = self.cholesky()?;
        let mut out = Mat::zeros(rhs.rows, rhs.cols);
        let mut col = vec![0.0; rhs.rows];
        for c in 0..rhs.cols {
            for r in 0..rhs.rows {
                col[r] = rhs[(r, c)];
            }
            l.cholesky_solve_in_place(&mut col);
            for r in 0..rhs.rows {
                out[(r, c)] = col[r];
            }
        }
        Some(out)
    }
}

impl std::ops::Index<(usize, usize)> for Mat {
    type Output = f64;
    fn index(&self, (r, c): (usize, usize)) -> &f64 {
        &self.data[r * self.cols + c]
    }
}

impl std::ops::IndexMut<(usize, usize)> for Mat {
    fn index_mut(&mut self, (r, c): (usize, usize)) -> &mut f64 {
        &mut self.data[r * self.cols + c]
    }
}

/// Tests only: whether `a` and `b` hold the same bits, except that a zero may have either
/// sign (skipping products with zero can turn −0 into +0, and nothing else).
#[cfg(test)]
pub(crate) fn same_bits_but_zero_signs(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| match *y == 0.0 {
            true => *x == 0.0,
            false => x.to_bits() == y.to_bits(),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The textbook Cholesky, every sum over every earlier column.
    fn plain_cholesky(a: &Mat) -> Mat {
        let n = a.rows;
        let mut l = Mat::zeros(n, n);
        for j in 0..n {
            let mut d = a[(j, j)];
            for k in 0..j {
                d -= l[(j, k)] * l[(j, k)];
            }
            let d = d.sqrt();
            l[(j, j)] = d;
            for i in j + 1..n {
                let mut s = a[(i, j)];
                for k in 0..j {
                    s -= l[(i, k)] * l[(j, k)];
                }
                l[(i, j)] = s / d;
            }
        }
        l
    }

    #[test]
    fn cholesky_skipping_the_envelope_gives_the_plain_factor() {
        let mut next = super::super::active_set::test_numbers(0x9e37_79b9_7f4a_7c15);
        // Dense, block diagonal over three axes (the planner's), and banded.
        for (n, keep) in [
            (
                7,
                &(|_: usize, _: usize| true) as &dyn Fn(usize, usize) -> bool,
            ),
            (15, &|i: usize, k: usize| i / 5 == k / 5),
            (12, &|i: usize, k: usize| i - k <= 2),
        ] {
            let mut m = Mat::zeros(n, n);
            for i in 0..n {
                for k in 0..=i {
                    if keep(i, k) {
                        m[(i, k)] = next();
                    }
                }
            }
            let mut a = m.mul(&m.t());
            for i in 0..n {
                a[(i, i)] += 1.0;
            }
            let fast = a.cholesky().unwrap();
            let plain = plain_cholesky(&a);
            assert!(
                same_bits_but_zero_signs(&fast.data, &plain.data),
                "n = {n}: {fast:?} vs {plain:?}"
            );
        }
    }

    #[test]
    fn spd_solve_inverts() {
        let a = Mat::from_rows(&[[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]]);
        let x = a.spd_solve(&Mat::identity(3)).unwrap();
        let id = a.mul(&x);
        for r in 0..3 {
            for c in 0..3 {
                let e = if r == c { 1.0 } else { 0.0 };
                assert!((id[(r, c)] - e).abs() < 1e-12);
            }
        }
        assert!(
            Mat::from_rows(&[[1.0, 2.0], [2.0, 1.0]])
                .cholesky()
                .is_none()
        );
    }
}
