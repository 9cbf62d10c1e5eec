//! Trainer behaviour on a small, seeded two-surface dataset.
//!
//! The vectors here are synthetic clusters (the trainer's unit of work is a labelled vector);
//! the product dataset is always extracted from simulated signals by `tire dataset`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tire_dsp::FeatureVector;
use tire_nn::train::{self, LabelledVector, TrainConfig};

fn dataset(n: usize, seed: u64) -> Vec<LabelledVector> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|k| {
            let snow = k % 2 == 1;
            let v = rng.random_range(2.8..13.9f32);
            let jitter = |rng: &mut ChaCha8Rng, s: f32| 1.0 + rng.random_range(-s..s);
            let w = if snow { 0.24 } else { 0.12 } * jitter(&mut rng, 0.15);
            let app = v * v / 0.3 * if snow { 0.3 } else { 1.0 } * jitter(&mut rng, 0.1);
            let sigma = v * if snow { 0.3 } else { 1.2 } * jitter(&mut rng, 0.2);
            let eps = 500.0 * jitter(&mut rng, 0.2);
            let (mu, sd) = if snow { (0.23, 0.011) } else { (0.75, 0.013) };
            LabelledVector {
                features: FeatureVector::from_array([v, eps, w, app, sigma]),
                mu: mu + sd * rng.random_range(-1.7..1.7f32),
                surface: if snow { "snow" } else { "cement" }.to_owned(),
            }
        })
        .collect()
}

fn config(seed: u64) -> TrainConfig {
    TrainConfig {
        max_epochs: 150,
        seed,
        progress: false,
        threads: 2,
        ..TrainConfig::default()
    }
}

#[test]
fn loss_falls_and_metrics_are_sane() {
    let data = dataset(300, 7);
    let c = TrainConfig {
        max_epochs: 500,
        ..config(3)
    };
    let t = train::train(&data, &c).expect("trains");
    let h = &t.fit.history;
    assert!(h.len() >= 10);
    assert!(
        h.last().unwrap().train < 0.25 * h[0].train,
        "loss {} -> {}",
        h[0].train,
        h.last().unwrap().train
    );
    let m = t.test.overall;
    assert_eq!(m.count, t.split.test.len());
    assert!(m.rmse < 0.04, "test RMSE {}", m.rmse);
    assert!(m.r2 > 0.9 && m.r2 <= 1.0, "R² {}", m.r2);
    assert!(
        m.accuracy > 0.9 && m.accuracy <= 1.0,
        "accuracy {}",
        m.accuracy
    );
    assert_eq!(t.surfaces, ["snow", "cement"]);
    assert!(t.test.per_surface.contains_key("snow") && t.test.per_surface.contains_key("cement"));
}

#[test]
fn same_seed_gives_bit_identical_weights() {
    let data = dataset(200, 11);
    let a = train::train(&data, &config(5)).expect("trains");
    let b = train::train(&data, &config(5)).expect("trains");
    let bits = |t: &train::Trained| {
        let w = t.network.weights();
        w.hidden_weights
            .iter()
            .flatten()
            .chain(&w.hidden_biases)
            .chain(&w.output_weights)
            .chain(std::iter::once(&w.output_bias))
            .map(|x| x.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
    let c = train::train(&data, &config(6)).expect("trains");
    assert_ne!(
        bits(&a),
        bits(&c),
        "a different seed must give different weights"
    );
}

#[test]
fn cross_validation_is_deterministic_across_thread_counts() {
    let data = dataset(200, 13);
    let mut one = config(2);
    one.folds = 5;
    one.max_epochs = 40;
    one.threads = 1;
    let mut two = one.clone();
    two.threads = 2;
    let a = train::cross_validate(&data, &one).expect("cv");
    let b = train::cross_validate(&data, &two).expect("cv");
    assert_eq!(a, b);
    assert_eq!(a.folds.len(), 5);
    assert_eq!(a.folds.iter().map(|m| m.count).sum::<usize>(), 200);
}

#[test]
fn ablation_reports_every_feature_and_shares_sum_to_100() {
    let data = dataset(150, 17);
    let mut c = config(4);
    c.folds = 3;
    c.max_epochs = 60;
    let (_, entries) = train::ablation(&data, &c).expect("ablation");
    assert_eq!(entries.len(), 5);
    let total: f64 = entries.iter().map(|e| e.contribution_pct).sum();
    assert!(
        total == 0.0 || (total - 100.0).abs() < 1e-9,
        "total {total}"
    );
}

#[test]
fn pearson_diagonal_is_one_and_matrix_symmetric() {
    let r = train::pearson(&dataset(100, 19));
    for (i, row) in r.iter().enumerate() {
        assert!((row[i] - 1.0).abs() < 1e-12);
        for (j, v) in row.iter().enumerate() {
            assert!((v - r[j][i]).abs() < 1e-12);
            assert!(v.abs() <= 1.0 + 1e-12);
        }
    }
}

#[test]
fn bad_label_is_rejected_with_its_row() {
    let mut data = dataset(50, 1);
    data[7].mu = 1.5;
    let e = train::train(&data, &config(1)).unwrap_err();
    assert!(e.to_string().contains("row 7"), "{e}");
}
