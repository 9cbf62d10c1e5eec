//! Dataset generation: features come from simulated signals through the chain, labels from
//! the simulator's truth, the CSV round-trips, and a seed fixes everything.

use tire_cli::dataset::{self, DatasetConfig};

fn small(seed: u64) -> DatasetConfig {
    DatasetConfig {
        size: 72,
        seed,
        ..DatasetConfig::default()
    }
}

#[test]
fn rows_are_balanced_labelled_and_match_the_truth() {
    let rows = dataset::generate(&small(5), 2).expect("dataset");
    assert_eq!(rows.len(), 72);
    let snow = rows.iter().filter(|r| r.surface == "fresh_snow").count();
    assert_eq!(snow, 36);
    for r in &rows {
        let (mu, sd) = if r.surface == "cement" {
            (0.75, 0.013)
        } else {
            (0.23, 0.011)
        };
        assert!(
            (r.mu - mu).abs() < 5.0 * sd,
            "label {} on {}",
            r.mu,
            r.surface
        );
        // Features are measured, not copied: V and W agree with the truth only as closely
        // as the chain can measure them. (While braking, V is the mean over the previous
        // revolution, which lags the true speed by up to μ·g × one period.)
        let v = r.features.speed_mps;
        if r.condition == "constant" {
            assert!(
                (v - r.true_speed_mps).abs() < 0.02 * r.true_speed_mps,
                "V {v} vs {}",
                r.true_speed_mps
            );
        } else {
            assert!(
                v >= 0.9 * r.true_speed_mps,
                "braking: V {v} vs {}",
                r.true_speed_mps
            );
        }
        assert_ne!(r.features.contact_length_m, r.true_contact_length_m);
        assert!(r.features.is_finite());
        assert!(r.true_speed_mps * 3.6 >= 9.5 && r.features.speed_mps * 3.6 >= 9.5);
    }
}

#[test]
fn same_seed_same_rows_other_seed_other_rows() {
    let a = dataset::generate(&small(9), 1).expect("dataset");
    let b = dataset::generate(&small(9), 2).expect("dataset");
    assert_eq!(a, b, "thread count must not change the dataset");
    let c = dataset::generate(&small(10), 2).expect("dataset");
    assert_ne!(a, c);
}

#[test]
fn csv_round_trips_bit_for_bit() {
    let rows = dataset::generate(&small(3), 2).expect("dataset");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("d.csv");
    dataset::write_csv(&path, &rows).expect("write");
    let text = std::fs::read_to_string(&path).expect("read");
    assert!(text.starts_with(dataset::CSV_HEADER));
    assert_eq!(dataset::read_csv(&path).expect("parse"), rows);
    assert_eq!(
        dataset::read_feature_csv(&path).expect("features").len(),
        rows.len()
    );
}

#[test]
fn csv_errors_name_file_line_and_column() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("bad.csv");
    let rows = dataset::generate(&small(3), 2).expect("dataset");
    dataset::write_csv(&path, &rows[..2]).expect("write");
    let text = std::fs::read_to_string(&path).expect("read");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    lines[2] = lines[2].replacen(&format!(",{},", rows[1].mu), ",oops,", 1);
    std::fs::write(&path, lines.join("\n")).expect("write");
    let e = dataset::read_csv(&path).expect_err("bad number");
    let msg = e.to_string();
    assert!(msg.contains("bad.csv:3") && msg.contains("`mu`"), "{msg}");
}
