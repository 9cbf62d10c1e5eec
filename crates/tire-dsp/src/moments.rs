//! Exact Savitzky–Golay for integer sensor counts, O(1) per sample whatever the window.
//!
//! A least-squares polynomial fit over a window only sees the window's *moments*
//! `M_r = Σ_k k^r x[c+k]` (k = −m..m around the centre c): the fitted value at the centre is
//! `Σ_j n_j M_j / D` and the fitted slope `Σ_j n'_j M_j / D'`, with integer `n_j`, `D`
//! computed once, exactly, from the normal equations (fraction-free, checked `i128`):
//! [`IntSavGolCoeffs`].
//!
//! [`SlidingSavGol`] / [`SlidingSavGolCoeffs`] slide the moments of one fixed window in
//! wrapping `i64` (oldest sample out, newest in, binomial re-centring), streaming (`push`)
//! or over a slice (`value_valid`, `slope_valid`, `numerators_valid`), evaluated in `i64`
//! when provably safe. The Python `savgol` runs it on integer arrays; the chain itself smooths
//! `f32` m/s² with [`crate::savgol`], and the edge detector uses neither (its slopes are the
//! kernels of `edges/slope.rs`).

use crate::error::ConfigError;
use crate::real::Real;
use crate::savgol::check_window;

/// Highest polynomial order of the exact integer path.
pub const MAX_INT_ORDER: usize = 5;
const NM: usize = MAX_INT_ORDER + 1;

/// An exact rational `num / den` (`den > 0`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Ratio {
    /// Numerator.
    pub num: i128,
    /// Denominator, positive.
    pub den: i128,
}

impl Ratio {
    /// Nearest `f64` (one rounding of each integer, one division).
    #[inline]
    pub fn to_f64(self) -> f64 {
        self.num as f64 / self.den as f64
    }
}

fn gcd(mut a: i128, mut b: i128) -> i128 {
    a = a.abs();
    b = b.abs();
    while b != 0 {
        let t = a % b;
        a = b;
        b = t;
    }
    a
}

/// Checked rational arithmetic on reduced `i128` fractions, for construction only.
#[derive(Debug, Clone, Copy)]
struct Q {
    n: i128,
    d: i128,
}

impl Q {
    const ZERO: Q = Q { n: 0, d: 1 };
    fn int(n: i128) -> Q {
        Q { n, d: 1 }
    }
    fn new(n: i128, d: i128) -> Option<Q> {
        if d == 0 {
            return None;
        }
        let g = gcd(n, d).max(1);
        let (mut n, mut d) = (n / g, d / g);
        if d < 0 {
            n = n.checked_neg()?;
            d = d.checked_neg()?;
        }
        Some(Q { n, d })
    }
    fn mul(self, o: Q) -> Option<Q> {
        let g1 = gcd(self.n, o.d).max(1);
        let g2 = gcd(o.n, self.d).max(1);
        Q::new(
            (self.n / g1).checked_mul(o.n / g2)?,
            (self.d / g2).checked_mul(o.d / g1)?,
        )
    }
    fn div(self, o: Q) -> Option<Q> {
        self.mul(Q::new(o.d, o.n)?)
    }
    fn sub(self, o: Q) -> Option<Q> {
        let g = gcd(self.d, o.d).max(1);
        let n = self
            .n
            .checked_mul(o.d / g)?
            .checked_sub(o.n.checked_mul(self.d / g)?)?;
        Q::new(n, (self.d / g).checked_mul(o.d)?)
    }
}

/// Solves `A c = e_0` exactly for a small positive-definite `A` (Gauss–Jordan on reduced
/// fractions). `None` on overflow.
fn solve_e0(a: &[[i128; NM]; NM], n: usize) -> Option<[Q; NM]> {
    let mut m = [[Q::ZERO; NM + 1]; NM];
    for i in 0..n {
        for j in 0..n {
            m[i][j] = Q::int(a[i][j]);
        }
        m[i][NM] = Q::int(i128::from(i == 0));
    }
    for c in 0..n {
        // Positive definite: the pivot is never zero without swapping.
        let piv = m[c][c];
        if piv.n == 0 {
            return None;
        }
        for r in 0..n {
            if r == c || m[r][c].n == 0 {
                continue;
            }
            let f = m[r][c].div(piv)?;
            for j in (c..n).chain(core::iter::once(NM)) {
                m[r][j] = m[r][j].sub(f.mul(m[c][j])?)?;
            }
        }
    }
    let mut out = [Q::ZERO; NM];
    for i in 0..n {
        out[i] = m[i][NM].div(m[i][i])?;
    }
    Some(out)
}

/// Exact integer weights of one (window, order) fit: value and slope as combinations of the
/// window moments.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IntSavGolCoeffs {
    window: usize,
    order: usize,
    value_num: [i128; NM],
    value_den: i128,
    slope_num: [i128; NM],
    slope_den: i128,
}

impl IntSavGolCoeffs {
    /// Exact weights for an odd `window` (≤ 255) and `order ≤ MAX_INT_ORDER`. Fails if the
    /// combination could overflow `i128` for 16-bit inputs.
    pub fn new(window: usize, order: usize) -> Result<Self, ConfigError> {
        check_window(window, order, 255)?;
        if order > MAX_INT_ORDER {
            return Err(ConfigError::IntegerOrderTooHigh {
                order,
                max: MAX_INT_ORDER,
            });
        }
        let overflow = ConfigError::IntegerOverflow { window, order };
        let m = (window / 2) as i128;
        let n = order + 1;
        // Power sums S_q = Σ_k k^q, q = 0..2p; Hankel matrix H_ij = S_{i+j}.
        let mut s = [0i128; 2 * NM];
        for k in -m..=m {
            let mut pw = 1i128;
            for q in s.iter_mut().take(2 * n - 1) {
                *q += pw;
                pw *= k;
            }
        }
        // The normal equations split by parity (S_q = 0 for odd q): the value at the centre
        // needs only even moments, the slope only odd ones. Solving the two halves keeps every
        // intermediate small enough for i128 up to (255, 5).
        let sub = |parity: usize| -> Option<([i128; NM], i128)> {
            let idx = |i: usize| 2 * i + parity;
            let k = (order + 1 - parity).div_ceil(2);
            let mut a = [[0i128; NM]; NM];
            for (i, row) in a.iter_mut().enumerate().take(k) {
                for (j, v) in row.iter_mut().enumerate().take(k) {
                    *v = s[idx(i) + idx(j)];
                }
            }
            let c = solve_e0(&a, k)?;
            // Common denominator, then integer numerators in monomial order.
            let mut den = 1i128;
            for q in c.iter().take(k) {
                den = (den / gcd(den, q.d).max(1)).checked_mul(q.d)?;
            }
            let mut num = [0i128; NM];
            for (i, q) in c.iter().enumerate().take(k) {
                num[idx(i)] = q.n.checked_mul(den / q.d)?;
            }
            Some((num, den))
        };
        let (value_num, value_den) = sub(0).ok_or(overflow)?;
        let (slope_num, slope_den) = if order >= 1 {
            sub(1).ok_or(overflow)?
        } else {
            ([0; NM], 1)
        };
        // Overflow bound for |x| ≤ 2^15: |M_j| ≤ 2^15 Σ_k |k|^j, Σ_j |n_j| |M_j| ≤ i128::MAX.
        let bound = |num: &[i128; NM]| -> Option<()> {
            let mut total = 0i128;
            for (j, nj) in num.iter().enumerate().take(n) {
                let mut mj = 0i128;
                for k in -m..=m {
                    mj = mj.checked_add(k.abs().checked_pow(j as u32)?)?;
                }
                let mj = mj.checked_mul(1 << 15)?;
                if mj > i64::MAX as i128 {
                    return None;
                }
                total = total.checked_add(nj.abs().checked_mul(mj)?)?;
            }
            Some(())
        };
        bound(&value_num).ok_or(overflow)?;
        bound(&slope_num).ok_or(overflow)?;
        Ok(Self {
            window,
            order,
            value_num,
            value_den,
            slope_num,
            slope_den,
        })
    }

    /// Window length, samples.
    pub fn window(&self) -> usize {
        self.window
    }

    /// Polynomial order.
    pub fn order(&self) -> usize {
        self.order
    }

    /// Half window `(W−1)/2`: the streaming lag, samples.
    pub fn delay_samples(&self) -> usize {
        self.window / 2
    }

    /// Integer weights and denominator of the fitted value: `Σ_j num[j]·M_j / den`.
    pub fn value_weights(&self) -> (&[i128], i128) {
        (&self.value_num[..=self.order], self.value_den)
    }

    /// Integer weights and denominator of the fitted slope per sample.
    pub fn slope_weights(&self) -> (&[i128], i128) {
        (&self.slope_num[..=self.order], self.slope_den)
    }

    /// Fitted value and slope (per sample) at the window centre from its moments.
    #[inline]
    pub fn evaluate(&self, moments: &[i64; NM]) -> (Ratio, Ratio) {
        let mut v = 0i128;
        let mut s = 0i128;
        let n = self.order + 1;
        for ((m, vn), sn) in moments[..n]
            .iter()
            .zip(&self.value_num[..n])
            .zip(&self.slope_num[..n])
        {
            // Cannot overflow: bounded at construction for 16-bit inputs.
            v += vn * *m as i128;
            s += sn * *m as i128;
        }
        (
            Ratio {
                num: v,
                den: self.value_den,
            },
            Ratio {
                num: s,
                den: self.slope_den,
            },
        )
    }
}

/// Output of the integer smoother for one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IntSmoothed {
    /// Absolute index of the sample the output refers to (the window centre).
    pub index: u64,
    /// Fitted value, counts.
    pub value: Ratio,
    /// Fitted slope, counts per sample.
    pub slope: Ratio,
}

/// Binomial coefficients `C(r, s)` of the moment re-centring.
const BINOM: [[i64; NM]; NM] = {
    let mut b = [[0i64; NM]; NM];
    let mut r = 0;
    while r < NM {
        b[r][0] = 1;
        let mut s = 1;
        while s <= r {
            b[r][s] = b[r - 1][s - 1] + if s < r { b[r - 1][s] } else { 0 };
            s += 1;
        }
        r += 1;
    }
    b
};

/// Configuration of the fixed-window exact smoother [`SlidingSavGol`]: window, the integer
/// weights of [`IntSavGolCoeffs`] and, when the construction-time bound allows it, the same
/// weights in `i64`.
///
/// `ORDER` (≤ [`MAX_INT_ORDER`]) is a const generic so the moment recurrence and the
/// evaluation unroll completely and the `ORDER + 1` moments stay in registers: the chain's
/// case is `SlidingSavGolCoeffs<2>` (value from M₀, M₂; slope from M₁ alone). Orders 2 and 3 have
/// the same value weights; the slope differs.
///
/// With the window fixed, the window moments themselves can slide: remove the oldest sample, add the
/// newest, re-centre with the binomial shift `M'_r = Σ_s C(r,s) (−1)^{r−s} T_s`
/// (`M'₁ = T₁ − T₀`, `M'₂ = T₂ − 2T₁ + T₀`, …). All of it is wrapping `i64`: every state is
/// congruent modulo 2⁶⁴ to the true window moments, and the true moments of 16-bit samples
/// fit in `i64` (|M₅| < 2⁵⁷ at W = 255), so the state *is* the true moments after any
/// number of samples — no drift, no re-sync, nothing that depends on an absolute index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SlidingSavGolCoeffs<const ORDER: usize> {
    exact: IntSavGolCoeffs,
    /// `(−h)^r`: weight of the sample leaving the window, in the old centre's coordinates.
    leave_pow: [i64; NM],
    /// `(h+1)^r`: weight of the sample entering the window, in the old centre's coordinates.
    enter_pow: [i64; NM],
    value_num: [i64; NM],
    slope_num: [i64; NM],
    /// True when `Σ_j |n_j|·max|M_j| ≤ i64::MAX` for value and slope: evaluate in `i64`.
    narrow: bool,
    /// Orders 2 and 3 with `narrow`: `[h, n₂, n₀ + n₂h², n₀ + n₂(h+1)²]`, the constants of
    /// the value-only recurrence (see [`value_valid`](Self::value_valid)).
    quadratic: Option<[i64; 4]>,
}

// Indexing parallel fixed arrays by moment order reads like the formulas and unrolls with the
// const bound; iterator chains over four arrays would not be clearer.
#[allow(clippy::needless_range_loop)]
impl<const ORDER: usize> SlidingSavGolCoeffs<ORDER> {
    /// Exact weights for an odd `window ≤ 255` at order `ORDER`.
    pub fn new(window: usize) -> Result<Self, ConfigError> {
        const { assert!(ORDER <= MAX_INT_ORDER, "ORDER above MAX_INT_ORDER") };
        let exact = IntSavGolCoeffs::new(window, ORDER)?;
        let h = (window / 2) as i64;
        let mut leave_pow = [0i64; NM];
        let mut enter_pow = [0i64; NM];
        let (mut lp, mut ep) = (1i64, 1i64);
        for r in 0..ORDER + 1 {
            leave_pow[r] = lp;
            enter_pow[r] = ep;
            // |h+1|^5 ≤ 128^5 = 2^35: no overflow.
            lp *= -h;
            ep *= h + 1;
        }
        // i64 evaluation is exact when the largest possible |Σ_j n_j M_j| fits: bound each
        // moment by 2^15 Σ_k |k|^j (16-bit samples), in i128.
        let fits = |num: &[i128; NM]| -> Option<[i64; NM]> {
            let mut total = 0i128;
            let mut out = [0i64; NM];
            for j in 0..ORDER + 1 {
                let mut mj = 0i128;
                for k in -h..=h {
                    mj += i128::from(k.unsigned_abs()).pow(j as u32);
                }
                total = total.checked_add(num[j].checked_abs()?.checked_mul(mj << 15)?)?;
                out[j] = i64::try_from(num[j]).ok()?;
            }
            (total <= i128::from(i64::MAX)).then_some(out)
        };
        let (value, slope) = (fits(&exact.value_num), fits(&exact.slope_num));
        let narrow = value.is_some() && slope.is_some();
        let quadratic = match (ORDER, value) {
            (2 | 3, Some(v)) if narrow => {
                // Constants below h·2^15 · |n| stay far inside i64 whenever `narrow` holds.
                let (n0, n2) = (v[0], v[2]);
                Some([h, n2, n0 + n2 * h * h, n0 + n2 * (h + 1) * (h + 1)])
            }
            _ => None,
        };
        Ok(Self {
            exact,
            leave_pow,
            enter_pow,
            value_num: value.unwrap_or([0; NM]),
            slope_num: slope.unwrap_or([0; NM]),
            narrow,
            quadratic,
        })
    }

    /// Window length, samples.
    #[inline]
    pub fn window(&self) -> usize {
        self.exact.window()
    }

    /// Half window `(W−1)/2`: the streaming lag, samples.
    #[inline]
    pub fn delay_samples(&self) -> usize {
        self.exact.delay_samples()
    }

    /// The general integer weights (same fit, same exact values).
    pub fn exact(&self) -> &IntSavGolCoeffs {
        &self.exact
    }

    /// Denominator of the fitted value (`value = numerator / value_den`).
    pub fn value_den(&self) -> i128 {
        self.exact.value_den
    }

    /// Denominator of the fitted slope per sample.
    pub fn slope_den(&self) -> i128 {
        self.exact.slope_den
    }

    /// True when value and slope are evaluated in `i64` (the construction-time bound proves
    /// it cannot overflow); otherwise they are evaluated in `i128`, equally exact.
    pub fn evaluates_in_i64(&self) -> bool {
        self.narrow
    }

    /// Moments of `x[..W]` about its centre, directly (start of a block).
    #[inline]
    fn initial_moments(&self, x: &[i16]) -> [i64; NM] {
        let h = self.delay_samples() as i64;
        let mut m = [0i64; NM];
        for (k, &v) in (-h..=h).zip(x) {
            let mut term = i64::from(v);
            for mr in m.iter_mut().take(ORDER + 1) {
                *mr = mr.wrapping_add(term);
                term = term.wrapping_mul(k);
            }
        }
        m
    }

    /// Slides the window moments by one sample: `leaving` out, `entering` in, centre + 1.
    #[inline(always)]
    fn slide(&self, m: &mut [i64; NM], leaving: i16, entering: i16) {
        let (o, n) = (i64::from(leaving), i64::from(entering));
        // T_r = M_r − (−h)^r·o + (h+1)^r·n  (old centre), then shift the centre by one:
        // M'_r = Σ_s C(r,s) (−1)^{r−s} T_s. With ORDER const, BINOM and the signs fold.
        // The first two weights need no table: (h+1)⁰·n − (−h)⁰·o = n − o, and
        // (h+1)·n − (−h)·o = h·(n + o) + n, one multiplication instead of two.
        let h = self.delay_samples() as i64;
        let mut t = [0i64; NM];
        t[0] = m[0].wrapping_add(n.wrapping_sub(o));
        if ORDER >= 1 {
            t[1] = m[1].wrapping_add(h.wrapping_mul(n.wrapping_add(o)).wrapping_add(n));
        }
        for r in 2..ORDER + 1 {
            let d = self.enter_pow[r]
                .wrapping_mul(n)
                .wrapping_sub(self.leave_pow[r].wrapping_mul(o));
            t[r] = m[r].wrapping_add(d);
        }
        for r in 0..ORDER + 1 {
            let mut acc = 0i64;
            for s in 0..r + 1 {
                let term = BINOM[r][s].wrapping_mul(t[s]);
                acc = if (r - s) % 2 == 0 {
                    acc.wrapping_add(term)
                } else {
                    acc.wrapping_sub(term)
                };
            }
            m[r] = acc;
        }
    }

    /// Value and slope numerators in `i64` (only when [`evaluates_in_i64`](Self::evaluates_in_i64)).
    #[inline(always)]
    fn eval_narrow(&self, m: &[i64; NM]) -> (i64, i64) {
        let (mut v, mut s) = (0i64, 0i64);
        // The value weights are zero on odd moments and the slope weights on even ones.
        for j in 0..ORDER + 1 {
            if j % 2 == 0 {
                v += self.value_num[j] * m[j];
            } else {
                s += self.slope_num[j] * m[j];
            }
        }
        (v, s)
    }

    /// Value and slope numerators in `i128` (always exact for 16-bit samples).
    #[inline(always)]
    fn eval_wide(&self, m: &[i64; NM]) -> (i128, i128) {
        let (mut v, mut s) = (0i128, 0i128);
        for j in 0..ORDER + 1 {
            if j % 2 == 0 {
                v += self.exact.value_num[j] * i128::from(m[j]);
            } else {
                s += self.exact.slope_num[j] * i128::from(m[j]);
            }
        }
        (v, s)
    }

    /// Runs the window over every valid position of `x` (at most `out.len()` of them),
    /// writing `f(moments)` for each. The moments live in locals the whole loop.
    #[inline(always)]
    fn walk<O>(&self, x: &[i16], out: &mut [O], f: impl Fn(&[i64; NM]) -> O) -> usize {
        let w = self.window();
        if x.len() < w || out.is_empty() {
            return 0;
        }
        let n = (x.len() - w + 1).min(out.len());
        let mut m = self.initial_moments(x);
        let (first, rest) = out[..n].split_first_mut().expect("n ≥ 1");
        *first = f(&m);
        for ((slot, &leaving), &entering) in rest.iter_mut().zip(x).zip(&x[w..]) {
            self.slide(&mut m, leaving, entering);
            *slot = f(&m);
        }
        n
    }

    /// Block API, "valid" part only: `y[i] = scale · value at x[i + (W−1)/2]` for every
    /// window inside `x` (e.g. `scale` = m/s² per count). Exact integer value, then one
    /// rounding of the numerator and one multiplication by `scale / den`. Returns the number
    /// of outputs written (`x.len() − W + 1`, limited by `y.len()`; 0 if `x` is too short).
    ///
    /// Orders 2 and 3 (the chain's case; their value weights coincide) run a value-only
    /// recurrence with four multiplications per sample: with `d = n − o` (entering, leaving),
    /// `M₀' = M₀ + d`, `M₁' = M₁ − M₀ + h(n + o) + o`, and the value numerator
    /// `V = n₀M₀ + n₂M₂` itself as state, `V' = V + n₂(M₀ − 2M₁) + (n₀ + n₂h²)·n − (n₀ + n₂(h+1)²)·o`
    /// (from `M₂' = M₂ − 2M₁ + M₀ + h²n − (h+1)²o`). Wrapping `i64` again: the state is
    /// congruent to the true, bounded `V`, hence equal to it.
    pub fn value_valid<T: Real>(&self, x: &[i16], scale: f64, y: &mut [T]) -> usize {
        let k = scale / self.exact.value_den as f64;
        if let Some(q) = self.quadratic {
            return self.quadratic_value_valid(q, x, k, y);
        }
        if self.narrow {
            self.walk(x, y, |m| T::from_f64(self.eval_narrow(m).0 as f64 * k))
        } else {
            self.walk(x, y, |m| T::from_f64(self.eval_wide(m).0 as f64 * k))
        }
    }

    #[inline(always)]
    fn quadratic_value_valid<T: Real>(&self, q: [i64; 4], x: &[i16], k: f64, y: &mut [T]) -> usize {
        let w = self.window();
        if x.len() < w || y.is_empty() {
            return 0;
        }
        let n_out = (x.len() - w + 1).min(y.len());
        let [h, n2, c_enter, c_leave] = q;
        let m = self.initial_moments(x);
        let (mut m0, mut m1) = (m[0], m[1]);
        let mut v = self.eval_narrow(&m).0;
        let (first, rest) = y[..n_out].split_first_mut().expect("n_out ≥ 1");
        *first = T::from_f64(v as f64 * k);
        for ((slot, &leaving), &entering) in rest.iter_mut().zip(x).zip(&x[w..]) {
            let (o, n) = (i64::from(leaving), i64::from(entering));
            v = v
                .wrapping_add(n2.wrapping_mul(m0.wrapping_sub(m1.wrapping_add(m1))))
                .wrapping_add(c_enter.wrapping_mul(n))
                .wrapping_sub(c_leave.wrapping_mul(o));
            m1 = m1
                .wrapping_sub(m0)
                .wrapping_add(h.wrapping_mul(n + o))
                .wrapping_add(o);
            m0 = m0.wrapping_add(n - o);
            *slot = T::from_f64(v as f64 * k);
        }
        n_out
    }

    /// Like [`value_valid`](Self::value_valid) for the slope per sample (times `scale`;
    /// pass `scale · fs` for units per second).
    pub fn slope_valid<T: Real>(&self, x: &[i16], scale: f64, y: &mut [T]) -> usize {
        let k = scale / self.exact.slope_den as f64;
        if self.narrow {
            self.walk(x, y, |m| T::from_f64(self.eval_narrow(m).1 as f64 * k))
        } else {
            self.walk(x, y, |m| T::from_f64(self.eval_wide(m).1 as f64 * k))
        }
    }

    /// Block API with exact results: `out[i] = (value numerator, slope numerator)` at
    /// `x[i + (W−1)/2]`, over [`value_den`](Self::value_den) and
    /// [`slope_den`](Self::slope_den). Returns the number of outputs written.
    pub fn numerators_valid(&self, x: &[i16], out: &mut [(i128, i128)]) -> usize {
        if self.narrow {
            self.walk(x, out, |m| {
                let (v, s) = self.eval_narrow(m);
                (i128::from(v), i128::from(s))
            })
        } else {
            self.walk(x, out, |m| self.eval_wide(m))
        }
    }
}

/// Streaming state of the fixed-window exact smoother: the last `W` samples in a ring of `R`
/// (power of two, ≥ W) and the current window moments. Allocation-free; one
/// [`SlidingSavGolCoeffs`] may drive many states.
///
/// Output equals the direct form `Σ_j n_j M_j` of [`IntSavGolCoeffs`] sample for sample
/// (tests/sliding_savgol.rs).
#[derive(Debug, Clone)]
pub struct SlidingSavGol<const ORDER: usize, const R: usize = 256> {
    ring: [i16; R],
    moments: [i64; NM],
    /// Samples pushed since the last reset (saturating is irrelevant: 2⁶⁴ samples).
    pushed: u64,
    first_index: u64,
}

impl<const ORDER: usize, const R: usize> SlidingSavGol<ORDER, R> {
    const MASK: usize = {
        assert!(R.is_power_of_two(), "ring length must be a power of two");
        R - 1
    };

    /// Empty state for `coeffs`, first sample at index 0. Fails if the window exceeds `R`.
    pub fn new(coeffs: &SlidingSavGolCoeffs<ORDER>) -> Result<Self, ConfigError> {
        Self::starting_at(coeffs, 0)
    }

    /// Empty state whose first sample has absolute index `first_index` (only the reported
    /// [`IntSmoothed::index`] depends on it).
    pub fn starting_at(
        coeffs: &SlidingSavGolCoeffs<ORDER>,
        first_index: u64,
    ) -> Result<Self, ConfigError> {
        let window = coeffs.window();
        if window > R {
            return Err(ConfigError::WindowTooLarge { window, max: R });
        }
        let _ = Self::MASK;
        Ok(Self {
            ring: [0; R],
            moments: [0; NM],
            pushed: 0,
            first_index,
        })
    }

    /// Forgets all samples; the next one gets index `first_index`.
    pub fn reset(&mut self, first_index: u64) {
        self.ring = [0; R];
        self.moments = [0; NM];
        self.pushed = 0;
        self.first_index = first_index;
    }

    /// Pushes one count; once a full window is held, returns the exact value and slope at its
    /// centre (the sample pushed `(W−1)/2` calls ago).
    #[inline]
    pub fn push(&mut self, coeffs: &SlidingSavGolCoeffs<ORDER>, x: i16) -> Option<IntSmoothed> {
        let w = coeffs.window();
        let pos = self.pushed as usize;
        // Before the window is full the slot W back was never written since the reset and
        // holds 0: the filling window is the true one padded with zeros, so its moments are
        // exact as soon as W samples are in.
        let leaving = self.ring[pos.wrapping_sub(w) & Self::MASK];
        self.ring[pos & Self::MASK] = x;
        coeffs.slide(&mut self.moments, leaving, x);
        self.pushed += 1;
        if self.pushed < w as u64 {
            return None;
        }
        let index = self
            .first_index
            .wrapping_add(self.pushed - 1 - coeffs.delay_samples() as u64);
        let (num_v, num_s) = if coeffs.narrow {
            let (v, s) = coeffs.eval_narrow(&self.moments);
            (i128::from(v), i128::from(s))
        } else {
            coeffs.eval_wide(&self.moments)
        };
        Some(IntSmoothed {
            index,
            value: Ratio {
                num: num_v,
                den: coeffs.exact.value_den,
            },
            slope: Ratio {
                num: num_s,
                den: coeffs.exact.slope_den,
            },
        })
    }

    /// The current window moments `M_r`, r = 0..=ORDER, about the centre of the last `W`
    /// samples (zeros stand for samples not yet pushed).
    pub fn moments(&self) -> [i64; NM] {
        self.moments
    }
}
