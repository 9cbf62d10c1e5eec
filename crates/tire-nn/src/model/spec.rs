//! The model file as serialised: plain serde structs, field for field as
//! `docs/model-format.md` documents them.

use serde::{Deserialize, Serialize};

#[cfg(doc)]
use super::{FORMAT_NAME, FORMAT_VERSION, INPUTS_ABSOLUTE, INPUTS_RELATIVE};
use crate::calibration::{CalibrationPrior, REFERENCED};
use crate::calibration_file::CalibrationFile;
#[cfg(doc)]
use tire_dsp::{FEATURE_NAMES, FEATURE_UNITS};

/// One feature: name, unit and min–max normalisation bounds from the training set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureSpec {
    /// Feature name, one of [`FEATURE_NAMES`], in input order.
    pub name: String,
    /// Unit, as in [`FEATURE_UNITS`].
    pub unit: String,
    /// Training-set minimum (maps to 0).
    pub min: f32,
    /// Training-set maximum (maps to 1).
    pub max: f32,
}

/// One dense layer: `y = activation(weights · x + biases)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerSpec {
    /// Number of inputs.
    pub inputs: usize,
    /// Number of outputs (neurons).
    pub outputs: usize,
    /// `"tanh"` (hidden) or `"sigmoid"` (output).
    pub activation: String,
    /// `outputs` rows of `inputs` weights each.
    pub weights: Vec<Vec<f32>>,
    /// `outputs` biases.
    pub biases: Vec<f32>,
}

/// One surface class of the training set, summarised for the confidence value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassSpec {
    /// Surface name (e.g. `"cement"`).
    pub surface: String,
    /// Mean μ label of the class.
    pub mu: f32,
    /// Number of training vectors in the class.
    pub count: usize,
    /// Mean of each normalised feature.
    pub centroid: Vec<f32>,
    /// Standard deviation of each normalised feature (≥ [`crate::MIN_SPREAD`]).
    pub spread: Vec<f32>,
}

/// The confidence section: training distribution per surface class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfidenceSpec {
    /// Distance (largest per-feature z-score) inside which the distance score is 1.
    pub free_distance: f32,
    /// The surface classes.
    pub classes: Vec<ClassSpec>,
}

/// Test metrics (docs/method.md §4 definitions).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsSpec {
    /// Root-mean-square error of μ.
    pub rmse: f64,
    /// Coefficient of determination.
    pub r2: f64,
    /// 1 − mean(|μ̂ − μ| / μ).
    pub accuracy: f64,
}

/// Mean and sample standard deviation of a metric over cross-validation folds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpreadSpec {
    /// Mean over folds.
    pub mean: f64,
    /// Sample standard deviation over folds.
    pub std: f64,
}

/// Cross-validation summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrossValidationSpec {
    /// Number of folds.
    pub folds: usize,
    /// RMSE over the held-out folds.
    pub rmse: SpreadSpec,
    /// R² over the held-out folds.
    pub r2: SpreadSpec,
    /// Accuracy over the held-out folds.
    pub accuracy: SpreadSpec,
}

/// Where the model came from: enough to regenerate it bit for bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// UTC creation time, RFC 3339 (`SOURCE_DATE_EPOCH` is honoured).
    pub created_utc: String,
    /// Program that trained the model, with version (e.g. `"tire-nn 0.1.0"`).
    pub trainer: String,
    /// Signal source of the training data (e.g. `"tire-sim 0.1.0"`; data are simulated).
    pub simulator: String,
    /// Seed of the dataset generator.
    pub dataset_seed: u64,
    /// Number of feature vectors in the dataset.
    pub dataset_size: usize,
    /// Vectors in the training, validation and test splits.
    pub split: [usize; 3],
    /// Seed of weight initialisation, shuffling and the split.
    pub training_seed: u64,
    /// Optimiser and its settings, e.g. `"adam lr=0.001 batch=32"`.
    pub optimizer: String,
    /// Epoch limit.
    pub max_epochs: usize,
    /// Epochs actually run.
    pub epochs_run: usize,
    /// Training MSE after the last epoch.
    pub final_train_loss: f64,
    /// Validation MSE of the weights kept.
    pub final_validation_loss: f64,
    /// Metrics on the held-out test split.
    pub test_metrics: MetricsSpec,
    /// 10-fold (or k-fold) cross-validation summary, if run.
    pub cross_validation: Option<CrossValidationSpec>,
}

/// The whole model file, as serialised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// Always [`FORMAT_NAME`].
    pub format: String,
    /// [`FORMAT_VERSION`] when written by this build; 1 is read as an absolute model.
    pub format_version: u32,
    /// [`INPUTS_RELATIVE`] or [`INPUTS_ABSOLUTE`] (absent in version 1: absolute).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inputs: Option<String>,
    /// The five input features, in network input order.
    pub features: Vec<FeatureSpec>,
    /// Hidden then output layer.
    pub layers: Vec<LayerSpec>,
    /// Training distribution per surface class.
    pub confidence: ConfidenceSpec,
    /// Where the model came from.
    pub provenance: Provenance,
    /// Calibration prior and default calibration of a reference-relative model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<ReferenceSpec>,
}

/// The `reference` section of a reference-relative model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSpec {
    /// What a reference drive must look like ([`CalibrationPrior`]).
    pub prior: PriorSpec,
    /// The calibration used when none is given: the nominal simulated tire's.
    pub default_calibration: CalibrationFile,
}

/// [`CalibrationPrior`], as serialised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PriorSpec {
    /// Speed exponents of eps_peak, W, A_pp, sigma used when only one speed was driven.
    pub exponents: [f32; REFERENCED],
    /// Largest accepted distance of a fitted exponent from the prior's.
    pub exponent_tolerance: [f32; REFERENCED],
    /// Accepted W at 10 m/s on the reference surface, m.
    pub contact_length_m: [f32; 2],
    /// Accepted A_pp over the centripetal level at 10 m/s on the reference surface.
    pub centripetal_ratio: [f32; 2],
}

impl From<CalibrationPrior> for PriorSpec {
    fn from(p: CalibrationPrior) -> Self {
        Self {
            exponents: p.exponents,
            exponent_tolerance: p.exponent_tolerance,
            contact_length_m: p.contact_length_m,
            centripetal_ratio: p.centripetal_ratio,
        }
    }
}

impl From<&PriorSpec> for CalibrationPrior {
    fn from(p: &PriorSpec) -> Self {
        Self {
            exponents: p.exponents,
            exponent_tolerance: p.exponent_tolerance,
            contact_length_m: p.contact_length_m,
            centripetal_ratio: p.centripetal_ratio,
        }
    }
}
