//! The load-time form of the network that [`Network::predict`](super::Network::predict) runs:
//! scaling folded into the first layer, class z-scores folded into one multiply-add, the
//! hidden layer padded to 8 lanes and a rational `tanh`.

use super::{ConfidenceModel, FeatureBounds, HIDDEN, INPUTS, MAX_CLASSES, Prediction, Weights};

/// Lanes of the hidden layer as evaluated: 7 neurons padded to 8 (two SSE / one AVX f32
/// vector). The padding neuron has zero weights, bias and output weight: tanh(0) · 0 = 0.
const LANES: usize = 8;
const _: () = assert!(
    HIDDEN < LANES && INPUTS == 5,
    "the fixed sum trees assume 5 inputs, 8 lanes"
);

/// The network rearranged once at construction so that a prediction needs no division, no
/// libm call on the common path and loops the compiler vectorises:
/// - min–max scaling folded into the first layer, `W₁' = W₁·diag(1/(max−min))`,
///   `b₁' = b₁ − W₁' · min` (in f64, rounded once), applied to the input clamped into the
///   bounds in its own units — the same as clamping the scaled input into [0, 1];
/// - the hidden layer transposed (`w1[i][j]`, input-major) so the 8 lanes of one input
///   update together;
/// - the class z-score `(z − m)/s` folded into `|x·a + b|` with `a = 1/((max−min)·s)`,
///   `b = −(min/(max−min) + m)/s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Fused {
    w1: [[f32; LANES]; INPUTS],
    b1: [f32; LANES],
    w2: [f32; LANES],
    b2: f32,
    mid: [f32; INPUTS],
    /// Feature-major (`[feature][class]`); unused classes have `a = 0`, `b = +∞`, so their
    /// distance is +∞ and the loop runs over all [`MAX_CLASSES`] lanes (vectorised).
    dist_a: [[f32; MAX_CLASSES]; INPUTS],
    dist_b: [[f32; MAX_CLASSES]; INPUTS],
    /// Midpoints between consecutive class μ (+∞ past the last class): the nearest class
    /// is the number of midpoints below μ̂, found without a data-dependent branch.
    mid_mu: [f32; MAX_CLASSES],
    /// Per class: μ and 1/h for a μ̂ at or above it, 1/h below it (h = half gap to the
    /// neighbour on that side, see [`ConfidenceModel::margin_score`]); 0 with one class.
    margin: [[f32; 3]; MAX_CLASSES],
}

#[allow(clippy::needless_range_loop)] // parallel fixed arrays, indexed as in the formulas
impl Fused {
    pub(super) fn new(w: &Weights, bounds: &FeatureBounds, conf: &ConfidenceModel) -> Self {
        let mut f = Fused {
            w1: [[0.0; LANES]; INPUTS],
            b1: [0.0; LANES],
            w2: [0.0; LANES],
            b2: w.output_bias,
            mid: [0.0; INPUTS],
            dist_a: [[0.0; MAX_CLASSES]; INPUTS],
            dist_b: [[f32::INFINITY; MAX_CLASSES]; INPUTS],
            mid_mu: [f32::INFINITY; MAX_CLASSES],
            margin: [[0.0; 3]; MAX_CLASSES],
        };
        let classes = conf.classes();
        let n = classes.len();
        for k in 0..n {
            if k + 1 < n {
                f.mid_mu[k] = 0.5 * (classes[k].mu + classes[k + 1].mu);
            }
            let inv_half_gap = |o: usize| 1.0 / (0.5 * libm::fabsf(classes[o].mu - classes[k].mu));
            f.margin[k][0] = classes[k].mu;
            if n >= 2 {
                let up = if k + 1 < n { k + 1 } else { k - 1 };
                let down = if k > 0 { k - 1 } else { k + 1 };
                f.margin[k][1] = inv_half_gap(up);
                f.margin[k][2] = inv_half_gap(down);
            }
        }
        let lo = bounds.min.map(f64::from);
        let range: [f64; INPUTS] = core::array::from_fn(|i| f64::from(bounds.max[i]) - lo[i]);
        for j in 0..HIDDEN {
            let mut b = f64::from(w.hidden_biases[j]);
            for i in 0..INPUTS {
                let wi = f64::from(w.hidden_weights[j][i]) / range[i];
                f.w1[i][j] = wi as f32;
                b -= wi * lo[i];
            }
            f.b1[j] = b as f32;
            f.w2[j] = w.output_weights[j];
        }
        for i in 0..INPUTS {
            f.mid[i] = (lo[i] + 0.5 * range[i]) as f32;
        }
        for (c, class) in conf.classes().iter().enumerate() {
            for i in 0..INPUTS {
                let s = f64::from(class.spread[i]);
                f.dist_a[i][c] = (1.0 / (range[i] * s)) as f32;
                f.dist_b[i][c] = (-(lo[i] / range[i] + f64::from(class.centroid[i])) / s) as f32;
            }
        }
        f
    }
}

#[allow(clippy::needless_range_loop)] // parallel fixed arrays, indexed as in the formulas
impl Fused {
    /// [`Network::predict_array`](super::Network::predict_array) in this form, for a network
    /// with these `bounds` and confidence model `conf`.
    #[inline]
    pub(super) fn predict(
        &self,
        bounds: &FeatureBounds,
        conf: &ConfidenceModel,
        x: &[f32; INPUTS],
    ) -> Prediction {
        let mut xc = [0.0f32; INPUTS];
        let mut mask = 0u8;
        let mut finite = true;
        for i in 0..INPUTS {
            let (lo, hi, v) = (bounds.min[i], bounds.max[i], x[i]);
            xc[i] = if v.is_nan() {
                finite = false;
                mask |= 1 << i;
                self.mid[i]
            } else if v < lo || v > hi {
                finite &= v.is_finite();
                mask |= 1 << i;
                v.clamp(lo, hi)
            } else {
                v
            };
        }
        let mut a = self.b1;
        for i in 0..INPUTS {
            for j in 0..LANES {
                a[j] += self.w1[i][j] * xc[i];
            }
        }
        // Activations lane-wise (vectorised), then the output sum as a fixed tree.
        let mut h = [0.0f32; LANES];
        for j in 0..LANES {
            h[j] = tanh_approx(a[j]);
        }
        let p: [f32; LANES] = core::array::from_fn(|j| self.w2[j] * h[j]);
        let out = self.b2 + (((p[0] + p[1]) + (p[2] + p[3])) + ((p[4] + p[5]) + (p[6] + p[7])));
        let mu = sigmoid_approx(out);
        let scored = finite.then(|| {
            // Per class the largest |z| over the features, then the nearest class; select
            // instead of f32::max/min so the class lanes vectorise.
            let mut worst = [0.0f32; MAX_CLASSES];
            for i in 0..INPUTS {
                for c in 0..MAX_CLASSES {
                    let z = libm::fabsf(x[i] * self.dist_a[i][c] + self.dist_b[i][c]);
                    worst[c] = if z > worst[c] { z } else { worst[c] };
                }
            }
            let mut d = f32::INFINITY;
            for w in worst {
                d = if w < d { w } else { d };
            }
            (d, conf.distance_score(d) * self.margin_score(mu))
        });
        Prediction::new(mu, mask, scored)
    }

    /// [`ConfidenceModel::margin_score`] with the nearest class found by counting midpoints
    /// and the half gap as a precomputed reciprocal (no division, no search loop branches).
    #[inline(always)]
    fn margin_score(&self, mu: f32) -> f32 {
        let mut k = 0usize;
        for m in &self.mid_mu {
            k += usize::from(mu > *m);
        }
        let [mu_k, inv_up, inv_down] = self.margin[k.min(MAX_CLASSES - 1)];
        if inv_up == 0.0 {
            return 1.0; // one class
        }
        let inv = if mu >= mu_k { inv_up } else { inv_down };
        let r = libm::fabsf(mu - mu_k) * inv;
        (1.0 - r * r).max(0.0)
    }
}

/// `tanh x` for the hidden layer and the sigmoid, as `x·P(x²)/Q(x²)` (degrees 4/4 in `x²`)
/// in `f64` on `x` clamped to ±9 (tanh 9 = 1 − 3e-8: both limits round to ±1 in `f32`).
///
/// The coefficients are a weighted least-squares rational fit of tanh on [0, 9] (Loeb's
/// iteration: linearised `x·P − tanh·(Q − 1) = tanh`, reweighted by 1/|Q| until it settles);
/// max |error| 5.3e-8 there, checked against libm `tanh` on a dense grid by
/// `tests/fast_inference.rs`. One division, both polynomials by Estrin's scheme: the
/// prediction is latency-bound, and this is a shorter chain than `1 − 2/(e^{2x} + 1)` with a
/// range-reduced `exp`. Pure arithmetic in a fixed order: deterministic on every target.
#[inline(always)]
fn tanh_rational(a: f64) -> f64 {
    const P: [f64; 5] = [
        0.999_999_923_080_084_9,
        0.133_847_772_593_507_36,
        0.003_500_279_904_737_282,
        2.069_519_322_410_976e-5,
        1.349_004_612_617_429_4e-8,
    ];
    const Q: [f64; 5] = [
        1.0,
        0.467_180_802_612_195_63,
        0.025_894_230_460_407_23,
        0.000_329_369_725_483_632_5,
        7.828_602_006_489_236e-7,
    ];
    // Compare-and-select rather than f64::clamp (whose NaN rules block vectorising).
    let x = if a < -9.0 { -9.0 } else { a };
    let x = if x > 9.0 { 9.0 } else { x };
    let u = x * x;
    let u2 = u * u;
    let p = (P[0] + P[1] * u) + u2 * ((P[2] + P[3] * u) + u2 * P[4]);
    let q = (Q[0] + Q[1] * u) + u2 * ((Q[2] + Q[3] * u) + u2 * Q[4]);
    // The fit overshoots 1 by ≤ 2.3e-8 near the clamp; keep tanh inside [−1, 1] so that
    // σ = ½ + ½·tanh stays inside [0, 1].
    let t = x * p / q;
    let t = if t > 1.0 { 1.0 } else { t };
    if t < -1.0 { -1.0 } else { t }
}

/// [`tanh_rational`] in `f32`, exposed for its accuracy test.
#[doc(hidden)]
#[inline]
pub fn tanh_approx(x: f32) -> f32 {
    tanh_rational(f64::from(x)) as f32
}

/// Logistic sigmoid via `σ(o) = ½ + ½·tanh(o/2)`, exposed for its accuracy test.
#[doc(hidden)]
#[inline]
pub fn sigmoid_approx(o: f32) -> f32 {
    (0.5 + 0.5 * tanh_rational(0.5 * f64::from(o))) as f32
}
