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

use std::collections::BTreeMap;
use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tire_dsp::{FEATURE_NAMES, FeatureVector};

use crate::network::{
    ConfidenceModel, DEFAULT_FREE_DISTANCE, FeatureBounds, HIDDEN, INPUTS, MIN_SPREAD, Network,
    SurfaceClass, Weights,
};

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

/// Regression metrics (definitions in docs/method.md, section 4).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Metrics {
    /// Number of vectors.
    pub count: usize,
    /// Root-mean-square error.
    pub rmse: f64,
    /// Mean absolute error.
    pub mae: f64,
    /// Coefficient of determination (NaN when the labels have no variance).
    pub r2: f64,
    /// Identification accuracy 1 − mean(|μ̂ − μ| / μ).
    pub accuracy: f64,
}

impl Metrics {
    /// Metrics of predictions against labels (equal lengths; empty gives zeros).
    pub fn compute(predicted: &[f32], truth: &[f32]) -> Self {
        let n = predicted.len().min(truth.len());
        if n == 0 {
            return Self::default();
        }
        let mean_t = truth[..n].iter().map(|&t| f64::from(t)).sum::<f64>() / n as f64;
        let (mut se, mut ae, mut rel, mut tot) = (0.0, 0.0, 0.0, 0.0);
        for (&p, &t) in predicted[..n].iter().zip(&truth[..n]) {
            let (p, t) = (f64::from(p), f64::from(t));
            se += (p - t) * (p - t);
            ae += (p - t).abs();
            rel += (p - t).abs() / t;
            tot += (t - mean_t) * (t - mean_t);
        }
        Self {
            count: n,
            rmse: (se / n as f64).sqrt(),
            mae: ae / n as f64,
            r2: if tot > 0.0 { 1.0 - se / tot } else { f64::NAN },
            accuracy: 1.0 - rel / n as f64,
        }
    }
}

/// Mean and sample standard deviation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub std: f64,
}

impl Spread {
    /// Mean and sample standard deviation of `values` (std 0 for fewer than two).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let v: Vec<f64> = values.into_iter().collect();
        if v.is_empty() {
            return Self::default();
        }
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let std = if v.len() > 1 {
            (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
        } else {
            0.0
        };
        Self { mean, std }
    }
}

/// Losses of one epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochLoss {
    /// Training-split MSE after the epoch.
    pub train: f64,
    /// Validation-split MSE after the epoch (NaN without a validation split).
    pub validation: f64,
}

/// One fitted network and how it got there.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// The kept weights (best validation loss, or last epoch without validation), as f32.
    pub weights: Weights,
    /// Loss per epoch run.
    pub history: Vec<EpochLoss>,
    /// True when the early-stop rule fired before the epoch limit.
    pub stopped_early: bool,
    /// Epoch (1-based) whose weights were kept.
    pub kept_epoch: usize,
}

impl Fit {
    /// Epochs actually run.
    pub fn epochs_run(&self) -> usize {
        self.history.len()
    }
}

/// Indices of the train / validation / test splits.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    /// Training rows.
    pub train: Vec<usize>,
    /// Validation rows (early stopping / weight selection).
    pub validation: Vec<usize>,
    /// Held-out test rows.
    pub test: Vec<usize>,
}

/// Shuffles `0..n` with `seed` and cuts it by `fractions` (train, validation; test = rest).
pub fn split_indices(n: usize, fractions: [f64; 3], seed: u64) -> Split {
    let mut idx: Vec<usize> = (0..n).collect();
    idx.shuffle(&mut ChaCha8Rng::seed_from_u64(seed ^ 0x5_1A1D));
    let n_train = (n as f64 * fractions[0]).round() as usize;
    let n_val = ((n as f64 * fractions[1]).round() as usize).min(n - n_train.min(n));
    let n_train = n_train.min(n);
    Split {
        train: idx[..n_train].to_vec(),
        validation: idx[n_train..n_train + n_val].to_vec(),
        test: idx[n_train + n_val..].to_vec(),
    }
}

/// Per-row fold numbers for k-fold CV: a seeded shuffle dealt round-robin into `k` folds.
pub fn fold_assignment(n: usize, k: usize, seed: u64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    idx.shuffle(&mut ChaCha8Rng::seed_from_u64(seed ^ 0xF01D));
    let mut fold = vec![0; n];
    for (pos, &row) in idx.iter().enumerate() {
        fold[row] = pos % k.max(1);
    }
    fold
}

/// Distinct groups in first-appearance order, with their rows.
fn group_rows(groups: &[usize]) -> Vec<Vec<usize>> {
    let mut index = BTreeMap::new();
    let mut out: Vec<Vec<usize>> = Vec::new();
    for (row, g) in groups.iter().enumerate() {
        let k = *index.entry(*g).or_insert_with(|| {
            out.push(Vec::new());
            out.len() - 1
        });
        out[k].push(row);
    }
    out
}

/// The train / validation / test split by whole groups: the groups (`groups[row]`) are
/// shuffled with `seed`, then dealt from the end of that order to the test split until it
/// holds at least its fraction of the rows, then likewise to validation; the rest train.
/// Each split with a fraction > 0 gets at least one group, and training keeps at least one.
/// Row indices within each split are in ascending order.
pub fn split_groups(groups: &[usize], fractions: [f64; 3], seed: u64) -> Result<Split, TrainError> {
    let mut by_group = group_rows(groups);
    let needed = 1 + usize::from(fractions[1] > 0.0) + usize::from(fractions[2] > 0.0);
    if by_group.len() < needed {
        return Err(TrainError::Groups {
            what: format!(
                "{} group(s), need at least {needed} (one each for training, validation and test)",
                by_group.len()
            ),
        });
    }
    by_group.shuffle(&mut ChaCha8Rng::seed_from_u64(seed ^ 0x5_1A1D));
    let n = groups.len() as f64;
    let mut test = Vec::new();
    let mut validation = Vec::new();
    let mut rest = by_group.len();
    for (list, fraction, reserve) in [
        (&mut test, fractions[2], 1 + usize::from(fractions[1] > 0.0)),
        (&mut validation, fractions[1], 1),
    ] {
        if fraction <= 0.0 {
            continue;
        }
        while rest > reserve && (list.is_empty() || (list.len() as f64) < fraction * n) {
            rest -= 1;
            list.extend_from_slice(&by_group[rest]);
        }
    }
    let mut train: Vec<usize> = by_group[..rest].concat();
    for v in [&mut train, &mut validation, &mut test] {
        v.sort_unstable();
    }
    Ok(Split {
        train,
        validation,
        test,
    })
}

/// Per-row fold numbers for k-fold CV by whole groups: the groups are shuffled with `seed`
/// and each, in that order, joins the fold holding the fewest rows so far, so every group
/// lies in exactly one fold and the folds stay near equal in size.
pub fn group_fold_assignment(
    groups: &[usize],
    k: usize,
    seed: u64,
) -> Result<Vec<usize>, TrainError> {
    let mut by_group = group_rows(groups);
    if by_group.len() < k {
        return Err(TrainError::Groups {
            what: format!(
                "{k}-fold cross-validation needs at least {k} groups, found {} (lower --folds)",
                by_group.len()
            ),
        });
    }
    by_group.shuffle(&mut ChaCha8Rng::seed_from_u64(seed ^ 0xF01D));
    let mut sizes = vec![0usize; k];
    let mut fold = vec![0; groups.len()];
    for rows in &by_group {
        let f = (0..k).min_by_key(|&f| (sizes[f], f)).unwrap_or(0);
        sizes[f] += rows.len();
        for &r in rows {
            fold[r] = f;
        }
    }
    Ok(fold)
}

/// The split [`train`] uses: by rows, or by groups when [`TrainConfig::groups`] is set.
fn split_for(data: &[LabelledVector], config: &TrainConfig) -> Result<Split, TrainError> {
    match &config.groups {
        None => Ok(split_indices(data.len(), config.split, config.seed)),
        Some(g) => split_groups(checked_groups(g, data.len())?, config.split, config.seed),
    }
}

/// The fold of each row for cross-validation and ablation: by rows, or by groups.
fn folds_for(data: &[LabelledVector], config: &TrainConfig) -> Result<Vec<usize>, TrainError> {
    match &config.groups {
        None => Ok(fold_assignment(data.len(), config.folds, config.seed)),
        Some(g) => group_fold_assignment(checked_groups(g, data.len())?, config.folds, config.seed),
    }
}

fn checked_groups(groups: &[usize], rows: usize) -> Result<&[usize], TrainError> {
    if groups.len() == rows {
        Ok(groups)
    } else {
        Err(TrainError::Groups {
            what: format!("{} group entries for {rows} rows", groups.len()),
        })
    }
}

const N_PARAMS: usize = HIDDEN * INPUTS + HIDDEN + HIDDEN + 1;
const B1: usize = HIDDEN * INPUTS;
const W2: usize = B1 + HIDDEN;
const B2: usize = W2 + HIDDEN;

/// The f64 training copy of the network, parameters in one flat array for Adam.
#[derive(Clone, Copy)]
struct Params([f64; N_PARAMS]);

impl Params {
    /// Xavier/Glorot uniform weights, zero biases.
    fn xavier(rng: &mut ChaCha8Rng) -> Self {
        let mut p = [0.0; N_PARAMS];
        let l1 = (6.0 / (INPUTS + HIDDEN) as f64).sqrt();
        let l2 = (6.0 / (HIDDEN + 1) as f64).sqrt();
        for w in &mut p[..B1] {
            *w = rng.random_range(-l1..l1);
        }
        for w in &mut p[W2..B2] {
            *w = rng.random_range(-l2..l2);
        }
        Self(p)
    }

    #[inline]
    fn forward(&self, z: &[f64; INPUTS], h: &mut [f64; HIDDEN]) -> f64 {
        let p = &self.0;
        let mut o = p[B2];
        for j in 0..HIDDEN {
            let mut a = p[B1 + j];
            for i in 0..INPUTS {
                a += p[j * INPUTS + i] * z[i];
            }
            h[j] = a.tanh();
            o += p[W2 + j] * h[j];
        }
        1.0 / (1.0 + (-o).exp())
    }

    /// Adds the gradient of (y − t)² · scale to `g`.
    #[inline]
    fn accumulate_gradient(&self, z: &[f64; INPUTS], t: f64, scale: f64, g: &mut [f64; N_PARAMS]) {
        let mut h = [0.0; HIDDEN];
        let y = self.forward(z, &mut h);
        let d_o = 2.0 * (y - t) * y * (1.0 - y) * scale;
        g[B2] += d_o;
        for j in 0..HIDDEN {
            g[W2 + j] += d_o * h[j];
            let d_h = d_o * self.0[W2 + j] * (1.0 - h[j] * h[j]);
            g[B1 + j] += d_h;
            for i in 0..INPUTS {
                g[j * INPUTS + i] += d_h * z[i];
            }
        }
    }

    fn mse(&self, rows: &[([f64; INPUTS], f64)]) -> f64 {
        if rows.is_empty() {
            return f64::NAN;
        }
        let mut h = [0.0; HIDDEN];
        rows.iter()
            .map(|(z, t)| {
                let e = self.forward(z, &mut h) - t;
                e * e
            })
            .sum::<f64>()
            / rows.len() as f64
    }

    fn to_weights(self) -> Weights {
        let p = &self.0;
        let mut w = Weights::default();
        for j in 0..HIDDEN {
            for i in 0..INPUTS {
                w.hidden_weights[j][i] = p[j * INPUTS + i] as f32;
            }
            w.hidden_biases[j] = p[B1 + j] as f32;
            w.output_weights[j] = p[W2 + j] as f32;
        }
        w.output_bias = p[B2] as f32;
        w
    }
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

fn normalised_rows(
    data: &[LabelledVector],
    rows: &[usize],
    bounds: &FeatureBounds,
    mask: [bool; INPUTS],
) -> Vec<([f64; INPUTS], f64)> {
    rows.iter()
        .map(|&r| {
            let s = bounds.scale(&data[r].features.to_array());
            let mut z = [0.0; INPUTS];
            for i in 0..INPUTS {
                // A masked (ablated) feature is held at 0: its weights then get no gradient,
                // which is the same as training a net without that input.
                z[i] = if mask[i] {
                    f64::from(s[i].clamp(0.0, 1.0))
                } else {
                    0.0
                };
            }
            (z, f64::from(data[r].mu))
        })
        .collect()
}

/// Trains one network with Adam on `train`, selecting the weights with the lowest loss on
/// `validation` (or the last epoch if it is empty).
fn fit_rows(
    train: &[([f64; INPUTS], f64)],
    validation: &[([f64; INPUTS], f64)],
    config: &TrainConfig,
    seed: u64,
    bar: &ProgressBar,
) -> Fit {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut params = Params::xavier(&mut rng);
    let mut m = [0.0; N_PARAMS];
    let mut v = [0.0; N_PARAMS];
    let mut step = 0i32;
    let mut order: Vec<usize> = (0..train.len()).collect();
    let mut history = Vec::with_capacity(config.max_epochs);
    let mut best = (f64::INFINITY, params, 0usize);
    let mut stopped_early = false;
    let mut best_train: Vec<f64> = Vec::with_capacity(config.max_epochs);
    let batch = config.batch_size.max(1);

    for epoch in 1..=config.max_epochs {
        order.shuffle(&mut rng);
        for chunk in order.chunks(batch) {
            let mut g = [0.0; N_PARAMS];
            let scale = 1.0 / chunk.len() as f64;
            for &r in chunk {
                params.accumulate_gradient(&train[r].0, train[r].1, scale, &mut g);
            }
            step += 1;
            let c1 = 1.0 - config.beta1.powi(step);
            let c2 = 1.0 - config.beta2.powi(step);
            for k in 0..N_PARAMS {
                m[k] = config.beta1 * m[k] + (1.0 - config.beta1) * g[k];
                v[k] = config.beta2 * v[k] + (1.0 - config.beta2) * g[k] * g[k];
                params.0[k] -=
                    config.learning_rate * (m[k] / c1) / ((v[k] / c2).sqrt() + config.epsilon);
            }
        }
        let loss = EpochLoss {
            train: params.mse(train),
            validation: params.mse(validation),
        };
        let select = if validation.is_empty() {
            loss.train
        } else {
            loss.validation
        };
        if select < best.0 {
            best = (select, params, epoch);
        }
        history.push(loss);
        bar.inc(1);
        // Early stop: the best training loss so far improved by less than
        // `early_stop_delta` over the last `early_stop_patience` epochs. Best-so-far rather
        // than the raw epoch loss, because mini-batch noise makes the raw loss wander by more
        // than 1e-5 up and down while the net is still improving.
        best_train.push(
            best_train
                .last()
                .map_or(loss.train, |b: &f64| b.min(loss.train)),
        );
        let p = config.early_stop_patience.max(1);
        if best_train.len() > p && epoch < config.max_epochs {
            let improvement =
                best_train[best_train.len() - 1 - p] - best_train[best_train.len() - 1];
            if improvement < config.early_stop_delta {
                stopped_early = true;
                bar.inc((config.max_epochs - epoch) as u64);
                break;
            }
        }
    }
    Fit {
        weights: best.1.to_weights(),
        history,
        stopped_early,
        kept_epoch: best.2,
    }
}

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

/// Summarises the training rows per surface for the confidence model.
fn surface_classes(
    data: &[LabelledVector],
    rows: &[usize],
    bounds: &FeatureBounds,
) -> Result<(ConfidenceModel, Vec<String>, Vec<usize>), TrainError> {
    let mut groups: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for &r in rows {
        groups.entry(data[r].surface.as_str()).or_default().push(r);
    }
    if groups.len() > crate::MAX_CLASSES {
        return Err(TrainError::TooManySurfaces {
            found: groups.len(),
        });
    }
    let mut classes = Vec::new();
    for (name, members) in &groups {
        let n = members.len() as f64;
        let mu = members.iter().map(|&r| f64::from(data[r].mu)).sum::<f64>() / n;
        let scaled: Vec<[f32; INPUTS]> = members
            .iter()
            .map(|&r| bounds.scale(&data[r].features.to_array()))
            .collect();
        let mut centroid = [0.0f32; INPUTS];
        let mut spread = [0.0f32; INPUTS];
        for i in 0..INPUTS {
            let s = Spread::of(scaled.iter().map(|z| f64::from(z[i])));
            centroid[i] = s.mean as f32;
            spread[i] = (s.std as f32).max(MIN_SPREAD);
        }
        classes.push((
            SurfaceClass {
                mu: mu as f32,
                centroid,
                spread,
            },
            name.to_string(),
            members.len(),
        ));
    }
    classes.sort_by(|a, b| a.0.mu.total_cmp(&b.0.mu));
    let model = ConfidenceModel::new(
        &classes.iter().map(|c| c.0).collect::<Vec<_>>(),
        DEFAULT_FREE_DISTANCE,
    )
    .map_err(|_| TrainError::Config {
        what: "surface classes must have distinct mean μ in (0, 1)",
    })?;
    Ok((
        model,
        classes.iter().map(|c| c.1.clone()).collect(),
        classes.iter().map(|c| c.2).collect(),
    ))
}

/// Predicts every row of `rows` with `net`, honouring an ablation mask.
fn predict_rows(
    net: &Network,
    data: &[LabelledVector],
    rows: &[usize],
    mask: [bool; INPUTS],
) -> Vec<f32> {
    rows.iter()
        .map(|&r| {
            let mut x = data[r].features.to_array();
            let b = net.bounds();
            for i in 0..INPUTS {
                if !mask[i] {
                    // Held at the lower bound, i.e. normalised 0, as in training.
                    x[i] = b.min[i];
                }
            }
            net.predict_array(&x).mu
        })
        .collect()
}

/// Metrics of `rows`, overall and grouped.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Evaluation {
    /// All rows.
    pub overall: Metrics,
    /// Per surface name.
    pub per_surface: BTreeMap<String, Metrics>,
    /// Per speed bin: measured speed V rounded to the nearest 10 km/h.
    pub per_speed_kmh: BTreeMap<u32, Metrics>,
    /// Rows predicted out of domain.
    pub out_of_domain: usize,
    /// Mean confidence.
    pub mean_confidence: f64,
}

/// Speed bin of a vector: V in km/h rounded to the nearest 10.
pub fn speed_bin_kmh(speed_mps: f32) -> u32 {
    ((speed_mps * 3.6 / 10.0).round().max(0.0) as u32) * 10
}

/// Evaluates `net` on `rows` of `data`.
pub fn evaluate(net: &Network, data: &[LabelledVector], rows: &[usize]) -> Evaluation {
    let preds: Vec<_> = rows
        .iter()
        .map(|&r| net.predict(&data[r].features))
        .collect();
    let mu: Vec<f32> = preds.iter().map(|p| p.mu).collect();
    let truth: Vec<f32> = rows.iter().map(|&r| data[r].mu).collect();
    let mut by_surface: BTreeMap<String, (Vec<f32>, Vec<f32>)> = BTreeMap::new();
    let mut by_speed: BTreeMap<u32, (Vec<f32>, Vec<f32>)> = BTreeMap::new();
    for (k, &r) in rows.iter().enumerate() {
        let e = by_surface.entry(data[r].surface.clone()).or_default();
        e.0.push(mu[k]);
        e.1.push(truth[k]);
        let e = by_speed
            .entry(speed_bin_kmh(data[r].features.speed_mps))
            .or_default();
        e.0.push(mu[k]);
        e.1.push(truth[k]);
    }
    Evaluation {
        overall: Metrics::compute(&mu, &truth),
        per_surface: by_surface
            .into_iter()
            .map(|(k, (p, t))| (k, Metrics::compute(&p, &t)))
            .collect(),
        per_speed_kmh: by_speed
            .into_iter()
            .map(|(k, (p, t))| (k, Metrics::compute(&p, &t)))
            .collect(),
        out_of_domain: preds.iter().filter(|p| p.out_of_domain).count(),
        mean_confidence: if preds.is_empty() {
            0.0
        } else {
            preds.iter().map(|p| f64::from(p.confidence)).sum::<f64>() / preds.len() as f64
        },
    }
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
    let network =
        Network::new(fit.weights, bounds, confidence).map_err(|_| TrainError::Config {
            what: "training diverged (non-finite weights)",
        })?;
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

/// k-fold cross-validation result.
#[derive(Debug, Clone, PartialEq)]
pub struct CrossValidation {
    /// Metrics of each held-out fold.
    pub folds: Vec<Metrics>,
    /// Epochs run per fold.
    pub epochs: Vec<usize>,
    /// RMSE over folds.
    pub rmse: Spread,
    /// R² over folds.
    pub r2: Spread,
    /// Accuracy over folds.
    pub accuracy: Spread,
}

/// Runs `jobs` closures on up to `threads` scoped threads; results in job order.
fn parallel<T: Send>(jobs: usize, threads: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let threads = threads.clamp(1, jobs.max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut results: Vec<Option<T>> = (0..jobs).map(|_| None).collect();
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut out = Vec::new();
                    loop {
                        let job = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if job >= jobs {
                            break;
                        }
                        out.push((job, f(job)));
                    }
                    out
                })
            })
            .collect();
        for h in handles {
            // A panicking job is a bug in this module; re-raise it on the caller's thread.
            for (job, r) in h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)) {
                results[job] = Some(r);
            }
        }
    });
    results.into_iter().flatten().collect()
}

fn cv_fold(
    data: &[LabelledVector],
    config: &TrainConfig,
    folds: &[usize],
    fold: usize,
    mask: [bool; INPUTS],
    bar: &ProgressBar,
) -> Result<(Metrics, usize), TrainError> {
    let k = config.folds;
    let held_out: Vec<usize> = (0..data.len()).filter(|&r| folds[r] == fold).collect();
    // Inside the k−1 training folds, one fold's worth is kept back for weight selection,
    // matching the 10 % validation share of the main split.
    let val_fold = (fold + 1) % k;
    let val: Vec<usize> = (0..data.len()).filter(|&r| folds[r] == val_fold).collect();
    let train: Vec<usize> = (0..data.len())
        .filter(|&r| folds[r] != fold && folds[r] != val_fold)
        .collect();
    let bounds = bounds_of(data, &train)?;
    let (confidence, ..) = surface_classes(data, &train, &bounds)?;
    let fit = fit_rows(
        &normalised_rows(data, &train, &bounds, mask),
        &normalised_rows(data, &val, &bounds, mask),
        config,
        config.seed.wrapping_add(1 + fold as u64),
        bar,
    );
    let net = Network::new(fit.weights, bounds, confidence).map_err(|_| TrainError::Config {
        what: "training diverged (non-finite weights)",
    })?;
    let truth: Vec<f32> = held_out.iter().map(|&r| data[r].mu).collect();
    let pred = predict_rows(&net, data, &held_out, mask);
    Ok((Metrics::compute(&pred, &truth), fit.epochs_run()))
}

fn summarise(
    results: Vec<Result<(Metrics, usize), TrainError>>,
) -> Result<CrossValidation, TrainError> {
    let results = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    let folds: Vec<Metrics> = results.iter().map(|r| r.0).collect();
    Ok(CrossValidation {
        rmse: Spread::of(folds.iter().map(|m| m.rmse)),
        r2: Spread::of(folds.iter().map(|m| m.r2)),
        accuracy: Spread::of(folds.iter().map(|m| m.accuracy)),
        epochs: results.iter().map(|r| r.1).collect(),
        folds,
    })
}

/// k-fold cross-validation over the whole dataset ([`TrainConfig::folds`] folds).
pub fn cross_validate(
    data: &[LabelledVector],
    config: &TrainConfig,
) -> Result<CrossValidation, TrainError> {
    let k = config.folds;
    if k < 3 {
        return Err(TrainError::Config {
            what: "cross-validation needs at least 3 folds",
        });
    }
    check(data, config, 3 * k)?;
    let folds = folds_for(data, config)?;
    let bar = progress_bar(config, (k * config.max_epochs) as u64, "cross-val");
    let results = parallel(k, config.threads, |fold| {
        cv_fold(data, config, &folds, fold, [true; INPUTS], &bar)
    });
    bar.finish_and_clear();
    summarise(results)
}

/// Ablation of one feature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureAblation {
    /// Feature name.
    pub feature: &'static str,
    /// Cross-validated RMSE without the feature.
    pub rmse: Spread,
    /// Increase of the mean CV RMSE over the full model (may be negative: noise).
    pub rmse_increase: f64,
    /// Share of the summed positive RMSE increases, in percent.
    pub contribution_pct: f64,
}

/// Feature ablation: each feature removed in turn (held at 0 through training and test), the
/// net retrained under the same k-fold CV, and the RMSE increase turned into a contribution
/// share. Returns the full model's CV and one entry per feature, in input order.
pub fn ablation(
    data: &[LabelledVector],
    config: &TrainConfig,
) -> Result<(CrossValidation, Vec<FeatureAblation>), TrainError> {
    let k = config.folds;
    if k < 3 {
        return Err(TrainError::Config {
            what: "ablation needs at least 3 folds",
        });
    }
    check(data, config, 3 * k)?;
    let folds = folds_for(data, config)?;
    let variants = INPUTS + 1;
    let bar = progress_bar(
        config,
        (variants * k * config.max_epochs) as u64,
        "ablation",
    );
    let results = parallel(variants * k, config.threads, |job| {
        let (variant, fold) = (job / k, job % k);
        let mut mask = [true; INPUTS];
        if variant > 0 {
            mask[variant - 1] = false;
        }
        cv_fold(data, config, &folds, fold, mask, &bar)
    });
    bar.finish_and_clear();
    let mut per_variant = Vec::with_capacity(variants);
    let mut it = results.into_iter();
    for _ in 0..variants {
        per_variant.push(summarise(it.by_ref().take(k).collect())?);
    }
    let full = per_variant.remove(0);
    let increases: Vec<f64> = per_variant
        .iter()
        .map(|cv| cv.rmse.mean - full.rmse.mean)
        .collect();
    let total: f64 = increases.iter().map(|d| d.max(0.0)).sum();
    let entries = per_variant
        .iter()
        .zip(&increases)
        .enumerate()
        .map(|(i, (cv, &inc))| FeatureAblation {
            feature: FEATURE_NAMES[i],
            rmse: cv.rmse,
            rmse_increase: inc,
            contribution_pct: if total > 0.0 {
                100.0 * inc.max(0.0) / total
            } else {
                0.0
            },
        })
        .collect();
    Ok((full, entries))
}

/// Pearson correlation matrix of the five features over `data`.
pub fn pearson(data: &[LabelledVector]) -> [[f64; INPUTS]; INPUTS] {
    let n = data.len() as f64;
    let cols: Vec<[f64; INPUTS]> = data
        .iter()
        .map(|v| v.features.to_array().map(f64::from))
        .collect();
    let mut mean = [0.0; INPUTS];
    for c in &cols {
        for i in 0..INPUTS {
            mean[i] += c[i] / n;
        }
    }
    let mut cov = [[0.0; INPUTS]; INPUTS];
    for c in &cols {
        for i in 0..INPUTS {
            for j in 0..INPUTS {
                cov[i][j] += (c[i] - mean[i]) * (c[j] - mean[j]);
            }
        }
    }
    let mut r = [[0.0; INPUTS]; INPUTS];
    for i in 0..INPUTS {
        for j in 0..INPUTS {
            r[i][j] = cov[i][j] / (cov[i][i] * cov[j][j]).sqrt();
        }
    }
    r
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

/// Current UTC time as RFC 3339 (seconds), or `SOURCE_DATE_EPOCH` when set, so that a
/// reproducible build can pin the provenance date.
pub fn utc_timestamp() -> String {
    let secs = std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.parse::<i64>().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs() as i64)
        });
    rfc3339_utc(secs)
}

/// RFC 3339 UTC text (seconds resolution) of a Unix time.
pub fn rfc3339_utc(secs: i64) -> String {
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil-from-days (H. Hinnant's algorithm), proleptic Gregorian calendar.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_match_hand_arithmetic() {
        let m = Metrics::compute(&[0.7, 0.3], &[0.75, 0.25]);
        assert!((m.rmse - 0.05).abs() < 1e-6);
        assert!((m.accuracy - (1.0 - (0.05 / 0.75 + 0.05 / 0.25) / 2.0)).abs() < 1e-6);
        assert!((m.r2 - (1.0 - 0.005 / 0.125)).abs() < 1e-5);
    }

    #[test]
    fn split_is_a_partition() {
        let s = split_indices(1200, [0.7, 0.1, 0.2], 3);
        assert_eq!(
            (s.train.len(), s.validation.len(), s.test.len()),
            (840, 120, 240)
        );
        let mut all: Vec<_> = s
            .train
            .iter()
            .chain(&s.validation)
            .chain(&s.test)
            .copied()
            .collect();
        all.sort_unstable();
        assert_eq!(all, (0..1200).collect::<Vec<_>>());
    }

    #[test]
    fn folds_are_balanced() {
        let f = fold_assignment(105, 10, 1);
        for k in 0..10 {
            let n = f.iter().filter(|&&x| x == k).count();
            assert!(n == 10 || n == 11);
        }
    }

    #[test]
    fn timestamps_of_known_instants() {
        assert_eq!(rfc3339_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(rfc3339_utc(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(rfc3339_utc(1_700_000_000), "2023-11-14T22:13:20Z");
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let p = Params::xavier(&mut rng);
        let z = [0.1, 0.9, 0.4, 0.3, 0.7];
        let t = 0.6;
        let mut g = [0.0; N_PARAMS];
        p.accumulate_gradient(&z, t, 1.0, &mut g);
        let loss = |q: &Params| {
            let mut h = [0.0; HIDDEN];
            let e = q.forward(&z, &mut h) - t;
            e * e
        };
        for (k, gk) in g.iter().enumerate() {
            let mut a = p;
            let mut b = p;
            a.0[k] += 1e-6;
            b.0[k] -= 1e-6;
            let numeric = (loss(&a) - loss(&b)) / 2e-6;
            assert!(
                (numeric - *gk).abs() < 1e-7,
                "param {k}: {numeric} vs {}",
                *gk
            );
        }
    }
}
