"""The model file: a numpy forward pass of the JSON file is the oracle for Model.predict."""

import json

import numpy as np
import pytest

import tirefriction as tf
from conftest import REPO

MODELS = [REPO / "models" / "default.json", REPO / "crates" / "tire-nn" / "tests" / "data" / "oracle_model.json"]


def numpy_forward(doc, x):
    """μ from the model file alone: min–max scale, clamp to [0, 1], tanh layer, sigmoid."""
    lo = np.array([f["min"] for f in doc["features"]])
    hi = np.array([f["max"] for f in doc["features"]])
    z = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    hidden, out = doc["layers"]
    assert (hidden["activation"], out["activation"]) == ("tanh", "sigmoid")
    h = np.tanh(z @ np.array(hidden["weights"]).T + np.array(hidden["biases"]))
    o = h @ np.array(out["weights"]).T + np.array(out["biases"])
    return 1.0 / (1.0 + np.exp(-o[:, 0])), np.any((x < lo) | (x > hi), axis=1)


def test_vectors(doc, n=500, seed=2):
    """Feature vectors spanning the training box and 20 % beyond it on every side."""
    lo = np.array([f["min"] for f in doc["features"]])
    hi = np.array([f["max"] for f in doc["features"]])
    u = np.random.default_rng(seed).uniform(-0.2, 1.2, size=(n, 5))
    return lo + u * (hi - lo)


test_vectors.__test__ = False  # a helper, not a test


def absolute_features(doc, x):
    """The features a reference-relative model (docs/model-format.md) turns into the inputs
    `x`: V unchanged, every other feature times its default calibration's reference
    `scale · (V / reference_speed)^exponent`. An absolute model's inputs are the features."""
    if doc.get("inputs") != "reference_relative":
        return x
    cal = doc["reference"]["default_calibration"]
    v = x[:, 0]
    ref = np.stack(
        [f["scale"] * (v / cal["reference_speed_mps"]) ** f["exponent"] for f in cal["features"]],
        axis=1,
    )
    return np.concatenate([x[:, :1], x[:, 1:] * ref], axis=1)


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.name)
def test_predict_equals_numpy_forward_pass_of_the_file(path):
    doc = json.loads(path.read_text())
    model = tf.Model.load(path)
    # Inputs spanning the training box (and beyond), as the features that produce them.
    z = test_vectors(doc)
    mu_ref, ood_ref = numpy_forward(doc, z)
    x = absolute_features(doc, z)
    mu = model.predict(x)
    assert mu.shape == (len(x),) and mu.dtype == np.float64
    # The Rust net runs in f32: agreement to f32 rounding of inputs and activations.
    np.testing.assert_allclose(mu, mu_ref, rtol=0, atol=2e-6)
    np.testing.assert_array_equal(model.out_of_domain(x), ood_ref)
    assert 0.0 < ood_ref.mean() < 1.0  # both cases exercised
    assert model.predict(x[0]) == pytest.approx(mu[0], abs=0)
    assert model.out_of_domain(x[0]) == bool(ood_ref[0])


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.name)
def test_weights_and_bounds_are_the_files(path):
    doc = json.loads(path.read_text())
    m = tf.Model.load(path)
    np.testing.assert_allclose(m.weights["hidden_weights"], doc["layers"][0]["weights"], rtol=1e-7)
    np.testing.assert_allclose(m.feature_min, [f["min"] for f in doc["features"]], rtol=1e-7)
    np.testing.assert_allclose(m.feature_max, [f["max"] for f in doc["features"]], rtol=1e-7)
    assert [f["name"] for f in doc["features"]] == list(tf.FEATURE_NAMES)
    assert m.provenance["dataset_size"] == doc["provenance"]["dataset_size"]


def test_default_model_is_the_committed_file_embedded():
    committed = tf.Model.load(REPO / "models" / "default.json")
    embedded = tf.Model.default()
    assert embedded.to_json() == committed.to_json()
    x = test_vectors(json.loads((REPO / "models" / "default.json").read_text()), n=50)
    np.testing.assert_array_equal(embedded.predict(x), committed.predict(x))


def test_confidence_is_in_unit_interval_and_zero_far_outside():
    m = tf.Model.default()
    x = test_vectors(json.loads((REPO / "models" / "default.json").read_text()))
    c = m.confidence(x)
    assert np.all((c >= 0) & (c <= 1))
    far = (m.feature_max + 10 * (m.feature_max - m.feature_min))[None, :]
    assert m.confidence(far)[0] < 1e-3
    d = m.predict_details(x)
    np.testing.assert_array_equal(d["mu"], m.predict(x))
    np.testing.assert_array_equal(d["out_of_domain"], d["clamped_features"] != 0)


def test_save_and_load_round_trip(tmp_path):
    m = tf.Model.default()
    m.save(tmp_path / "m.json")
    assert tf.Model.load(tmp_path / "m.json").to_json() == m.to_json()


def test_bad_model_file_names_file_and_field(tmp_path):
    doc = json.loads((REPO / "models" / "default.json").read_text())
    doc["features"][2]["min"] = doc["features"][2]["max"] + 1.0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(tf.ModelFormatError) as e:
        tf.Model.load(bad)
    assert e.value.field is not None and e.value.field.startswith("features[2]")
    assert e.value.path == str(bad) and str(bad) in str(e.value)
    assert isinstance(e.value, tf.TireFrictionError)

    with pytest.raises(tf.ModelFormatError) as e:
        tf.Model.load(tmp_path / "missing.json")
    assert e.value.field is None

    with pytest.raises(tf.ModelFormatError):
        tf.Model.from_json('{"format": "tire-friction-model"')


def test_wrong_feature_shape_is_a_value_error():
    with pytest.raises(ValueError):
        tf.Model.default().predict(np.zeros((3, 4)))
