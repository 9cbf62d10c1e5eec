//! Grouped splits (`tire train --group-by group`): the test split, the validation split and
//! every cross-validation fold hold whole groups, so no model is scored on a group (a
//! recording, a simulated run) it trained on. Asserted on the fold and split membership the
//! trainer uses. (Simulated data.)

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

use tire_cli::dataset::{self, DatasetConfig};
use tire_cli::training;
use tire_nn::train::{self, TrainConfig, TrainError};

/// Groups of uneven size, interleaved as rows of several recordings would not be.
fn uneven_groups() -> Vec<usize> {
    let sizes = [3, 17, 8, 1, 12, 5, 20, 9, 2, 14, 6, 11];
    let mut rows: Vec<usize> = sizes
        .iter()
        .enumerate()
        .flat_map(|(g, &n)| std::iter::repeat_n(g * 7 + 100, n))
        .collect();
    // Interleave: groups are found by value, not by position.
    rows.rotate_left(13);
    rows.swap(0, 50);
    rows
}

fn groups_of(groups: &[usize], rows: &[usize]) -> BTreeSet<usize> {
    rows.iter().map(|&r| groups[r]).collect()
}

#[test]
fn every_group_lies_in_exactly_one_fold_and_folds_are_balanced() {
    let groups = uneven_groups();
    for k in [3, 5, 12] {
        for seed in 1..=5 {
            let folds = train::group_fold_assignment(&groups, k, seed).unwrap();
            let mut fold_of_group = BTreeMap::new();
            for (row, &g) in groups.iter().enumerate() {
                let f = *fold_of_group.entry(g).or_insert(folds[row]);
                assert_eq!(
                    f, folds[row],
                    "group {g} split across folds {f} and {}",
                    folds[row]
                );
            }
            let mut sizes = vec![0usize; k];
            for &f in &folds {
                sizes[f] += 1;
            }
            assert!(
                sizes.iter().all(|&n| n > 0),
                "k={k}: an empty fold {sizes:?}"
            );
            let spread = sizes.iter().max().unwrap() - sizes.iter().min().unwrap();
            assert!(spread <= 20, "k={k}: fold sizes {sizes:?}");
        }
    }
    let e = train::group_fold_assignment(&groups, 13, 1).unwrap_err();
    assert!(matches!(e, TrainError::Groups { .. }), "{e}");
    assert!(e.to_string().contains("13 groups"), "{e}");
}

#[test]
fn the_split_never_shares_a_group_and_covers_every_row() {
    let groups = uneven_groups();
    for seed in 1..=20 {
        let s = train::split_groups(&groups, [0.7, 0.1, 0.2], seed).unwrap();
        let (tr, va, te) = (
            groups_of(&groups, &s.train),
            groups_of(&groups, &s.validation),
            groups_of(&groups, &s.test),
        );
        assert!(tr.is_disjoint(&va) && tr.is_disjoint(&te) && va.is_disjoint(&te));
        assert!(!tr.is_empty() && !va.is_empty() && !te.is_empty());
        let mut all: Vec<usize> = [s.train, s.validation, s.test].concat();
        all.sort_unstable();
        assert_eq!(all, (0..groups.len()).collect::<Vec<_>>());
        // The test split reaches its share with whole groups, overshooting by < one group.
        let n_test = groups.iter().filter(|g| te.contains(g)).count() as f64;
        assert!(n_test >= 0.2 * groups.len() as f64 && n_test < 0.2 * groups.len() as f64 + 20.0);
    }
    let two = [1, 1, 2, 2, 2];
    assert!(train::split_groups(&two, [0.7, 0.1, 0.2], 1).is_err());
}

#[test]
fn grouped_training_tests_and_cross_validates_on_unseen_runs_only() {
    let rows = dataset::generate(
        &DatasetConfig {
            size: 144,
            seed: 3,
            ..DatasetConfig::default()
        },
        2,
    )
    .unwrap();
    let groups = training::group_indices(&rows);
    let n_groups = groups.iter().collect::<BTreeSet<_>>().len();
    assert!(n_groups >= 10, "{n_groups} simulated runs");
    let config = TrainConfig {
        max_epochs: 15,
        folds: 5,
        threads: 2,
        progress: false,
        groups: Some(groups.clone()),
        ..TrainConfig::default()
    };
    let data: Vec<_> = rows.iter().map(|r| r.labelled()).collect();
    let t = train::train(&data, &config).unwrap();
    let (tr, va, te) = (
        groups_of(&groups, &t.split.train),
        groups_of(&groups, &t.split.validation),
        groups_of(&groups, &t.split.test),
    );
    assert!(tr.is_disjoint(&te) && tr.is_disjoint(&va) && va.is_disjoint(&te));
    // The row-wise default split on the same data does mix runs (the reason for --group-by).
    let plain = train::split_indices(rows.len(), config.split, config.seed);
    assert!(!groups_of(&groups, &plain.train).is_disjoint(&groups_of(&groups, &plain.test)));
    let cv = train::cross_validate(&data, &config).unwrap();
    assert_eq!(cv.folds.len(), 5);
    // Every fold holds whole runs, so each held-out fold is scored by a net that never saw it.
    let folds = train::group_fold_assignment(&groups, 5, config.seed).unwrap();
    for f in 0..5 {
        let held: Vec<usize> = (0..rows.len()).filter(|&r| folds[r] == f).collect();
        let rest: Vec<usize> = (0..rows.len()).filter(|&r| folds[r] != f).collect();
        assert!(groups_of(&groups, &held).is_disjoint(&groups_of(&groups, &rest)));
        assert_eq!(cv.folds[f].count, held.len());
    }
}

#[test]
fn tire_train_group_by_recording_runs_on_a_dataset_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("ds.csv");
    let rows = dataset::generate(
        &DatasetConfig {
            size: 90,
            seed: 4,
            ..DatasetConfig::default()
        },
        2,
    )
    .unwrap();
    dataset::write_csv(&csv, &rows).unwrap();
    let model = dir.path().join("m.json");
    let out = Command::new(env!("CARGO_BIN_EXE_tire"))
        .args([
            "train",
            "--group-by",
            "recording",
            "--folds",
            "3",
            "--epochs",
            "5",
            "--quiet",
        ])
        .arg("--dataset")
        .arg(&csv)
        .arg("--out")
        .arg(&model)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("whole groups"), "{stdout}");
    assert!(stdout.contains("3-fold CV"), "{stdout}");
    let m = tire_nn::Model::load(&model).unwrap();
    assert!(
        m.provenance.trainer.contains("by group"),
        "{}",
        m.provenance.trainer
    );
}
