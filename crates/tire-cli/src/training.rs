//! `tire train` / `tire eval`: the trainer run on a dataset, packaged as a model file with
//! full provenance, and readable metric tables.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use tire_nn::train::{self, CrossValidation, DataOrigin, Evaluation, LabelledVector, TrainConfig};

use tire_dsp::{ChainConfig, FeatureVector};
use tire_nn::calibration::REFERENCED;
use tire_nn::{Calibration, CalibrationPrior, CalibrationRecord};

use crate::CliError;
use crate::dataset::{self, DatasetRow};
use crate::field::RECORDED_CONDITION;

fn is_recorded(r: &DatasetRow) -> bool {
    r.condition == RECORDED_CONDITION
}

/// Index of each row's `group` (first-appearance order), for [`TrainConfig::groups`].
pub fn group_indices(rows: &[DatasetRow]) -> Vec<usize> {
    let mut index = BTreeMap::new();
    rows.iter()
        .map(|r| {
            let next = index.len();
            *index.entry(r.group.as_str()).or_insert(next)
        })
        .collect()
}

/// Distinct groups among `rows[i]` for `i` in `subset`.
pub fn groups_in(rows: &[DatasetRow], subset: &[usize]) -> usize {
    subset
        .iter()
        .filter_map(|&i| rows.get(i))
        .map(|r| r.group.as_str())
        .collect::<BTreeSet<_>>()
        .len()
}

/// `"simulated"`, `"recorded"` or `"simulated and recorded"`: what a table was computed on.
pub fn data_kind(rows: &[DatasetRow]) -> &'static str {
    let recorded = rows.iter().filter(|r| is_recorded(r)).count();
    match recorded {
        0 => "simulated",
        n if n == rows.len() => "recorded",
        _ => "simulated and recorded",
    }
}

/// What a training run produced: the model file and the runs behind it.
pub use tire_nn::train::TrainedModel as TrainingOutcome;

/// Where the dataset came from, for the provenance.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetOrigin {
    /// Seed the dataset was generated with.
    pub seed: u64,
}

/// Trains on `rows` with `config`, runs cross-validation, and assembles the model file
/// ([`tire_nn::train::train_model`], the same path the Python package takes).
pub fn train_model(
    rows: &[DatasetRow],
    origin: &DatasetOrigin,
    config: &TrainConfig,
) -> Result<TrainingOutcome, CliError> {
    let data: Vec<LabelledVector> = rows.iter().map(DatasetRow::labelled).collect();
    let recorded = rows.iter().filter(|r| is_recorded(r)).count();
    let source = if recorded == 0 {
        format!(
            "tire-sim {} (simulated data: no public in-tire recording exists)",
            env!("CARGO_PKG_VERSION")
        )
    } else {
        let groups: BTreeSet<&str> = rows
            .iter()
            .filter(|r| is_recorded(r))
            .map(|r| r.group.as_str())
            .collect();
        format!(
            "recorded data: {recorded} of {} rows from {} recordings via `tire dataset --recording` ({})",
            rows.len(),
            groups.len(),
            groups.into_iter().collect::<Vec<_>>().join(", ")
        )
    };
    let origin = DataOrigin {
        trainer: format!(
            "tire-nn {} via tire-cli{}",
            env!("CARGO_PKG_VERSION"),
            if config.groups.is_some() {
                " (split and cross-validated by group)"
            } else {
                ""
            }
        ),
        simulator: source,
        dataset_seed: if recorded == 0 { origin.seed } else { 0 },
    };
    let mut outcome = train::train_model(&data, config, origin)?;
    if let Some((prior, default)) = reference_of(rows, chain_for_default())? {
        outcome.model = outcome.model.with_reference(prior, default);
    }
    Ok(outcome)
}

fn chain_for_default() -> &'static ChainConfig {
    static CHAIN: std::sync::OnceLock<ChainConfig> = std::sync::OnceLock::new();
    CHAIN.get_or_init(ChainConfig::default)
}

/// For a dataset whose rows carry calibration references: the prior a reference drive must
/// fit (from the dataset's own installations) and the nominal tire's calibration, which
/// the model ships as its default. `None` when the rows have no references (an absolute model).
///
/// Each group's reference curves are recovered exactly from its rows (`ln ref` is linear in
/// `ln V`); the prior's exponents are their median, the tolerances three times their spread
/// (at least the physics' default), and the accepted W at 10 m/s the groups' range widened
/// by 15 %. The centripetal-ratio envelope stays the physics' default: the rows do not say
/// each installation's circumference.
pub fn reference_of(
    rows: &[DatasetRow],
    chain: &ChainConfig,
) -> Result<Option<(CalibrationPrior, CalibrationRecord)>, CliError> {
    if rows.is_empty() || rows.iter().any(|r| r.reference.is_none()) {
        return Ok(None);
    }
    let mut groups = std::collections::BTreeMap::<&str, Vec<FeatureVector>>::new();
    for r in rows {
        if let Some(x) = r.reference {
            groups
                .entry(r.group.as_str())
                .or_default()
                .push(FeatureVector::from_array([
                    r.features.speed_mps,
                    x[0],
                    x[1],
                    x[2],
                    x[3],
                ]));
        }
    }
    let loose = CalibrationPrior {
        exponent_tolerance: [f32::MAX; REFERENCED],
        contact_length_m: [1e-6, f32::MAX],
        centripetal_ratio: [1e-9, f32::MAX],
        ..CalibrationPrior::default()
    };
    let fits: Vec<Calibration> = groups
        .values()
        .filter_map(|v| Calibration::fit(v, chain.circumference_m, &loose).ok())
        .filter(|c| c.exponents_fitted)
        .collect();
    let base = CalibrationPrior::default();
    let mut prior = base;
    if fits.len() >= 3 {
        for k in 0..REFERENCED {
            let mut e: Vec<f32> = fits.iter().map(|c| c.curves[k].exponent).collect();
            e.sort_by(f32::total_cmp);
            let median = e[e.len() / 2];
            let mean = e.iter().sum::<f32>() / e.len() as f32;
            let sd = (e.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / e.len() as f32).sqrt();
            prior.exponents[k] = median;
            prior.exponent_tolerance[k] = (3.0 * sd).max(base.exponent_tolerance[k]);
        }
        let range = |f: &dyn Fn(&Calibration) -> f32| {
            let (lo, hi) = fits
                .iter()
                .map(f)
                .fold((f32::INFINITY, 0.0f32), |(l, h), x| (l.min(x), h.max(x)));
            [lo / 1.15, hi * 1.15]
        };
        let v0 = tire_nn::calibration::REFERENCE_SPEED_MPS;
        prior.contact_length_m = range(&|c| c.curves[1].at(v0));
    }
    let nominal = dataset::nominal_calibration(chain)?;
    let mut record = CalibrationRecord::new(nominal, "cement", chain.circumference_m);
    record.wheel = "nominal".into();
    record.source = format!(
        "tire-sim {}: nominal paper tire, 10 s each at 20 and 40 km/h on cement, seed 0 (simulated)",
        env!("CARGO_PKG_VERSION")
    );
    Ok(Some((prior, record)))
}

/// A metrics table of an evaluation: overall, per surface, per speed bin.
pub fn evaluation_table(e: &Evaluation) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| group | n | RMSE | MAE | R² | accuracy |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|");
    // R² only for the whole set: within one surface the labels vary only by the per-run μ
    // draw (±0.013), which no feature carries, so a per-surface R² is ≤ 0 by construction.
    let row = |s: &mut String, name: &str, m: &train::Metrics, with_r2: bool| {
        let r2 = if m.r2.is_nan() || !with_r2 {
            "–".to_owned()
        } else {
            format!("{:.4}", m.r2)
        };
        let _ = writeln!(
            s,
            "| {name} | {} | {:.4} | {:.4} | {r2} | {:.2} % |",
            m.count,
            m.rmse,
            m.mae,
            100.0 * m.accuracy
        );
    };
    row(&mut s, "all", &e.overall, true);
    for (k, m) in &e.per_surface {
        row(&mut s, &format!("surface {k}"), m, false);
    }
    for (k, m) in &e.per_speed_kmh {
        row(&mut s, &format!("V ≈ {k} km/h"), m, false);
    }
    let _ = writeln!(
        s,
        "\nout of domain: {} of {}; mean confidence {:.3}",
        e.out_of_domain, e.overall.count, e.mean_confidence
    );
    s
}

/// One-line summary of a cross-validation.
pub fn cv_line(cv: &CrossValidation) -> String {
    format!("{}-fold CV: {}", cv.folds.len(), cv_figures(cv))
}

/// The cross-validation figures: RMSE, R² and accuracy as mean ± sample s.d. over the folds.
pub fn cv_figures(cv: &CrossValidation) -> String {
    format!(
        "RMSE {:.4} ± {:.4}, R² {:.4} ± {:.4}, accuracy {:.2} ± {:.2} %",
        cv.rmse.mean,
        cv.rmse.std,
        cv.r2.mean,
        cv.r2.std,
        100.0 * cv.accuracy.mean,
        100.0 * cv.accuracy.std
    )
}
