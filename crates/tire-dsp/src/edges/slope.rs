//! Slope kernels of the edge timing: least-squares first derivatives of a sampled signal and
//! the sub-sample position of their extremum.

use super::tuning::{LSQ_TOP, TEMPLATE_POINTS, VERTEX_TOP};

/// Least-squares slope (per sample) of the signal `x` at `c`, half-width `h` (the SG
/// first-derivative weights of order 1 and 2 are the same: `k / Σk²`).
pub(super) fn slope_at<F: Fn(u64) -> f32>(x: &F, c: u64, h: u64) -> f32 {
    let mut acc = 0.0f32;
    for k in 1..=h {
        acc += k as f32 * (x(c + k) - x(c - k));
    }
    let s2 = (h * (h + 1) * (2 * h + 1) / 3) as f32;
    acc / s2
}

/// Most slope values [`steepest`] keeps at once (the edge search spans at most a quarter of
/// the longest plausible patch, `H / 4`, on either side plus one derivative window; a longer
/// span falls back to evaluating every slope directly).
const SLOPE_SCRATCH: usize = 2048;

/// Sub-sample extremum of the slope over `[lo, hi]`; `sign` −1 for the steepest fall, +1
/// for the steepest rise. Returns (position in samples, slope per sample).
///
/// The slopes of consecutive centres are slid in O(1) each instead of O(h): with the window
/// sum `A(c)`, `S(c + 1) = S(c) + h·x(c − h) + (h + 1)·x(c + h + 1) − A(c + 1)` for
/// `S(c) = Σₖ k·(x(c + k) − x(c − k))`. In f64 the terms (integer multiples of f32 values)
/// add exactly, so nothing drifts along the span; this was ~70 % of the detector's time.
pub(super) fn steepest<F: Fn(u64) -> f32>(
    x: &F,
    lo: u64,
    hi: u64,
    h: u64,
    sign: f32,
) -> (f64, f32) {
    let n = (hi - lo + 1) as usize;
    if n > SLOPE_SCRATCH {
        let (pos, v) = steepest_of(&|c| sign * slope_at(x, c, h), lo, hi, h, VERTEX_TOP);
        return (pos, sign * v);
    }
    let mut slopes = [0.0f32; SLOPE_SCRATCH];
    let s2 = (h * (h + 1) * (2 * h + 1) / 3) as f64;
    let hf = h as f64;
    let (mut a, mut acc) = (0.0f64, 0.0f64);
    for k in 0..=2 * h {
        let v = x(lo - h + k) as f64;
        a += v;
        acc += (k as f64 - hf) * v;
    }
    slopes[0] = sign * (acc / s2) as f32;
    for (i, slot) in slopes.iter_mut().enumerate().take(n).skip(1) {
        let c = lo + i as u64 - 1;
        let out = x(c - h) as f64;
        let inn = x(c + h + 1) as f64;
        a += inn - out;
        acc += hf * out + (hf + 1.0) * inn - a;
        *slot = sign * (acc / s2) as f32;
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

/// Largest half-width of the odd-polynomial derivatives on a template, grid points.
pub(super) const MAX_ODD_HALF: usize = TEMPLATE_POINTS / 2;

/// Least-squares slope (per sample) from a fit of odd polynomial terms to the antisymmetric
/// part `x(c + k) − x(c − k)`, `k = 1..=m`: order 3 (`k, k³`) has much less bias on a curved
/// slope than the linear fit of the same width, order 5 (`k, k³, k⁵`) less again (bias falls
/// with the sixth power of the window instead of the fourth). The fit is linear in the data,
/// so it is kept as fixed weights: one multiply-add per `k` and candidate centre instead of
/// the normal equations at every centre.
#[derive(Debug, Clone)]
pub(super) struct OddSlope {
    w: [f64; MAX_ODD_HALF + 1],
    m: u64,
}

impl OddSlope {
    /// Cubic fit over `c ± m`.
    pub(super) fn cubic(m: u64) -> Self {
        let m = m.min(MAX_ODD_HALF as u64);
        let (mut s2, mut s4, mut s6) = (0.0f64, 0.0, 0.0);
        for k in 1..=m {
            let k2 = (k * k) as f64;
            s2 += 2.0 * k2;
            s4 += 2.0 * k2 * k2;
            s6 += 2.0 * k2 * k2 * k2;
        }
        let det = s2 * s6 - s4 * s4;
        let mut w = [0.0f64; MAX_ODD_HALF + 1];
        for k in 1..=m {
            let kf = k as f64;
            w[k as usize] = if det.abs() < 1e-300 {
                kf / s2.max(1.0)
            } else {
                (s6 * kf - s4 * kf * kf * kf) / det
            };
        }
        Self { w, m }
    }

    /// Quintic fit over `c ± m` (`k` scaled by `m` for conditioning); the cubic one below
    /// three points.
    pub(super) fn quintic(m: u64) -> Self {
        let m = m.min(MAX_ODD_HALF as u64);
        let inv = 1.0 / m as f64;
        let (mut s2, mut s4, mut s6, mut s8, mut s10) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
        for k in 1..=m {
            let t = k as f64 * inv;
            let t2 = t * t;
            let t4 = t2 * t2;
            s2 += t2;
            s4 += t4;
            s6 += t4 * t2;
            s8 += t4 * t4;
            s10 += t4 * t4 * t2;
        }
        // Normal equations of d = 2 (a₁ t + a₃ t³ + a₅ t⁵); the slope is a₁ / m, and a₁ is
        // the first row of their inverse (cofactors over the determinant) times Σ tⁱ·d.
        let det = s2 * (s6 * s10 - s8 * s8) - s4 * (s4 * s10 - s8 * s6) + s6 * (s4 * s8 - s6 * s6);
        if m < 3 || det.abs() < 1e-300 {
            return Self::cubic(m);
        }
        let (c1, c3, c5) = (s6 * s10 - s8 * s8, s6 * s8 - s4 * s10, s4 * s8 - s6 * s6);
        let mut w = [0.0f64; MAX_ODD_HALF + 1];
        for k in 1..=m {
            let t = k as f64 * inv;
            let t2 = t * t;
            w[k as usize] = 0.5 * inv * t * (c1 + t2 * (c3 + t2 * c5)) / det;
        }
        Self { w, m }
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
    pub(super) fn steepest_lsq(
        &self,
        x: &[f32; TEMPLATE_POINTS],
        lo: u64,
        hi: u64,
        sign: f64,
    ) -> f64 {
        let mut v = [0.0f32; TEMPLATE_POINTS];
        for c in lo..=hi {
            v[c as usize] = (sign * self.at_grid(x, c as usize)) as f32;
        }
        steepest_of(&|c| v[c as usize], lo, hi, self.m, LSQ_TOP).0
    }

    /// [`at`](Self::at) on a template grid: slices instead of a closure, four partial sums
    /// (the sum is latency-bound otherwise). `m ≤ c < TEMPLATE_POINTS − m` (the callers'
    /// ranges keep `m + 2` points from either end).
    #[inline]
    pub(super) fn at_grid(&self, v: &[f32; TEMPLATE_POINTS], c: usize) -> f64 {
        let m = self.m as usize;
        let (right, left, w) = (&v[c + 1..=c + m], &v[c - m..c], &self.w[1..=m]);
        let mut acc = [0.0f64; 4];
        for (i, ((&wk, &r), &l)) in w.iter().zip(right).zip(left.iter().rev()).enumerate() {
            acc[i % 4] += wk * (r - l) as f64;
        }
        (acc[0] + acc[1]) + (acc[2] + acc[3])
    }

    /// Sub-sample extremum of this slope over `[lo, hi]` (see [`steepest`]), refined by a
    /// 3-point parabola: for the quiet mean shape on its fine grid.
    pub(super) fn steepest<F: Fn(u64) -> f32>(&self, x: &F, lo: u64, hi: u64, sign: f64) -> f64 {
        let mut best = lo;
        let mut best_v = f64::NEG_INFINITY;
        for c in lo..=hi {
            let v = sign * self.at(x, c);
            if v > best_v {
                best_v = v;
                best = c;
            }
        }
        let mut pos = best as f64;
        if best > lo && best < hi {
            let a = sign * self.at(x, best - 1);
            let c = sign * self.at(x, best + 1);
            let den = a - 2.0 * best_v + c;
            if den < 0.0 {
                pos += (0.5 * (a - c) / den).clamp(-0.5, 0.5);
            }
        }
        pos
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

    #[test]
    fn sliding_slopes_find_the_same_extremum_as_direct_ones() {
        let x = signal(1024);
        let f = |i: u64| x[i as usize];
        for h in [3u64, 17, 60, 127] {
            for sign in [-1.0f32, 1.0] {
                let (lo, hi) = (h + 2, 1023 - h - 2);
                let (p, v) = steepest(&f, lo, hi, h, sign);
                let (pd, vd) = steepest_of(&|c| sign * slope_at(&f, c, h), lo, hi, h, VERTEX_TOP);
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
            let quintic = OddSlope::quintic(m).at(&sextic, c);
            assert!(
                (quintic - 2.0 / 50.0).abs() < 2e-5,
                "quintic m {m}: {quintic}"
            );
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
