//! The float64 block kernel behind `tirefriction.savgol`: the Savitzky–Golay smoothing
//! weights as a symmetric FIR folded at its centre, run with AVX-512 or AVX2 + FMA when the
//! CPU has them (detected at run time), with NEON on aarch64, or as plain scalar code.
//!
//! Every kernel computes each output with the same operations in the same order,
//! `acc = h_c·x_c`, then `acc = fma(e_k, x_k + x_{W−1−k}, acc)` for the tap pairs from the
//! window's ends inward, so all kernels are bit-identical: the vector kernels only compute
//! one output per lane, which reassociates nothing. Their speed comes from register
//! blocking: a block of outputs stays in registers across all taps (each output is stored
//! once, never reloaded), and the block holds enough independent FMA chains to hide the FMA
//! latency. scipy's `correlate1d` runs one output at a time with one chained sum, which is
//! what bounds it.
//!
//! No threads: a numpy-style function is expected to run on the caller's thread, and the
//! GIL is released meanwhile so a caller can run several arrays in parallel if it wants to.
// Runtime CPU dispatch: calling a `#[target_feature]` function is `unsafe`; each call site
// is guarded by the matching `is_x86_feature_detected!`.
#![allow(unsafe_code)]

/// A kernel that computes [`SymmetricFir::apply`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// One output at a time, portable; the reference the others are checked against.
    Scalar,
    /// 32 outputs per block in AVX2 registers with FMA (x86-64).
    Avx2,
    /// 128 outputs per block in AVX-512 registers (x86-64).
    Avx512,
    /// 32 outputs per block in NEON registers (aarch64, where NEON and FMA are baseline).
    Neon,
}

impl Kernel {
    /// Every kernel, fastest first.
    pub const ALL: [Kernel; 4] = [Kernel::Avx512, Kernel::Avx2, Kernel::Neon, Kernel::Scalar];

    /// Name as the Python layer spells it.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Scalar => "scalar",
            Kernel::Avx2 => "avx2",
            Kernel::Avx512 => "avx512",
            Kernel::Neon => "neon",
        }
    }

    /// True when this CPU can run the kernel.
    pub fn available(self) -> bool {
        match self {
            Kernel::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => {
                is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "aarch64")]
            Kernel::Neon => true,
            #[allow(unreachable_patterns)]
            _ => false,
        }
    }

    /// The fastest kernel this CPU can run.
    pub fn best() -> Kernel {
        Self::ALL
            .into_iter()
            .find(|k| k.available())
            .unwrap_or(Kernel::Scalar)
    }
}

/// A symmetric FIR of odd length `W`: centre weight `h_c` and pair weights `e_k`, where
/// `e_k` multiplies `x_k + x_{W−1−k}` (k < W/2, outermost pair first).
#[derive(Debug, Clone)]
pub struct SymmetricFir {
    centre: f64,
    pairs: Vec<f64>,
}

impl SymmetricFir {
    /// From odd-length weights in dot order. Savitzky–Golay smoothing weights are symmetric
    /// up to the last bit of their fit; each pair weight is the mean of its two entries.
    pub fn from_symmetric(h: &[f64]) -> Self {
        debug_assert!(h.len() % 2 == 1, "an odd window");
        let w = h.len();
        let c = w / 2;
        Self {
            centre: h[c],
            pairs: (0..c).map(|k| 0.5 * (h[k] + h[w - 1 - k])).collect(),
        }
    }

    /// Window length, samples.
    pub fn window(&self) -> usize {
        2 * self.pairs.len() + 1
    }

    /// Appends the valid part of the filtered `x` to `y`: output `i` is centred on
    /// `x[i + W/2]`, `x.len() − W + 1` outputs (none when `x` is shorter than the window).
    /// `kernel` must be [`available`](Kernel::available); an unavailable one falls back to
    /// [`Kernel::Scalar`], which gives the same bits.
    pub fn apply(&self, kernel: Kernel, x: &[f64], y: &mut Vec<f64>) {
        let n = (x.len() + 1).saturating_sub(self.window());
        y.reserve(n);
        if n == 0 {
            return;
        }
        match kernel {
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 if kernel.available() => {
                // SAFETY: avx512f and fma were detected on this CPU just above.
                unsafe { blocked_avx512(self, x, n, y) }
            }
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 if kernel.available() => {
                // SAFETY: avx2 and fma were detected on this CPU just above.
                unsafe { blocked_avx2(self, x, n, y) }
            }
            #[cfg(target_arch = "aarch64")]
            Kernel::Neon => blocked::<32>(self, x, n, y),
            _ => (0..n).for_each(|i| y.push(self.one(&x[i..]))),
        }
    }

    /// One output from the window starting at `x[0]` (`x` holds at least `W` samples).
    #[inline(always)]
    fn one(&self, x: &[f64]) -> f64 {
        let w = self.window();
        let mut acc = self.centre * x[w / 2];
        for (k, &e) in self.pairs.iter().enumerate() {
            acc = e.mul_add(x[k] + x[w - 1 - k], acc);
        }
        acc
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn blocked_avx2(fir: &SymmetricFir, x: &[f64], n: usize, y: &mut Vec<f64>) {
    // 16 ymm registers: 32 outputs are 8 accumulators, which leaves registers for the
    // operands; measured faster than 16 (too few FMA chains) and 64 (spills).
    blocked::<32>(fir, x, n, y);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn blocked_avx512(fir: &SymmetricFir, x: &[f64], n: usize, y: &mut Vec<f64>) {
    // 32 zmm registers: 128 outputs are 16 accumulators; measured faster than 64 and 256.
    blocked::<128>(fir, x, n, y);
}

/// `n` outputs, `B` at a time held in one accumulator array across every tap, the last
/// `n mod B` one at a time; the same operations per output as [`SymmetricFir::one`].
#[inline(always)]
fn blocked<const B: usize>(fir: &SymmetricFir, x: &[f64], n: usize, y: &mut Vec<f64>) {
    let w = fir.window();
    let c = w / 2;
    let mut i = 0;
    while i + B <= n {
        let mut acc = [0.0f64; B];
        let xc = &x[i + c..i + c + B];
        for (a, &v) in acc.iter_mut().zip(xc) {
            *a = fir.centre * v;
        }
        for (k, &e) in fir.pairs.iter().enumerate() {
            let lo = &x[i + k..i + k + B];
            let hi = &x[i + w - 1 - k..i + w - 1 - k + B];
            for ((a, &l), &h) in acc.iter_mut().zip(lo).zip(hi) {
                *a = e.mul_add(l + h, *a);
            }
        }
        y.extend_from_slice(&acc);
        i += B;
    }
    for i in i..n {
        y.push(fir.one(&x[i..]));
    }
}
