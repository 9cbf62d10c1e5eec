//! `tire calibrate` on `tire sim --out` recordings: a drive on cement gives a calibration file
//! the other commands take; a drive on fresh snow is rejected, naming why. (Simulated data.)

use std::path::Path;
use std::process::Command;

fn tire(args: &[&str]) -> (bool, String, String) {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out = Command::new(env!("CARGO_BIN_EXE_tire"))
        .current_dir(repo)
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn record(path: &Path, road: &str, kmh: &str) {
    let (ok, _, err) = tire(&[
        "sim",
        "--out",
        path.to_str().unwrap(),
        "--road",
        road,
        "--speed-kmh",
        kmh,
        "--duration-s",
        "20",
        "--frames-only",
        "--seed",
        "3",
    ]);
    assert!(ok, "{err}");
}

#[test]
fn a_cement_drive_calibrates_and_the_file_serves_predict() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("ref.mcap");
    record(&mcap, "cement@0", "30");
    let cal = dir.path().join("cal.json");
    let (ok, out, err) = tire(&[
        "calibrate",
        "--recording",
        mcap.to_str().unwrap(),
        "--surface",
        "cement",
        "--out",
        cal.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("passes"), "{out}");
    let record = tire_nn::CalibrationRecord::load(&cal).unwrap();
    assert_eq!(record.wheel, "FL");
    // 20 s at 30 km/h is ≈ 80 revolutions; one speed: exponents from the model's prior.
    assert!(
        record.calibration.passes >= 60,
        "{}",
        record.calibration.passes
    );
    assert!(!record.calibration.exponents_fitted);
    let (ok, out, err) = tire(&[
        "predict",
        "--calibration",
        cal.to_str().unwrap(),
        "--features",
        "8.3,500,0.12,300,20",
    ]);
    assert!(ok, "{err}");
    assert_eq!(out.lines().count(), 2, "{out}");
}

#[test]
fn a_snow_drive_is_rejected_naming_why() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("snow.mcap");
    record(&mcap, "fresh_snow@0", "30");
    let cal = dir.path().join("cal.json");
    let (ok, _, err) = tire(&[
        "calibrate",
        "--recording",
        mcap.to_str().unwrap(),
        "--out",
        cal.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(err.contains("snow"), "{err}");
    assert!(!cal.exists());
}

#[test]
fn a_drive_too_short_says_what_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("short.mcap");
    let (ok, _, err) = tire(&[
        "sim",
        "--out",
        mcap.to_str().unwrap(),
        "--road",
        "cement@0",
        "--speed-kmh",
        "20",
        "--duration-s",
        "3",
        "--frames-only",
    ]);
    assert!(ok, "{err}");
    let (ok, _, err) = tire(&[
        "calibrate",
        "--recording",
        mcap.to_str().unwrap(),
        "--out",
        dir.path().join("c.json").to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(err.contains("16 needed"), "{err}");
}
