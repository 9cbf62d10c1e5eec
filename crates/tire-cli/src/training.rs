//! `tire train` / `tire eval`: the trainer run on a dataset, packaged as a model file with
//! full provenance, and readable metric tables.

use std::fmt::Write as _;

use tire_nn::train::{self, CrossValidation, DataOrigin, Evaluation, LabelledVector, TrainConfig};

use crate::CliError;
use crate::dataset::DatasetRow;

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
    let origin = DataOrigin {
        trainer: format!("tire-nn {} via tire-cli", env!("CARGO_PKG_VERSION")),
        simulator: format!(
            "tire-sim {} (simulated data: no public in-tire recording exists)",
            env!("CARGO_PKG_VERSION")
        ),
        dataset_seed: origin.seed,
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
