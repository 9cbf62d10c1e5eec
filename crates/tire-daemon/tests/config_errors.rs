//! A bad configuration or model stops start-up with exit code 2 and a message that names the
//! file and the field; `--check-config` accepts the documented example.

mod common;

use std::path::Path;
use std::process::{Command, Output};

fn daemon(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tire-daemon"))
        .args(args)
        .output()
        .expect("run tire-daemon")
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

const WHEEL: &str =
    "[[wheel]]\nname = \"FL\"\nindex = 0\nsource = { kind = \"serial\", device = \"/dev/null\" }\n";

/// Writes `text` as a configuration file, runs the daemon on it with `args`, and checks exit
/// code 2 and a message naming the file and `field`.
fn assert_config_rejected(text: &str, args: &[&str], field: &str) {
    let dir = tempfile::tempdir().unwrap();
    let file = write(dir.path(), "bad.toml", text);
    let mut all = vec!["--config", file.as_str()];
    all.extend(args);
    let out = daemon(&all);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(&file) && err.contains(field), "{err}");
}

#[test]
fn an_unknown_key_exits_2_naming_file_and_field() {
    assert_config_rejected(
        &format!("[publish]\nstale_afer_ms = 50\n{WHEEL}"),
        &["--check-config"],
        "publish.stale_afer_ms",
    );
}

#[test]
fn a_wrong_value_inside_a_wheel_source_exits_2_naming_the_field() {
    // Without --check-config: a daemon that would run stops at the file as well.
    assert_config_rejected(
        &format!(
            "{WHEEL}\n[[wheel]]\nname = \"FR\"\nindex = 1\nsource = {{ kind = \"sim\", speed_kmh = \"fast\" }}\n"
        ),
        &[],
        "wheel[1].source.speed_kmh",
    );
}

#[test]
fn an_invalid_value_exits_2_naming_file_and_field() {
    assert_config_rejected(
        &format!("[chain]\nsmoothing_window = 50\n{WHEEL}"),
        &["--check-config"],
        "chain.smoothing_window",
    );
}

#[test]
fn a_bad_model_file_exits_2_naming_the_model_file() {
    let dir = tempfile::tempdir().unwrap();
    let model = write(dir.path(), "model.json", "{\"format\": 3}");
    let file = write(
        dir.path(),
        "ok.toml",
        &format!("[model]\npath = {model:?}\n{WHEEL}"),
    );
    let out = daemon(&["--config", &file, "--check-config"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(&model) && err.contains("field"), "{err}");
}

#[test]
fn no_wheels_and_no_demo_exits_2_and_says_what_to_do() {
    let out = daemon(&["--model", "/nonexistent.json", "--check-config"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("wheel") && err.contains("--demo"), "{err}");
}

#[test]
fn check_config_accepts_the_documented_example() {
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/tire-daemon.toml");
    let model = common::any_model();
    let out = daemon(&[
        "--config",
        example.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
        "--check-config",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("configuration valid"));
}

#[test]
fn a_negative_duration_exits_2_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let file = write(dir.path(), "ok.toml", WHEEL);
    let model = common::any_model();
    let out = daemon(&[
        "--config",
        &file,
        "--model",
        model.to_str().unwrap(),
        "--duration=-1",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--duration"), "{err}");
}

#[test]
fn the_demo_runs_from_a_directory_without_the_repository() {
    // No model file anywhere near: the built-in model serves, as for an installed daemon.
    let dir = tempfile::tempdir().unwrap();
    let service = common::unique_service("demo-anywhere");
    let out = Command::new(env!("CARGO_BIN_EXE_tire-daemon"))
        .args(["--demo", "--duration", "1.5", "--service", &service])
        .args(["--status-service", &format!("{service}/status")])
        .current_dir(dir.path())
        .output()
        .expect("run tire-daemon");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("μ"),
        "an estimate line is printed: {stdout}\n{err}"
    );
}
