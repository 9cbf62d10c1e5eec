//! The one numeric trait the float paths are generic over (`f32`, `f64`).
//!
//! A tiny sealed trait instead of a `num-traits` dependency: the filters need only field
//! arithmetic, comparisons and lossless-enough conversion from the `f64` in which every
//! coefficient is computed.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// A floating-point sample type: implemented for `f32` and `f64` only.
pub trait Real:
    sealed::Sealed
    + Copy
    + Default
    + Debug
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + 'static
{
    /// Additive identity.
    const ZERO: Self;
    /// Multiplicative identity.
    const ONE: Self;
    /// Converts from `f64` (rounding to nearest for `f32`).
    fn from_f64(x: f64) -> Self;
    /// Converts to `f64` (exact).
    fn to_f64(self) -> f64;
    /// True unless NaN or ±∞.
    fn is_finite(self) -> bool;
}

macro_rules! impl_real {
    ($t:ty) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            #[inline(always)]
            fn from_f64(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
        }
    };
}
impl_real!(f32);
impl_real!(f64);

/// Dot product written with eight independent accumulators.
///
/// Floating-point addition is not associative, so a plain `fold` forces LLVM to keep one
/// serial chain; eight lanes let it use SIMD registers (4×f64 or 8×f32 per AVX register)
/// while staying deterministic (the summation order is fixed by this code, not by the CPU).
#[inline]
pub fn dot<T: Real>(a: &[T], b: &[T]) -> T {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [T::ZERO; 8];
    let mut ca = a.chunks_exact(8);
    let mut cb = b.chunks_exact(8);
    for (xa, xb) in (&mut ca).zip(&mut cb) {
        for l in 0..8 {
            acc[l] += xa[l] * xb[l];
        }
    }
    let mut tail = T::ZERO;
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        tail += *x * *y;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// Outputs [`dot_sliding`] computes side by side: one vector lane each.
pub const SLIDING_LANES: usize = 8;

/// Sliding dot products, bit for bit what [`dot`] gives at every offset:
/// `y[i] = dot(h, &x[i..i + h.len()])` for every `i` whose window lies inside `x`, limited by
/// `y.len()`. Returns the number of outputs written (0 when `x` is shorter than `h`).
///
/// [`dot`] runs one dependent chain of additions per lane, so one output waits on the
/// latency of its additions. Here [`SLIDING_LANES`] neighbouring outputs share each
/// coefficient: output `i + o` sits in vector lane `o` and does exactly the scalar operations
/// [`dot`] does for it, in the same order (the same eight partial sums, the same tail, the
/// same final tree), so nothing is reassociated and the chains of the outputs overlap.
///
/// Runs with AVX2 where the CPU has it ([`isa`](crate::isa)): wider lanes, the same results
/// bit for bit.
#[inline]
pub fn dot_sliding<T: Real>(h: &[T], x: &[T], y: &mut [T]) -> usize {
    crate::isa::dot_sliding(h, x, y)
}

/// The body of [`dot_sliding`], inlined into each instruction set's copy.
#[inline(always)]
pub(crate) fn dot_sliding_body<T: Real>(h: &[T], x: &[T], y: &mut [T]) -> usize {
    let w = h.len();
    if x.len() < w {
        return 0;
    }
    let n = (x.len() - w + 1).min(y.len());
    let full = w - w % 8;
    const L: usize = SLIDING_LANES;
    let mut i = 0;
    while i + L <= n {
        let xw = &x[i..i + w + L - 1];
        // acc[l][o]: partial sum `l` of output `i + o`, four partial sums at a time (their
        // lanes fill half the vector registers; each one's additions depend on each other,
        // the others' do not, so they overlap), over the taps in groups of eight: sum `l`
        // takes taps l, l + 8, … in that order.
        let mut acc = [[T::ZERO; L]; 8];
        for (half, acc_half) in acc.chunks_exact_mut(4).enumerate() {
            let mut a = [[T::ZERO; L]; 4];
            for (q, hq) in h[..full].chunks_exact(8).enumerate() {
                let xq = &xw[8 * q..8 * q + 8 + L - 1];
                for (s, a_s) in a.iter_mut().enumerate() {
                    let l = 4 * half + s;
                    let c = hq[l];
                    let xs = &xq[l..l + L];
                    for o in 0..L {
                        a_s[o] += c * xs[o];
                    }
                }
            }
            acc_half.copy_from_slice(&a);
        }
        let mut tail = [T::ZERO; L];
        for (k, &c) in h.iter().enumerate().skip(full) {
            let xs = &xw[k..k + L];
            for o in 0..L {
                tail[o] += c * xs[o];
            }
        }
        let out: &mut [T] = &mut y[i..i + L];
        for (o, v) in out.iter_mut().enumerate() {
            *v = ((acc[0][o] + acc[4][o]) + (acc[1][o] + acc[5][o]))
                + ((acc[2][o] + acc[6][o]) + (acc[3][o] + acc[7][o]))
                + tail[o];
        }
        i += L;
    }
    for (k, out) in y[i..n].iter_mut().enumerate() {
        *out = dot(h, &x[i + k..i + k + w]);
    }
    n
}

#[cfg(test)]
pub(crate) mod sliding_tests {
    use super::*;

    /// A deterministic, sign-mixed, wide-range sequence (no RNG dependency in no_std tests).
    pub(crate) fn signal(n: usize, seed: u32) -> [f32; 600] {
        let mut out = [0.0f32; 600];
        let mut s = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
        for v in out.iter_mut().take(n) {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            let u = (s >> 8) as f32 / (1u32 << 24) as f32 - 0.5;
            *v = u * if s & 1 == 0 { 1e3 } else { 1e-2 };
        }
        out
    }

    #[test]
    fn sliding_dots_equal_dot_bit_for_bit_at_every_offset_and_width() {
        let mut y = [0.0f32; 600];
        for w in [1usize, 3, 7, 8, 9, 15, 16, 17, 31, 51, 101, 201] {
            let h = signal(w, w as u32 + 7);
            for len in [w.saturating_sub(1), w, w + 1, w + 7, w + 8, w + 9, 300, 600] {
                let x = signal(len, len as u32);
                let (h, x) = (&h[..w], &x[..len]);
                let n = dot_sliding(h, x, &mut y);
                assert_eq!(n, (len + 1).saturating_sub(w));
                for (i, got) in y[..n].iter().enumerate() {
                    let want = dot(h, &x[i..i + w]);
                    assert_eq!(got.to_bits(), want.to_bits(), "w {w} len {len} i {i}");
                }
            }
        }
    }

    #[test]
    fn sliding_dots_stop_at_the_output_buffer() {
        let h = [0.5f64, 0.25, 0.25];
        let x = [1.0f64, 2.0, 3.0, 4.0, 5.0, 6.0];
        let mut y = [0.0f64; 2];
        assert_eq!(dot_sliding(&h, &x, &mut y), 2);
        assert_eq!(y, [dot(&h, &x[0..3]), dot(&h, &x[1..4])]);
    }
}
