//! The Cholesky factor of the active rows' Gram matrix: projection of a new row, the dual
//! direction, appending, Givens downdate on a drop, rebuild; and the triangular solves.

use super::dots::dots;
use super::{ActiveSet, DEPENDENT, NO_SLACK};
use crate::mpc::dense::Mat;

impl ActiveSet {
    /// v = Ñ_Aᵀñ_p, w = L_G⁻¹v; returns ‖ñ_p‖² − wᵀw (= ‖(I − P_A)ñ_p‖², free coordinates).
    pub(super) fn project(&mut self, p: usize) -> f64 {
        let k = self.active.len();
        // The dense parts four rows at a time (the sums of `dot`, in the same order), then
        // the slack coordinate an active row may share with p.
        let n = self.n;
        if p < self.hard + self.soft {
            dots(
                &self.a,
                &self.active,
                &self.a[p * n..(p + 1) * n],
                &mut self.v,
            );
        } else {
            self.v.clear();
            self.v.resize(k, 0.0);
        }
        let slack = self.slack_of[p];
        if slack != NO_SLACK && !self.pinned[slack as usize] {
            for (v, &i) in self.v.iter_mut().zip(&self.active) {
                if self.slack_of[i] == slack {
                    *v += self.coef[i] * self.coef[p];
                }
            }
        }
        self.w.clear();
        self.w.extend_from_slice(&self.v);
        lower_solve(&self.gram, self.cap, &mut self.w, &mut self.inv);
        self.projected_norm(p)
    }

    /// ‖ñ_p‖² − wᵀw with the w of the last [`ActiveSet::project`]: after freeing p's own
    /// slack, which no active row has, only ‖ñ_p‖² moves (v, w and r stay).
    pub(super) fn projected_norm(&self, p: usize) -> f64 {
        // A full set spans every free coordinate (the slacks' only when freed): p depends on it.
        let free = self.n + self.free.len();
        if self.active.len() >= free.min(self.cap) {
            return 0.0;
        }
        self.dot(p, p) - self.w.iter().map(|v| v * v).sum::<f64>()
    }

    /// r = G⁻¹v = L_G⁻ᵀw.
    pub(super) fn dual_direction(&mut self) {
        self.r.clear();
        self.r.extend_from_slice(&self.w);
        upper_solve(&self.gram, self.cap, &mut self.r, &mut self.inv);
    }

    /// Appends p to A with the factor row w and pivot √zz (from [`ActiveSet::project`]).
    pub(super) fn append(&mut self, p: usize, zz: f64, up: f64) {
        let k = self.active.len();
        let cap = self.cap;
        for j in 0..k {
            self.gram[k * cap + j] = self.w[j];
        }
        self.gram[k * cap + k] = zz.sqrt();
        self.active.push(p);
        self.in_active[p] = true;
        self.pricing.hold(p);
        self.u.push(up);
    }

    /// Removes A's entry `idx` and downdates the Gram matrix's factor in O(|A|²): with row
    /// `idx` of L removed, the rows below it reach one column past the diagonal; Givens
    /// rotations of neighbouring columns (orthogonal, so L Lᵀ is kept) clear that entry row by
    /// row.
    pub(super) fn drop_active(&mut self, idx: usize) {
        self.drop_active_rotating(idx, false);
    }

    /// [`ActiveSet::drop_active`]; with `rotate_w`, the rotations also go through w (the
    /// factor row of the row being added, from [`ActiveSet::project`]) as through one more
    /// row of the factor. With row `idx` gone, L w = v still holds for the rows left (v
    /// without entry idx), and rotating L's columns rotates w's entries alike, so the first
    /// |A| entries of the rotated w are the new L⁻¹v: no products with the rows and no
    /// triangular solve. Returns whether w is that (false: the factor was rebuilt, or w was
    /// not asked for).
    pub(super) fn drop_active_rotating(&mut self, idx: usize, rotate_w: bool) -> bool {
        let p = self.active.remove(idx);
        self.in_active[p] = false;
        self.pricing.release(p);
        self.u.remove(idx);
        let (k, cap) = (self.active.len(), self.cap);
        let g = &mut self.gram;
        for r in idx..k {
            for c in 0..=r + 1 {
                g[r * cap + c] = g[(r + 1) * cap + c];
            }
        }
        for r in idx..k {
            let (a, b) = (g[r * cap + r], g[r * cap + r + 1]);
            let h = a.hypot(b);
            if h == 0.0 {
                continue;
            }
            let (c, s) = (a / h, b / h);
            for i in r..k {
                let (x, y) = (g[i * cap + r], g[i * cap + r + 1]);
                g[i * cap + r] = c * x + s * y;
                g[i * cap + r + 1] = c * y - s * x;
            }
            if rotate_w {
                let (x, y) = (self.w[r], self.w[r + 1]);
                self.w[r] = c * x + s * y;
                self.w[r + 1] = c * y - s * x;
            }
        }
        if rotate_w {
            self.w.truncate(k);
        }
        for r in 0..k {
            if !(g[r * cap + r] > 0.0) {
                // A dependent set slipped in (rounding): rebuild from the rows.
                self.refactor();
                return false;
            }
        }
        rotate_w
    }

    /// The factor of G ± c²·e_idx e_idxᵀ (`add`: +), in place in O((|A| − idx)²): rows above
    /// idx are untouched, the rest are rotated as in the classical rank-one update. False
    /// (the factor half-updated, to be rebuilt) when a downdate would leave a pivot below
    /// √DEPENDENT relative to the old one.
    pub(super) fn diagonal_rank_one(&mut self, idx: usize, c: f64, add: bool) -> bool {
        let (k, cap) = (self.active.len(), self.cap);
        let g = &mut self.gram;
        let w = &mut self.tmp;
        w.clear();
        w.resize(k, 0.0);
        w[idx] = c;
        let sign = if add { 1.0 } else { -1.0 };
        for col in idx..k {
            let l = g[col * cap + col];
            let r2 = l * l + sign * w[col] * w[col];
            if !(r2 > DEPENDENT * l * l) {
                return false;
            }
            let r = r2.sqrt();
            let (cs, sn) = (r / l, w[col] / l);
            g[col * cap + col] = r;
            for i in col + 1..k {
                let lic = (g[i * cap + col] + sign * sn * w[i]) / cs;
                g[i * cap + col] = lic;
                w[i] = cs * w[i] - sn * lic;
            }
        }
        true
    }

    pub(super) fn refactor(&mut self) {
        let k = self.active.len();
        let cap = self.cap;
        for i in 0..k {
            for j in 0..=i {
                let mut s = self.dot(self.active[i], self.active[j]);
                for l in 0..j {
                    s -= self.gram[i * cap + l] * self.gram[j * cap + l];
                }
                self.gram[i * cap + j] = if i == j {
                    s.max(DEPENDENT).sqrt()
                } else {
                    s / self.gram[j * cap + j]
                };
            }
        }
    }
}

/// The reciprocals of the first `k` diagonal entries of the Gram factor, into `inv`. The
/// triangular solves multiply by them: each entry of z waits on the one before it, and a
/// multiplication's latency is a third of a division's (the divisions here do not wait on
/// each other). Measured on the 64-swap's replayed planner QPs: −5 % a slow solve.
fn reciprocals(l: &[f64], cap: usize, k: usize, inv: &mut Vec<f64>) {
    inv.clear();
    inv.extend((0..k).map(|i| 1.0 / l[i * cap + i]));
}

/// Solves L z = b in place for the Gram factor (row-major, stride `cap`, size `b.len()`).
///
/// Rows go four at a time: their sums over the entries solved before the four are one loop
/// (four independent chains, and one loop of a new length per four rows instead of one per
/// row), then each finishes within the four's own triangle. Every row's sum is formed as
/// `row[..i]·b[..i]` forms it (from −0.0, term by term in order), so the bits are those of
/// one row at a time.
pub(super) fn lower_solve(l: &[f64], cap: usize, b: &mut [f64], inv: &mut Vec<f64>) {
    let k = b.len();
    reciprocals(l, cap, k, inv);
    let mut i0 = 0;
    while i0 + 4 <= k {
        let row = |t: usize| &l[(i0 + t) * cap..(i0 + t) * cap + i0 + t + 1];
        let (r0, r1, r2, r3) = (row(0), row(1), row(2), row(3));
        let mut s = [-0.0f64; 4];
        for (j, &bj) in b[..i0].iter().enumerate() {
            s[0] += r0[j] * bj;
            s[1] += r1[j] * bj;
            s[2] += r2[j] * bj;
            s[3] += r3[j] * bj;
        }
        let z0 = (b[i0] - s[0]) * inv[i0];
        s[1] += r1[i0] * z0;
        s[2] += r2[i0] * z0;
        s[3] += r3[i0] * z0;
        let z1 = (b[i0 + 1] - s[1]) * inv[i0 + 1];
        s[2] += r2[i0 + 1] * z1;
        s[3] += r3[i0 + 1] * z1;
        let z2 = (b[i0 + 2] - s[2]) * inv[i0 + 2];
        s[3] += r3[i0 + 2] * z2;
        let z3 = (b[i0 + 3] - s[3]) * inv[i0 + 3];
        b[i0..i0 + 4].copy_from_slice(&[z0, z1, z2, z3]);
        i0 += 4;
    }
    for i in i0..k {
        let row = &l[i * cap..i * cap + i + 1];
        let s: f64 = row[..i].iter().zip(&b[..i]).map(|(l, b)| l * b).sum();
        b[i] = (b[i] - s) * inv[i];
    }
}

/// Solves Lᵀ z = b in place for the Gram factor, by rows of L (contiguous): once z_i is known
/// it is removed from every earlier entry.
///
/// Rows go four at a time from the last: the four z are solved within their own triangle,
/// then removed from the earlier entries in one loop, each entry losing the four terms in
/// the order one row at a time removes them (the same bits; one loop exit per four rows, as
/// in [`lower_solve`]).
pub(super) fn upper_solve(l: &[f64], cap: usize, b: &mut [f64], inv: &mut Vec<f64>) {
    let mut end = b.len();
    reciprocals(l, cap, end, inv);
    while end >= 4 {
        let i0 = end - 4;
        let row = |t: usize| &l[(i0 + t) * cap..(i0 + t) * cap + i0 + t + 1];
        let (r0, r1, r2, r3) = (row(0), row(1), row(2), row(3));
        let z3 = b[i0 + 3] * inv[i0 + 3];
        b[i0 + 2] -= r3[i0 + 2] * z3;
        b[i0 + 1] -= r3[i0 + 1] * z3;
        b[i0] -= r3[i0] * z3;
        let z2 = b[i0 + 2] * inv[i0 + 2];
        b[i0 + 1] -= r2[i0 + 1] * z2;
        b[i0] -= r2[i0] * z2;
        let z1 = b[i0 + 1] * inv[i0 + 1];
        b[i0] -= r1[i0] * z1;
        let z0 = b[i0] * inv[i0];
        b[i0..i0 + 4].copy_from_slice(&[z0, z1, z2, z3]);
        for (j, bj) in b[..i0].iter_mut().enumerate() {
            *bj = *bj - r3[j] * z3 - r2[j] * z2 - r1[j] * z1 - r0[j] * z0;
        }
        end = i0;
    }
    for i in (0..end).rev() {
        let row = &l[i * cap..i * cap + i + 1];
        let zi = b[i] * inv[i];
        b[i] = zi;
        for (bj, lij) in b[..i].iter_mut().zip(&row[..i]) {
            *bj -= lij * zi;
        }
    }
}

/// Solves L z = b in place (z keeps b's leading zeros, which are skipped: box rows and
/// one-axis rows start with many). `start[i]` is the first nonzero column of L's row i
/// ([`row_starts`]); the zeros before it are skipped too (the planner's H is block diagonal
/// over the axes when its terms are isotropic, so two thirds of L's lower triangle are 0).
///
/// An entry whose row of L reaches no nonzero of z so far and whose b is 0 stays 0 and is
/// skipped: a box row's L⁻¹c fills only its own axis's block.
pub(super) fn forward(l: &Mat, start: &[usize], b: &mut [f64]) {
    let n = l.rows;
    let first = b[..n].iter().position(|v| *v != 0.0).unwrap_or(n);
    // The last nonzero entry of z so far.
    let mut last = first;
    for i in first..n {
        let lo = first.max(start[i]);
        if lo > last && b[i] == 0.0 {
            continue;
        }
        let row = &l.data[i * n + lo..i * n + i];
        let s: f64 = row.iter().zip(&b[lo..i]).map(|(l, b)| l * b).sum();
        b[i] = (b[i] - s) / l.data[i * n + i];
        if b[i] != 0.0 {
            last = i;
        }
    }
}

/// [`forward`] on every row of the row-major `rows` (stride `l.rows`): rows in groups of
/// four that start at the same column are solved side by side (four independent chains of
/// the same sums in the same order, so the same bits), the others one by one.
pub(super) fn forward_rows(l: &Mat, start: &[usize], rows: &mut [f64]) {
    let n = l.rows;
    let first = |b: &[f64]| b.iter().position(|v| *v != 0.0).unwrap_or(n);
    let mut groups = rows.chunks_exact_mut(4 * n);
    for g in &mut groups {
        let (a, rest) = g.split_at_mut(n);
        let (b, rest) = rest.split_at_mut(n);
        let (c, d) = rest.split_at_mut(n);
        let f = first(a);
        if [&*b, &*c, &*d].iter().all(|r| first(r) == f) {
            forward4(l, start, [a, b, c, d], f);
        } else {
            for r in [a, b, c, d] {
                forward(l, start, r);
            }
        }
    }
    for r in groups.into_remainder().chunks_exact_mut(n) {
        forward(l, start, r);
    }
}

/// [`forward`] on four rows whose first nonzero entry is at column `first`.
fn forward4(l: &Mat, start: &[usize], rows: [&mut [f64]; 4], first: usize) {
    let n = l.rows;
    let [a, b, c, d] = rows;
    for i in first..n {
        let lo = first.max(start[i]);
        let row = &l.data[i * n + lo..i * n + i];
        let mut s = [-0.0f64; 4];
        for (k, lk) in (lo..i).zip(row) {
            s[0] += lk * a[k];
            s[1] += lk * b[k];
            s[2] += lk * c[k];
            s[3] += lk * d[k];
        }
        let diag = l.data[i * n + i];
        a[i] = (a[i] - s[0]) / diag;
        b[i] = (b[i] - s[1]) / diag;
        c[i] = (c[i] - s[2]) / diag;
        d[i] = (d[i] - s[3]) / diag;
    }
}

/// The first nonzero column of each row of the lower-triangular `l`, into `start`.
pub(super) fn row_starts(l: &Mat, start: &mut Vec<usize>) {
    let n = l.rows;
    start.clear();
    start.extend((0..n).map(|i| (0..i).find(|&k| l.data[i * n + k] != 0.0).unwrap_or(i)));
}

/// Solves Lᵀ z = b in place.
pub(super) fn backward(l: &Mat, b: &mut [f64]) {
    let n = l.rows;
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l.data[k * n + i] * b[k];
        }
        b[i] = s / l.data[i * n + i];
    }
}

#[cfg(test)]
mod tests {
    use super::super::ActiveSet;
    use super::{forward, forward_rows, lower_solve, row_starts, upper_solve};
    use crate::mpc::dense::{Mat, same_bits_but_zero_signs};

    /// The bit patterns of `v`, for comparisons to the bit.
    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// A lower-triangular n×n factor with random entries where `keep(i, k)` (k < i) and a
    /// diagonal in [1, 2).
    fn factor(
        n: usize,
        keep: impl Fn(usize, usize) -> bool,
        next: &mut impl FnMut() -> f64,
    ) -> Mat {
        let mut l = Mat::zeros(n, n);
        for i in 0..n {
            for k in 0..i {
                if keep(i, k) {
                    l[(i, k)] = next();
                }
            }
            l[(i, i)] = 1.0 + next().abs();
        }
        l
    }

    #[test]
    fn skipping_zero_blocks_gives_the_plain_solve() {
        let mut next = super::super::test_numbers(0x51_7cc1_b727_220a);
        let n = 15;
        // Block diagonal over three axes, as the planner's H factor is.
        let l = factor(n, |i, k| i / 5 == k / 5, &mut next);
        let mut start = Vec::new();
        row_starts(&l, &mut start);
        for r in 0..40 {
            // One nonzero (a box row), one axis's block, or every entry.
            let b: Vec<f64> = (0..n)
                .map(|k| match r % 3 {
                    0 if k == r % n => next(),
                    1 if k / 5 == (r / 3) % 3 => next(),
                    2 => next(),
                    _ => 0.0,
                })
                .collect();
            let mut plain = b.clone();
            for i in 0..n {
                let s: f64 = (0..i).map(|k| l[(i, k)] * plain[k]).sum();
                plain[i] = (plain[i] - s) / l[(i, i)];
            }
            let mut fast = b.clone();
            forward(&l, &start, &mut fast);
            assert!(
                same_bits_but_zero_signs(&fast, &plain),
                "row {r}: {fast:?} vs {plain:?}"
            );
        }
    }

    #[test]
    fn rows_four_at_a_time_give_the_bits_of_one_at_a_time() {
        let mut next = super::super::test_numbers(0x2545_f491_4f6c_dd1d);
        let n = 15;
        // Zero blocks, as H's factor has over the axes.
        let l = factor(n, |i, k| (i / 5 == k / 5) || i % 3 == 0, &mut next);
        let mut start = Vec::new();
        row_starts(&l, &mut start);
        // 23 rows: runs that start at column 0 and rows with leading zeros mixed in.
        let mut rows: Vec<f64> = Vec::new();
        for r in 0..23 {
            let lead = if r % 5 == 4 { r % n } else { 0 };
            rows.extend((0..n).map(|k| if k < lead { 0.0 } else { next() }));
        }
        let mut one = rows.clone();
        for r in one.chunks_exact_mut(n) {
            forward(&l, &start, r);
        }
        forward_rows(&l, &start, &mut rows);
        assert_eq!(bits(&rows), bits(&one));
    }

    #[test]
    fn gram_solves_four_rows_at_a_time_give_the_plain_bits() {
        // The plain solves multiply by each diagonal entry's reciprocal, as the fast ones do.
        let mut next = super::super::test_numbers(0x9b05_688c_2b3e_6c1f);
        let cap = 19;
        for k in 0..=cap {
            // The factor's rows in a buffer of stride `cap`, stale numbers past the diagonal.
            let l: Vec<f64> = (0..cap * cap)
                .map(|e| match (e / cap, e % cap) {
                    (i, j) if j == i => 1.0 + next().abs(),
                    _ => next() * 10.0,
                })
                .collect();
            let b: Vec<f64> = (0..k).map(|_| next()).collect();
            let mut plain = b.clone();
            for i in 0..k {
                let s: f64 = (0..i).map(|j| l[i * cap + j] * plain[j]).sum();
                plain[i] = (plain[i] - s) * (1.0 / l[i * cap + i]);
            }
            let (mut fast, mut inv) = (b.clone(), Vec::new());
            lower_solve(&l, cap, &mut fast, &mut inv);
            assert_eq!(bits(&fast), bits(&plain), "lower, k = {k}");
            let mut plain = b.clone();
            for i in (0..k).rev() {
                let zi = plain[i] * (1.0 / l[i * cap + i]);
                plain[i] = zi;
                for j in 0..i {
                    plain[j] -= l[i * cap + j] * zi;
                }
            }
            let mut fast = b;
            upper_solve(&l, cap, &mut fast, &mut inv);
            assert_eq!(bits(&fast), bits(&plain), "upper, k = {k}");
        }
    }

    #[test]
    fn a_drop_rotates_the_entering_rows_factor_row_into_the_fresh_one() {
        let mut next = super::super::test_numbers(0x3c6e_f372_fe94_f82b);
        let n = 9;
        let mut h = Mat::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                h[(i, j)] = 0.3 * next();
            }
        }
        let mut h = h.t().mul(&h);
        for i in 0..n {
            h[(i, i)] += 1.0;
        }
        let q: Vec<f64> = (0..n).map(|_| next()).collect();
        let (mut checked, k) = (0, 7);
        for drop in 0..k {
            let mut s = ActiveSet::default();
            s.reset(&h, &q).unwrap();
            for _ in 0..=k {
                let c: Vec<f64> = (0..n).map(|_| next()).collect();
                s.push_hard(&c, 1.0);
            }
            s.finish_rows();
            s.pricing.start(s.rows());
            for p in 0..k {
                let zz = s.project(p);
                s.append(p, zz, 0.0);
            }
            // Row k enters; row `drop` of A leaves on the way.
            let _ = s.project(k);
            assert!(s.drop_active_rotating(drop, true));
            let (rotated, zz_rotated) = (s.w.clone(), s.projected_norm(k));
            let zz = s.project(k);
            assert_eq!(rotated.len(), s.w.len());
            for (a, b) in rotated.iter().zip(&s.w) {
                assert!(
                    (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                    "drop {drop}: {a} vs {b}"
                );
            }
            assert!(
                (zz - zz_rotated).abs() <= 1e-12,
                "drop {drop}: {zz} vs {zz_rotated}"
            );
            checked += 1;
        }
        assert_eq!(checked, k);
    }
}
