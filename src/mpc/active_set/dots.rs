//! Inner products of several rows with one vector at once. A dot product summed in order is
//! a chain of dependent additions, so one row at a time waits on the adder's latency at every
//! term; four rows side by side are four independent chains the processor overlaps. Each
//! row's sum is formed exactly as `a.iter().zip(y).map(|(a, y)| a * y).sum()` forms it (from
//! −0.0, term by term in order), so the results are the same to the bit.

/// ⟨aᵢ, y⟩ for four rows of `y.len()` entries each.
#[inline]
pub(super) fn dot4(a: [&[f64]; 4], y: &[f64]) -> [f64; 4] {
    let n = y.len();
    let (a0, a1, a2, a3) = (&a[0][..n], &a[1][..n], &a[2][..n], &a[3][..n]);
    let mut s = [-0.0f64; 4];
    for k in 0..n {
        let yk = y[k];
        s[0] += a0[k] * yk;
        s[1] += a1[k] * yk;
        s[2] += a2[k] * yk;
        s[3] += a3[k] * yk;
    }
    s
}

/// ⟨aᵢ, y⟩ for each row index in `rows` of the row-major `a` (stride `y.len()`), into `out`.
pub(super) fn dots(a: &[f64], rows: &[usize], y: &[f64], out: &mut Vec<f64>) {
    let n = y.len();
    let row = |i: usize| &a[i * n..(i + 1) * n];
    out.clear();
    let mut chunks = rows.chunks_exact(4);
    for c in &mut chunks {
        out.extend(dot4([row(c[0]), row(c[1]), row(c[2]), row(c[3])], y));
    }
    for &i in chunks.remainder() {
        out.push(row(i).iter().zip(y).map(|(a, y)| a * y).sum());
    }
}

/// ⟨aᵢ, y⟩ for the first `count` rows of the row-major `a` (stride `y.len()`), into `out`.
pub(super) fn dots_first(a: &[f64], count: usize, y: &[f64], out: &mut Vec<f64>) {
    let n = y.len();
    out.clear();
    let mut rows = a[..count * n].chunks_exact(n);
    while rows.len() >= 4 {
        let mut next = || rows.next().expect("four left");
        out.extend(dot4([next(), next(), next(), next()], y));
    }
    out.extend(rows.map(|r| r.iter().zip(y).map(|(a, y)| a * y).sum::<f64>()));
}

/// ‖aᵢ‖² for the first `count` rows of the row-major `a` (stride `n`), into `out`, four rows
/// at a time; each formed as `a.iter().map(|v| v * v).sum()` forms it.
pub(super) fn squares_first(a: &[f64], count: usize, n: usize, out: &mut Vec<f64>) {
    out.clear();
    let mut rows = a[..count * n].chunks_exact(n);
    while rows.len() >= 4 {
        let mut next = || rows.next().expect("four left");
        let (a0, a1, a2, a3) = (next(), next(), next(), next());
        let mut s = [-0.0f64; 4];
        for k in 0..n {
            s[0] += a0[k] * a0[k];
            s[1] += a1[k] * a1[k];
            s[2] += a2[k] * a2[k];
            s[3] += a3[k] * a3[k];
        }
        out.extend(s);
    }
    out.extend(rows.map(|r| r.iter().map(|v| v * v).sum::<f64>()));
}

#[cfg(test)]
mod tests {
    use super::{dots, dots_first, squares_first};

    #[test]
    fn squares_four_rows_at_a_time_give_the_plain_bits() {
        let mut next = super::super::test_numbers(0x2545_f491_4f6c_dd1d);
        for n in [1, 3, 15, 16] {
            for count in [0, 1, 3, 4, 5, 23] {
                let a: Vec<f64> = (0..count * n).map(|_| next() * 1e3).collect();
                let mut out = Vec::new();
                squares_first(&a, count, n, &mut out);
                let plain: Vec<u64> = a
                    .chunks_exact(n)
                    .map(|r| r.iter().map(|v| v * v).sum::<f64>().to_bits())
                    .collect();
                let got: Vec<u64> = out.iter().map(|v| v.to_bits()).collect();
                assert_eq!(got, plain, "n {n}, count {count}");
            }
        }
    }

    #[test]
    fn same_bits_as_one_row_at_a_time() {
        let mut next = super::super::test_numbers(0x9e37_79b9_7f4a_7c15);
        for n in [1, 3, 15, 16] {
            let a: Vec<f64> = (0..23 * n).map(|_| next() * 1e3).collect();
            let y: Vec<f64> = (0..n).map(|_| next()).collect();
            let rows: Vec<usize> = (0..23).rev().chain([4, 4, 0]).collect();
            let mut out = Vec::new();
            dots(&a, &rows, &y, &mut out);
            let one = |i: usize| -> f64 {
                a[i * n..(i + 1) * n]
                    .iter()
                    .zip(&y)
                    .map(|(a, y)| a * y)
                    .sum()
            };
            for (&i, v) in rows.iter().zip(&out) {
                assert_eq!(v.to_bits(), one(i).to_bits(), "n {n} row {i}");
            }
            for count in [0, 3, 4, 9, 23] {
                dots_first(&a, count, &y, &mut out);
                assert_eq!(out.len(), count);
                for (i, v) in out.iter().enumerate() {
                    assert_eq!(v.to_bits(), one(i).to_bits(), "n {n} first {count} row {i}");
                }
            }
        }
    }
}
