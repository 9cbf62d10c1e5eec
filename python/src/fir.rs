//! The float64 block kernels behind `tirefriction.savgol`, run with AVX-512 or AVX2 + FMA
//! when the CPU has them (detected at run time), with NEON on aarch64, or as plain scalar
//! code. Two forms of the same filter:
//!
//! - **Folded FIR** (any order): `acc = h_c·x_c`, then `acc = fma(e_k, x_k + x_{W−1−k}, acc)`
//!   for the tap pairs from the window's ends inward. A block of outputs stays in registers
//!   across all taps, so each output is stored once and the block holds enough independent
//!   FMA chains to keep the FMA units busy; about 2 floating-point operations per tap.
//! - **Sliding moments** (orders 0–3, whose centre weights are a quadratic `a₀ + a₂k²` in the
//!   tap offset k; windows of [`MOMENT_MIN_WINDOW`] and more, where it is the faster form):
//!   each output is `a₀Σx + a₂Σk²x`, and the window's `Σx`, `Σkx`, `Σk²x` slide one sample at
//!   a time with a few operations, whatever the window. [`MOMENT_LANES`] blocks of
//!   [`MOMENT_BLOCK`] outputs slide side by side in vector lanes; each block starts from its
//!   first window's sums taken directly, so rounding stays at the size of one block's slides
//!   (measured within 1e-11 of the inputs' scale from scipy, tested at 1e-9). A span with a
//!   non-finite or huge sample takes the FIR instead, so NaN and ∞ reach exactly the outputs
//!   whose window holds them, as in scipy.
//! - **Quartic sliding moments** (orders 4 and 5, weights `a₀ + a₂k² + a₄k⁴`; windows of
//!   [`QUARTIC_MIN_WINDOW`] and more): the same with five sums `Σkᵖx`, p = 0..4, in shorter
//!   blocks of [`QUARTIC_BLOCK`] (a first sum's rounding reaches `Σk⁴x` as the fourth power
//!   of the steps), so a block's direct start costs about `W/25` operations per output: 2.0
//!   ns/sample at W = 51 and 3.4 at 255 against the FIR's 3.4 and 16.7 (measured on this
//!   machine, 480 000 samples, `out=`). Measured within 1e-11 of the inputs' scale from
//!   the exact rational weights' result (a random walk, and a signal on a 1e4 offset; W 31
//!   to 255), tested at 1e-9; scipy's own least-squares weights drift from those by up to
//!   1.4e-8 at W = 255.
//!
//! Every kernel runs the same body with the same operations in the same order per output,
//! so all kernels are bit-identical: the vector kernels only put independent outputs (or
//! independent blocks) in different lanes, which reassociates nothing.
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
    /// The weights as an even polynomial in the tap offset k, when the sliding-moment form
    /// applies.
    even: Option<EvenWeights>,
}

/// Savitzky–Golay smoothing weights as an even polynomial in the tap offset k from the
/// window's centre (the odd terms of the fit do not reach the centre value).
#[derive(Debug, Clone, Copy, PartialEq)]
enum EvenWeights {
    /// Orders 0–3: `a₀ + a₂k²`.
    Quadratic { a0: f64, a2: f64 },
    /// Orders 4 and 5: `a₀ + a₂k² + a₄k⁴`.
    Quartic { a0: f64, a2: f64, a4: f64 },
}

/// Outputs per block of the sliding-moment form; [`MOMENT_LANES`] blocks run side by side.
pub const MOMENT_BLOCK: usize = 512;
/// Blocks whose sums slide together: one AVX2 register per sum, so the three sums, the
/// output and the two samples stay in registers (8 lanes spilled and measured slower).
pub const MOMENT_LANES: usize = 4;
/// Samples beyond this magnitude send their span to the FIR (`k²·x` must not overflow).
const MOMENT_LIMIT: f64 = 1e150;
/// Shortest window given to the sliding-moment form. Measured with `_savgol_with_kernel`
/// on 480 000 samples, both forms alternating in one process (thread CPU time, medians of
/// 60 pairs): the moments cost 1.3–1.4 ns/sample at any window, the FIR 1.1 at W = 15,
/// 1.45 at 21, 1.7 at 25 and 2.1 at 31, so the crossover lies near 21.
pub const MOMENT_MIN_WINDOW: usize = 25;
/// Outputs per block of the quartic sliding-moment form. Its slides carry a rounding error
/// of a block's first sums into `M₄` as the fourth power of the steps taken (a Pascal-matrix
/// recurrence), so its blocks are shorter: measured on a random walk, 512 outputs left
/// 2e-8 of the output's scale at W = 31, a fourth power of 4 more than this length.
pub const QUARTIC_BLOCK: usize = 128;
/// Shortest window given to the quartic sliding-moment form (orders 4 and 5: five sums
/// slide instead of three).
pub const QUARTIC_MIN_WINDOW: usize = 31;

impl SymmetricFir {
    /// From odd-length weights in dot order. Savitzky–Golay smoothing weights are symmetric
    /// up to the last bit of their fit; each pair weight is the mean of its two entries.
    fn from_symmetric(h: &[f64]) -> Self {
        debug_assert!(h.len() % 2 == 1, "an odd window");
        let w = h.len();
        let c = w / 2;
        Self {
            centre: h[c],
            pairs: (0..c).map(|k| 0.5 * (h[k] + h[w - 1 - k])).collect(),
            even: None,
        }
    }

    /// The Savitzky–Golay smoothing filter of `window` (odd) and `order`, from its weights
    /// `h` in dot order. Orders up to 3 also get the exact quadratic form of their weights
    /// (Savitzky & Golay's closed form, m = W/2): `a₀ = 3(3m² + 3m − 1)/D`, `a₂ = −15/D`,
    /// D = (2m + 3)(2m + 1)(2m − 1), and `1/W` for orders 0 and 1. Orders 4 and 5 get the
    /// quartic form ([`quartic_weights`]).
    pub fn savgol(h: &[f64], order: usize) -> Self {
        let mut fir = Self::from_symmetric(h);
        let m = (h.len() / 2) as f64;
        fir.even = match order {
            0 | 1 => Some(EvenWeights::Quadratic {
                a0: 1.0 / h.len() as f64,
                a2: 0.0,
            }),
            2 | 3 if h.len() >= 3 => {
                let d = (2.0 * m + 3.0) * (2.0 * m + 1.0) * (2.0 * m - 1.0);
                Some(EvenWeights::Quadratic {
                    a0: 3.0 * (3.0 * m * m + 3.0 * m - 1.0) / d,
                    a2: -15.0 / d,
                })
            }
            4 | 5 if h.len() >= 5 => {
                let [a0, a2, a4] = quartic_weights(h.len() / 2);
                Some(EvenWeights::Quartic { a0, a2, a4 })
            }
            _ => None,
        };
        fir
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
        let n = self.outputs(x.len());
        y.reserve(n);
        self.dispatch(kernel, x, n, y);
    }

    /// Outputs of the valid part for `len` input samples.
    pub fn outputs(&self, len: usize) -> usize {
        (len + 1).saturating_sub(self.window())
    }

    /// [`apply`](Self::apply) into `out`, which must hold exactly
    /// [`outputs`](Self::outputs)`(x.len())` values (else `Err` with that count and nothing
    /// written): a caller filtering many arrays of one length reuses one output buffer
    /// instead of fresh memory, whose first touch (page faults) can cost more than the filter.
    pub fn apply_into(&self, kernel: Kernel, x: &[f64], out: &mut [f64]) -> Result<(), usize> {
        let n = self.outputs(x.len());
        if out.len() != n {
            return Err(n);
        }
        let mut sink = SliceSink { out, len: 0 };
        self.dispatch(kernel, x, n, &mut sink);
        debug_assert_eq!(sink.len, n);
        Ok(())
    }

    fn dispatch<S: Sink>(&self, kernel: Kernel, x: &[f64], n: usize, y: &mut S) {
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
            Kernel::Neon => run::<32, S>(self, x, n, y),
            _ => run::<1, S>(self, x, n, y),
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
fn blocked_avx2<S: Sink>(fir: &SymmetricFir, x: &[f64], n: usize, y: &mut S) {
    // 16 ymm registers: 32 outputs are 8 accumulators, which leaves registers for the
    // operands; measured faster than 16 (too few FMA chains) and 64 (spills).
    run::<32, S>(fir, x, n, y);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn blocked_avx512<S: Sink>(fir: &SymmetricFir, x: &[f64], n: usize, y: &mut S) {
    // 32 zmm registers: 128 outputs are 16 accumulators; measured faster than 64 and 256.
    run::<128, S>(fir, x, n, y);
}

/// All `n` outputs: spans of `MOMENT_LANES × MOMENT_BLOCK` outputs by sliding moments
/// where the weights allow it and the samples are finite, everything else by the FIR with
/// `B` outputs per register block.
#[inline(always)]
fn run<const B: usize, S: Sink>(fir: &SymmetricFir, x: &[f64], n: usize, y: &mut S) {
    let w = fir.window();
    match fir.even {
        Some(EvenWeights::Quadratic { a0, a2 }) if w >= MOMENT_MIN_WINDOW => {
            slide_spans::<MOMENT_BLOCK, B, S>(fir, x, n, y, |lanes| moments(a0, a2, w, lanes));
        }
        Some(EvenWeights::Quartic { a0, a2, a4 }) if w >= QUARTIC_MIN_WINDOW => {
            slide_spans::<QUARTIC_BLOCK, B, S>(fir, x, n, y, |lanes| {
                moments_quartic([a0, a2, a4], w, lanes)
            });
        }
        _ => blocked::<B, S>(fir, x, 0, n, y),
    }
}

/// All `n` outputs in spans of [`MOMENT_LANES`] blocks of `L` outputs by `slide` (the
/// sliding moments, in place on the loaded lanes) where every sample of the span is usable,
/// the FIR for the rest.
#[inline(always)]
fn slide_spans<const L: usize, const B: usize, S: Sink>(
    fir: &SymmetricFir,
    x: &[f64],
    n: usize,
    y: &mut S,
    mut slide: impl FnMut(&mut [[f64; MOMENT_LANES]]),
) {
    let w = fir.window();
    let span = MOMENT_LANES * L;
    let mut lanes = vec![[0.0f64; MOMENT_LANES]; L + w];
    let mut i = 0;
    while i + span <= n {
        let x = &x[i..i + span + w - 1];
        if load_lanes::<L>(x, w, &mut lanes) {
            slide(&mut lanes);
            for j in 0..MOMENT_LANES {
                y.extend_column(&lanes[..L], j);
            }
        } else {
            blocked::<B, S>(fir, x, 0, span, y);
        }
        i += span;
    }
    blocked::<B, S>(fir, x, i, n, y);
}

/// The inputs of [`MOMENT_LANES`] consecutive blocks of `L` outputs from `x` into the
/// columns of `lanes` (one row per sample offset); false, with the copy partial, when a
/// sample is not finite or beyond [`MOMENT_LIMIT`]: the caller takes the FIR for the span.
#[inline(always)]
fn load_lanes<const L: usize>(x: &[f64], w: usize, lanes: &mut [[f64; MOMENT_LANES]]) -> bool {
    let rows = L + w - 1;
    let columns: [&[f64]; MOMENT_LANES] = core::array::from_fn(|j| &x[j * L..j * L + rows]);
    // A row at a time, each lane's sample loaded and the row stored whole: column-wise
    // stores compile to scatters under AVX-512, which are slow (Zen 4). `&` over every
    // sample (no early exit) keeps the copy a straight loop; NaN compares false.
    let mut usable = true;
    for (r, row) in lanes[..rows].iter_mut().enumerate() {
        *row = core::array::from_fn(|j| columns[j][r]);
        usable &= row.iter().fold(true, |u, v| u & (v.abs() <= MOMENT_LIMIT));
    }
    usable
}

/// `MOMENT_LANES` consecutive blocks of `MOMENT_BLOCK` outputs by sliding moments, in place:
/// `lanes` holds their inputs ([`load_lanes`]), one row per sample offset and one column per
/// block, and its first `MOMENT_BLOCK` rows receive the outputs.
///
/// Each block starts with its first window's moments summed directly, `M₀ = Σx`,
/// `M₁ = Σkx`, `M₂ = Σk²x` (k = offset from the window's centre), and slides them one
/// sample at a time: with `x₋` the sample leaving and `x₊` the one entering,
/// `M₂ ← M₂ − 2M₁ + M₀ − (m+1)²x₋ + m²x₊`, `M₁ ← M₁ − M₀ + (m+1)x₋ + mx₊`,
/// `M₀ ← M₀ − x₋ + x₊`; each output is `a₀M₀ + a₂M₂`. The blocks sit side by side in the
/// columns, so one step advances every block at once (vector lanes) and the three add
/// chains of one block wait on nothing else. The same fused steps (`mul_add`) on every
/// kernel, so every kernel gives the same bits.
#[inline(always)]
fn moments(a0: f64, a2: f64, w: usize, lanes: &mut [[f64; MOMENT_LANES]]) {
    const L: usize = MOMENT_BLOCK;
    let m = w / 2;
    let zero = [0.0f64; MOMENT_LANES];
    let (mut m0, mut m1, mut m2) = (zero, zero, zero);
    for (i, row) in lanes[..w].iter().enumerate() {
        let k = i as f64 - m as f64;
        for j in 0..MOMENT_LANES {
            let kv = k * row[j];
            m0[j] += row[j];
            m1[j] += kv;
            m2[j] += k * kv;
        }
    }
    // With d = x₊ − x₋ and q = m: the slides above, rearranged to fused steps.
    let q = m as f64;
    let (q2, r) = (q * q, -(2.0 * q + 1.0));
    // Output u overwrites row u once its leaving sample (row u) has been read.
    for u in 0..L {
        let mut out = zero;
        for j in 0..MOMENT_LANES {
            out[j] = a2.mul_add(m2[j], a0 * m0[j]);
        }
        if u + 1 < L {
            let (leave, enter) = (lanes[u], lanes[u + w]);
            for j in 0..MOMENT_LANES {
                let (xo, xi) = (leave[j], enter[j]);
                let d = xi - xo;
                let t = r.mul_add(xo, q2.mul_add(d, (-2.0f64).mul_add(m1[j], m0[j])));
                m2[j] += t;
                m1[j] += q.mul_add(xo + xi, xo) - m0[j];
                m0[j] += d;
            }
        }
        lanes[u] = out;
    }
}

/// [`moments`] for orders 4 and 5: five moments `M_p = Σkᵖx` (p = 0..4) slide, by the
/// binomial expansion of `(k − 1)ᵖ` for the samples that stay,
/// `M_p ← Σ_{j≤p} C(p, j)(−1)^(p−j) M_j − (−(m+1))ᵖ x₋ + mᵖ x₊`, and each output is
/// `a₀M₀ + a₂M₂ + a₄M₄`. The same fused steps on every kernel.
#[inline(always)]
fn moments_quartic([a0, a2, a4]: [f64; 3], w: usize, lanes: &mut [[f64; MOMENT_LANES]]) {
    const L: usize = QUARTIC_BLOCK;
    let m = w / 2;
    let zero = [0.0f64; MOMENT_LANES];
    let mut mm = [zero; 5];
    for (i, row) in lanes[..w].iter().enumerate() {
        let k = i as f64 - m as f64;
        for j in 0..MOMENT_LANES {
            let mut kp = row[j];
            for p in &mut mm {
                p[j] += kp;
                kp *= k;
            }
        }
    }
    let q = m as f64;
    let q1 = q + 1.0;
    // The leaving sample's coefficient −(−(m+1))ᵖ and the entering one's mᵖ, p = 1..4.
    let leave_c = [q1, -(q1 * q1), q1 * q1 * q1, -(q1 * q1 * q1 * q1)];
    let enter_c = [q, q * q, q * q * q, q * q * q * q];
    for u in 0..L {
        let mut out = zero;
        for j in 0..MOMENT_LANES {
            out[j] = a4.mul_add(mm[4][j], a2.mul_add(mm[2][j], a0 * mm[0][j]));
        }
        if u + 1 < L {
            let (leave, enter) = (lanes[u], lanes[u + w]);
            for j in 0..MOMENT_LANES {
                let (xo, xi) = (leave[j], enter[j]);
                let [s0, s1, s2, s3] = [mm[0][j], mm[1][j], mm[2][j], mm[3][j]];
                let t4 = (-4.0f64).mul_add(s3, 6.0f64.mul_add(s2, (-4.0f64).mul_add(s1, s0)));
                let t3 = (-3.0f64).mul_add(s2, 3.0f64.mul_add(s1, -s0));
                let t2 = (-2.0f64).mul_add(s1, s0);
                let t1 = -s0;
                let t = [t1, t2, t3, t4];
                for p in 0..4 {
                    let step = leave_c[p].mul_add(xo, enter_c[p].mul_add(xi, t[p]));
                    mm[p + 1][j] += step;
                }
                mm[0][j] += xi - xo;
            }
        }
        lanes[u] = out;
    }
}

/// `[a₀, a₂, a₄]` of the Savitzky–Golay smoothing weights of orders 4 and 5 over `k = −m..m`,
/// `h_k = a₀ + a₂k² + a₄k⁴`: the centre value of the least-squares fit on the even basis
/// 1, k², k⁴, i.e. the first row of the inverse of its normal equations (the power sums
/// `s_p = Σk²ᵖ`), by Cramer's rule in exact integers (`i128` holds them for every window up
/// to 255).
fn quartic_weights(m: usize) -> [f64; 3] {
    let mut s = [0i128; 5];
    for k in -(m as i128)..=(m as i128) {
        let k2 = k * k;
        let mut kp = 1i128;
        for v in &mut s {
            *v += kp;
            kp *= k2;
        }
    }
    let [s0, s1, s2, s3, s4] = s;
    let (c0, c1, c2) = (s2 * s4 - s3 * s3, s2 * s3 - s1 * s4, s1 * s3 - s2 * s2);
    let d = s0 * c0 + s1 * c1 + s2 * c2;
    // Each integer rounds once to f64 and the quotient once more: within a few ulp.
    [c0, c1, c2].map(|c| c as f64 / d as f64)
}

/// Outputs `from..to`, `B` at a time held in one accumulator array across every tap, the
/// rest one at a time; the same operations per output as [`SymmetricFir::one`].
#[inline(always)]
fn blocked<const B: usize, S: Sink>(
    fir: &SymmetricFir,
    x: &[f64],
    from: usize,
    to: usize,
    y: &mut S,
) {
    let n = to;
    let w = fir.window();
    let c = w / 2;
    let mut i = from;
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

/// Where the kernels put their outputs, in order: a growing `Vec` or a caller's buffer.
trait Sink {
    /// Appends `v`.
    fn extend_from_slice(&mut self, v: &[f64]);
    /// Appends one value.
    fn push(&mut self, v: f64);
    /// Appends column `j` of `rows`, in row order (one block of the sliding moments, written
    /// straight from its lane: no staging copy).
    fn extend_column(&mut self, rows: &[[f64; MOMENT_LANES]], j: usize);
}

impl Sink for Vec<f64> {
    #[inline(always)]
    fn extend_from_slice(&mut self, v: &[f64]) {
        Vec::extend_from_slice(self, v);
    }
    #[inline(always)]
    fn push(&mut self, v: f64) {
        Vec::push(self, v);
    }
    #[inline(always)]
    fn extend_column(&mut self, rows: &[[f64; MOMENT_LANES]], j: usize) {
        self.extend(rows.iter().map(|row| row[j]));
    }
}

/// A caller's buffer filled from the front; the kernels write exactly its length.
struct SliceSink<'a> {
    out: &'a mut [f64],
    len: usize,
}

impl Sink for SliceSink<'_> {
    #[inline(always)]
    fn extend_from_slice(&mut self, v: &[f64]) {
        self.out[self.len..self.len + v.len()].copy_from_slice(v);
        self.len += v.len();
    }
    #[inline(always)]
    fn push(&mut self, v: f64) {
        self.out[self.len] = v;
        self.len += 1;
    }
    #[inline(always)]
    fn extend_column(&mut self, rows: &[[f64; MOMENT_LANES]], j: usize) {
        for (o, row) in self.out[self.len..self.len + rows.len()]
            .iter_mut()
            .zip(rows)
        {
            *o = row[j];
        }
        self.len += rows.len();
    }
}
