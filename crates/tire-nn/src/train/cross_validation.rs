//! k-fold cross-validation and feature ablation: many independent fits, run in parallel.

use indicatif::ProgressBar;
use tire_dsp::FEATURE_NAMES;

use crate::network::{INPUTS, Network};

use super::confidence::surface_classes;
use super::optimiser::{fit_rows, normalised_rows};
use super::parallel::parallel;
use super::split::folds_for;
use super::{
    LabelledVector, Metrics, Spread, TrainConfig, TrainError, bounds_of, check, network_of,
    progress_bar,
};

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

/// Trains on all folds but `fold` (one of them kept for weight selection) and scores the
/// held-out `fold`; returns its metrics and the epochs run.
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
    let net = network_of(&fit, bounds, confidence)?;
    let truth: Vec<f32> = held_out.iter().map(|&r| data[r].mu).collect();
    let pred = predict_rows(&net, data, &held_out, mask);
    Ok((Metrics::compute(&pred, &truth), fit.epochs_run()))
}

/// The fold of each row, once the data and configuration are fit for k-fold training;
/// `too_few_folds` is the error when fewer than 3 folds are asked for.
fn checked_folds(
    data: &[LabelledVector],
    config: &TrainConfig,
    too_few_folds: &'static str,
) -> Result<Vec<usize>, TrainError> {
    if config.folds < 3 {
        return Err(TrainError::Config {
            what: too_few_folds,
        });
    }
    check(data, config, 3 * config.folds)?;
    folds_for(data, config)
}

/// Mean and spread over the folds of one run (the first error, if any fold failed).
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
    let folds = checked_folds(data, config, "cross-validation needs at least 3 folds")?;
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
    let folds = checked_folds(data, config, "ablation needs at least 3 folds")?;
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
