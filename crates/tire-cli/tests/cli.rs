//! The `tire` binary end to end on a small dataset: dataset → train → eval → predict, and a
//! bad model file stops with a message naming the file and the field.

use std::process::Command;

fn tire(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tire"))
        .args(args)
        .output()
        .expect("tire runs")
}

#[test]
fn dataset_train_eval_predict_round_trip() {
    let dir = tempfile::tempdir().expect("tempdir");
    let csv = dir.path().join("d.csv");
    let model = dir.path().join("m.json");
    let (csv_s, model_s) = (csv.to_str().unwrap(), model.to_str().unwrap());

    let out = tire(&[
        "dataset",
        "--size",
        "108",
        "--data-seed",
        "4",
        "--out",
        csv_s,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).expect("csv");
    assert_eq!(text.lines().count(), 109, "header + 108 rows");

    let out = tire(&[
        "train",
        "--dataset",
        csv_s,
        "--out",
        model_s,
        "--folds",
        "3",
        "--epochs",
        "120",
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("3-fold CV"), "{stdout}");
    tire_nn::Model::load(&model).expect("trained model loads");

    let out = tire(&["eval", "--model", model_s, "--dataset", csv_s]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("| all | 108 |"));

    let out = tire(&[
        "predict",
        "--model",
        model_s,
        "--input",
        csv_s,
        "-f",
        "8,950,0.12,400,40",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(str::to_owned)
        .collect();
    assert_eq!(lines.len(), 1 + 1 + 108);
    assert!(lines[0].starts_with("V_mps,eps_peak_ue,W_m,A_pp_mps2,sigma_mps2,mu,confidence"));
}

#[test]
fn bad_model_file_names_file_and_field() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("bad.json");
    let good = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/default.json"
    ))
    .expect("committed model");
    std::fs::write(&path, good.replacen("\"tanh\"", "\"relu\"", 1)).expect("write");
    let out = tire(&[
        "predict",
        "--model",
        path.to_str().unwrap(),
        "-f",
        "8,950,0.12,400,40",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.json") && err.contains("layers[0].activation"),
        "{err}"
    );
}

#[test]
fn predict_rejects_a_short_feature_vector() {
    let out = tire(&["predict", "-f", "1,2,3"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected 5 values"));
}

#[test]
fn sim_and_predict_work_from_a_directory_without_the_repository() {
    // The built-in model stands in for models/default.json, so an installed `tire` works
    // from any working directory.
    let dir = tempfile::tempdir().expect("tempdir");
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_tire"))
            .args(args)
            .current_dir(dir.path())
            .output()
            .expect("tire runs")
    };
    let out = run(&["sim", "--out", "x.mcap", "--duration-s", "1"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.path().join("x.mcap").is_file());
    let out = run(&["predict", "--features", "8.3,960,0.11,480,55"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 2);
}
