//! Slope kernels of the edge timing: least-squares first derivatives of a sampled signal and
//! the sub-sample position of their extremum.

use super::tuning::{LSQ_TOP, MAX_EDGE_WINDOW, TEMPLATE_POINTS, VERTEX_TOP};
use crate::savgol::fit_weights;

/// Most slope values [`steepest`] keeps at once (the edge search spans at most a quarter of
/// the longest plausible patch, `H / 4`, on either side plus one derivative window; a longer
/// span falls back to evaluating every slope directly).
const SLOPE_SCRATCH: usize = 2048;

/// Sub-sample extremum of the linear least-squares slope `line` ([`OddSlope::linear`]) over
/// `[lo, hi]`; `sign` −1 for the steepest fall, +1 for the steepest rise. Returns (position
/// in samples, slope per sample).
///
/// The linear weights are `w_k = k·w₁`, so the slopes of consecutive centres are slid in O(1)
/// each instead of O(h): with the window sum `A(c)`,
/// `S(c + 1) = S(c) + h·x(c − h) + (h + 1)·x(c + h + 1) − A(c + 1)` for
/// `S(c) = Σₖ k·(x(c + k) − x(c − k))`, and the slope is `w₁·S(c)`. In f64 the terms (integer
/// multiples of f32 values) add exactly, so nothing drifts along the span; this was ~70 % of
/// the detector's time.
pub(super) fn steepest<F: Fn(u64) -> f32>(
    x: &F,
    lo: u64,
    hi: u64,
    line: &OddSlope,
    sign: f32,
) -> (f64, f32) {
    let n = (hi - lo + 1) as usize;
    // The scratch is zeroed on every call: sized to the span (a pass's span is usually a few
    // hundred samples) rather than always the largest.
    match n {
        0..=256 => steepest_in::<F, 256>(x, lo, hi, line, sign),
        257..=1024 => steepest_in::<F, 1024>(x, lo, hi, line, sign),
        1025..=SLOPE_SCRATCH => steepest_in::<F, SLOPE_SCRATCH>(x, lo, hi, line, sign),
        _ => {
            let v = |c| sign * line.at(x, c) as f32;
            let (pos, v) = steepest_of(&v, lo, hi, line.m, VERTEX_TOP);
            (pos, sign * v)
        }
    }
}

/// [`steepest`] with the slopes kept in a scratch of `S ≥ hi − lo + 1` values.
fn steepest_in<F: Fn(u64) -> f32, const S: usize>(
    x: &F,
    lo: u64,
    hi: u64,
    line: &OddSlope,
    sign: f32,
) -> (f64, f32) {
    let h = line.m;
    let n = (hi - lo + 1) as usize;
    let mut slopes = [0.0f32; S];
    let w1 = line.w[1];
    let hf = h as f64;
    let (mut a, mut acc) = (0.0f64, 0.0f64);
    for k in 0..=2 * h {
        let v = x(lo - h + k) as f64;
        a += v;
        acc += (k as f64 - hf) * v;
    }
    slopes[0] = sign * (acc * w1) as f32;
    for (i, slot) in slopes.iter_mut().enumerate().take(n).skip(1) {
        let c = lo + i as u64 - 1;
        let out = x(c - h) as f64;
        let inn = x(c + h + 1) as f64;
        a += inn - out;
        acc += hf * out + (hf + 1.0) * inn - a;
        *slot = sign * (acc * w1) as f32;
    }
    let (pos, v) = steepest_of(&|c| slopes[(c - lo) as usize], lo, hi, h, VERTEX_TOP);
    (pos, sign * v)
}

/// [`steepest`] on given (sign-applied) slope values `v(c)` for `c` in `[lo, hi]`; returns the
/// position and the sign-applied slope there. The vertex is fitted over the stretch above
/// `top` × the peak.
pub(super) fn steepest_of<V: Fn(u64) -> f32>(
    v: &V,
    lo: u64,
    hi: u64,
    h: u64,
    top: f32,
) -> (f64, f32) {
    let mut best = lo;
    let mut best_v = f32::NEG_INFINITY;
    for c in lo..=hi {
        let value = v(c);
        if value > best_v {
            best_v = value;
            best = c;
        }
    }
    // Sub-sample vertex: least-squares parabola through the slope values around the
    // maximum, over the stretch where the slope stays above `top` ([`VERTEX_TOP`] in the edge search)
    // of its peak (at least ±1 sample, at most ±2h). On broad, noisy edges (fresh snow) the
    // top of the slope curve is flat and a 3-point parabola mostly fits noise; the wider fit
    // averages it.
    let mut pos = best as f64;
    let mut val = best_v;
    if best > lo && best < hi && best_v > 0.0 {
        let floor = top * best_v;
        let span = 2 * h;
        let mut l = 1u64;
        while l < span && best - l > lo && v(best - l - 1) > floor {
            l += 1;
        }
        let mut r = 1u64;
        while r < span && best + r < hi && v(best + r + 1) > floor {
            r += 1;
        }
        // Fit v(t) = a + b t + c t² on t = −l..r (t relative to `best`).
        let (mut s0, mut s1, mut s2, mut s3, mut s4) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
        let (mut y0, mut y1, mut y2) = (0.0f64, 0.0, 0.0);
        for i in 0..=(l + r) {
            let t = i as f64 - l as f64;
            let y = v(best - l + i) as f64;
            let t2 = t * t;
            s0 += 1.0;
            s1 += t;
            s2 += t2;
            s3 += t2 * t;
            s4 += t2 * t2;
            y0 += y;
            y1 += y * t;
            y2 += y * t2;
        }
        // Solve the 3×3 normal equations by Cramer's rule.
        let det3 = |m: [[f64; 3]; 3]| {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let a = [[s0, s1, s2], [s1, s2, s3], [s2, s3, s4]];
        let d = det3(a);
        if d.abs() > 1e-12 {
            let db = det3([[s0, y0, s2], [s1, y1, s3], [s2, y2, s4]]);
            let dc = det3([[s0, s1, y0], [s1, s2, y1], [s2, s3, y2]]);
            let da = det3([[y0, s1, s2], [y1, s2, s3], [y2, s3, s4]]);
            let (ca, cb, cc) = (da / d, db / d, dc / d);
            if cc < 0.0 {
                let t = (-cb / (2.0 * cc)).clamp(-(l as f64), r as f64);
                pos += t;
                val = (ca + cb * t + cc * t * t) as f32;
            }
        }
    }
    (pos, val)
}

/// Largest half-width of the slope kernels, samples or grid points: the wider of the widest
/// edge-timing derivative ([`MAX_EDGE_WINDOW`] / 2) and half a template.
pub(super) const MAX_ODD_HALF: usize = max(MAX_EDGE_WINDOW / 2, TEMPLATE_POINTS / 2);

/// The larger of two, at compile time.
const fn max(a: usize, b: usize) -> usize {
    if a > b { a } else { b }
}
/// Capacity of the window the kernels are fitted over.
const FIT_POINTS: usize = 2 * MAX_ODD_HALF + 1;

/// Least-squares slope (per sample) at the centre of a polynomial fit over `c ± m`, as fixed
/// weights on the antisymmetric part: `slope(c) = Σ_{k=1..m} w_k·(x(c + k) − x(c − k))`.
///
/// On a symmetric window the even terms of the polynomial do not touch the slope at the
/// centre, so the weights of order 2p+1 are those of order 2p+2; they are the first-derivative
/// Savitzky–Golay weights of [`savgol::fit_weights`](crate::savgol), taken from one
/// orthonormal basis instead of the normal equations. Order 3 has much less bias on a curved
/// slope than the linear fit of the same width, order 5 less again (bias falls with the sixth
/// power of the window instead of the fourth). One multiply-add per `k` and candidate centre.
#[derive(Debug, Clone)]
pub(super) struct OddSlope {
    w: [f64; MAX_ODD_HALF + 1],
    m: u64,
}

impl OddSlope {
    /// The fit of polynomial order `order` over `c ± m` (`m` at most [`MAX_ODD_HALF`]; the
    /// order is capped at what `2m + 1` points determine).
    fn fit(m: u64, order: usize) -> Self {
        let m = m.min(MAX_ODD_HALF as u64);
        let window = 2 * m as usize + 1;
        let order = order.min(window - 1);
        let mut w = [0.0f64; MAX_ODD_HALF + 1];
        // The fit's scratch (five arrays of its capacity, zeroed) sized to the window: most
        // kernels here are a few dozen samples wide.
        match window {
            0..=65 => Self::weights::<65>(window, order, &mut w),
            66..=129 => Self::weights::<129>(window, order, &mut w),
            _ => Self::weights::<FIT_POINTS>(window, order, &mut w),
        }
        Self { w, m }
    }

    /// The antisymmetric half `w[1..=m]` of the slope weights of a fit over `window = 2m + 1`
    /// points, `N ≥ window`.
    fn weights<const N: usize>(window: usize, order: usize, w: &mut [f64; MAX_ODD_HALF + 1]) {
        let m = window / 2;
        let mut value = [0.0f64; N];
        let mut slope = [0.0f64; N];
        fit_weights(window, order, &mut value, &mut slope);
        w[1..=m].copy_from_slice(&slope[m + 1..=2 * m]);
    }

    /// Linear (= quadratic) fit over `c ± m`: `w_k = k / Σ_{j=−m..m} j²`.
    pub(super) fn linear(m: u64) -> Self {
        Self::fit(m, 1)
    }

    /// Cubic fit over `c ± m`.
    pub(super) fn cubic(m: u64) -> Self {
        Self::fit(m, 3)
    }

    /// Standard deviation of the slope estimate per unit white noise on the samples:
    /// `√(2 Σ w_k²)`.
    pub(super) fn noise_gain(&self) -> f64 {
        let s: f64 = self.w[1..=self.m as usize].iter().map(|w| w * w).sum();
        libm::sqrt(2.0 * s)
    }

    /// Slope of `x` at `c`, per sample.
    #[inline]
    pub(super) fn at<F: Fn(u64) -> f32>(&self, x: &F, c: u64) -> f64 {
        let mut acc = 0.0f64;
        for k in 1..=self.m {
            acc += self.w[k as usize] * (x(c + k) - x(c - k)) as f64;
        }
        acc
    }

    /// Sub-sample extremum of this slope over `[lo, hi]`, refined by the least-squares
    /// parabola of [`steepest_of`] over the top [`LSQ_TOP`] of the slope pulse: on a noisy mean
    /// with a flat-topped slope (broad edges) three points mostly fit the noise.
    /// `slopes` receives the slope at every centre of the range (its other entries are left
    /// as they were).
    pub(super) fn steepest_lsq(
        &self,
        x: &[f32; TEMPLATE_POINTS],
        lo: u64,
        hi: u64,
        sign: f64,
        slopes: &mut [f64; TEMPLATE_POINTS],
    ) -> f64 {
        self.on_grid::<4, 4>(x, lo as usize, hi as usize, slopes);
        // `steepest_of` reads only centres in [lo, hi].
        let v = |c: u64| (sign * slopes[c as usize]) as f32;
        steepest_of(&v, lo, hi, self.m, LSQ_TOP).0
    }

    /// The slope at every grid point `c` in `[lo, hi]` into `out[c]`, each summed over `k` in
    /// `SUMS` partial sums (term `k` into sum `(k − 1) mod SUMS`, combined pairwise): 1 is the
    /// single running sum of [`at`](Self::at), 4 four interleaved ones (a single sum is
    /// latency-bound). Centres go `LANES` at a time, each lane doing exactly the operations of
    /// its own centre in the same order, so the lanes' sums stay in vector registers and
    /// nothing is reassociated: the per-pass template work is this loop. A range that does
    /// not divide into blocks ends with a block shifted back onto centres already done (they
    /// come out the same). `m ≤ lo ≤ hi < TEMPLATE_POINTS − m`.
    ///
    /// Runs with AVX2 where the CPU has it ([`isa`](crate::isa)): wider lanes, the same
    /// results bit for bit.
    pub(super) fn on_grid<const SUMS: usize, const LANES: usize>(
        &self,
        v: &[f32; TEMPLATE_POINTS],
        lo: usize,
        hi: usize,
        out: &mut [f64; TEMPLATE_POINTS],
    ) {
        crate::isa::with_active_isa(
            #[inline(always)]
            || self.on_grid_body::<SUMS, LANES>(v, lo, hi, out),
        );
    }

    /// The body of [`on_grid`](Self::on_grid), inlined into each instruction set's copy.
    #[inline(always)]
    fn on_grid_body<const SUMS: usize, const LANES: usize>(
        &self,
        v: &[f32; TEMPLATE_POINTS],
        lo: usize,
        hi: usize,
        out: &mut [f64; TEMPLATE_POINTS],
    ) {
        if hi + 1 - lo < LANES {
            for (c, slot) in out.iter_mut().enumerate().take(hi + 1).skip(lo) {
                *slot = self.on_block::<SUMS, 1>(v, c)[0];
            }
            return;
        }
        let mut c0 = lo;
        loop {
            let c = c0.min(hi + 1 - LANES);
            out[c..c + LANES].copy_from_slice(&self.on_block::<SUMS, LANES>(v, c));
            if c + LANES > hi {
                return;
            }
            c0 += LANES;
        }
    }

    /// The slopes at the `LANES` centres from `c0` (see [`on_grid`](Self::on_grid)).
    #[inline(always)]
    fn on_block<const SUMS: usize, const LANES: usize>(
        &self,
        v: &[f32; TEMPLATE_POINTS],
        c0: usize,
    ) -> [f64; LANES] {
        let m = self.m as usize;
        let mut acc = [[0.0f64; LANES]; SUMS];
        let term = |acc: &mut [f64; LANES], k: usize| {
            let wk = self.w[k];
            let (right, left) = (&v[c0 + k..][..LANES], &v[c0 - k..][..LANES]);
            for j in 0..LANES {
                acc[j] += wk * (right[j] - left[j]) as f64;
            }
        };
        let full = m / SUMS;
        for q in 0..full {
            for (s, a) in acc.iter_mut().enumerate() {
                term(a, q * SUMS + s + 1);
            }
        }
        for (s, a) in acc.iter_mut().enumerate().take(m % SUMS) {
            term(a, full * SUMS + s + 1);
        }
        core::array::from_fn(|j| combine(acc.map(|a| a[j])))
    }

    /// Sub-sample extremum of this slope over `[lo, hi]` (see [`steepest`]), refined by a
    /// 3-point parabola: for the quiet mean shape on its fine grid. `slopes` receives the
    /// slope at every centre of the range (the values [`at`](Self::at) gives, bit for bit).
    pub(super) fn steepest_grid(
        &self,
        x: &[f32; TEMPLATE_POINTS],
        lo: u64,
        hi: u64,
        sign: f64,
        slopes: &mut [f64; TEMPLATE_POINTS],
    ) -> f64 {
        let (lo, hi) = (lo as usize, hi as usize);
        self.on_grid::<1, 8>(x, lo, hi, slopes);
        let mut best = lo;
        let mut best_v = f64::NEG_INFINITY;
        for (c, &s) in slopes.iter().enumerate().take(hi + 1).skip(lo) {
            let v = sign * s;
            if v > best_v {
                best_v = v;
                best = c;
            }
        }
        let mut pos = best as f64;
        if best > lo && best < hi {
            let a = sign * slopes[best - 1];
            let c = sign * slopes[best + 1];
            let den = a - 2.0 * best_v + c;
            if den < 0.0 {
                pos += (0.5 * (a - c) / den).clamp(-0.5, 0.5);
            }
        }
        pos
    }
}

/// The partial sums of [`OddSlope::on_grid`] combined as the scalar forms combine them: one
/// sum as it is, four as `(s₀ + s₁) + (s₂ + s₃)`, any other count in order.
#[inline]
fn combine<const SUMS: usize>(s: [f64; SUMS]) -> f64 {
    match s.len() {
        1 => s[0],
        4 => (s[0] + s[1]) + (s[2] + s[3]),
        _ => s.iter().fold(0.0, |a, b| a + b),
    }
}

/// Slope kernels kept from one pass to the next and refitted only when a half-width they are
/// asked for is not among the [`CACHED_KERNELS`] held. The edge-timing widths follow the patch
/// duration and the measured edge width, which change slowly and drift by a grid point or a
/// sample every few passes; a refit (about 1.5 µs at the quintic's widths) lands on the push
/// that completes a pass, the costliest one. So [`prefetch`](Self::prefetch), called between
/// passes, fits the neighbours of the width in use ahead of need.
#[derive(Debug, Clone)]
pub(super) struct CachedSlope {
    order: usize,
    kernels: [OddSlope; CACHED_KERNELS],
    /// The kernel of the last [`get`](Self::get).
    current: usize,
}

/// Kernels a [`CachedSlope`] keeps (about 1 KB each): the widths of the last passes and their
/// neighbours. On a road that alternates surfaces the widths of both, and their drift, stay
/// held: on the bench road at 50 km/h (cement with a snow patch every 40 m) the detector's
/// four caches refitted about 3 kernels per pass when each kept 4, and 0.7 with 16.
const CACHED_KERNELS: usize = 16;

impl CachedSlope {
    /// A cache of fits of polynomial order `order`.
    pub(super) fn new(order: usize) -> Self {
        Self {
            order,
            kernels: core::array::from_fn(|_| OddSlope::fit(0, order)),
            current: 0,
        }
    }

    /// The kernel of half-width `m`.
    pub(super) fn get(&mut self, m: u64) -> &OddSlope {
        let m = m.min(MAX_ODD_HALF as u64);
        if self.kernels[self.current].m != m {
            self.current = match self.slot_of(m) {
                Some(i) => i,
                None => self.fit_into_spare(m),
            };
        }
        &self.kernels[self.current]
    }

    /// The kernel of the last [`get`](Self::get).
    pub(super) fn current(&self) -> &OddSlope {
        &self.kernels[self.current]
    }

    /// Fits one missing neighbour (half-width ± 1) of the kernel in use; false when both are
    /// held already (nothing was done).
    pub(super) fn prefetch(&mut self) -> bool {
        let m = self.kernels[self.current].m;
        let neighbours = [m.saturating_sub(1).max(1), (m + 1).min(MAX_ODD_HALF as u64)];
        match neighbours.into_iter().find(|&n| self.slot_of(n).is_none()) {
            Some(n) => {
                self.fit_into_spare(n);
                true
            }
            None => false,
        }
    }

    fn slot_of(&self, m: u64) -> Option<usize> {
        self.kernels.iter().position(|k| k.m == m)
    }

    /// Fits half-width `m` into the slot farthest in width from the kernel in use (never
    /// that one) and returns the slot.
    fn fit_into_spare(&mut self, m: u64) -> usize {
        let in_use = self.kernels[self.current].m;
        let spare = (0..CACHED_KERNELS)
            .filter(|&i| i != self.current)
            .max_by_key(|&i| self.kernels[i].m.abs_diff(in_use))
            .unwrap_or(0);
        self.kernels[spare] = OddSlope::fit(m, self.order);
        spare
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reproducible test signal: a noisy smooth step (an edge) on a slow wave.
    fn signal(n: usize) -> [f32; 1024] {
        let mut x = [0.0f32; 1024];
        let mut state = 0x2545_f491_4f6c_dd1du64;
        for (i, v) in x.iter_mut().enumerate().take(n) {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let noise = (state >> 40) as f32 / (1u64 << 24) as f32 - 0.5;
            let t = (i as f32 - 500.0) / 40.0;
            *v = 300.0 / (1.0 + libm::expf(-t)) + 20.0 * libm::sinf(i as f32 * 0.01) + 3.0 * noise;
        }
        x
    }

    /// The weights as derived by hand from the normal equations of the odd terms (`k / Σk²`;
    /// Cramer's rule for `k, k³`; cofactors for `k, k³, k⁵` with `k` scaled by `m`).
    fn closed_form(m: u64, order: usize) -> Vec<f64> {
        let mf = m as f64;
        let t = |k: u64| k as f64 / mf;
        let s = |p: i32| (1..=m).map(|k| t(k).powi(p)).sum::<f64>();
        match order {
            1 => {
                let s2: f64 = (1..=m).map(|k| 2.0 * (k * k) as f64).sum();
                (1..=m).map(|k| k as f64 / s2).collect()
            }
            3 => {
                let (s2, s4, s6) = (2.0 * s(2), 2.0 * s(4), 2.0 * s(6));
                let det = s2 * s6 - s4 * s4;
                (1..=m)
                    .map(|k| (s6 * t(k) - s4 * t(k).powi(3)) / det / mf)
                    .collect()
            }
            _ => {
                let (s2, s4, s6, s8, s10) = (s(2), s(4), s(6), s(8), s(10));
                let det = s2 * (s6 * s10 - s8 * s8) - s4 * (s4 * s10 - s8 * s6)
                    + s6 * (s4 * s8 - s6 * s6);
                let (c1, c3, c5) = (s6 * s10 - s8 * s8, s6 * s8 - s4 * s10, s4 * s8 - s6 * s6);
                (1..=m)
                    .map(|k| {
                        let t2 = t(k) * t(k);
                        0.5 / mf * t(k) * (c1 + t2 * (c3 + t2 * c5)) / det
                    })
                    .collect()
            }
        }
    }

    fn quintic(m: u64) -> OddSlope {
        OddSlope::fit(m, 5)
    }

    #[test]
    fn kernel_weights_from_the_savgol_fit_equal_the_closed_forms() {
        for (order, kernel) in [
            (1, OddSlope::linear as fn(u64) -> OddSlope),
            (3, OddSlope::cubic),
            (5, quintic),
        ] {
            for m in [
                order as u64 / 2 + 1,
                4,
                16,
                40,
                64,
                127,
                MAX_ODD_HALF as u64,
            ] {
                let k = kernel(m);
                let want = closed_form(m, order);
                let scale = want.iter().fold(0.0f64, |a, w| a.max(w.abs()));
                for (i, w) in want.iter().enumerate() {
                    let d = (k.w[i + 1] - w).abs() / scale;
                    assert!(
                        d < 1e-12,
                        "order {order}, m {m}, k {}: {} vs {w}",
                        i + 1,
                        k.w[i + 1]
                    );
                }
            }
        }
        // Below the points an order needs, the fit drops to the highest order they determine.
        let close =
            |a: &OddSlope, b: &OddSlope| a.w.iter().zip(&b.w).all(|(x, y)| (x - y).abs() < 1e-12);
        assert!(close(&quintic(2), &OddSlope::cubic(2)));
        assert!(close(&OddSlope::cubic(1), &OddSlope::linear(1)));
    }

    #[test]
    fn sliding_slopes_find_the_same_extremum_as_direct_ones() {
        let x = signal(1024);
        let f = |i: u64| x[i as usize];
        for h in [3u64, 17, 60, 127] {
            for sign in [-1.0f32, 1.0] {
                let (lo, hi) = (h + 2, 1023 - h - 2);
                let line = OddSlope::linear(h);
                let (p, v) = steepest(&f, lo, hi, &line, sign);
                let direct = |c| sign * line.at(&f, c) as f32;
                let (pd, vd) = steepest_of(&direct, lo, hi, h, VERTEX_TOP);
                let vd = sign * vd;
                assert!((p - pd).abs() < 1e-3, "h {h} sign {sign}: {p} vs {pd}");
                assert!(
                    (v - vd).abs() <= 1e-4 * vd.abs().max(1.0),
                    "h {h}: {v} vs {vd}"
                );
            }
        }
    }

    #[test]
    fn grid_slopes_in_lanes_are_bit_identical_to_one_centre_at_a_time() {
        let x = signal(1024);
        let mut grid = [0.0f32; TEMPLATE_POINTS];
        grid.copy_from_slice(&x[300..300 + TEMPLATE_POINTS]);
        let f = |i: u64| grid[i as usize];
        for m in [2u64, 3, 5, 16, 33, 64] {
            let kernel = OddSlope::fit(m, 5);
            let m_ = m as usize;
            // Ranges shorter than a block, not a multiple of it (18 centres about the
            // middle, where the kernel fits), and the widest.
            let top = TEMPLATE_POINTS - 1 - m_;
            let middle = (
                (TEMPLATE_POINTS / 2 - 8).max(m_),
                (TEMPLATE_POINTS / 2 + 9).min(top),
            );
            for (lo, hi) in [((m_ + 2).min(top), (m_ + 4).min(top)), middle, (m_, top)] {
                let mut one = [0.0f64; TEMPLATE_POINTS];
                kernel.on_grid::<1, 8>(&grid, lo, hi, &mut one);
                let mut four = [0.0f64; TEMPLATE_POINTS];
                kernel.on_grid::<4, 4>(&grid, lo, hi, &mut four);
                for c in lo..=hi {
                    let direct = kernel.at(&f, c as u64);
                    assert_eq!(one[c].to_bits(), direct.to_bits(), "m {m}, c {c}");
                    // Four partial sums, term k into sum (k − 1) mod 4, written plainly.
                    let mut acc = [0.0f64; 4];
                    for k in 1..=m_ {
                        acc[(k - 1) % 4] += kernel.w[k] * (grid[c + k] - grid[c - k]) as f64;
                    }
                    let want = (acc[0] + acc[1]) + (acc[2] + acc[3]);
                    assert_eq!(four[c].to_bits(), want.to_bits(), "m {m}, c {c}");
                }
            }
        }
    }

    #[test]
    fn a_kernel_cache_gives_the_fit_of_the_width_asked_for() {
        let mut cache = CachedSlope::new(5);
        // More widths than it keeps, revisited out of order.
        let widths = [
            4u64, 9, 4, 12, 30, 9, 17, 4, 200, 3, 21, 40, 6, 25, 50, 14, 60, 33, 8, 70, 4, 45, 12,
        ];
        let distinct = widths
            .iter()
            .enumerate()
            .filter(|(i, m)| !widths[..*i].contains(m))
            .count();
        assert!(distinct > CACHED_KERNELS);
        for m in widths {
            let want = OddSlope::fit(m, 5);
            let got = cache.get(m);
            assert_eq!(got.m, want.m);
            assert!(
                got.w
                    .iter()
                    .zip(&want.w)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
            assert_eq!(cache.current().m, want.m);
            // Fitting the neighbours ahead changes neither the kernel in use nor what a later
            // width gets.
            while cache.prefetch() {}
            assert_eq!(cache.current().m, want.m.min(MAX_ODD_HALF as u64));
            for n in [want.m - 1, want.m + 1] {
                let n = n.min(MAX_ODD_HALF as u64);
                assert!(
                    cache.kernels.iter().any(|k| k.m == n),
                    "neighbour {n} of {m}"
                );
            }
        }
    }

    #[test]
    fn odd_fits_are_exact_on_polynomials_of_their_order() {
        // Slope at c of p(t) = Σ aⱼ (t − c)ʲ is a₁: the cubic fit must be exact up to degree
        // 4 (even terms cancel in x(c + k) − x(c − k)), the quintic up to degree 6.
        let c = 200u64;
        fn poly(coef: [f64; 7], c: u64) -> impl Fn(u64) -> f32 {
            move |i: u64| {
                let t = (i as f64 - c as f64) / 50.0;
                coef.iter().rev().fold(0.0, |acc, a| acc * t + a) as f32
            }
        }
        let quartic = poly([1.0, 2.0, -3.0, 0.5, 0.25, 0.0, 0.0], c);
        let sextic = poly([1.0, 2.0, -3.0, 0.5, 0.25, -0.4, 0.1], c);
        for m in [4u64, 20, 60] {
            let cubic = OddSlope::cubic(m).at(&quartic, c);
            assert!((cubic - 2.0 / 50.0).abs() < 2e-5, "cubic m {m}: {cubic}");
            let fifth = quintic(m).at(&sextic, c);
            assert!((fifth - 2.0 / 50.0).abs() < 2e-5, "quintic m {m}: {fifth}");
        }
        // And the quintic fit is not exact by accident of a too-low order: the cubic one
        // misses the fifth-degree term.
        let cubic = OddSlope::cubic(60).at(&sextic, c);
        assert!(
            (cubic - 2.0 / 50.0).abs() > 1e-4,
            "cubic on a sextic: {cubic}"
        );
    }
}
