//! Regression metrics, their spread over folds, per-group evaluation and the Pearson matrix.

use std::collections::BTreeMap;

use nalgebra::{Const, Dyn, OMatrix};

use crate::network::{INPUTS, Network};

use super::LabelledVector;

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

/// Pearson correlation matrix of the five features over `data`: the scatter matrix XᵀX of
/// the column-centred data matrix X, scaled by the columns' norms.
pub fn pearson(data: &[LabelledVector]) -> [[f64; INPUTS]; INPUTS] {
    let mut x = OMatrix::<f64, Dyn, Const<INPUTS>>::from_fn(data.len(), |row, i| {
        f64::from(data[row].features.to_array()[i])
    });
    let mean = x.row_mean();
    for mut row in x.row_iter_mut() {
        row -= &mean;
    }
    let scatter = x.tr_mul(&x);
    let norms = scatter.diagonal().map(f64::sqrt);
    let r = scatter.component_div(&(norms * norms.transpose()));
    std::array::from_fn(|i| std::array::from_fn(|j| r[(i, j)]))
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
    fn pearson_matches_the_pairwise_definition() {
        let data: Vec<LabelledVector> = (0..40)
            .map(|k| {
                let t = k as f32;
                LabelledVector {
                    features: tire_dsp::FeatureVector::from_array([
                        t,
                        (t * 0.7).sin() * 50.0 + 400.0,
                        0.1 + 0.002 * t * t,
                        900.0 - 3.0 * t,
                        (t * 1.3).cos(),
                    ]),
                    mu: 0.5,
                    surface: String::new(),
                }
            })
            .collect();
        let col = |i: usize| -> Vec<f64> {
            data.iter()
                .map(|v| f64::from(v.features.to_array()[i]))
                .collect()
        };
        let r = pearson(&data);
        for (i, row) in r.iter().enumerate() {
            for (j, &rij) in row.iter().enumerate() {
                let (a, b) = (col(i), col(j));
                let (ma, mb) = (Spread::of(a.clone()).mean, Spread::of(b.clone()).mean);
                let dot = |x: &[f64], mx: f64, y: &[f64], my: f64| -> f64 {
                    x.iter().zip(y).map(|(x, y)| (x - mx) * (y - my)).sum()
                };
                let expected =
                    dot(&a, ma, &b, mb) / (dot(&a, ma, &a, ma) * dot(&b, mb, &b, mb)).sqrt();
                assert!(
                    (rij - expected).abs() < 1e-12,
                    "r[{i}][{j}] {rij} vs {expected}"
                );
            }
        }
        assert!(
            (r[0][3] + 1.0).abs() < 1e-12,
            "a linear falling feature correlates −1"
        );
    }
}
