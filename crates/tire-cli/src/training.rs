//! `tire train` / `tire eval`: the trainer run on a dataset, packaged as a model file with
//! full provenance, and readable metric tables.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use tire_nn::train::{self, CrossValidation, DataOrigin, Evaluation, LabelledVector, TrainConfig};

use crate::CliError;
use crate::dataset::DatasetRow;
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
    Ok(train::train_model(&data, config, origin)?)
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
    format!(
        "{}-fold CV: RMSE {:.4} ± {:.4}, R² {:.4} ± {:.4}, accuracy {:.2} ± {:.2} %",
        cv.folds.len(),
        cv.rmse.mean,
        cv.rmse.std,
        cv.r2.mean,
        cv.r2.std,
        100.0 * cv.accuracy.mean,
        100.0 * cv.accuracy.std
    )
}
