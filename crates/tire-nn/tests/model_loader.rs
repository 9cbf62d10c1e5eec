//! The model-file loader rejects each malformed field and names the file and the field.

use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use tire_nn::{Model, ModelError};

fn fixture() -> Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/oracle_model.json");
    serde_json::from_str(&std::fs::read_to_string(path).expect("fixture")).expect("json")
}

/// Applies `edit` to the fixture, writes it to a temp file, loads it, and returns the error.
fn load_broken(edit: impl FnOnce(&mut Value)) -> (ModelError, PathBuf) {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("broken-model.json");
    let mut v = fixture();
    edit(&mut v);
    std::fs::write(&path, serde_json::to_string_pretty(&v).expect("ser")).expect("write");
    let err = Model::load(&path).expect_err("malformed model must be rejected");
    (err, path)
}

fn assert_names(edit: impl FnOnce(&mut Value), field: &str) {
    let (err, path) = load_broken(edit);
    let msg = err.to_string();
    assert!(
        msg.contains(&path.display().to_string()),
        "no file name in: {msg}"
    );
    assert!(msg.contains(field), "field `{field}` not named in: {msg}");
    assert_eq!(err.field(), Some(field), "{msg}");
}

#[test]
fn fixture_loads() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/oracle_model.json");
    let m = Model::load(&path).expect("fixture loads");
    assert_eq!(m.surfaces, ["snow", "cement"]);
}

#[test]
fn round_trip_preserves_every_bit() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/oracle_model.json");
    let m = Model::load(&path).expect("fixture loads");
    let again = Model::from_json(&m.to_json(), Path::new("round-trip")).expect("reloads");
    assert_eq!(m, again);
}

#[test]
fn wrong_format_name() {
    assert_names(|v| v["format"] = json!("onnx"), "format");
}

#[test]
fn unknown_version() {
    assert_names(|v| v["format_version"] = json!(3), "format_version");
}

#[test]
fn version_2_without_inputs() {
    assert_names(|v| v["format_version"] = json!(2), "inputs");
}

#[test]
fn four_features() {
    assert_names(
        |v| v["features"].as_array_mut().unwrap().truncate(4),
        "features",
    );
}

#[test]
fn features_out_of_order() {
    assert_names(
        |v| v["features"][2]["name"] = json!("sigma"),
        "features[2].name",
    );
}

#[test]
fn wrong_unit() {
    assert_names(
        |v| v["features"][2]["unit"] = json!("mm"),
        "features[2].unit",
    );
}

#[test]
fn min_not_below_max() {
    assert_names(|v| v["features"][0]["min"] = json!(100.0), "features[0]");
}

#[test]
fn bound_beyond_f32() {
    assert_names(|v| v["features"][3]["max"] = json!(1e39), "features[3].max");
}

#[test]
fn one_layer() {
    assert_names(
        |v| v["layers"].as_array_mut().unwrap().truncate(1),
        "layers",
    );
}

#[test]
fn hidden_inputs_not_five() {
    assert_names(|v| v["layers"][0]["inputs"] = json!(4), "layers[0].inputs");
}

#[test]
fn hidden_outputs_not_seven() {
    assert_names(
        |v| v["layers"][0]["outputs"] = json!(8),
        "layers[0].outputs",
    );
}

#[test]
fn output_inputs_not_seven() {
    assert_names(|v| v["layers"][1]["inputs"] = json!(6), "layers[1].inputs");
}

#[test]
fn unknown_hidden_activation() {
    assert_names(
        |v| v["layers"][0]["activation"] = json!("relu"),
        "layers[0].activation",
    );
}

#[test]
fn output_activation_not_sigmoid() {
    assert_names(
        |v| v["layers"][1]["activation"] = json!("tanh"),
        "layers[1].activation",
    );
}

#[test]
fn short_weight_row() {
    assert_names(
        |v| {
            v["layers"][0]["weights"][3].as_array_mut().unwrap().pop();
        },
        "layers[0].weights[3]",
    );
}

#[test]
fn missing_weight_row() {
    assert_names(
        |v| {
            v["layers"][0]["weights"].as_array_mut().unwrap().pop();
        },
        "layers[0].weights",
    );
}

#[test]
fn weight_not_a_number() {
    assert_names(
        |v| v["layers"][0]["weights"][2][1] = json!("0.5"),
        "layers[0].weights[2][1]",
    );
}

#[test]
fn weight_beyond_f32() {
    assert_names(
        |v| v["layers"][1]["weights"][0][6] = json!(-3e40),
        "layers[1].weights[0][6]",
    );
}

#[test]
fn bias_beyond_f32() {
    assert_names(
        |v| v["layers"][0]["biases"][6] = json!(1e39),
        "layers[0].biases[6]",
    );
}

#[test]
fn missing_output_bias() {
    assert_names(|v| v["layers"][1]["biases"] = json!([]), "layers[1].biases");
}

#[test]
fn negative_free_distance() {
    assert_names(
        |v| v["confidence"]["free_distance"] = json!(-1.0),
        "confidence.free_distance",
    );
}

#[test]
fn no_classes() {
    assert_names(
        |v| v["confidence"]["classes"] = json!([]),
        "confidence.classes",
    );
}

#[test]
fn class_mu_above_one() {
    assert_names(
        |v| v["confidence"]["classes"][1]["mu"] = json!(1.5),
        "confidence.classes[1].mu",
    );
}

#[test]
fn duplicate_class_mu() {
    assert_names(
        |v| v["confidence"]["classes"][1]["mu"] = v["confidence"]["classes"][0]["mu"].clone(),
        "confidence.classes",
    );
}

#[test]
fn zero_spread() {
    assert_names(
        |v| v["confidence"]["classes"][0]["spread"][2] = json!(0.0),
        "confidence.classes[0].spread[2]",
    );
}

#[test]
fn short_centroid() {
    assert_names(
        |v| v["confidence"]["classes"][0]["centroid"] = json!([0.1, 0.2, 0.3]),
        "confidence.classes[0].centroid",
    );
}

#[test]
fn split_does_not_add_up() {
    assert_names(
        |v| v["provenance"]["dataset_size"] = json!(1200),
        "provenance.split",
    );
}

#[test]
fn missing_section_is_named() {
    let (err, _) = load_broken(|v| {
        v.as_object_mut().unwrap().remove("provenance");
    });
    assert!(
        err.to_string().contains("missing field `provenance`"),
        "{err}"
    );
}

#[test]
fn unknown_field_is_named() {
    let (err, _) = load_broken(|v| v["layers"][0]["dropout"] = json!(0.1));
    assert!(err.to_string().contains("dropout"), "{err}");
    assert_eq!(err.field(), Some("layers[0].dropout"), "{err}");
}

#[test]
fn missing_file_names_the_path() {
    let err = Model::load("/nonexistent/model.json").expect_err("no such file");
    assert!(matches!(err, ModelError::Read { .. }));
    assert!(err.to_string().contains("/nonexistent/model.json"), "{err}");
}

#[test]
fn truncated_json_is_a_parse_error_with_position() {
    let err = Model::from_json(
        "{\"format\": \"tire-friction-model\", \"format_ver",
        Path::new("t.json"),
    )
    .expect_err("truncated");
    assert!(matches!(err, ModelError::Parse { .. }), "{err}");
    assert!(
        err.to_string().contains("t.json") && err.to_string().contains("line 1"),
        "{err}"
    );
}

#[test]
fn an_empty_json_key_is_named_not_left_blank() {
    let (err, _) = load_broken(|v| {
        v.as_object_mut()
            .expect("object")
            .insert(String::new(), json!(1));
    });
    let field = err.field().expect("a field").to_owned();
    assert!(!field.is_empty(), "{err}");
    assert!(err.to_string().contains("empty key"), "{err}");
}

#[test]
fn the_builtin_model_is_the_committed_file() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/default.json");
    let committed = tire_nn::Model::load(&path).expect("models/default.json loads");
    let builtin = tire_nn::Model::builtin().expect("the built-in model loads");
    assert_eq!(builtin.to_json(), committed.to_json());
}
