//! One value or four at once, with the same IEEE operations: the plant's batched step is
//! written once over [`Lane`] and runs on `f64` (one vehicle) or [`F64x4`] (four vehicles, AVX
//! on x86-64). No fused multiply-add anywhere, so both give the same bits.

use std::ops::{Add, Div, Mul, Sub};

/// A number or a vector of numbers, lane by lane.
pub trait Lane:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// Every lane `x`.
    fn splat(x: f64) -> Self;
    /// `a` where `z` is zero, `b` elsewhere.
    fn where_zero(z: Self, a: Self, b: Self) -> Self;
    /// (sin, cos) from the reduced (s, c) = (sin r, cos r) and the quadrant q held in the low
    /// bits of `y` (x = q·π/2 + r): (s, c), (c, −s), (−s, −c), (−c, s) for q mod 4 = 0..3.
    fn by_quadrant(y: Self, s: Self, c: Self) -> (Self, Self);
}

impl Lane for f64 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }

    #[inline(always)]
    fn where_zero(z: Self, a: Self, b: Self) -> Self {
        if z == 0.0 { a } else { b }
    }

    #[inline(always)]
    fn by_quadrant(y: Self, s: Self, c: Self) -> (Self, Self) {
        let q = y.to_bits();
        let swap = (q & 1).wrapping_neg();
        let (sb, cb) = (s.to_bits(), c.to_bits());
        let sin = ((cb & swap) | (sb & !swap)) ^ ((q & 2) << 62);
        let cos = ((sb & swap) | (cb & !swap)) ^ ((q.wrapping_add(1) & 2) << 62);
        (f64::from_bits(sin), f64::from_bits(cos))
    }
}

#[cfg(target_arch = "x86_64")]
pub use avx::F64x4;

#[cfg(target_arch = "x86_64")]
mod avx {
    //! Four lanes in an AVX register. Only used inside functions compiled with AVX2 (the
    //! caller checks the CPU), where these intrinsics inline to single instructions.
    #![expect(
        unsafe_code,
        reason = "AVX2 intrinsics; every caller has checked the CPU"
    )]

    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Sub};

    use super::Lane;

    /// Four `f64` lanes.
    #[derive(Clone, Copy)]
    pub struct F64x4(__m256d);

    impl F64x4 {
        /// The lanes of `a`.
        #[inline(always)]
        pub fn load(a: &[f64; 4]) -> Self {
            // SAFETY: callers run with AVX2 (see the module's note); `a` has four values.
            unsafe { Self(_mm256_loadu_pd(a.as_ptr())) }
        }

        /// The lanes as an array.
        #[inline(always)]
        pub fn store(self) -> [f64; 4] {
            let mut a = [0.0; 4];
            // SAFETY: as for `load`.
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }

        /// Whether every lane lies in `[lo, hi]` lane by lane (a NaN does not).
        #[inline(always)]
        pub fn all_within(self, lo: Self, hi: Self) -> bool {
            // SAFETY: as for `load`.
            unsafe {
                let ge = _mm256_cmp_pd::<_CMP_GE_OQ>(self.0, lo.0);
                let le = _mm256_cmp_pd::<_CMP_LE_OQ>(self.0, hi.0);
                _mm256_movemask_pd(_mm256_and_pd(ge, le)) == 0b1111
            }
        }
    }

    macro_rules! binary {
        ($trait:ident, $f:ident, $op:ident) => {
            impl $trait for F64x4 {
                type Output = Self;
                #[inline(always)]
                fn $f(self, o: Self) -> Self {
                    // SAFETY: as for `load`.
                    unsafe { Self($op(self.0, o.0)) }
                }
            }
        };
    }
    binary!(Add, add, _mm256_add_pd);
    binary!(Sub, sub, _mm256_sub_pd);
    binary!(Mul, mul, _mm256_mul_pd);
    binary!(Div, div, _mm256_div_pd);

    impl Lane for F64x4 {
        #[inline(always)]
        fn splat(x: f64) -> Self {
            // SAFETY: as for `load`.
            unsafe { Self(_mm256_set1_pd(x)) }
        }

        #[inline(always)]
        fn where_zero(z: Self, a: Self, b: Self) -> Self {
            // SAFETY: as for `load`.
            unsafe {
                let zero = _mm256_cmp_pd::<_CMP_EQ_OQ>(z.0, _mm256_setzero_pd());
                Self(_mm256_blendv_pd(b.0, a.0, zero))
            }
        }

        #[inline(always)]
        fn by_quadrant(y: Self, s: Self, c: Self) -> (Self, Self) {
            // SAFETY: as for `load`.
            unsafe {
                let q = _mm256_castpd_si256(y.0);
                let one = _mm256_set1_epi64x(1);
                let two = _mm256_set1_epi64x(2);
                let swap = _mm256_sub_epi64(_mm256_setzero_si256(), _mm256_and_si256(q, one));
                let (sb, cb) = (_mm256_castpd_si256(s.0), _mm256_castpd_si256(c.0));
                let sin_sign = _mm256_slli_epi64::<62>(_mm256_and_si256(q, two));
                let cos_sign =
                    _mm256_slli_epi64::<62>(_mm256_and_si256(_mm256_add_epi64(q, one), two));
                // swap ? c : s, and swap ? s : c.
                let sc = _mm256_or_si256(_mm256_and_si256(cb, swap), _mm256_andnot_si256(swap, sb));
                let cs = _mm256_or_si256(_mm256_and_si256(sb, swap), _mm256_andnot_si256(swap, cb));
                let sin = _mm256_xor_si256(sc, sin_sign);
                let cos = _mm256_xor_si256(cs, cos_sign);
                (
                    Self(_mm256_castsi256_pd(sin)),
                    Self(_mm256_castsi256_pd(cos)),
                )
            }
        }
    }
}
