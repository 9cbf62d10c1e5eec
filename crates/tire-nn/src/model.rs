//! The JSON model file: schema, validation and (de)serialisation (`std`).
//!
//! The schema is documented field by field in `docs/model-format.md`. Loading validates
//! everything before a [`Network`] is built, and every error names the file and the field
//! (a JSON path such as `layers[0].weights[3][1]`), so a daemon that is handed a bad model
//! stops at start-up with a message the operator can act on.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tire_dsp::{FEATURE_NAMES, FEATURE_UNITS};

use crate::calibration::{Calibration, CalibrationPrior, REFERENCED};
use crate::calibration_file::{CalibrationFile, CalibrationRecord};
use crate::network::{
    ConfidenceError, ConfidenceModel, FeatureBounds, HIDDEN, INPUTS, Network, ReferenceSource,
    SurfaceClass, Weights,
};

/// Value of the `format` field.
pub const FORMAT_NAME: &str = "tire-friction-model";
/// The `format_version` this build writes. Version 1 files (absolute features, no
/// `inputs` field) still load, as absolute-feature models.
pub const FORMAT_VERSION: u32 = 2;
/// `inputs` of a model that reads features relative to an installation's calibration.
pub const INPUTS_RELATIVE: &str = "reference_relative";
/// `inputs` of a model that reads the absolute features (every version 1 file).
pub const INPUTS_ABSOLUTE: &str = "absolute";
/// Units of the features of a reference-relative model: V absolute, the rest ratios.
pub const RELATIVE_UNITS: [&str; INPUTS] = ["m/s", "1", "1", "1", "1"];
/// Activation of the hidden layer.
pub const HIDDEN_ACTIVATION: &str = "tanh";
/// Activation of the output layer.
pub const OUTPUT_ACTIVATION: &str = "sigmoid";

/// Result alias for model-file operations.
pub type Result<T, E = ModelError> = std::result::Result<T, E>;

/// A model file that could not be read, parsed, validated or written.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{}: cannot read model file: {source}", path.display())]
    Read {
        /// The model file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file could not be written.
    #[error("{}: cannot write model file: {source}", path.display())]
    Write {
        /// The model file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not JSON of the expected shape (syntax error, missing or unknown field,
    /// wrong type). `field` is the JSON path where parsing stopped.
    #[error("{}: field `{field}`: {message}", path.display())]
    Parse {
        /// The model file.
        path: PathBuf,
        /// JSON path of the offending element (`.` for the document root).
        field: String,
        /// What serde found wrong, with line and column.
        message: String,
    },
    /// The file parsed but a field holds an unusable value.
    #[error("{}: field `{field}`: {problem}", path.display())]
    Invalid {
        /// The model file.
        path: PathBuf,
        /// JSON path of the offending field.
        field: String,
        /// What is wrong with it.
        problem: Problem,
    },
}

impl ModelError {
    /// The JSON path of the field at fault, when the error is about a field.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Parse { field, .. } | Self::Invalid { field, .. } => Some(field),
            Self::Read { .. } | Self::Write { .. } => None,
        }
    }
}

/// What is wrong with a field of a model file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Problem {
    /// `format` is not [`FORMAT_NAME`].
    #[error("expected \"{FORMAT_NAME}\", found {found:?}")]
    Format {
        /// The value found.
        found: String,
    },
    /// `format_version` is not one this build reads.
    #[error(
        "unsupported format version {found} (this build reads versions 1 and {FORMAT_VERSION})"
    )]
    Version {
        /// The value found.
        found: u32,
    },
    /// A list has the wrong number of entries.
    #[error("expected {expected} entries, found {found}")]
    Length {
        /// Entries required.
        expected: usize,
        /// Entries present.
        found: usize,
    },
    /// A layer dimension is not what a 5-7-1 network needs.
    #[error("expected {expected}, found {found}")]
    Dimension {
        /// Required value.
        expected: usize,
        /// Value found.
        found: usize,
    },
    /// A name (feature, unit) differs from what the network's input order requires.
    #[error("expected {expected:?}, found {found:?}")]
    Name {
        /// Required value.
        expected: &'static str,
        /// Value found.
        found: String,
    },
    /// An activation this build does not implement at that layer.
    #[error("unknown activation {found:?} for this layer (expected {expected:?})")]
    Activation {
        /// Required activation.
        expected: &'static str,
        /// Value found.
        found: String,
    },
    /// A number is NaN or infinite (for example a JSON literal beyond the f32 range).
    #[error("not a finite number")]
    NonFinite,
    /// `inputs` is neither `"absolute"` nor `"reference_relative"`.
    #[error("expected \"{INPUTS_ABSOLUTE}\" or \"{INPUTS_RELATIVE}\", found {found:?}")]
    Inputs {
        /// The value found.
        found: String,
    },
    /// A reference-relative model without its `reference` section, or an absolute one with.
    #[error("{0}")]
    Reference(&'static str),
    /// The embedded default calibration is invalid.
    #[error("{0}")]
    Calibration(String),
    /// Normalisation bounds with `min >= max`.
    #[error("min {min} must be smaller than max {max}")]
    Bounds {
        /// Lower bound found.
        min: f32,
        /// Upper bound found.
        max: f32,
    },
    /// A number outside the range it must lie in.
    #[error("{value} is outside {range}")]
    Range {
        /// The value found.
        value: f32,
        /// The allowed range, as text for the message.
        range: &'static str,
    },
    /// The confidence section is unusable as a whole.
    #[error("{0}")]
    Confidence(ConfidenceError),
}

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

/// What a reference-relative model carries besides the net.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelReference {
    /// What a reference drive must look like; [`Calibration::fit`] takes it.
    pub prior: CalibrationPrior,
    /// The nominal simulated tire's calibration, used when none is given.
    pub default_calibration: CalibrationRecord,
}

/// A calibration was given for a model that reads absolute features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "the model reads absolute features (format version 1 or inputs \"absolute\"); it takes no calibration"
)]
pub struct NoReference;

/// A validated model: the runnable [`Network`] plus what the file says about it.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// The network, ready for inference.
    pub network: Network,
    /// Surface names of the confidence classes, in ascending-μ order.
    pub surfaces: Vec<String>,
    /// Vectors per class, same order as `surfaces`.
    pub class_counts: Vec<usize>,
    /// Where it came from.
    pub provenance: Provenance,
    /// `Some` for a reference-relative model (then `network` carries the default calibration
    /// as its reference), `None` for an absolute one.
    pub reference: Option<ModelReference>,
}

struct Checker<'a> {
    path: &'a Path,
}

impl Checker<'_> {
    fn err(&self, field: impl fmt::Display, problem: Problem) -> ModelError {
        ModelError::Invalid {
            path: self.path.to_path_buf(),
            field: field.to_string(),
            problem,
        }
    }

    fn finite(&self, field: impl fmt::Display, v: f32) -> Result<f32> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, Problem::NonFinite))
        }
    }

    fn finite64(&self, field: impl fmt::Display, v: f64) -> Result<f64> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, Problem::NonFinite))
        }
    }

    fn len(&self, field: impl fmt::Display, expected: usize, found: usize) -> Result<()> {
        if expected == found {
            Ok(())
        } else {
            Err(self.err(field, Problem::Length { expected, found }))
        }
    }

    fn array<const N: usize>(&self, field: &str, v: &[f32]) -> Result<[f32; N]> {
        self.len(field, N, v.len())?;
        let mut out = [0.0; N];
        for (i, (o, x)) in out.iter_mut().zip(v).enumerate() {
            *o = self.finite(format_args!("{field}[{i}]"), *x)?;
        }
        Ok(out)
    }

    fn layer(
        &self,
        index: usize,
        layer: &LayerSpec,
        inputs: usize,
        outputs: usize,
        activation: &'static str,
    ) -> Result<()> {
        let at = |f: &str| format!("layers[{index}].{f}");
        if layer.inputs != inputs {
            return Err(self.err(
                at("inputs"),
                Problem::Dimension {
                    expected: inputs,
                    found: layer.inputs,
                },
            ));
        }
        if layer.outputs != outputs {
            return Err(self.err(
                at("outputs"),
                Problem::Dimension {
                    expected: outputs,
                    found: layer.outputs,
                },
            ));
        }
        if layer.activation != activation {
            return Err(self.err(
                at("activation"),
                Problem::Activation {
                    expected: activation,
                    found: layer.activation.clone(),
                },
            ));
        }
        self.len(at("weights"), outputs, layer.weights.len())?;
        for (j, row) in layer.weights.iter().enumerate() {
            self.len(at(&format!("weights[{j}]")), inputs, row.len())?;
            for (i, w) in row.iter().enumerate() {
                self.finite(at(&format!("weights[{j}][{i}]")), *w)?;
            }
        }
        self.len(at("biases"), outputs, layer.biases.len())?;
        for (j, b) in layer.biases.iter().enumerate() {
            self.finite(at(&format!("biases[{j}]")), *b)?;
        }
        Ok(())
    }
}

impl ModelFile {
    /// Validates every field and builds the runnable [`Model`]. `path` only labels errors.
    pub fn validate(&self, path: &Path) -> Result<Model> {
        let c = Checker { path };
        if self.format != FORMAT_NAME {
            return Err(c.err(
                "format",
                Problem::Format {
                    found: self.format.clone(),
                },
            ));
        }
        if !(self.format_version == 1 || self.format_version == FORMAT_VERSION) {
            return Err(c.err(
                "format_version",
                Problem::Version {
                    found: self.format_version,
                },
            ));
        }

        let relative = match (self.format_version, self.inputs.as_deref()) {
            (1, None) | (FORMAT_VERSION, Some(INPUTS_ABSOLUTE)) => false,
            (FORMAT_VERSION, Some(INPUTS_RELATIVE)) => true,
            (_, found) => {
                return Err(c.err(
                    "inputs",
                    Problem::Inputs {
                        found: found.unwrap_or("(absent)").to_owned(),
                    },
                ));
            }
        };
        let units = if relative {
            RELATIVE_UNITS
        } else {
            FEATURE_UNITS
        };
        c.len("features", INPUTS, self.features.len())?;
        let mut bounds = FeatureBounds {
            min: [0.0; INPUTS],
            max: [0.0; INPUTS],
        };
        for (i, f) in self.features.iter().enumerate() {
            if f.name != FEATURE_NAMES[i] {
                return Err(c.err(
                    format_args!("features[{i}].name"),
                    Problem::Name {
                        expected: FEATURE_NAMES[i],
                        found: f.name.clone(),
                    },
                ));
            }
            if f.unit != units[i] {
                return Err(c.err(
                    format_args!("features[{i}].unit"),
                    Problem::Name {
                        expected: units[i],
                        found: f.unit.clone(),
                    },
                ));
            }
            let min = c.finite(format_args!("features[{i}].min"), f.min)?;
            let max = c.finite(format_args!("features[{i}].max"), f.max)?;
            if min >= max {
                return Err(c.err(format_args!("features[{i}]"), Problem::Bounds { min, max }));
            }
            bounds.min[i] = min;
            bounds.max[i] = max;
        }

        c.len("layers", 2, self.layers.len())?;
        c.layer(0, &self.layers[0], INPUTS, HIDDEN, HIDDEN_ACTIVATION)?;
        c.layer(1, &self.layers[1], HIDDEN, 1, OUTPUT_ACTIVATION)?;
        let mut weights = Weights::default();
        for j in 0..HIDDEN {
            weights.hidden_weights[j].copy_from_slice(&self.layers[0].weights[j]);
        }
        weights
            .hidden_biases
            .copy_from_slice(&self.layers[0].biases);
        weights
            .output_weights
            .copy_from_slice(&self.layers[1].weights[0]);
        weights.output_bias = self.layers[1].biases[0];

        let conf = &self.confidence;
        let free = c.finite("confidence.free_distance", conf.free_distance)?;
        if free <= 0.0 {
            return Err(c.err(
                "confidence.free_distance",
                Problem::Range {
                    value: free,
                    range: "(0, ∞)",
                },
            ));
        }
        if conf.classes.is_empty() || conf.classes.len() > crate::MAX_CLASSES {
            return Err(c.err(
                "confidence.classes",
                Problem::Confidence(ConfidenceError::ClassCount {
                    found: conf.classes.len(),
                }),
            ));
        }
        let mut classes = Vec::with_capacity(conf.classes.len());
        for (k, cls) in conf.classes.iter().enumerate() {
            let at = |f: &str| format!("confidence.classes[{k}].{f}");
            let mu = c.finite(at("mu"), cls.mu)?;
            if !(mu > 0.0 && mu < 1.0) {
                return Err(c.err(
                    at("mu"),
                    Problem::Range {
                        value: mu,
                        range: "(0, 1)",
                    },
                ));
            }
            let centroid = c.array::<INPUTS>(&at("centroid"), &cls.centroid)?;
            let spread = c.array::<INPUTS>(&at("spread"), &cls.spread)?;
            for (i, s) in spread.iter().enumerate() {
                if *s < crate::MIN_SPREAD {
                    return Err(c.err(
                        at(&format!("spread[{i}]")),
                        Problem::Range {
                            value: *s,
                            range: "[0.001, ∞)",
                        },
                    ));
                }
            }
            classes.push(SurfaceClass {
                mu,
                centroid,
                spread,
            });
        }
        let confidence = ConfidenceModel::new(&classes, free)
            .map_err(|e| c.err("confidence.classes", Problem::Confidence(e)))?;

        let p = &self.provenance;
        c.len("provenance.split", p.dataset_size, p.split.iter().sum())?;
        c.finite64("provenance.final_train_loss", p.final_train_loss)?;
        c.finite64("provenance.final_validation_loss", p.final_validation_loss)?;
        c.finite64("provenance.test_metrics.rmse", p.test_metrics.rmse)?;
        c.finite64("provenance.test_metrics.r2", p.test_metrics.r2)?;
        c.finite64("provenance.test_metrics.accuracy", p.test_metrics.accuracy)?;

        // Every check above mirrors one in `Network::new`, so this cannot fail; map it
        // anyway rather than unwrap.
        let mut network = Network::new(weights, bounds, confidence)
            .map_err(|_| c.err("layers", Problem::NonFinite))?;
        let reference = match (&self.reference, relative) {
            (None, false) => None,
            (Some(_), false) => {
                return Err(c.err(
                    "reference",
                    Problem::Reference("an absolute model takes no reference section"),
                ));
            }
            (None, true) => {
                return Err(c.err(
                    "reference",
                    Problem::Reference(
                        "a reference-relative model needs its prior and default calibration",
                    ),
                ));
            }
            (Some(r), true) => {
                let prior = CalibrationPrior::from(&r.prior);
                if !prior.is_valid() {
                    return Err(c.err(
                        "reference.prior",
                        Problem::Reference("non-finite values or unordered ranges"),
                    ));
                }
                let default_calibration = r.default_calibration.validate(path).map_err(|e| {
                    c.err(
                        format_args!("reference.default_calibration.{}", e.field().unwrap_or("")),
                        Problem::Calibration(e.to_string()),
                    )
                })?;
                network = network.with_reference(
                    default_calibration.calibration,
                    ReferenceSource::ModelDefault,
                );
                Some(ModelReference {
                    prior,
                    default_calibration,
                })
            }
        };

        let mut order: Vec<usize> = (0..conf.classes.len()).collect();
        order.sort_by(|a, b| conf.classes[*a].mu.total_cmp(&conf.classes[*b].mu));
        Ok(Model {
            network,
            surfaces: order
                .iter()
                .map(|k| conf.classes[*k].surface.clone())
                .collect(),
            class_counts: order.iter().map(|k| conf.classes[*k].count).collect(),
            provenance: p.clone(),
            reference,
        })
    }
}

/// Deserialises JSON text, or says at which field it failed and why: the JSON path of the
/// field (`"" (empty key)` for a key `""`, whose path would otherwise print as nothing) and
/// the message. The model and calibration loaders share it, so their errors read alike.
pub(crate) fn parse_json<T: serde::de::DeserializeOwned>(
    text: &str,
) -> core::result::Result<T, (String, String)> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let mut field = e.path().to_string();
        if field.is_empty() {
            field = "\"\" (empty key)".to_owned();
        }
        (field, e.into_inner().to_string())
    })
}

/// How the built-in model is named in messages (it has no path of its own).
pub const BUILTIN_MODEL_LABEL: &str = "built-in model (models/default.json at build time)";

/// The committed `models/default.json`, compiled into every program that links this crate, so
/// that the daemon, the `tire` tool and the Python package work from any directory without a
/// model file; a `--model` / `[model] path` overrides it.
pub const BUILTIN_MODEL_JSON: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../models/default.json"
));

impl Model {
    /// The built-in model ([`BUILTIN_MODEL_JSON`]), validated like any model file. A test keeps
    /// it loadable, so an error here means the build embedded a damaged file.
    pub fn builtin() -> Result<Self> {
        Self::from_json(BUILTIN_MODEL_JSON, Path::new(BUILTIN_MODEL_LABEL))
    }

    /// Reads and validates a model file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&text, path)
    }

    /// Parses and validates model JSON; `path` only labels errors.
    pub fn from_json(text: &str, path: &Path) -> Result<Self> {
        let file: ModelFile = parse_json(text).map_err(|(field, message)| ModelError::Parse {
            path: path.to_path_buf(),
            field,
            message,
        })?;
        file.validate(path)
    }

    /// The serialisable form of this model.
    pub fn to_file(&self) -> ModelFile {
        let n = &self.network;
        let w = n.weights();
        let b = n.bounds();
        let classes = n.confidence_model().classes();
        let units = if self.reference.is_some() {
            RELATIVE_UNITS
        } else {
            FEATURE_UNITS
        };
        ModelFile {
            format: FORMAT_NAME.to_owned(),
            format_version: FORMAT_VERSION,
            inputs: Some(
                if self.reference.is_some() {
                    INPUTS_RELATIVE
                } else {
                    INPUTS_ABSOLUTE
                }
                .to_owned(),
            ),
            features: (0..INPUTS)
                .map(|i| FeatureSpec {
                    name: FEATURE_NAMES[i].to_owned(),
                    unit: units[i].to_owned(),
                    min: b.min[i],
                    max: b.max[i],
                })
                .collect(),
            layers: vec![
                LayerSpec {
                    inputs: INPUTS,
                    outputs: HIDDEN,
                    activation: HIDDEN_ACTIVATION.to_owned(),
                    weights: w.hidden_weights.iter().map(|r| r.to_vec()).collect(),
                    biases: w.hidden_biases.to_vec(),
                },
                LayerSpec {
                    inputs: HIDDEN,
                    outputs: 1,
                    activation: OUTPUT_ACTIVATION.to_owned(),
                    weights: vec![w.output_weights.to_vec()],
                    biases: vec![w.output_bias],
                },
            ],
            confidence: ConfidenceSpec {
                free_distance: n.confidence_model().free_distance(),
                classes: classes
                    .iter()
                    .enumerate()
                    .map(|(k, c)| ClassSpec {
                        surface: self.surfaces.get(k).cloned().unwrap_or_default(),
                        mu: c.mu,
                        count: self.class_counts.get(k).copied().unwrap_or(0),
                        centroid: c.centroid.to_vec(),
                        spread: c.spread.to_vec(),
                    })
                    .collect(),
            },
            provenance: self.provenance.clone(),
            reference: self.reference.as_ref().map(|r| ReferenceSpec {
                prior: r.prior.into(),
                default_calibration: r.default_calibration.to_file(),
            }),
        }
    }

    /// Makes this a reference-relative model: the net's inputs are features relative to an
    /// installation's calibration, `default` (the nominal tire's) is used when none is given.
    pub fn with_reference(mut self, prior: CalibrationPrior, default: CalibrationRecord) -> Self {
        self.network = self
            .network
            .with_reference(default.calibration, ReferenceSource::ModelDefault);
        self.reference = Some(ModelReference {
            prior,
            default_calibration: default,
        });
        self
    }

    /// The network for an installation: with its calibration when given, else the model's
    /// default. Fails for an absolute model handed a calibration (it has no use for one).
    pub fn network_for(&self, calibration: Option<&Calibration>) -> Result<Network, NoReference> {
        match (calibration, &self.reference) {
            (None, _) => Ok(self.network),
            (Some(c), Some(_)) => Ok(self
                .network
                .with_reference(*c, ReferenceSource::Installation)),
            (Some(_), None) => Err(NoReference),
        }
    }

    /// The prior a calibration for this model is fitted with ([`CalibrationPrior::default`]
    /// for an absolute model).
    pub fn calibration_prior(&self) -> CalibrationPrior {
        self.reference
            .as_ref()
            .map_or_else(CalibrationPrior::default, |r| r.prior)
    }

    /// Pretty-printed JSON of this model.
    pub fn to_json(&self) -> String {
        // Serialising plain structs of numbers and strings cannot fail.
        let mut s = serde_json::to_string_pretty(&self.to_file()).unwrap_or_default();
        s.push('\n');
        s
    }

    /// Writes the model as pretty JSON.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        std::fs::write(path, self.to_json()).map_err(|source| ModelError::Write {
            path: path.to_path_buf(),
            source,
        })
    }
}
