//! The trainer (feature `train`): Adam on MSE with early stopping, seeded Xavier
//! initialisation, the 70/10/20 split, k-fold cross-validation, metrics, feature ablation and
//! the Pearson matrix (docs/method.md, sections 3–4).
//!
//! Determinism: all arithmetic is f64 in a fixed order, every random draw comes from a
//! ChaCha8 generator seeded from [`TrainConfig::seed`] (and the fold or job index), and
//! parallel jobs never share state, so the same data and seed give bit-identical weights
//! whatever the thread count.
//!
//! Training runs in f64 and the kept weights are rounded to f32 once; every reported metric
//! is computed with the f32 [`Network`] that ships, not with the f64 training copy.

//!
//! One module per concern: the split and folds (`split`), Adam and its fit loop
//! (`optimiser`), metrics and evaluation (`metrics`), the confidence classes (`confidence`),
//! cross-validation and ablation (`cross_validation`) on scoped threads (`parallel`), and the
//! provenance timestamp (`timestamp`). Everything public is re-exported here, so callers name
//! `tire_nn::train::X` whichever module holds it.

mod confidence;
mod cross_validation;
mod metrics;
mod optimiser;
mod parallel;
mod split;
mod timestamp;

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use tire_dsp::{FEATURE_NAMES, FeatureVector};

use crate::network::{ConfidenceModel, FeatureBounds, INPUTS, Network};

pub use cross_validation::{CrossValidation, FeatureAblation, ablation, cross_validate};
pub use metrics::{Evaluation, Metrics, Spread, evaluate, pearson, speed_bin_kmh};
pub use optimiser::{EpochLoss, Fit};
pub use parallel::parallel;
pub use split::{Split, fold_assignment, group_fold_assignment, split_groups, split_indices};
pub use timestamp::{rfc3339_utc, utc_timestamp};

use confidence::surface_classes;
use optimiser::{fit_rows, normalised_rows};
use split::split_for;

/// One labelled training example: a feature vector extracted from a (simulated) signal, the
/// ground-truth μ of the surface it was rolled on, and that surface's name.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelledVector {
    /// The five features.
    pub features: FeatureVector,
    /// Ground-truth friction coefficient.
    pub mu: f32,
    /// Surface name (e.g. `"cement"`, `"snow"`), used for per-surface errors and the
    /// confidence classes.
    pub surface: String,
}

/// Training settings. [`Default`] is the paper's recipe (docs/method.md, section 3).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    /// Adam learning rate (paper: 0.001).
    pub learning_rate: f64,
    /// Adam β₁.
    pub beta1: f64,
    /// Adam β₂.
    pub beta2: f64,
    /// Adam ε.
    pub epsilon: f64,
    /// Epoch limit (paper: 500).
    pub max_epochs: usize,
    /// Mini-batch size. The paper does not say. At lr 0.001 the number of Adam steps, not
    /// the epochs, limits convergence: 8 gives 105 steps per epoch on 840 vectors and
    /// reaches the noise floor inside 500 epochs, where full batch (1 step per epoch) would
    /// not come close. The work per epoch is the same for any batch size.
    pub batch_size: usize,
    /// Stop when the training MSE improved by less than this (paper: 1e-5)…
    pub early_stop_delta: f64,
    /// …over this many epochs, measured on the best loss so far. A slowly improving net can
    /// gain < 1e-5 in one epoch while still falling by several % over twenty; 1 is the
    /// literal epoch-to-epoch rule.
    pub early_stop_patience: usize,
    /// Fractions for train / validation / test (paper: 70/10/20).
    pub split: [f64; 3],
    /// Number of cross-validation folds (paper: 10); 0 or 1 skips CV.
    pub folds: usize,
    /// Seed for initialisation, shuffling and splits.
    pub seed: u64,
    /// Worker threads for cross-validation and ablation (≥ 1).
    pub threads: usize,
    /// Show an indicatif progress bar (only drawn when stderr is a terminal).
    pub progress: bool,
    /// Group of each row (e.g. the recording it came from), one entry per row of the data.
    /// When set, the train / validation / test split and every cross-validation fold take
    /// whole groups ([`split_groups`], [`group_fold_assignment`]), so no model is ever
    /// evaluated on a group it was trained on. Passes of one drive share its tire, road,
    /// load and weather, so a row-wise split would score a model on near-copies of its
    /// training rows. `None` (default): rows are split one by one, the paper's recipe.
    pub groups: Option<Vec<usize>>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            learning_rate: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
            max_epochs: 500,
            batch_size: 8,
            early_stop_delta: 1e-5,
            early_stop_patience: 20,
            split: [0.7, 0.1, 0.2],
            folds: 10,
            seed: 1,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            progress: true,
            groups: None,
        }
    }
}

impl TrainConfig {
    /// The optimiser, as recorded in the model's provenance.
    pub fn optimizer_description(&self) -> String {
        format!(
            "adam lr={} beta1={} beta2={} eps={} batch={} loss=mse early_stop=best-loss gain over {} epochs < {}, best-validation weights kept",
            self.learning_rate,
            self.beta1,
            self.beta2,
            self.epsilon,
            self.batch_size,
            self.early_stop_patience,
            self.early_stop_delta
        )
    }
}

/// Why training could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainError {
    /// Too few vectors for the split and folds asked for.
    #[error("dataset has {found} vectors, need at least {needed}")]
    TooSmall {
        /// Vectors present.
        found: usize,
        /// Vectors needed.
        needed: usize,
    },
    /// A feature is constant or not finite over the training split.
    #[error("feature {feature} has no spread or a non-finite value in the training split")]
    DegenerateFeature {
        /// Feature name.
        feature: &'static str,
    },
    /// A label is not a finite number in (0, 1).
    #[error("row {row}: label μ = {mu} is not in (0, 1)")]
    BadLabel {
        /// Row index.
        row: usize,
        /// Label found.
        mu: f32,
    },
    /// A configuration value is unusable.
    #[error("bad training configuration: {what}")]
    Config {
        /// Which setting.
        what: &'static str,
    },
    /// Grouped splitting (see [`TrainConfig::groups`]) cannot be done.
    #[error("grouped split: {what}")]
    Groups {
        /// What is wrong.
        what: String,
    },
    /// The training data hold more surface classes than a model can describe.
    #[error("{found} surface classes, at most {max} supported", max = crate::MAX_CLASSES)]
    TooManySurfaces {
        /// Classes found.
        found: usize,
    },
}

/// A bar shared by all jobs of one run, counting epochs; hidden when stderr is no terminal.
fn progress_bar(config: &TrainConfig, total_epochs: u64, message: &str) -> ProgressBar {
    if !(config.progress && std::io::stderr().is_terminal()) {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(total_epochs), ProgressDrawTarget::stderr());
    if let Ok(style) =
        ProgressStyle::with_template("{msg:>14} [{bar:40}] {pos}/{len} epochs ({elapsed})")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(message.to_owned());
    bar
}

/// Checks the data size, the labels and the configuration before any training.
fn check(data: &[LabelledVector], config: &TrainConfig, needed: usize) -> Result<(), TrainError> {
    if data.len() < needed {
        return Err(TrainError::TooSmall {
            found: data.len(),
            needed,
        });
    }
    if !(config.learning_rate > 0.0 && config.learning_rate.is_finite()) {
        return Err(TrainError::Config {
            what: "learning_rate must be > 0",
        });
    }
    if config.max_epochs == 0 {
        return Err(TrainError::Config {
            what: "max_epochs must be ≥ 1",
        });
    }
    let [a, b, c] = config.split;
    if !(a > 0.0 && b >= 0.0 && c >= 0.0 && ((a + b + c) - 1.0).abs() < 1e-9) {
        return Err(TrainError::Config {
            what: "split fractions must be ≥ 0, train > 0, and sum to 1",
        });
    }
    for (row, v) in data.iter().enumerate() {
        if !(v.mu.is_finite() && v.mu > 0.0 && v.mu < 1.0) {
            return Err(TrainError::BadLabel { row, mu: v.mu });
        }
    }
    Ok(())
}

/// The shipped f32 network of a fit; fails when training diverged.
fn network_of(
    fit: &Fit,
    bounds: FeatureBounds,
    confidence: ConfidenceModel,
) -> Result<Network, TrainError> {
    Network::new(fit.weights, bounds, confidence).map_err(|_| TrainError::Config {
        what: "training diverged (non-finite weights)",
    })
}

/// Min–max bounds of the features over `rows`; names the first degenerate feature.
fn bounds_of(data: &[LabelledVector], rows: &[usize]) -> Result<FeatureBounds, TrainError> {
    let arrays: Vec<[f32; INPUTS]> = rows.iter().map(|&r| data[r].features.to_array()).collect();
    FeatureBounds::from_data(arrays.iter()).ok_or_else(|| {
        let feature = (0..INPUTS)
            .find(|&i| {
                let mut it = arrays.iter().map(|a| a[i]);
                let first = it.next().unwrap_or(f32::NAN);
                !first.is_finite()
                    || it.all(|x| x == first)
                    || arrays.iter().any(|a| !a[i].is_finite())
            })
            .unwrap_or(0);
        TrainError::DegenerateFeature {
            feature: FEATURE_NAMES[feature],
        }
    })
}

/// Outcome of one train/validation/test run.
#[derive(Debug, Clone, PartialEq)]
pub struct Trained {
    /// The network (weights, training bounds, confidence classes).
    pub network: Network,
    /// Surface names of the confidence classes, ascending μ.
    pub surfaces: Vec<String>,
    /// Training vectors per class, same order.
    pub class_counts: Vec<usize>,
    /// How the fit went.
    pub fit: Fit,
    /// The split used.
    pub split: Split,
    /// Metrics on the test split.
    pub test: Evaluation,
    /// Metrics on the training split.
    pub train: Evaluation,
}

/// One network trained with the paper's split: bounds and confidence classes from the
/// training split, weights selected on the validation split, metrics on the test split.
pub fn train(data: &[LabelledVector], config: &TrainConfig) -> Result<Trained, TrainError> {
    let bar = progress_bar(config, config.max_epochs as u64, "training");
    let trained = train_masked(data, config, [true; INPUTS], &bar);
    bar.finish_and_clear();
    trained
}

/// [`train`] with some inputs held at 0 (`mask[i] == false`).
fn train_masked(
    data: &[LabelledVector],
    config: &TrainConfig,
    mask: [bool; INPUTS],
    bar: &ProgressBar,
) -> Result<Trained, TrainError> {
    check(data, config, 10)?;
    let split = split_for(data, config)?;
    let bounds = bounds_of(data, &split.train)?;
    let (confidence, surfaces, class_counts) = surface_classes(data, &split.train, &bounds)?;
    let train_rows = normalised_rows(data, &split.train, &bounds, mask);
    let val_rows = normalised_rows(data, &split.validation, &bounds, mask);
    let fit = fit_rows(&train_rows, &val_rows, config, config.seed, bar);
    let network = network_of(&fit, bounds, confidence)?;
    let test = evaluate(&network, data, &split.test);
    let train = evaluate(&network, data, &split.train);
    Ok(Trained {
        network,
        surfaces,
        class_counts,
        fit,
        split,
        test,
        train,
    })
}

/// Where a model's training data came from, recorded in its [`Provenance`](crate::Provenance).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DataOrigin {
    /// Program that trained the model, with version (e.g. `"tire-nn 0.1.0 via tire-cli"`).
    pub trainer: String,
    /// Signal source of the training data (e.g. `"tire-sim 0.1.0"`; data are simulated).
    pub simulator: String,
    /// Seed the dataset was generated with (0 when the caller supplied the data).
    pub dataset_seed: u64,
}

/// A trained model ready to save, with the runs it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainedModel {
    /// The model file: network, surface classes and provenance.
    pub model: crate::Model,
    /// The single train/validation/test run that produced the weights.
    pub trained: Trained,
    /// Cross-validation over the whole dataset (`None` when `config.folds < 3`).
    pub cross_validation: Option<CrossValidation>,
}

/// Trains on `data` ([`train`]), cross-validates when `config.folds >= 3`
/// ([`cross_validate`]), and packages the model file with its provenance. The one way a
/// model file is made: the `tire` tool and the Python package both call this.
pub fn train_model(
    data: &[LabelledVector],
    config: &TrainConfig,
    origin: DataOrigin,
) -> Result<TrainedModel, TrainError> {
    use crate::model::{CrossValidationSpec, MetricsSpec, SpreadSpec};
    let trained = train(data, config)?;
    let cross_validation = if config.folds >= 3 {
        Some(cross_validate(data, config)?)
    } else {
        None
    };
    let m = trained.test.overall;
    let last = trained.fit.history.last().copied();
    let kept = trained
        .fit
        .history
        .get(trained.fit.kept_epoch.saturating_sub(1))
        .copied();
    let spread = |s: Spread| SpreadSpec {
        mean: s.mean,
        std: s.std,
    };
    let provenance = crate::Provenance {
        created_utc: utc_timestamp(),
        trainer: origin.trainer,
        simulator: origin.simulator,
        dataset_seed: origin.dataset_seed,
        dataset_size: data.len(),
        split: [
            trained.split.train.len(),
            trained.split.validation.len(),
            trained.split.test.len(),
        ],
        training_seed: config.seed,
        optimizer: config.optimizer_description(),
        max_epochs: config.max_epochs,
        epochs_run: trained.fit.epochs_run(),
        final_train_loss: last.map_or(f64::NAN, |l| l.train),
        final_validation_loss: kept.map_or(f64::NAN, |l| l.validation),
        test_metrics: MetricsSpec {
            rmse: m.rmse,
            r2: m.r2,
            accuracy: m.accuracy,
        },
        cross_validation: cross_validation.as_ref().map(|cv| CrossValidationSpec {
            folds: cv.folds.len(),
            rmse: spread(cv.rmse),
            r2: spread(cv.r2),
            accuracy: spread(cv.accuracy),
        }),
    };
    let model = crate::Model {
        network: trained.network,
        surfaces: trained.surfaces.clone(),
        class_counts: trained.class_counts.clone(),
        provenance,
        reference: None,
    };
    Ok(TrainedModel {
        model,
        trained,
        cross_validation,
    })
}
