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

mod confidence;
mod fused;

use core::fmt;

use crate::calibration::Calibration;
use tire_dsp::{FEATURE_COUNT, FeatureVector};

pub use confidence::{ConfidenceError, ConfidenceModel, SurfaceClass};
use fused::Fused;
#[doc(hidden)]
pub use fused::{sigmoid_approx, tanh_approx};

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

impl Prediction {
    /// A prediction of `mu` whose input had the features of mask `clamped_features` clamped
    /// or replaced; `scored` is the distance and confidence when every feature was finite
    /// (the confidence clamped into [0, 1] here), `None` otherwise (distance +∞,
    /// confidence 0).
    #[inline]
    fn new(mu: f32, clamped_features: u8, scored: Option<(f32, f32)>) -> Self {
        let (distance, confidence) =
            scored.map_or((f32::INFINITY, 0.0), |(d, c)| (d, c.clamp(0.0, 1.0)));
        Self {
            mu,
            confidence,
            out_of_domain: clamped_features != 0,
            clamped_features,
            distance,
        }
    }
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
    pub fn predict_array(&self, x: &[f32; INPUTS]) -> Prediction {
        self.fused.predict(&self.bounds, &self.confidence, x)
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
        let scored = finite.then(|| {
            let d = self.confidence.distance(&scaled);
            (
                d,
                self.confidence.distance_score(d) * self.confidence.margin_score(mu),
            )
        });
        Prediction::new(mu, mask, scored)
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
