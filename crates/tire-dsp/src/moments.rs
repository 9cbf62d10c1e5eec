//! Exact Savitzky–Golay for integer sensor counts, O(1) per sample whatever the window.
//!
//! A least-squares polynomial fit over a window only sees the window's *moments*
//! `M_r = Σ_k k^r x[c+k]` (k = −m..m around the centre c): the fitted value at the centre is
//! `Σ_j n_j M_j / D` and the fitted slope `Σ_j n'_j M_j / D'`, with integer `n_j`, `D`
//! computed once, exactly, from the normal equations (fraction-free, checked `i128`).
//!
//! The moments come from running prefix sums `P_r(i) = Σ_{j≤i} j^r x_j` kept in a ring:
//! any window `[a, b]` has `Σ_{j=a}^{b} (j−c)^r x_j = Σ_s C(r,s) (−c)^{r−s} (P_s(b) − P_s(a−1))`.
//! All of it is done in wrapping `i64`: the identity is a polynomial one, so it holds modulo
//! 2^64, and the true window moment fits easily in `i64` (a 255-sample window of ±2^15 counts
//! has |M_5| < 2^57). The prefix sums therefore may wrap freely — the result is exact after
//! any number of hours, with no floating-point drift and no periodic re-sync — and one ring
//! gives the moments of *every* window length up to its size at the same O(p²) cost, which the
//! edge timing uses for derivatives at several scales.

use crate::error::ConfigError;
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

/// Running prefix moments of an integer stream in a ring of `R` entries (power of two).
#[derive(Debug, Clone)]
pub struct PrefixMoments<const R: usize = 256> {
    ring: [[i64; NM]; R],
    order: usize,
    next: u64,
    count: u64,
}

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

impl<const R: usize> PrefixMoments<R> {
    const MASK: usize = {
        assert!(R.is_power_of_two(), "ring length must be a power of two");
        R - 1
    };

    /// Empty stream whose first sample will have absolute index `first_index`, keeping moments
    /// up to `order` (≤ [`MAX_INT_ORDER`]).
    pub fn new(order: usize, first_index: u64) -> Self {
        Self {
            ring: [[0; NM]; R],
            order: order.min(MAX_INT_ORDER),
            next: first_index,
            count: 0,
        }
    }

    /// Appends the sample with the next index.
    #[inline]
    pub fn push(&mut self, x: i16) {
        let i = self.next;
        let prev = if self.count == 0 {
            [0; NM]
        } else {
            self.ring[(i.wrapping_sub(1) as usize) & Self::MASK]
        };
        let mut cur = [0i64; NM];
        let mut term = x as i64;
        let iw = i as i64;
        for r in 0..=self.order {
            cur[r] = prev[r].wrapping_add(term);
            term = term.wrapping_mul(iw);
        }
        self.ring[(i as usize) & Self::MASK] = cur;
        self.next = i.wrapping_add(1);
        self.count += 1;
    }

    /// Index the next sample will get.
    pub fn next_index(&self) -> u64 {
        self.next
    }

    /// Moments `M_r = Σ_{k=−h}^{h} k^r x[centre+k]`, r = 0..=order, or `None` if the window
    /// is not (or no longer) in the ring.
    #[inline]
    pub fn moments(&self, centre: u64, half: usize) -> Option<[i64; NM]> {
        let h = half as u64;
        let newest = self.next.wrapping_sub(1);
        // Window [centre−h, centre+h] must be pushed, and P(centre−h−1) still held (or be
        // the implicit zero before the first sample).
        let ahead = newest.wrapping_sub(centre.wrapping_add(h));
        let span = 2 * h + 1;
        if self.count == 0 || ahead >= self.count || ahead >= R as u64 || ahead + span > self.count
        {
            return None;
        }
        let before_first = ahead + span == self.count;
        if !before_first && ahead + span + 1 > R as u64 {
            return None;
        }
        let hi = self.ring[(centre.wrapping_add(h) as usize) & Self::MASK];
        let lo = if before_first {
            [0; NM]
        } else {
            self.ring[(centre.wrapping_sub(h + 1) as usize) & Self::MASK]
        };
        let mut diff = [0i64; NM];
        for r in 0..=self.order {
            diff[r] = hi[r].wrapping_sub(lo[r]);
        }
        let neg_c = (centre as i64).wrapping_neg();
        let mut out = [0i64; NM];
        for r in 0..=self.order {
            // Σ_s C(r,s) (−c)^{r−s} D_s
            let mut acc = 0i64;
            let mut pw = 1i64; // (−c)^{r−s}, s from r down to 0
            for s in (0..=r).rev() {
                acc = acc.wrapping_add(BINOM[r][s].wrapping_mul(pw).wrapping_mul(diff[s]));
                pw = pw.wrapping_mul(neg_c);
            }
            out[r] = acc;
        }
        Some(out)
    }
}

/// Streaming exact Savitzky–Golay smoother (value and slope) for 16-bit counts.
///
/// `R` is the ring length (power of two, > window). One [`IntSavGolCoeffs`] may drive many
/// states.
#[derive(Debug, Clone)]
pub struct IntSavGol<const R: usize = 256> {
    prefix: PrefixMoments<R>,
    half: usize,
    pushed: u64,
}

impl<const R: usize> IntSavGol<R> {
    /// Empty state for `coeffs`, first sample at index 0.
    pub fn new(coeffs: &IntSavGolCoeffs) -> Self {
        Self::starting_at(coeffs, 0)
    }

    /// Empty state whose first sample has absolute index `first_index` (e.g. the stream's
    /// sample counter); any value works, the prefix sums wrap exactly.
    pub fn starting_at(coeffs: &IntSavGolCoeffs, first_index: u64) -> Self {
        Self {
            prefix: PrefixMoments::new(coeffs.order(), first_index),
            half: coeffs.delay_samples(),
            pushed: 0,
        }
    }

    /// The moment ring, for windows of other lengths around any held centre.
    pub fn prefix(&self) -> &PrefixMoments<R> {
        &self.prefix
    }

    /// Forgets all samples; the next one gets index `first_index`.
    pub fn reset(&mut self, first_index: u64) {
        self.prefix = PrefixMoments::new(self.prefix.order, first_index);
        self.pushed = 0;
    }

    /// Pushes one count; once a full window is held, returns the exact value and slope at its
    /// centre (the sample pushed `(W−1)/2` calls ago).
    #[inline]
    pub fn process(&mut self, coeffs: &IntSavGolCoeffs, x: i16) -> Option<IntSmoothed> {
        self.prefix.push(x);
        self.pushed += 1;
        if self.pushed < (2 * self.half + 1) as u64 {
            return None;
        }
        let centre = self.prefix.next_index().wrapping_sub(1 + self.half as u64);
        let mom = self.prefix.moments(centre, self.half)?;
        let (value, slope) = coeffs.evaluate(&mom);
        Some(IntSmoothed {
            index: centre,
            value,
            slope,
        })
    }
}
