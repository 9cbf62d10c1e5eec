//! Bad files and arguments (docs/reliability.md §3), end to end through the `tire-daemon` binary: a model
//! file with each field wrong in turn, and a configuration with an unknown key, a wrong type, a
//! missing device, an impossible sample rate. Every case must stop start-up with exit code 2
//! and a message that names the file and the field. (The loaders' own unit tests check the
//! error values; this checks what an operator sees.)

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::{Value, json};

fn run(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tire-daemon"))
        .args(args)
        .output()
        .expect("run tire-daemon");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

const WHEEL: &str =
    "[[wheel]]\nname = \"FL\"\nindex = 0\nsource = { kind = \"serial\", device = \"/dev/null\" }\n";

fn model() -> Value {
    serde_json::from_str(&std::fs::read_to_string(common::any_model()).unwrap()).unwrap()
}

/// Writes `text` as a model file, runs `--check-config` with it, and checks exit 2 plus the
/// file and every `needles` entry in the message.
fn assert_model_rejected(dir: &Path, name: &str, text: &str, needles: &[&str]) {
    let path = dir.join(format!("{name}.json"));
    std::fs::write(&path, text).unwrap();
    let config = dir.join(format!("{name}.toml"));
    std::fs::write(&config, format!("[model]\npath = {path:?}\n{WHEEL}")).unwrap();
    assert_check_config_rejects(&config, &path, name, needles);
}

/// Runs `--check-config` on `config` and checks exit 2, that the message names the file at
/// fault (`named`), and every `needles` entry.
fn assert_check_config_rejects(config: &Path, named: &Path, name: &str, needles: &[&str]) {
    let (code, err) = run(&["--config", config.to_str().unwrap(), "--check-config"]);
    assert_eq!(code, Some(2), "{name}: {err}");
    assert!(
        err.contains(named.to_str().unwrap()),
        "{name}: file not named: {err}"
    );
    for n in needles {
        assert!(err.contains(n), "{name}: {n:?} not named: {err}");
    }
}

fn edited(edit: impl FnOnce(&mut Value)) -> String {
    let mut m = model();
    edit(&mut m);
    serde_json::to_string_pretty(&m).unwrap()
}

#[test]
fn each_model_field_wrong_in_turn_exits_2_naming_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Shapes.
    assert_model_rejected(
        d,
        "six_hidden_rows",
        &edited(|m| {
            m["layers"][0]["weights"].as_array_mut().unwrap().pop();
        }),
        &["layers[0].weights", "expected 7 entries, found 6"],
    );
    assert_model_rejected(
        d,
        "short_row",
        &edited(|m| {
            m["layers"][0]["weights"][2].as_array_mut().unwrap().pop();
        }),
        &["layers[0].weights[2]"],
    );
    assert_model_rejected(
        d,
        "output_inputs",
        &edited(|m| m["layers"][1]["inputs"] = json!(6)),
        &["layers[1].inputs"],
    );
    assert_model_rejected(
        d,
        "four_features",
        &edited(|m| {
            m["features"].as_array_mut().unwrap().pop();
        }),
        &["features", "expected 5 entries, found 4"],
    );
    assert_model_rejected(
        d,
        "three_layers",
        &edited(|m| {
            let l = m["layers"][1].clone();
            m["layers"].as_array_mut().unwrap().push(l);
        }),
        &["layers"],
    );
    // NaN: JSON has no NaN, so a writer that emits the bare token makes the file unparsable;
    // the message still names the field where parsing stopped.
    let nan =
        edited(|m| m["layers"][0]["weights"][3][1] = json!(12345.678)).replace("12345.678", "NaN");
    assert_model_rejected(d, "nan_weight", &nan, &["layers[0].weights[3]"]);
    // A number beyond f32 (it would read as infinity) is refused as out of range.
    let inf =
        edited(|m| m["layers"][0]["biases"][4] = json!(12345.678)).replace("12345.678", "1e39");
    assert_model_rejected(
        d,
        "inf_bias",
        &inf,
        &["layers[0].biases[4]", "out of range"],
    );
    let inf_bound =
        edited(|m| m["features"][1]["max"] = json!(12345.678)).replace("12345.678", "-1e40");
    assert_model_rejected(d, "inf_bound", &inf_bound, &["features[1].max"]);
    // min >= max, both ways.
    assert_model_rejected(
        d,
        "min_eq_max",
        &edited(|m| m["features"][2]["min"] = m["features"][2]["max"].clone()),
        &["features[2]", "must be smaller than max"],
    );
    assert_model_rejected(
        d,
        "min_gt_max",
        &edited(|m| {
            let (lo, hi) = (
                m["features"][4]["min"].clone(),
                m["features"][4]["max"].clone(),
            );
            m["features"][4]["min"] = hi;
            m["features"][4]["max"] = lo;
        }),
        &["features[4]"],
    );
    // Unknown version, wrong format name.
    assert_model_rejected(
        d,
        "version_3",
        &edited(|m| m["format_version"] = json!(3)),
        &["format_version", "unsupported format version 3"],
    );
    assert_model_rejected(
        d,
        "format_name",
        &edited(|m| m["format"] = json!("onnx")),
        &["format"],
    );
    // Wrong activation, missing section, unknown field, wrong type.
    assert_model_rejected(
        d,
        "relu",
        &edited(|m| m["layers"][0]["activation"] = json!("relu")),
        &["layers[0].activation", "relu"],
    );
    assert_model_rejected(
        d,
        "no_confidence",
        &edited(|m| {
            m.as_object_mut().unwrap().remove("confidence");
        }),
        &["confidence"],
    );
    assert_model_rejected(
        d,
        "unknown_field",
        &edited(|m| m["layers"][0]["dropout"] = json!(0.1)),
        &["layers[0]", "dropout"],
    );
    assert_model_rejected(
        d,
        "string_weight",
        &edited(|m| m["layers"][1]["weights"][0][3] = json!("0.5")),
        &["layers[1].weights[0][3]"],
    );
    // Truncated file and empty file.
    let full = edited(|_| {});
    assert_model_rejected(d, "truncated", &full[..full.len() / 2], &["field"]);
    assert_model_rejected(d, "empty", "", &["field"]);
}

fn assert_config_rejected(dir: &Path, name: &str, text: &str, needles: &[&str]) -> PathBuf {
    let model = common::any_model();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("[model]\npath = {model:?}\n{text}")).unwrap();
    assert_check_config_rejects(&path, &path, name, needles);
    path
}

#[test]
fn bad_configuration_values_exit_2_naming_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Unknown keys, at top level, in a table, in a wheel's inline source.
    assert_config_rejected(
        d,
        "unknown_table",
        &format!("[chian]\nx = 1\n{WHEEL}"),
        &["chian"],
    );
    assert_config_rejected(
        d,
        "unknown_key",
        &format!("[chain]\nsmoothing_windw = 51\n{WHEEL}"),
        &["chain.smoothing_windw"],
    );
    assert_config_rejected(
        d,
        "unknown_source_key",
        "[[wheel]]\nname = \"FL\"\nindex = 0\nsource = { kind = \"serial\", devise = \"/dev/null\" }\n",
        &["wheel[0].source.devise"],
    );
    // Wrong types.
    assert_config_rejected(
        d,
        "rate_string",
        &format!("[chain]\nsample_rate_hz = \"8k\"\n{WHEEL}"),
        &["chain.sample_rate_hz"],
    );
    assert_config_rejected(
        d,
        "index_float",
        "[[wheel]]\nname = \"FL\"\nindex = 0.5\nsource = { kind = \"serial\", device = \"/dev/null\" }\n",
        &["wheel[0].index"],
    );
    assert_config_rejected(
        d,
        "unknown_kind",
        "[[wheel]]\nname = \"FL\"\nindex = 0\nsource = { kind = \"usb\", device = \"/dev/null\" }\n",
        &["wheel[0].source.kind", "usb"],
    );
    // Missing device.
    assert_config_rejected(
        d,
        "missing_device",
        "[[wheel]]\nname = \"FL\"\nindex = 0\nsource = { kind = \"serial\" }\n",
        &["wheel[0].source", "missing field `device`"],
    );
    assert_config_rejected(
        d,
        "missing_source",
        "[[wheel]]\nname = \"FL\"\nindex = 0\n",
        // Serde reports a missing key at the table: the message gives `wheel[0]`, the line
        // of the [[wheel]] header and the missing key.
        &["wheel[0]", "line 3", "missing field `source`"],
    );
    // Impossible sample rates.
    for (name, rate) in [
        ("rate_zero", "0.0"),
        ("rate_negative", "-8000.0"),
        ("rate_nan", "nan"),
        ("rate_inf", "inf"),
    ] {
        assert_config_rejected(
            d,
            name,
            &format!("[chain]\nsample_rate_hz = {rate}\n{WHEEL}"),
            &["chain.sample_rate_hz"],
        );
    }
    // Out-of-range values that parse.
    assert_config_rejected(
        d,
        "wheel_index",
        "[[wheel]]\nname = \"FL\"\nindex = 7\nsource = { kind = \"serial\", device = \"/dev/null\" }\n",
        &["wheel[0].index"],
    );
    assert_config_rejected(
        d,
        "stale_zero",
        &format!("[publish]\nstale_after_ms = 0\n{WHEEL}"),
        &["publish.stale_after_ms"],
    );
    // Not TOML at all.
    assert_config_rejected(d, "garbage", "\u{1}\u{2}[[[ = ", &[]);
}

/// The wire carries the sample rate in 16 bits (docs/protocol.md): a configured rate above
/// 65 535 Hz can never match a sensor, and a rate so low that the smoothing window spans
/// seconds cannot resolve a contact patch. Until e359548 both passed validation.
#[test]
fn a_sample_rate_no_sensor_can_send_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    for (name, rate) in [("rate_1mhz", "1000000.0"), ("rate_1hz", "1.0")] {
        assert_config_rejected(
            dir.path(),
            name,
            &format!("[chain]\nsample_rate_hz = {rate}\n{WHEEL}"),
            &["chain.sample_rate_hz"],
        );
    }
}

#[test]
fn bad_arguments_exit_2_and_say_what_is_wrong() {
    let model = common::any_model();
    let model = model.to_str().unwrap();
    // A missing configuration file is named.
    let (code, err) = run(&["--config", "/nonexistent/tire.toml", "--check-config"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("/nonexistent/tire.toml"), "{err}");
    // A missing model file is named.
    let (code, err) = run(&[
        "--model",
        "/nonexistent/model.json",
        "--serial",
        "/dev/null",
        "--check-config",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("/nonexistent/model.json"), "{err}");
    // An option value out of range is the command line's fault and says which option.
    let (code, err) = run(&[
        "--model",
        model,
        "--serial",
        "/dev/null",
        "--stale-after-ms",
        "0",
        "--check-config",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("stale_after_ms"), "{err}");
    // Five wheels.
    let mut args = vec!["--model", model, "--check-config"];
    for _ in 0..5 {
        args.extend(["--serial", "/dev/null"]);
    }
    let (code, err) = run(&args);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("wheel"), "{err}");
    // Unparsable option values (clap's usage errors are exit code 2 too).
    let (code, err) = run(&["--duration", "soon"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--duration"), "{err}");
}

/// A calibration file that validates (the nominal tire's, as the default model ships it).
fn calibration() -> Value {
    let m = model();
    m["reference"]["default_calibration"].clone()
}

/// `--check-config` of one serial wheel with `model` and a `--calibration` per entry.
fn check_serial_wheel(model: &Path, calibrations: &[&Path]) -> (Option<i32>, String) {
    let mut args = vec!["--model", model.to_str().unwrap(), "--serial", "/dev/null"];
    for c in calibrations {
        args.extend(["--calibration", c.to_str().unwrap()]);
    }
    args.push("--check-config");
    run(&args)
}

/// A damaged-file case: its name, the damage done to the JSON, what the message must name.
type Case = (&'static str, fn(&mut Value), &'static [&'static str]);

#[test]
fn each_calibration_field_wrong_in_turn_exits_2_naming_file_and_field() {
    if model().get("reference").is_none() {
        // An absolute (format version 1) model takes no calibration: checked below.
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let model_path = common::any_model();
    let cases: [Case; 5] = [
        (
            "zero_scale",
            |c| c["features"][1]["scale"] = json!(0.0),
            &["features[1].scale", "outside"],
        ),
        (
            "wrong_name",
            |c| c["features"][2]["name"] = json!("sigma"),
            &["features[2].name", "expected \"A_pp\""],
        ),
        (
            "version",
            |c| c["format_version"] = json!(7),
            &["format_version", "unsupported"],
        ),
        (
            "unknown_key",
            |c| c["gain"] = json!(1.0),
            &["unknown field `gain`"],
        ),
        (
            "three_curves",
            |c| {
                c["features"].as_array_mut().unwrap().pop();
            },
            &["features", "expected 4 entries, found 3"],
        ),
    ];
    for (name, edit, needles) in cases {
        let mut c = calibration();
        edit(&mut c);
        let path = d.join(format!("{name}.json"));
        std::fs::write(&path, serde_json::to_string_pretty(&c).unwrap()).unwrap();
        let config = d.join(format!("{name}.toml"));
        std::fs::write(
            &config,
            format!("[model]\npath = {model_path:?}\n{WHEEL}calibration = {path:?}\n"),
        )
        .unwrap();
        assert_check_config_rejects(&config, &path, name, needles);
        // The same file through --calibration.
        let (code, err) = check_serial_wheel(&model_path, &[&path]);
        assert_eq!(code, Some(2), "{name}: {err}");
        assert!(err.contains(path.to_str().unwrap()), "{name}: {err}");
    }
    // A good one passes --check-config.
    let good = d.join("good.json");
    std::fs::write(&good, serde_json::to_string_pretty(&calibration()).unwrap()).unwrap();
    let (code, err) = check_serial_wheel(&model_path, &[&good]);
    assert_eq!(code, Some(0), "{err}");
    // More calibrations than wheels is the command line's mistake.
    let (code, err) = check_serial_wheel(&model_path, &[&good, &good]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("calibration"), "{err}");
}
