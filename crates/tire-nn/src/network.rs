//! The 5-7-1 network: normalisation, forward pass, out-of-domain check and confidence.
//!
//! Everything here is `no_std`, works on fixed arrays and allocates nothing, so one
//! [`Network`] (a plain `Copy` value of a few hundred floats) can be shared by the four wheel
//! estimators of a vehicle and called once per tire revolution on the hot path.
//!
//! [`Network::new`] also builds a load-time form of the same network (`Fused`): min–max
//! scaling folded into the first layer, class z-scores folded into one multiply-add, the
//! hidden layer padded to 8 lanes, a rational `tanh` (max error 5.3e-8) for the hidden layer
//! and the sigmoid. [`Network::predict`] runs that form; [`Network::predict_reference`] is
//! the same prediction written from the definitions, and the two agree within 1e-6 in μ
//! (tests/fast_inference.rs), as both do with the numpy oracle (tests/oracle.rs).

use core::fmt;

use crate::calibration::Calibration;
use tire_dsp::{FEATURE_COUNT, FeatureVector};

/// Number of network inputs: the five features of docs/method.md §3, in [`tire_dsp::FEATURE_NAMES`] order.
pub const INPUTS: usize = FEATURE_COUNT;
/// Number of hidden neurons. The paper's network is 5-7-1 (its quoted rule of thumb,
/// 2 × inputs + 1, would give 11; we follow the topology it actually reports).
pub const HIDDEN: usize = 7;
/// Largest number of surface classes a model may describe for the confidence value.
pub const MAX_CLASSES: usize = 8;

/// Distance (largest per-feature z-score, in class standard deviations) inside which a
/// feature vector counts as fully "like the training data"; beyond it the distance part of
/// the confidence decays as a half-Gaussian of unit width. The largest of five Gaussian
/// z-scores exceeds 3.5 with probability ≈ 0.2 %, and the training features (bounded, not
/// Gaussian) stay inside it almost everywhere, while one feature a few spreads beyond every
/// class is marked down quickly. (An RMS over the five features would dilute a single wild
/// feature by √5, which is why the largest z is used.)
pub const DEFAULT_FREE_DISTANCE: f32 = 3.5;

/// Smallest class spread (in normalised units) the confidence model works with: guards the
/// z-distance against a feature that happens to be constant within a class.
pub const MIN_SPREAD: f32 = 1e-3;

/// Min–max normalisation bounds, one pair per feature, taken from the training set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureBounds {
    /// Lower bound of each feature (maps to 0), in the feature's own unit.
    pub min: [f32; INPUTS],
    /// Upper bound of each feature (maps to 1), in the feature's own unit.
    pub max: [f32; INPUTS],
}

impl FeatureBounds {
    /// Scales `x` into the unit box without clamping (values outside the training range fall
    /// outside [0, 1]). A non-finite feature maps to NaN.
    #[inline]
    pub fn scale(&self, x: &[f32; INPUTS]) -> [f32; INPUTS] {
        let mut z = [0.0; INPUTS];
        for i in 0..INPUTS {
            z[i] = (x[i] - self.min[i]) / (self.max[i] - self.min[i]);
        }
        z
    }

    /// Smallest and largest raw values from a set of feature arrays.
    ///
    /// Returns `None` for an empty set or one where a feature has no spread (min == max),
    /// since such bounds cannot normalise.
    pub fn from_data<'a, I>(rows: I) -> Option<Self>
    where
        I: IntoIterator<Item = &'a [f32; INPUTS]>,
    {
        let mut min = [f32::INFINITY; INPUTS];
        let mut max = [f32::NEG_INFINITY; INPUTS];
        for row in rows {
            for i in 0..INPUTS {
                min[i] = min[i].min(row[i]);
                max[i] = max[i].max(row[i]);
            }
        }
        (0..INPUTS)
            .all(|i| min[i].is_finite() && max[i].is_finite() && min[i] < max[i])
            .then_some(Self { min, max })
    }
}

/// Weights and biases of the 5-7-1 network (hidden tanh, output sigmoid).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Weights {
    /// Hidden-layer weights, `hidden_weights[j][i]` from input `i` to hidden neuron `j`.
    pub hidden_weights: [[f32; INPUTS]; HIDDEN],
    /// Hidden-layer biases.
    pub hidden_biases: [f32; HIDDEN],
    /// Output weights, from hidden neuron `j` to the single output.
    pub output_weights: [f32; HIDDEN],
    /// Output bias.
    pub output_bias: f32,
}

impl Weights {
    /// Forward pass on an already normalised input: μ = σ(w₂ · tanh(W₁ z + b₁) + b₂).
    #[inline]
    pub fn forward(&self, z: &[f32; INPUTS]) -> f32 {
        let mut out = self.output_bias;
        for j in 0..HIDDEN {
            // Accumulated in input order, as the numpy oracle and the trainer do.
            let a = self.hidden_weights[j]
                .iter()
                .zip(z)
                .fold(self.hidden_biases[j], |a, (w, x)| a + w * x);
            out += self.output_weights[j] * libm::tanhf(a);
        }
        sigmoid(out)
    }

    /// True when every weight and bias is a finite number.
    pub fn is_finite(&self) -> bool {
        self.hidden_weights.iter().flatten().all(|w| w.is_finite())
            && self.hidden_biases.iter().all(|b| b.is_finite())
            && self.output_weights.iter().all(|w| w.is_finite())
            && self.output_bias.is_finite()
    }
}

/// Logistic sigmoid, written so that neither tail overflows.
#[inline]
fn sigmoid(x: f32) -> f32 {
    if x >= 0.0 {
        1.0 / (1.0 + libm::expf(-x))
    } else {
        let e = libm::expf(x);
        e / (1.0 + e)
    }
}

/// One surface class of the training set, as the confidence model sees it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SurfaceClass {
    /// Mean μ label of the class (e.g. 0.75 for dry cement).
    pub mu: f32,
    /// Mean of each normalised feature over the class's training vectors.
    pub centroid: [f32; INPUTS],
    /// Standard deviation of each normalised feature over the class (≥ [`MIN_SPREAD`]).
    pub spread: [f32; INPUTS],
}

/// Why a [`ConfidenceModel`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfidenceError {
    /// No class was given, or more than [`MAX_CLASSES`].
    ClassCount {
        /// Number of classes given.
        found: usize,
    },
    /// A class has a non-finite number, a μ outside (0, 1) or a spread below [`MIN_SPREAD`].
    BadClass {
        /// Index of the offending class.
        index: usize,
    },
    /// Two classes have the same μ, so there is no decision boundary between them.
    DuplicateMu {
        /// Index of the second class with that μ.
        index: usize,
    },
    /// The free distance is not a finite positive number.
    FreeDistance,
}

impl fmt::Display for ConfidenceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ClassCount { found } => {
                write!(f, "{found} surface classes given, need 1..={MAX_CLASSES}")
            }
            Self::BadClass { index } => write!(
                f,
                "surface class {index} has a non-finite value, μ outside (0, 1) or a spread below {MIN_SPREAD}"
            ),
            Self::DuplicateMu { index } => {
                write!(f, "surface class {index} repeats the μ of another class")
            }
            Self::FreeDistance => write!(f, "free distance must be finite and > 0"),
        }
    }
}

impl core::error::Error for ConfidenceError {}

/// The training distribution, summarised per surface class, from which the confidence of a
/// prediction is derived (see [`Network::predict`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfidenceModel {
    /// Classes sorted by ascending μ; only the first `len` are meaningful.
    classes: [SurfaceClass; MAX_CLASSES],
    len: usize,
    free_distance: f32,
}

impl ConfidenceModel {
    /// Builds the model from 1..=[`MAX_CLASSES`] classes (any order; kept sorted by μ).
    pub fn new(classes: &[SurfaceClass], free_distance: f32) -> Result<Self, ConfidenceError> {
        if classes.is_empty() || classes.len() > MAX_CLASSES {
            return Err(ConfidenceError::ClassCount {
                found: classes.len(),
            });
        }
        if !(free_distance.is_finite() && free_distance > 0.0) {
            return Err(ConfidenceError::FreeDistance);
        }
        for (index, c) in classes.iter().enumerate() {
            let ok = c.mu.is_finite()
                && c.mu > 0.0
                && c.mu < 1.0
                && c.centroid.iter().all(|v| v.is_finite())
                && c.spread.iter().all(|s| s.is_finite() && *s >= MIN_SPREAD);
            if !ok {
                return Err(ConfidenceError::BadClass { index });
            }
            if classes[..index].iter().any(|o| o.mu == c.mu) {
                return Err(ConfidenceError::DuplicateMu { index });
            }
        }
        let mut sorted = [SurfaceClass::default(); MAX_CLASSES];
        sorted[..classes.len()].copy_from_slice(classes);
        sorted[..classes.len()].sort_unstable_by(|a, b| a.mu.total_cmp(&b.mu));
        Ok(Self {
            classes: sorted,
            len: classes.len(),
            free_distance,
        })
    }

    /// The classes, sorted by ascending μ.
    pub fn classes(&self) -> &[SurfaceClass] {
        &self.classes[..self.len]
    }

    /// Distance (largest per-feature z-score) inside which the distance score is 1.
    pub fn free_distance(&self) -> f32 {
        self.free_distance
    }

    /// Distance from the normalised (unclamped) input to the nearest class: for each class
    /// the largest per-feature |z-score| (z in that class's spreads), then the smallest over
    /// the classes.
    #[inline]
    pub fn distance(&self, z: &[f32; INPUTS]) -> f32 {
        let mut best = f32::INFINITY;
        for c in self.classes() {
            let worst = z
                .iter()
                .zip(&c.centroid)
                .zip(&c.spread)
                .fold(0.0f32, |worst, ((x, m), s)| {
                    worst.max(libm::fabsf((x - m) / s))
                });
            best = best.min(worst);
        }
        best
    }

    /// Distance score in [0, 1]: 1 within the free distance, then exp(−½ (d − d₀)²).
    #[inline]
    pub fn distance_score(&self, distance: f32) -> f32 {
        let excess = distance - self.free_distance;
        if excess <= 0.0 {
            1.0
        } else {
            libm::expf(-0.5 * excess * excess)
        }
    }

    /// Margin score in [0, 1]: 1 − (|μ̂ − μₖ| / h)², clamped at 0, where μₖ is the nearest
    /// class μ and h is half the gap from μₖ to its neighbour class on μ̂'s side (the
    /// decision boundary). A μ̂ on the boundary between two surfaces scores 0. Beyond the
    /// outermost class the half gap to its only neighbour is used; with one class the score
    /// is 1.
    #[inline]
    pub fn margin_score(&self, mu: f32) -> f32 {
        let classes = self.classes();
        if classes.len() < 2 {
            return 1.0;
        }
        let mut k = 0;
        for (i, c) in classes.iter().enumerate() {
            if libm::fabsf(mu - c.mu) < libm::fabsf(mu - classes[k].mu) {
                k = i;
            }
        }
        let neighbour = if mu >= classes[k].mu {
            if k + 1 < classes.len() { k + 1 } else { k - 1 }
        } else if k > 0 {
            k - 1
        } else {
            k + 1
        };
        let half_gap = 0.5 * libm::fabsf(classes[neighbour].mu - classes[k].mu);
        let r = libm::fabsf(mu - classes[k].mu) / half_gap;
        (1.0 - r * r).max(0.0)
    }
}

/// The result of one forward pass.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Prediction {
    /// Estimated friction coefficient μ in [0, 1].
    pub mu: f32,
    /// How far the estimate can be trusted, in [0, 1]: distance score × margin score.
    pub confidence: f32,
    /// True when at least one feature lay outside the training bounds (it was clamped before
    /// the net) or was not a finite number.
    pub out_of_domain: bool,
    /// Bit `i` set when feature `i` (in [`tire_dsp::FEATURE_NAMES`] order) was clamped or
    /// replaced because it was not finite.
    pub clamped_features: u8,
    /// Distance to the nearest training class: largest per-feature z-score (+∞ for a
    /// non-finite input).
    pub distance: f32,
}

/// A slice passed to [`Network::predict_batch`] had the wrong length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchLengthMismatch {
    /// Number of feature vectors.
    pub features: usize,
    /// Number of output slots.
    pub outputs: usize,
}

impl fmt::Display for BatchLengthMismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "batch of {} feature vectors but {} output slots",
            self.features, self.outputs
        )
    }
}

impl core::error::Error for BatchLengthMismatch {}

/// A trained 5-7-1 network with its normalisation bounds and confidence model.
///
/// `predict` is the whole inference: min–max scaling with the training bounds, clamping
/// into them, the forward pass, and the confidence. It allocates nothing and cannot panic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Network {
    weights: Weights,
    bounds: FeatureBounds,
    confidence: ConfidenceModel,
    /// Load-time form of the three above for [`predict`](Self::predict).
    fused: Fused,
    /// The installation reference the net reads features relative to (`None`: the net's
    /// inputs are the absolute features).
    reference: Option<Reference>,
}

/// Where a network's installation reference came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReferenceSource {
    /// A calibration of this installation (a calibration file or [`Calibration::fit`]).
    Installation,
    /// The model's default: the nominal simulated tire's calibration, shipped in the model
    /// file, used when no calibration was given. The estimator trusts fewer passes on it
    /// (see [`crate::EstimateFlags::UNCALIBRATED`]).
    ModelDefault,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Reference {
    calibration: Calibration,
    source: ReferenceSource,
}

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
struct Fused {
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
    fn new(w: &Weights, bounds: &FeatureBounds, conf: &ConfidenceModel) -> Self {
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

impl Fused {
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

/// Why [`Network::new`] refused its parts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NetworkError {
    /// A weight or bias is not finite.
    NonFiniteWeight,
    /// Feature `feature` has a non-finite bound or `min >= max`.
    Bounds {
        /// Index of the feature, in input order.
        feature: usize,
    },
}

impl fmt::Display for NetworkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFiniteWeight => write!(f, "a weight or bias is not finite"),
            Self::Bounds { feature } => write!(
                f,
                "feature {} ({}) needs finite bounds with min < max",
                feature,
                tire_dsp::FEATURE_NAMES
                    .get(*feature)
                    .copied()
                    .unwrap_or("?")
            ),
        }
    }
}

impl core::error::Error for NetworkError {}

impl Network {
    /// Assembles a network, checking that weights are finite and bounds are usable.
    pub fn new(
        weights: Weights,
        bounds: FeatureBounds,
        confidence: ConfidenceModel,
    ) -> Result<Self, NetworkError> {
        if !weights.is_finite() {
            return Err(NetworkError::NonFiniteWeight);
        }
        for feature in 0..INPUTS {
            let (lo, hi) = (bounds.min[feature], bounds.max[feature]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(NetworkError::Bounds { feature });
            }
        }
        Ok(Self {
            weights,
            bounds,
            confidence,
            fused: Fused::new(&weights, &bounds, &confidence),
            reference: None,
        })
    }

    /// The same network reading its features relative to `calibration` (see
    /// [`Calibration::relative`]): for a model trained on reference-relative features.
    pub fn with_reference(mut self, calibration: Calibration, source: ReferenceSource) -> Self {
        self.reference = Some(Reference {
            calibration,
            source,
        });
        self
    }

    /// The same network without an installation reference (inputs taken as they come).
    pub fn without_reference(mut self) -> Self {
        self.reference = None;
        self
    }

    /// The installation reference and where it came from, if the net reads relative features.
    pub fn reference(&self) -> Option<(&Calibration, ReferenceSource)> {
        self.reference.as_ref().map(|r| (&r.calibration, r.source))
    }

    /// The features as the net's inputs: relative to the reference when there is one.
    #[inline]
    pub fn inputs(&self, features: &FeatureVector) -> [f32; INPUTS] {
        match &self.reference {
            Some(r) => r.calibration.relative(features).to_array(),
            None => features.to_array(),
        }
    }

    /// The weights.
    pub fn weights(&self) -> &Weights {
        &self.weights
    }

    /// The normalisation bounds (the training domain).
    pub fn bounds(&self) -> &FeatureBounds {
        &self.bounds
    }

    /// The confidence model.
    pub fn confidence_model(&self) -> &ConfidenceModel {
        &self.confidence
    }

    /// Estimates μ from one feature vector.
    ///
    /// Each feature is min–max scaled with the training bounds. A value outside [0, 1] is
    /// clamped into it before the net (the net never extrapolates) and the prediction is
    /// marked out of domain; a non-finite feature is replaced by the middle of its range,
    /// marked, and forces the confidence to 0.
    ///
    /// Confidence = distance score × margin score (both in [0, 1]):
    /// - distance score: from the distance of the *unclamped* scaled input to the nearest
    ///   training class (its largest per-feature z-score, z in units of that class's
    ///   spread); 1 within [`ConfidenceModel::free_distance`], then a half-Gaussian decay;
    /// - margin score: how far μ̂ sits from the decision boundary between the surface
    ///   classes, see [`ConfidenceModel::margin_score`].
    ///
    /// With a reference ([`with_reference`](Self::with_reference)) the features are first
    /// divided by the installation's reference levels at their speed; bounds, classes and
    /// clamping are then in that relative space.
    #[inline]
    pub fn predict(&self, features: &FeatureVector) -> Prediction {
        self.predict_array(&self.inputs(features))
    }

    /// [`predict`](Self::predict) on an array already in the net's input space (relative
    /// features for a net with a reference; no reference is applied here).
    ///
    /// Runs the load-time form (scaling folded into the first layer, a rational tanh for the
    /// hidden layer and the sigmoid, one division per activation; see `Fused` in the source): it agrees
    /// with [`predict_reference`](Self::predict_reference) and the numpy oracle within 1e-6
    /// in μ (tests/oracle.rs; measured ≈ 3e-7) and is deterministic.
    #[inline]
    // Parallel fixed arrays indexed by input and lane read like the formulas and vectorise.
    #[allow(clippy::needless_range_loop)]
    pub fn predict_array(&self, x: &[f32; INPUTS]) -> Prediction {
        let f = &self.fused;
        let mut xc = [0.0f32; INPUTS];
        let mut mask = 0u8;
        let mut finite = true;
        for i in 0..INPUTS {
            let (lo, hi, v) = (self.bounds.min[i], self.bounds.max[i], x[i]);
            xc[i] = if v.is_nan() {
                finite = false;
                mask |= 1 << i;
                f.mid[i]
            } else if v < lo || v > hi {
                finite &= v.is_finite();
                mask |= 1 << i;
                v.clamp(lo, hi)
            } else {
                v
            };
        }
        let mut a = f.b1;
        for i in 0..INPUTS {
            for j in 0..LANES {
                a[j] += f.w1[i][j] * xc[i];
            }
        }
        // Activations lane-wise (vectorised), then the output sum as a fixed tree.
        let mut h = [0.0f32; LANES];
        for j in 0..LANES {
            h[j] = tanh_approx(a[j]);
        }
        let p: [f32; LANES] = core::array::from_fn(|j| f.w2[j] * h[j]);
        let out = f.b2 + (((p[0] + p[1]) + (p[2] + p[3])) + ((p[4] + p[5]) + (p[6] + p[7])));
        let mu = sigmoid_approx(out);
        let (distance, confidence) = if finite {
            // Per class the largest |z| over the features, then the nearest class; select
            // instead of f32::max/min so the class lanes vectorise.
            let mut worst = [0.0f32; MAX_CLASSES];
            for i in 0..INPUTS {
                for c in 0..MAX_CLASSES {
                    let z = libm::fabsf(x[i] * f.dist_a[i][c] + f.dist_b[i][c]);
                    worst[c] = if z > worst[c] { z } else { worst[c] };
                }
            }
            let mut d = f32::INFINITY;
            for w in worst {
                d = if w < d { w } else { d };
            }
            let c = self.confidence.distance_score(d) * f.margin_score(mu);
            (d, c.clamp(0.0, 1.0))
        } else {
            (f32::INFINITY, 0.0)
        };
        Prediction {
            mu,
            confidence,
            out_of_domain: mask != 0,
            clamped_features: mask,
            distance,
        }
    }

    /// The same prediction written straight from the definitions (divide to scale, clamp in
    /// [0, 1], libm `tanhf`/`expf`, z-scores by division) — the readable reference the fast
    /// [`predict_array`](Self::predict_array) is tested against.
    pub fn predict_reference(&self, x: &[f32; INPUTS]) -> Prediction {
        let scaled = self.bounds.scale(x);
        let mut clamped = scaled;
        let mut mask = 0u8;
        let mut finite = true;
        for i in 0..INPUTS {
            let z = scaled[i];
            if z.is_nan() {
                finite = false;
                clamped[i] = 0.5;
                mask |= 1 << i;
            } else if !(0.0..=1.0).contains(&z) {
                if z.is_infinite() {
                    finite = false;
                }
                clamped[i] = z.clamp(0.0, 1.0);
                mask |= 1 << i;
            }
        }
        let mu = self.weights.forward(&clamped);
        let (distance, confidence) = if finite {
            let d = self.confidence.distance(&scaled);
            let c = self.confidence.distance_score(d) * self.confidence.margin_score(mu);
            (d, c.clamp(0.0, 1.0))
        } else {
            (f32::INFINITY, 0.0)
        };
        Prediction {
            mu,
            confidence,
            out_of_domain: mask != 0,
            clamped_features: mask,
            distance,
        }
    }

    /// Batch form: `out[i] = predict(&features[i])`. The slices must have equal lengths.
    pub fn predict_batch(
        &self,
        features: &[FeatureVector],
        out: &mut [Prediction],
    ) -> Result<(), BatchLengthMismatch> {
        if features.len() != out.len() {
            return Err(BatchLengthMismatch {
                features: features.len(),
                outputs: out.len(),
            });
        }
        for (f, o) in features.iter().zip(out.iter_mut()) {
            *o = self.predict(f);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_class() -> ConfidenceModel {
        let snow = SurfaceClass {
            mu: 0.23,
            centroid: [0.5; INPUTS],
            spread: [0.1; INPUTS],
        };
        let cement = SurfaceClass {
            mu: 0.75,
            centroid: [0.2; INPUTS],
            spread: [0.1; INPUTS],
        };
        ConfidenceModel::new(&[cement, snow], DEFAULT_FREE_DISTANCE).unwrap()
    }

    fn net() -> Network {
        let mut w = Weights::default();
        w.hidden_weights[0] = [1.0, -1.0, 0.5, 0.0, 2.0];
        w.output_weights[0] = 1.5;
        Network::new(
            w,
            FeatureBounds {
                min: [0.0; INPUTS],
                max: [10.0; INPUTS],
            },
            two_class(),
        )
        .unwrap()
    }

    #[test]
    fn classes_are_sorted_by_mu() {
        let m = two_class();
        assert!(m.classes()[0].mu < m.classes()[1].mu);
    }

    #[test]
    fn margin_is_one_on_a_class_and_zero_on_the_boundary() {
        let m = two_class();
        assert_eq!(m.margin_score(0.75), 1.0);
        assert_eq!(m.margin_score(0.23), 1.0);
        assert!(m.margin_score(0.49) < 1e-6);
        assert!(m.margin_score(0.6) > 0.0 && m.margin_score(0.6) < 1.0);
    }

    #[test]
    fn out_of_bounds_feature_is_clamped_and_flagged() {
        let n = net();
        let inside = n.predict_array(&[10.0, 0.0, 0.0, 0.0, 0.0]);
        let outside = n.predict_array(&[1e6, 0.0, 0.0, 0.0, 0.0]);
        assert!(!inside.out_of_domain);
        assert!(outside.out_of_domain);
        assert_eq!(outside.clamped_features, 1);
        assert_eq!(inside.mu, outside.mu);
        assert!(outside.confidence < 1e-6);
    }

    #[test]
    fn nan_feature_gives_zero_confidence_and_finite_mu() {
        let p = net().predict_array(&[f32::NAN, 1.0, 1.0, 1.0, 1.0]);
        assert!(p.mu.is_finite());
        assert_eq!(p.confidence, 0.0);
        assert!(p.out_of_domain);
    }

    #[test]
    fn sigmoid_tails_do_not_overflow() {
        assert_eq!(sigmoid(-1e30), 0.0);
        assert_eq!(sigmoid(1e30), 1.0);
    }

    #[test]
    fn batch_rejects_length_mismatch() {
        let mut out = [Prediction::default(); 2];
        assert!(
            net()
                .predict_batch(&[FeatureVector::default()], &mut out)
                .is_err()
        );
    }
}
