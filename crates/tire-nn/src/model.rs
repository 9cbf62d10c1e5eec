//! The JSON model file: schema, validation and (de)serialisation (`std`).
//!
//! The schema is documented field by field in `docs/model-format.md`. Loading validates
//! everything before a [`Network`] is built, and every error names the file and the field
//! (a JSON path such as `layers[0].weights[3][1]`), so a daemon that is handed a bad model
//! stops at start-up with a message the operator can act on.

mod spec;
mod validate;

use std::path::Path;

use tire_dsp::{FEATURE_NAMES, FEATURE_UNITS};

use crate::calibration::{Calibration, CalibrationPrior};
use crate::calibration_file::CalibrationRecord;
use crate::json_file::{self, FileProblem, JsonFileError};
use crate::network::{ConfidenceError, HIDDEN, INPUTS, Network, ReferenceSource};

pub use spec::{
    ClassSpec, ConfidenceSpec, CrossValidationSpec, FeatureSpec, LayerSpec, MetricsSpec, ModelFile,
    PriorSpec, Provenance, ReferenceSpec, SpreadSpec,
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
pub type ModelError = JsonFileError<Problem>;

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

impl FileProblem for Problem {
    const FILE: &'static str = "model file";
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
        Self::from_json(&json_file::read(path)?, path)
    }

    /// Parses and validates model JSON; `path` only labels errors.
    pub fn from_json(text: &str, path: &Path) -> Result<Self> {
        let file: ModelFile = json_file::parse(text, path)?;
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
        json_file::to_pretty(&self.to_file())
    }

    /// Writes the model as pretty JSON.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        json_file::write(path.as_ref(), &self.to_json())
    }
}
