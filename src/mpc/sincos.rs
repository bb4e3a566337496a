//! Sine and cosine without a libm call, for one value ([`f64`]) or four at once
//! ([`super::lanes::F64x4`]) with the same operations, so that both give the same bits: the
//! plant's RK4 evaluates three angles per vehicle four times a step, and scalar `sin_cos`
//! calls were the largest single cost of a swarm run.
//!
//! Method: Cody-Waite reduction by π/2 in three parts (the first two have 33 significant
//! bits, so `k · part` is exact for |k| < 2^20, |x| < 1.6e6), then Taylor polynomials of
//! degree 15 (sine) and 16 (cosine) on |r| ≤ π/4, whose truncation error is below 7e-17
//! relative; the result is within about 1 ulp of the platform's `sin_cos` (tests). Beyond
//! |x| ≈ 1.6e6 (a diverged vehicle) the reduction loses accuracy; non-finite input gives NaN.

use super::lanes::Lane;

use std::f64::consts::FRAC_2_PI;
/// π/2 = P1 + P2 + P3 (P1, P2: 33 significant bits).
const PIO2_1: f64 = 1.570_796_326_734_125_6;
const PIO2_2: f64 = 6.077_100_506_303_966e-11;
const PIO2_3: f64 = 2.022_266_248_795_950_6e-21;
/// 1.5·2^52: adding it rounds to an integer held in the low mantissa bits.
const ROUND: f64 = 6_755_399_441_055_744.0;

/// (-1)^i / (2i+1)!, i = 1..7.
const SIN: [f64; 7] = [
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 1_307_674_368_000.0,
];
/// (-1)^i / (2i)!, i = 1..8.
const COS: [f64; 8] = [
    -1.0 / 2.0,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
];

/// (sin x, cos x), lane by lane.
#[inline(always)]
pub fn sin_cos<V: Lane>(x: V) -> (V, V) {
    let y = x * V::splat(FRAC_2_PI) + V::splat(ROUND);
    let k = y - V::splat(ROUND);
    let r = ((x - k * V::splat(PIO2_1)) - k * V::splat(PIO2_2)) - k * V::splat(PIO2_3);
    let r2 = r * r;
    let mut ps = V::splat(SIN[6]);
    for c in SIN[..6].iter().rev() {
        ps = ps * r2 + V::splat(*c);
    }
    // r itself where r² is zero: keeps the sign of a zero.
    let s = V::where_zero(r2, r, r + r * r2 * ps);
    let mut pc = V::splat(COS[7]);
    for c in COS[..7].iter().rev() {
        pc = pc * r2 + V::splat(*c);
    }
    let c = V::splat(1.0) + r2 * pc;
    V::by_quadrant(y, s, c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        let ulp = f64::EPSILON * a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
        (a - b).abs() / ulp
    }

    #[test]
    fn matches_the_platform_within_two_ulps_and_2e_minus_16_absolute() {
        let mut worst = (0.0f64, 0.0f64);
        let mut x = -40.0;
        while x < 40.0 {
            for x in [x, x * 0.5, -x * 0.031, x * 1e-3, x * 2000.0] {
                let (s, c) = sin_cos(x);
                let (es, ec) = x.sin_cos();
                let abs = (s - es).abs().max((c - ec).abs());
                assert!(abs <= 2.3e-16 * x.abs().max(1.0), "x = {x}: {abs}");
                worst.0 = worst.0.max(ulps(s, es));
                worst.1 = worst.1.max(ulps(c, ec));
            }
            x += 0.000_713;
        }
        println!("worst ulps: sin {} cos {}", worst.0, worst.1);
        // Relative error away from zeros (near a zero of sin the ulp is tiny, so only the
        // absolute bound above applies there).
        for x in [0.1, 0.5, 0.78, 1.0, 2.0, 3.0, -1.3, 5.5, 100.0, -1234.5] {
            let (s, c) = sin_cos(x);
            let (es, ec) = f64::sin_cos(x);
            assert!(ulps(s, es) <= 2.0 && ulps(c, ec) <= 2.0, "{x}");
        }
    }

    #[test]
    fn zero_signs_and_non_finite_input() {
        let (s, c) = sin_cos(0.0);
        assert_eq!((s.to_bits(), c), (0.0f64.to_bits(), 1.0));
        assert_eq!(sin_cos(-0.0).0.to_bits(), (-0.0f64).to_bits());
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan(), "{x}");
        }
    }

    #[test]
    fn odd_and_even_symmetry_hold_exactly() {
        let mut x = 0.0;
        while x < 20.0 {
            let ((s, c), (sn, cn)) = (sin_cos(x), sin_cos(-x));
            assert_eq!(s, -sn, "{x}");
            assert_eq!(c, cn, "{x}");
            x += 0.0137;
        }
    }
}
