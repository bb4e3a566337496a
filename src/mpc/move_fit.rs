//! Whether an axis loop's unconstrained moves `−G e` all lie in a box, four moves at a time
//! on x86-64 CPUs with AVX2. Each move is the sum [`super::axis::AxisMpc::unconstrained_moves`]
//! forms, of the same products in the same order (no fused multiply-add), so the verdict is
//! the one a check of that sequence gives (tested).

use super::dense::Mat;

/// `G`'s three columns, each padded to a multiple of four moves with copies of its last
/// entry (a copy of the last move changes no verdict).
#[derive(Debug, Clone, Default)]
pub struct GainColumns {
    /// Moves N.
    n: usize,
    /// Padded length (a multiple of 4).
    padded: usize,
    /// Column 0, then 1, then 2, each `padded` long.
    cols: Vec<f64>,
}

impl GainColumns {
    /// The columns of an N×3 gain sequence.
    pub fn new(g: &Mat) -> Self {
        let n = g.rows;
        let padded = n.div_ceil(4) * 4;
        let cols = (0..3)
            .flat_map(|c| (0..padded).map(move |r| g[(r.min(n.saturating_sub(1)), c)]))
            .collect();
        Self { n, padded, cols }
    }

    /// Whether every move `(−G e)ₖ` lies in `[lo, hi]` (a NaN does not; no moves do).
    pub fn all_within(&self, e: [f64; 3], lo: f64, hi: f64) -> bool {
        if self.n == 0 {
            return true;
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            #[expect(unsafe_code, reason = "enters the AVX2 check once the CPU is checked")]
            return unsafe { batched::all_within(self, e, lo, hi) };
        }
        self.all_within_one_by_one(e, lo, hi)
    }

    /// [`GainColumns::all_within`] one move at a time (CPUs without AVX2).
    fn all_within_one_by_one(&self, e: [f64; 3], lo: f64, hi: f64) -> bool {
        let (c0, rest) = self.cols.split_at(self.padded);
        let (c1, c2) = rest.split_at(self.padded);
        (0..self.n).all(|k| {
            let m = -move_sum(c0[k], c1[k], c2[k], e);
            m >= lo && m <= hi
        })
    }
}

/// The sum `unconstrained_moves` forms for one move, before its sign flips.
#[inline(always)]
fn move_sum(a: f64, b: f64, c: f64, e: [f64; 3]) -> f64 {
    [a * e[0], b * e[1], c * e[2]].into_iter().sum()
}

#[cfg(target_arch = "x86_64")]
mod batched {
    use super::super::lanes::{F64x4, Lane};
    use super::GainColumns;

    /// Four moves at a time: the same left-to-right sum from the same start as
    /// [`super::move_sum`], its sign flipped exactly (× −1).
    #[target_feature(enable = "avx2")]
    pub fn all_within(g: &GainColumns, e: [f64; 3], lo: f64, hi: f64) -> bool {
        let start = F64x4::splat(std::iter::empty::<f64>().sum::<f64>());
        let (e0, e1, e2) = (F64x4::splat(e[0]), F64x4::splat(e[1]), F64x4::splat(e[2]));
        let (lo, hi, minus) = (F64x4::splat(lo), F64x4::splat(hi), F64x4::splat(-1.0));
        let (c0, rest) = g.cols.split_at(g.padded);
        let (c1, c2) = rest.split_at(g.padded);
        let lanes = |c: &[f64]| F64x4::load(c.try_into().expect("four entries"));
        let mut fits = true;
        for ((a, b), c) in c0
            .chunks_exact(4)
            .zip(c1.chunks_exact(4))
            .zip(c2.chunks_exact(4))
        {
            let s = ((start + lanes(a) * e0) + lanes(b) * e1) + lanes(c) * e2;
            fits &= (s * minus).all_within(lo, hi);
        }
        fits
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_verdict_is_the_check_of_the_moves_for_every_horizon() {
        let mut r = crate::mpc::test_numbers::Lcg(7);
        let mut next = move || r.next();
        for n in 1..=11 {
            let mut g = Mat::zeros(n, 3);
            for v in g.data.iter_mut() {
                *v = next() * 3.0;
            }
            let cols = GainColumns::new(&g);
            let es = [
                [next(), next(), next()],
                [0.0, -0.0, 0.0],
                [f64::NAN, 0.0, 1.0],
            ];
            for e in es {
                let mut moves = vec![0.0; n];
                for (k, m) in moves.iter_mut().enumerate() {
                    *m = -[g[(k, 0)] * e[0], g[(k, 1)] * e[1], g[(k, 2)] * e[2]]
                        .into_iter()
                        .sum::<f64>();
                }
                let mut bounds = vec![(-1.0, 1.0), (-0.0, 0.0), (-10.0, 10.0)];
                // Bounds at the largest and smallest move, and just inside them.
                let (lo, hi) = moves
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(a, b), m| (a.min(*m), b.max(*m)));
                bounds.extend([(lo, hi), (lo.next_up(), hi), (lo, hi.next_down())]);
                for (lo, hi) in bounds {
                    let want = moves.iter().all(|m| *m >= lo && *m <= hi);
                    assert_eq!(
                        cols.all_within(e, lo, hi),
                        want,
                        "N {n}, e {e:?}, [{lo}, {hi}]"
                    );
                    assert_eq!(cols.all_within_one_by_one(e, lo, hi), want, "N {n}");
                }
            }
        }
        assert!(GainColumns::new(&Mat::zeros(0, 3)).all_within([1.0; 3], 1.0, -1.0));
    }
}
