//! The 5-7-1 friction network of docs/method.md §3: a model file, allocation-free inference, THE
//! per-wheel estimator, and the trainer.
//!
//! Layers of this crate, bottom-up:
//! - [`network`] (`no_std`, no allocation): min–max normalisation with the training bounds,
//!   clamping and the out-of-domain flag, the tanh/sigmoid forward pass, and a confidence
//!   value in [0, 1]. [`Network`] is a plain `Copy` value.
//! - [`estimator`] (`no_std`): [`Estimator`] wraps a [`tire_dsp::FeatureChain`] and a
//!   [`Network`]; it turns a stream of sensor samples into one [`FrictionEstimate`] per tire
//!   revolution, with flags that say when the estimate must not be trusted. The daemon, the
//!   `tire` tool and the Python package all use this one type.
//! - `model` (feature `std`): the JSON model file, validated field by field on load.
//! - `train` (feature `train`): Adam, early stopping, k-fold cross-validation, metrics,
//!   feature ablation and the Pearson matrix.
//!
//! ```
//! use tire_nn::{ConfidenceModel, FeatureBounds, Network, SurfaceClass, Weights};
//! use tire_dsp::FeatureVector;
//!
//! let bounds = FeatureBounds { min: [2.0, 100.0, 0.05, 10.0, 0.1], max: [14.0, 900.0, 0.4, 900.0, 20.0] };
//! let class = |mu, c| SurfaceClass { mu, centroid: [c; 5], spread: [0.2; 5] };
//! let confidence = ConfidenceModel::new(&[class(0.75, 0.3), class(0.23, 0.7)], 3.5).unwrap();
//! let net = Network::new(Weights::default(), bounds, confidence).unwrap();
//! let p = net.predict(&FeatureVector::from_array([8.0, 400.0, 0.12, 300.0, 5.0]));
//! assert!((0.0..=1.0).contains(&p.mu) && (0.0..=1.0).contains(&p.confidence));
//! ```
#![cfg_attr(not(any(test, feature = "std")), no_std)]

pub mod calibration;
#[cfg(feature = "std")]
pub mod calibration_file;
pub mod estimator;
#[cfg(feature = "std")]
pub mod json_file;
#[cfg(feature = "std")]
pub mod model;
pub mod network;
#[cfg(feature = "train")]
pub mod train;

pub use calibration::{Calibration, CalibrationError, CalibrationPrior, ReferenceCurve};
#[cfg(feature = "std")]
pub use calibration_file::{
    CalibrationFile, CalibrationFileError, CalibrationProblem, CalibrationRecord,
};
pub use estimator::{
    DEFAULT_MIN_CONFIDENCE, EstimateFlags, Estimator, FrictionEstimate, UNCALIBRATED_MAX_DISTANCE,
};
#[cfg(feature = "std")]
pub use model::{
    BUILTIN_MODEL_JSON, BUILTIN_MODEL_LABEL, Model, ModelError, ModelFile, ModelReference,
    NoReference, Problem, Provenance,
};
pub use network::{
    BatchLengthMismatch, ConfidenceError, ConfidenceModel, DEFAULT_FREE_DISTANCE, FeatureBounds,
    HIDDEN, INPUTS, MAX_CLASSES, MIN_SPREAD, Network, NetworkError, Prediction, ReferenceSource,
    SurfaceClass, Weights,
};
