//! Library side of the `tire` tool: it composes the simulator, the signal chain and the
//! network into datasets, training, evaluation, prediction and the paper's table.
//!
//! - [`dataset`]: feature vectors extracted by [`tire_dsp::FeatureChain`] from
//!   [`tire_sim`] runs, labelled with the simulator's truth; CSV in and out.
//! - [`field`]: dataset rows from the user's own MCAP recordings and label files
//!   (`tire dataset --recording`, docs/field-data.md).
//! - [`trace`]: a scenario pushed through [`tire_nn::Estimator`] (the per-wheel chain), with
//!   the truth beside every estimate — the μ trace across a road change.
//! - [`calibrate`]: a wheel's calibration from a recording on the reference surface.
//! - [`transfer`]: leave-one-tire-out, calibrated and uncalibrated side by side.
//! - [`reproduce`]: regenerates `docs/reproduction.md` (docs/method.md §4 rows, ours beside the
//!   paper's, and the command that produced each number).
//!
//! All data here are simulated (there is no public in-tire recording), except what a user
//! brings with `tire dataset --recording`.

use std::path::{Path, PathBuf};

pub mod calibrate;
pub mod dataset;
pub mod field;
pub mod reproduce;
pub mod trace;
pub mod training;
pub mod transfer;

/// The model file at `path`, or the built-in model (the committed `models/default.json`,
/// compiled in) when none is given, so the tool runs from any directory.
pub fn load_model(path: Option<&Path>) -> Result<tire_nn::Model, tire_nn::ModelError> {
    match path {
        Some(path) => tire_nn::Model::load(path),
        None => tire_nn::Model::builtin(),
    }
}

/// How [`load_model`]'s model is named in messages.
pub fn model_name(path: Option<&Path>) -> String {
    path.map_or_else(
        || tire_nn::BUILTIN_MODEL_LABEL.to_owned(),
        |p| p.display().to_string(),
    )
}

/// Errors of the `tire` tool's library.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A CSV file is malformed.
    #[error("{}:{line}: {message}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The simulator rejected a scenario.
    #[error("simulator ({what}): {source}")]
    Simulator {
        /// Which run.
        what: String,
        /// The simulator's error.
        #[source]
        source: tire_sim::SimError,
    },
    /// The chain configuration is invalid.
    #[error("signal chain configuration: {0}")]
    Chain(tire_dsp::ConfigError),
    /// The model file is bad.
    #[error(transparent)]
    Model(#[from] tire_nn::ModelError),
    /// Training failed.
    #[error("training: {0}")]
    Train(#[from] tire_nn::train::TrainError),
    /// Dataset generation could not meet its quota.
    #[error("dataset: {0}")]
    Dataset(String),
    /// Bad command-line input.
    #[error("{0}")]
    Usage(String),
    /// Reference passes could not support a calibration.
    #[error("calibration ({what}): {source}")]
    Calibration {
        /// Which drive or recording.
        what: String,
        /// What is missing or contradicts the reference surface.
        #[source]
        source: tire_nn::CalibrationError,
    },
    /// A calibration file is bad.
    #[error(transparent)]
    CalibrationFile(#[from] tire_nn::CalibrationFileError),
}
