//! Everything the reproduction measures, computed before any of it is written.

use tire_dsp::FEATURE_COUNT;
use tire_nn::Model;
use tire_nn::train::{self, FeatureAblation, LabelledVector, TrainConfig};

use super::baseline::{self, Baseline};
use super::entry::EntryStudy;
use super::first_revolution::FirstRevolutionStudy;
use super::stats::{mean, median, percentile};
use super::{CEMENT, ReproduceConfig, SNOW};
use crate::CliError;
use crate::dataset::{self, DatasetConfig, DatasetRow};
use crate::training::{self, DatasetOrigin, TrainingOutcome};
use crate::transfer::{self, Score, TransferResult};

/// The computed results of `tire reproduce`; [`render`](super::render) writes them as
/// docs/reproduction.md.
pub struct Reproduction {
    /// The recipe the results came from.
    pub(super) config: ReproduceConfig,
    /// The training recipe as run (the configured one with the run's thread count).
    pub(super) train: TrainConfig,
    /// First line of the dataset's summary ([`dataset::describe`]).
    pub(super) dataset_summary: String,
    /// The retrained model with its split, fit, test evaluation and cross-validation.
    pub(super) outcome: TrainingOutcome,
    /// Whether the retrained network equals the committed one; `None`: none could be read.
    pub(super) identical: Option<bool>,
    /// Feature statistics of the dataset.
    pub(super) features: FeatureStats,
    /// The label draw farthest from its surface's mean.
    pub(super) extreme_draw: Option<LabelDraw>,
    /// Cross-validation of the full model under the ablation's folds.
    pub(super) ablation_cv: train::CrossValidation,
    /// One retraining per feature held at 0, in feature order.
    pub(super) ablation: Vec<FeatureAblation>,
    /// The same ablation under other training seeds ([`ABLATION_SEED_OFFSETS`]): the shares
    /// move with the initialisation, and a verdict should not rest on one draw.
    pub(super) ablation_other_seeds: Vec<(u64, Vec<FeatureAblation>)>,
    /// Pearson correlation of the features over the whole dataset.
    pub(super) pearson: [[f64; FEATURE_COUNT]; FEATURE_COUNT],
    /// The deceleration baseline against the network.
    pub(super) baseline: Baseline,
    /// The braking runs across the cement→snow entry.
    pub(super) entry: EntryStudy,
    /// The first revolution on snow, per condition.
    pub(super) first_revolution: FirstRevolutionStudy,
    /// The model on held-out installations.
    pub(super) transfer: Vec<TransferResult>,
    /// The model on installations drawn at random beyond the training ranges
    /// ([`transfer::beyond_training`], [`BEYOND_DRAWS`] of them, one run per condition).
    pub(super) beyond: Vec<(tire_sim::Installation, TransferResult)>,
    /// The ablation under other dataset seeds ([`OTHER_DATASET_SEED_OFFSETS`]; the training
    /// seed as configured): each a new draw of runs and installations.
    pub(super) ablation_other_data: Vec<(u64, Vec<FeatureAblation>)>,
    /// The same recipe on fewer installations: why a dataset draws
    /// [`dataset::DEFAULT_INSTALLATIONS`]. `None` when the dataset draws none.
    pub(super) compared: Option<CountStudy>,
}

/// Installations drawn beyond the training ranges for [`Reproduction::beyond`].
pub(super) const BEYOND_DRAWS: u64 = 24;

/// Installations of the dataset [`CountStudy`] compares with.
pub(super) const COMPARED_INSTALLATIONS: usize = 60;

/// The ablation is repeated under the configured dataset seed plus each of these.
pub(super) const OTHER_DATASET_SEED_OFFSETS: [u64; 3] = [1, 2, 3];

/// The dataset, training, ablation and leave-one-tire-out evaluation rerun with one change:
/// the dataset draws [`COMPARED_INSTALLATIONS`] installations, so that each recurs over
/// several runs.
pub(super) struct CountStudy {
    /// The ablation under each training seed (the main one first).
    pub(super) ablation: Vec<(u64, Vec<FeatureAblation>)>,
    /// Held-out installations, all together, with their own calibration.
    pub(super) calibrated: Score,
    /// Held-out installations, all together, on the model's default calibration.
    pub(super) uncalibrated: Score,
}

impl CountStudy {
    fn compute(config: &ReproduceConfig, tc: &TrainConfig) -> Result<Option<Self>, CliError> {
        let mut dataset = config.dataset.clone();
        let Some(plan) = dataset.installations.as_mut() else {
            return Ok(None);
        };
        plan.count = COMPARED_INSTALLATIONS;
        let rows = dataset::generate(&dataset, config.threads)?;
        let data: Vec<LabelledVector> = rows.iter().map(DatasetRow::labelled).collect();
        let origin = DatasetOrigin { seed: dataset.seed };
        let model = training::train_model(&rows, &origin, tc)?.model;
        let mut ablation = Vec::new();
        for seed in
            std::iter::once(tc.seed).chain(ABLATION_SEED_OFFSETS.map(|k| tc.seed.wrapping_add(k)))
        {
            let other = TrainConfig { seed, ..tc.clone() };
            ablation.push((seed, train::ablation(&data, &other)?.1));
        }
        let held_out = transfer::evaluate(
            &model,
            &dataset.chain,
            config.transfer_seeds,
            config.threads,
        )?;
        let (calibrated, uncalibrated) = transfer::totals(&held_out);
        Ok(Some(Self {
            ablation,
            calibrated,
            uncalibrated,
        }))
    }
}

/// The ablation (training seed as configured) on the datasets of the other dataset seeds.
fn ablation_other_data(
    config: &ReproduceConfig,
    tc: &TrainConfig,
) -> Result<Vec<(u64, Vec<FeatureAblation>)>, CliError> {
    let mut out = Vec::new();
    for seed in OTHER_DATASET_SEED_OFFSETS.map(|k| config.dataset.seed.wrapping_add(k)) {
        let dataset = DatasetConfig {
            seed,
            ..config.dataset.clone()
        };
        let rows = dataset::generate(&dataset, config.threads)?;
        let data: Vec<LabelledVector> = rows.iter().map(DatasetRow::labelled).collect();
        out.push((seed, train::ablation(&data, tc)?.1));
    }
    Ok(out)
}

/// Statistics of the dataset's features and pass timing.
pub(super) struct FeatureStats {
    /// Mean σ at constant 20 km/h on cement, m/s².
    pub(super) sigma_cement_20: f64,
    /// Mean σ at constant 20 km/h on snow, m/s².
    pub(super) sigma_snow_20: f64,
    /// Mean σ at constant 10 km/h on snow, m/s².
    pub(super) sigma_snow_10: f64,
    /// W on snow over W on cement, %, at constant 10, 20, 30, 40 and 50 km/h.
    pub(super) w_gain_pct: Vec<f64>,
    /// Entry-time error against the simulator, ms: median and 95th percentile.
    pub(super) entry_error_ms: (f64, f64),
    /// Exit-time error against the simulator, ms: median and 95th percentile.
    pub(super) exit_error_ms: (f64, f64),
    /// Number of dataset passes behind the timing errors.
    pub(super) passes: usize,
    /// Per feature, 1st–99th percentile of the net's input (the feature over its
    /// installation's reference) on cement and on snow.
    pub(super) input_range: [[(f64, f64); 2]; FEATURE_COUNT],
    /// The same range of σ at constant 10 km/h only, cement and snow.
    pub(super) sigma_slow_range: [(f64, f64); 2],
}

/// One run's μ draw.
pub(super) struct LabelDraw {
    pub(super) condition: String,
    pub(super) surface: String,
    pub(super) nominal_kmh: f64,
    pub(super) mu: f32,
    /// Distance from the surface's mean in the paper's standard deviations.
    pub(super) sigmas: f64,
    /// Dataset vectors from that run.
    pub(super) vectors: usize,
}

/// The ablation is repeated with the configured training seed plus each of these.
pub(super) const ABLATION_SEED_OFFSETS: [u64; 2] = [1, 2];

/// Runs the whole reproduction: dataset, training, ablation and every simulated study.
pub fn compute(config: &ReproduceConfig) -> Result<Reproduction, CliError> {
    let rows = dataset::generate(&config.dataset, config.threads)?;
    let data: Vec<LabelledVector> = rows.iter().map(DatasetRow::labelled).collect();
    let tc = TrainConfig {
        threads: config.threads,
        ..config.train.clone()
    };
    let outcome = training::train_model(
        &rows,
        &DatasetOrigin {
            seed: config.dataset.seed,
        },
        &tc,
    )?;
    let (ablation_cv, ablation) = train::ablation(&data, &tc)?;
    let mut ablation_other_seeds = Vec::new();
    for seed in ABLATION_SEED_OFFSETS.map(|k| tc.seed.wrapping_add(k)) {
        let other = TrainConfig { seed, ..tc.clone() };
        ablation_other_seeds.push((seed, train::ablation(&data, &other)?.1));
    }
    let pearson = train::pearson(&data);
    let identical = Model::load(&config.committed_model)
        .ok()
        .map(|c| c.network == outcome.model.network);
    let network = &outcome.model.network;
    let chain = &config.dataset.chain;
    let entry = EntryStudy::compute(network, chain, &config.entry_seeds, config.threads)?;
    let baseline = baseline::deceleration_baseline(&rows, network);
    let first_revolution = FirstRevolutionStudy::compute(network, chain, config.threads)?;
    let transfer =
        transfer::evaluate(&outcome.model, chain, config.transfer_seeds, config.threads)?;
    let beyond_cases = transfer::beyond_training(BEYOND_DRAWS);
    let beyond = transfer::evaluate_cases(&outcome.model, chain, &beyond_cases, 1, config.threads)?
        .into_iter()
        .zip(&beyond_cases)
        .map(|(r, c)| (c.installation, r))
        .collect();
    let ablation_other_data = ablation_other_data(config, &tc)?;
    let compared = CountStudy::compute(config, &tc)?;
    Ok(Reproduction {
        config: config.clone(),
        train: tc,
        dataset_summary: dataset::describe(&rows)
            .lines()
            .next()
            .unwrap_or("")
            .to_owned(),
        outcome,
        identical,
        features: FeatureStats::compute(&rows),
        extreme_draw: extreme_draw(&rows),
        ablation_cv,
        ablation,
        ablation_other_seeds,
        pearson,
        baseline,
        entry,
        first_revolution,
        transfer,
        beyond,
        ablation_other_data,
        compared,
    })
}

/// Mean of a feature over constant-speed rows of one surface and speed.
fn feature_mean(
    rows: &[DatasetRow],
    surface: &str,
    kmh: f64,
    f: impl Fn(&DatasetRow) -> f64,
) -> f64 {
    mean(
        rows.iter()
            .filter(|r| r.surface == surface && r.condition == "constant" && r.nominal_kmh == kmh)
            .map(f),
    )
}

impl FeatureStats {
    fn compute(rows: &[DatasetRow]) -> Self {
        let sigma =
            |s: &str, v: f64| feature_mean(rows, s, v, |r| f64::from(r.features.sigma_mps2));
        let w_gain_pct = [10.0, 20.0, 30.0, 40.0, 50.0]
            .iter()
            .map(|&v| {
                let w =
                    |s: &str| feature_mean(rows, s, v, |r| f64::from(r.features.contact_length_m));
                100.0 * (w(SNOW) / w(CEMENT) - 1.0)
            })
            .collect();
        let error_ms = |e: fn(&DatasetRow) -> f64| {
            let v: Vec<f64> = rows.iter().map(|r| 1e3 * e(r).abs()).collect();
            (median(v.clone()), percentile(v, 0.95))
        };
        // The net's inputs (relative to each row's calibration reference), per surface.
        let ratio_range = |surface: &str, k: usize, keep: &dyn Fn(&DatasetRow) -> bool| {
            let v: Vec<f64> = rows
                .iter()
                .filter(|r| r.surface == surface && keep(r))
                .map(|r| f64::from(r.net_features().to_array()[k]))
                .collect();
            (percentile(v.clone(), 0.01), percentile(v, 0.99))
        };
        let all = |_: &DatasetRow| true;
        let slow = |r: &DatasetRow| r.condition == "constant" && r.nominal_kmh == 10.0;
        Self {
            sigma_cement_20: sigma(CEMENT, 20.0),
            sigma_snow_20: sigma(SNOW, 20.0),
            sigma_snow_10: sigma(SNOW, 10.0),
            w_gain_pct,
            entry_error_ms: error_ms(|r| r.entry_s - r.true_entry_s),
            exit_error_ms: error_ms(|r| r.exit_s - r.true_exit_s),
            passes: rows.len(),
            input_range: std::array::from_fn(|k| {
                [ratio_range(CEMENT, k, &all), ratio_range(SNOW, k, &all)]
            }),
            sigma_slow_range: [ratio_range(CEMENT, 4, &slow), ratio_range(SNOW, 4, &slow)],
        }
    }
}

/// The run whose μ lies farthest from its surface's mean. The per-run μ draw is Gaussian;
/// naming the most extreme one lets a fold with a larger RMSE be traced to its labels rather
/// than to the net.
fn extreme_draw(rows: &[DatasetRow]) -> Option<LabelDraw> {
    let class_mean = |s: &str| {
        mean(
            rows.iter()
                .filter(|r| r.surface == s)
                .map(|r| f64::from(r.mu)),
        )
    };
    let class_sd = |s: &str| if s == SNOW { 0.011 } else { 0.013 };
    let z = |r: &DatasetRow| (f64::from(r.mu) - class_mean(&r.surface)) / class_sd(&r.surface);
    let r = rows
        .iter()
        .max_by(|a, b| z(a).abs().total_cmp(&z(b).abs()))?;
    Some(LabelDraw {
        condition: r.condition.clone(),
        surface: r.surface.clone(),
        nominal_kmh: r.nominal_kmh,
        mu: r.mu,
        sigmas: z(r),
        vectors: rows.iter().filter(|x| x.run_seed == r.run_seed).count(),
    })
}
