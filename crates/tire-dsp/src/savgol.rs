//! Savitzky–Golay smoothing and first derivative, direct (convolution) form, `f32`/`f64`.
//!
//! [`SavGolCoeffs`] is the configuration: the least-squares weights for the value and the
//! slope at the window centre, both taken from the *same* polynomial fit. [`SavGol`] is the
//! per-channel state (the last `window` samples). One coefficient set drives any number of
//! states, e.g. the four wheels of a car.
//!
//! Coefficient order is "dot" order: `coeffs[i]` multiplies the `i`-th oldest sample of the
//! window, i.e. offset `i − (W−1)/2` from the centre. This is
//! `scipy.signal.savgol_coeffs(W, p, use="dot")`; for the symmetric smoothing weights it is
//! also the default `use="conv"` order, for the antisymmetric slope weights it is reversed.
//!
//! Two block forms: `smooth_valid`/`slope_valid` compute each output with the same dot
//! product as the streaming state (bit-equal to it, for tests and replays), while
//! `smooth_valid_vectorised`/`slope_valid_vectorised` reorganise the sum for throughput over
//! long arrays (equal to rounding). For 16-bit counts the exact integer path in
//! [`crate::moments`] is faster still and independent of the window.

use crate::error::ConfigError;
use crate::real::{Real, dot, dot_sliding};

/// Default capacity (largest window) of the filter types, samples.
pub const DEFAULT_MAX_WINDOW: usize = 255;

/// Checks a (window, order) pair against a capacity `max`.
pub(crate) fn check_window(window: usize, order: usize, max: usize) -> Result<(), ConfigError> {
    if window.is_multiple_of(2) {
        return Err(ConfigError::EvenWindow { window });
    }
    if window > max {
        return Err(ConfigError::WindowTooLarge { window, max });
    }
    if order >= window {
        return Err(ConfigError::OrderTooHigh { order, window });
    }
    Ok(())
}

/// Least-squares weights of the value (`smooth`) and first derivative (`slope`, per sample) at
/// the centre of a window of `window` points, polynomial order `order`, written into the first
/// `window` entries of the two outputs.
///
/// Method: discrete orthonormal polynomials on the integer grid −m..m, built by the Stieltjes
/// three-term recurrence with one re-orthogonalisation step. The fitted value at the centre is
/// Σ_j q_j(0)·⟨q_j, x⟩ and its derivative Σ_j q_j'(0)·⟨q_j, x⟩, so both weight vectors come
/// from one basis, never from the ill-conditioned Vandermonde normal equations.
pub(crate) fn fit_weights<const N: usize>(
    window: usize,
    order: usize,
    smooth: &mut [f64; N],
    slope: &mut [f64; N],
) {
    let m = (window / 2) as f64;
    // Three basis vectors q_{j−1}, q_j, q_{j+1}, rotated by reference each order (moving
    // the arrays themselves cost more than the fit's arithmetic at the edge detector's widths).
    let mut basis = [[0.0f64; N]; 3];
    let [b0, b1, b2] = &mut basis;
    let (mut prev, mut cur, mut next) = (b0, b1, b2);
    let q0 = 1.0 / libm::sqrt(window as f64);
    for v in cur.iter_mut().take(window) {
        *v = q0;
    }
    smooth.iter_mut().for_each(|v| *v = 0.0);
    slope.iter_mut().for_each(|v| *v = 0.0);
    let centre = window / 2;
    // q_j(0) and q_j'(0) along the recurrence; q_{-1} ≡ 0.
    let (mut d_prev, mut d_cur) = (0.0f64, 0.0f64);
    let mut b_cur = 0.0f64; // b_j, with q_{j} b_j = … ; b_0 unused
    for j in 0..=order {
        let q_at_0 = cur[centre];
        for i in 0..window {
            smooth[i] += q_at_0 * cur[i];
            slope[i] += d_cur * cur[i];
        }
        if j == order {
            break;
        }
        // r = (x − a_j) q_j − b_j q_{j−1}
        let mut a = 0.0;
        for (i, c) in cur.iter().enumerate().take(window) {
            let x = i as f64 - m;
            a += x * c * c;
        }
        for i in 0..window {
            let x = i as f64 - m;
            next[i] = (x - a) * cur[i] - b_cur * prev[i];
        }
        // Re-orthogonalise against the two previous basis vectors (classical Gram–Schmidt
        // once more): keeps the basis orthonormal to rounding at the orders users ask for.
        let (mut c1, mut c0) = (0.0, 0.0);
        for i in 0..window {
            c1 += next[i] * cur[i];
            c0 += next[i] * prev[i];
        }
        for i in 0..window {
            next[i] -= c1 * cur[i] + c0 * prev[i];
        }
        let b_next = libm::sqrt(next.iter().take(window).map(|v| v * v).sum::<f64>());
        for v in next.iter_mut().take(window) {
            *v /= b_next;
        }
        // Derivative at 0 by differentiating the recurrence:
        // b_{j+1} q'_{j+1}(0) = q_j(0) − a_j q'_j(0) − b_j q'_{j−1}(0).
        let d_next = (q_at_0 - a * d_cur - b_cur * d_prev) / b_next;
        d_prev = d_cur;
        d_cur = d_next;
        b_cur = b_next;
        (prev, cur, next) = (cur, next, prev);
    }
}

/// Savitzky–Golay configuration: smoothing and slope weights of one least-squares fit.
///
/// `N` is the capacity (largest window) fixed at compile time; the actual window is chosen at
/// run time and must be odd, `≤ N`, and longer than the order.
#[derive(Debug, Clone, PartialEq)]
pub struct SavGolCoeffs<T, const N: usize = DEFAULT_MAX_WINDOW> {
    window: usize,
    order: usize,
    smooth: [T; N],
    slope: [T; N],
}

impl<T: Real, const N: usize> SavGolCoeffs<T, N> {
    /// Computes the weights for an odd `window` and polynomial `order < window`.
    pub fn new(window: usize, order: usize) -> Result<Self, ConfigError> {
        check_window(window, order, N)?;
        let mut s = [0.0f64; N];
        let mut d = [0.0f64; N];
        fit_weights::<N>(window, order, &mut s, &mut d);
        Ok(Self {
            window,
            order,
            smooth: s.map(T::from_f64),
            slope: d.map(T::from_f64),
        })
    }

    /// Window length, samples.
    #[inline]
    pub fn window(&self) -> usize {
        self.window
    }

    /// Polynomial order of the fit.
    #[inline]
    pub fn order(&self) -> usize {
        self.order
    }

    /// Group delay of a causal streaming filter, `(W−1)/2` samples.
    #[inline]
    pub fn delay_samples(&self) -> usize {
        self.window / 2
    }

    /// Smoothing weights in dot order (oldest sample first).
    #[inline]
    pub fn smoothing(&self) -> &[T] {
        &self.smooth[..self.window]
    }

    /// First-derivative weights in dot order, per sample (multiply by the sample rate for
    /// per-second units). Same fit as [`smoothing`](Self::smoothing).
    #[inline]
    pub fn slope(&self) -> &[T] {
        &self.slope[..self.window]
    }

    /// Smoothed value at the centre of `window` (exactly `W` samples, oldest first).
    #[inline]
    pub fn smooth_at(&self, window: &[T]) -> T {
        dot(self.smoothing(), window)
    }

    /// Slope (per sample) at the centre of `window` (exactly `W` samples, oldest first).
    #[inline]
    pub fn slope_at(&self, window: &[T]) -> T {
        dot(self.slope(), window)
    }

    /// Block API over a whole slice, "valid" part only: `y[i]` is the smoothed value at
    /// `x[i + (W−1)/2]`, for every `i` whose window lies inside `x`. Returns the number of
    /// outputs written (`x.len() − W + 1`, limited by `y.len()`; 0 if `x` is too short).
    pub fn smooth_valid(&self, x: &[T], y: &mut [T]) -> usize {
        self.apply_valid(self.smoothing(), x, y)
    }

    /// Like [`smooth_valid`](Self::smooth_valid) for the slope (per sample).
    pub fn slope_valid(&self, x: &[T], y: &mut [T]) -> usize {
        self.apply_valid(self.slope(), x, y)
    }

    /// Same outputs as [`smooth_valid`](Self::smooth_valid) to rounding (not bit-equal: the
    /// sums run in another order), written for throughput over long arrays (the Python
    /// `savgol`): taps outer, an axpy over a cache-sized block of outputs inner, and the
    /// window folded at its centre so each pair of taps costs one multiply
    /// (`h_k·(x_a + x_b)`; the smoothing weights are symmetric). The inner loops have no
    /// reduction, so they vectorise without reassociating anything.
    pub fn smooth_valid_vectorised(&self, x: &[T], y: &mut [T]) -> usize {
        self.apply_valid_folded(self.smoothing(), x, y)
    }

    /// Like [`smooth_valid_vectorised`](Self::smooth_valid_vectorised) for the slope (the
    /// slope weights are antisymmetric: `h_k·(x_a − x_b)`).
    pub fn slope_valid_vectorised(&self, x: &[T], y: &mut [T]) -> usize {
        self.apply_valid_folded(self.slope(), x, y)
    }

    fn apply_valid_folded(&self, h: &[T], x: &[T], y: &mut [T]) -> usize {
        /// Outputs per block: 4 KiB of f64 accumulators, with the window's inputs, in L1.
        const BLOCK: usize = 512;
        let w = self.window;
        if x.len() < w {
            return 0;
        }
        let n = (x.len() - w + 1).min(y.len());
        let c = w / 2;
        // Even and odd parts of the weights about the centre: y = h_c·x_c + Σ_k e_k (x_k +
        // x_k') + o_k (x_k − x_k'), k' = W−1−k. One part is zero for SG weights (up to the
        // last bit of the fit); the other is skipped then, any weights stay correct.
        let half = T::from_f64(0.5);
        let even = |k: usize| half * (h[k] + h[w - 1 - k]);
        let odd = |k: usize| half * (h[k] - h[w - 1 - k]);
        let size =
            |f: &dyn Fn(usize) -> T| (0..c).fold(0.0f64, |a, k| a + libm::fabs(f(k).to_f64()));
        let (e_size, o_size) = (size(&even), size(&odd));
        let scale = e_size + o_size;
        let use_even = e_size > 1e-15 * scale;
        let use_odd = o_size > 1e-15 * scale;
        for (b, yb) in y[..n].chunks_mut(BLOCK).enumerate() {
            let o = b * BLOCK;
            let len = yb.len();
            let hc = h[c];
            for (yv, xv) in yb.iter_mut().zip(&x[o + c..o + c + len]) {
                *yv = hc * *xv;
            }
            let xb = &x[o..o + len + w - 1];
            if use_even {
                fold_taps::<T, false>(yb, xb, w, &even);
            }
            if use_odd {
                fold_taps::<T, true>(yb, xb, w, &odd);
            }
        }
        n
    }

    fn apply_valid(&self, h: &[T], x: &[T], y: &mut [T]) -> usize {
        // Each output is `dot(h, window)` bit for bit; neighbouring outputs run side by side.
        dot_sliding(&h[..self.window], x, y)
    }
}

/// `y[i] += Σ_k f(k)·(x[i+k] ± x[i+W−1−k])` over the tap pairs k < W/2, four pairs per pass
/// over `y` so each accumulator is loaded and stored once per four pairs (the pass is a
/// load/store-bound axpy otherwise). `x` holds `y.len() + W − 1` samples.
#[inline(always)]
fn fold_taps<T: Real, const ODD: bool>(y: &mut [T], x: &[T], w: usize, f: &dyn Fn(usize) -> T) {
    let len = y.len();
    let pair = |k: usize| (&x[k..k + len], &x[w - 1 - k..w - 1 - k + len]);
    let comb = |a: T, b: T| if ODD { a - b } else { a + b };
    let c = w / 2;
    let mut k = 0;
    while k + 4 <= c {
        let (f0, f1, f2, f3) = (f(k), f(k + 1), f(k + 2), f(k + 3));
        let ((a0, b0), (a1, b1)) = (pair(k), pair(k + 1));
        let ((a2, b2), (a3, b3)) = (pair(k + 2), pair(k + 3));
        for i in 0..len {
            let s01 = f0 * comb(a0[i], b0[i]) + f1 * comb(a1[i], b1[i]);
            let s23 = f2 * comb(a2[i], b2[i]) + f3 * comb(a3[i], b3[i]);
            y[i] += s01 + s23;
        }
        k += 4;
    }
    while k < c {
        let fk = f(k);
        let (a, b) = pair(k);
        for ((yv, a), b) in y.iter_mut().zip(a).zip(b) {
            *yv += fk * comb(*a, *b);
        }
        k += 1;
    }
}

/// Streaming Savitzky–Golay state for one channel: the last `W` samples.
///
/// Stored twice in a contiguous `2N` buffer ("double-written ring"): each sample goes to
/// positions `p` and `p + W`, so the current window is always one contiguous slice and the
/// dot product runs on it directly (and vectorises) with no modulo in the inner loop.
#[derive(Debug, Clone)]
pub struct SavGol<T, const N: usize = DEFAULT_MAX_WINDOW> {
    buf: [[T; N]; 2],
    window: usize,
    pos: usize,
    filled: usize,
}

impl<T: Real, const N: usize> SavGol<T, N> {
    /// Empty state for the window of `coeffs`.
    pub fn new(coeffs: &SavGolCoeffs<T, N>) -> Self {
        Self {
            buf: [[T::ZERO; N]; 2],
            window: coeffs.window(),
            pos: 0,
            filled: 0,
        }
    }

    /// Forgets all samples (e.g. after a gap in the stream).
    pub fn reset(&mut self) {
        self.pos = 0;
        self.filled = 0;
    }

    /// True once `W` samples have been pushed since construction or [`reset`](Self::reset).
    #[inline]
    pub fn is_full(&self) -> bool {
        self.filled >= self.window
    }

    /// Appends one sample without computing an output.
    #[inline]
    pub fn append(&mut self, x: T) {
        let w = self.window;
        let flat = self.buf.as_flattened_mut();
        flat[self.pos] = x;
        flat[self.pos + w] = x;
        self.pos += 1;
        if self.pos == w {
            self.pos = 0;
        }
        if self.filled < w {
            self.filled += 1;
        }
    }

    /// Appends `xs` in order without computing outputs: the state [`append`](Self::append)
    /// one sample at a time leaves, bit for bit, written as at most four slice copies (only
    /// the last `W` samples can still be in the window).
    #[inline]
    pub fn extend(&mut self, xs: &[T]) {
        let w = self.window;
        if w == 0 {
            return;
        }
        let skip = xs.len().saturating_sub(w);
        let tail = &xs[skip..];
        let pos = (self.pos + skip) % w;
        let first = (w - pos).min(tail.len());
        let (head, wrapped) = tail.split_at(first);
        let flat = self.buf.as_flattened_mut();
        flat[pos..pos + first].copy_from_slice(head);
        flat[pos + w..pos + w + first].copy_from_slice(head);
        flat[..wrapped.len()].copy_from_slice(wrapped);
        flat[w..w + wrapped.len()].copy_from_slice(wrapped);
        self.pos = (pos + tail.len()) % w;
        self.filled = (self.filled + xs.len()).min(w);
    }

    /// The current window, oldest sample first (shorter than `W` until full).
    #[inline]
    pub fn window(&self) -> &[T] {
        let flat = self.buf.as_flattened();
        // After a push at p the newest sample is at p + W and the oldest at p + 1 (mod W),
        // so the window is flat[pos .. pos + W] with `pos` already advanced.
        let start = self.pos + self.window - self.filled;
        &flat[start..self.pos + self.window]
    }

    /// The raw sample at the window centre, i.e. the input the next smoothed output refers to.
    #[inline]
    pub fn centre(&self) -> Option<T> {
        self.is_full().then(|| self.window()[self.window / 2])
    }

    /// Appends `x` and returns the smoothed value of the sample `(W−1)/2` pushes ago, once the
    /// window is full.
    #[inline]
    pub fn push(&mut self, coeffs: &SavGolCoeffs<T, N>, x: T) -> Option<T> {
        self.append(x);
        self.is_full().then(|| coeffs.smooth_at(self.window()))
    }

    /// Like [`push`](Self::push), returning `(value, slope per sample)` from the same fit.
    #[inline]
    pub fn push_with_slope(&mut self, coeffs: &SavGolCoeffs<T, N>, x: T) -> Option<(T, T)> {
        self.append(x);
        self.is_full().then(|| {
            let w = self.window();
            (coeffs.smooth_at(w), coeffs.slope_at(w))
        })
    }

    /// Block API: streams `x` through the filter, writing one output per input that completes
    /// a window into `y` (in order). Returns the number of outputs written; stops early when
    /// `y` is full (remaining inputs are still consumed).
    pub fn block(&mut self, coeffs: &SavGolCoeffs<T, N>, x: &[T], y: &mut [T]) -> usize {
        let mut n = 0;
        for &v in x {
            if let (Some(out), Some(slot)) = (self.push(coeffs, v), y.get_mut(n)) {
                *slot = out;
                n += 1;
            }
        }
        n
    }
}
