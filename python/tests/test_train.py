"""train(): the trainer of `tire train` on features the chain extracted from simulated runs."""

import json

import numpy as np
import pytest

import tirefriction as tf


@pytest.fixture(scope="module")
def dataset():
    rows, labels = [], []
    for k, (kmh, surface) in enumerate([(s, r) for s in (15, 25, 35, 45) for r in ("cement", "fresh_snow")]):
        r = tf.simulate(kmh, road=surface, duration_s=4.0, seed=100 + k)
        f = tf.extract_features(r["radial_mps2"], r["strain_ue"])
        mu = r["mu"][0]  # one surface per run
        rows.append(f)
        labels += [mu] * len(f)
    return np.vstack(rows), np.array(labels)


def test_training_learns_snow_from_cement_and_is_deterministic(dataset):
    x, y = dataset
    assert len(x) >= 60
    a = tf.train(x, y, max_epochs=150, folds=0, seed=3)
    b = tf.train(x, y, max_epochs=150, folds=0, seed=3)
    strip = lambda m: {k: v for k, v in json.loads(m.to_json()).items() if k != "provenance"}
    assert strip(a) == strip(b)  # same data and seed, bit-identical weights
    assert a.surfaces == ["fresh_snow", "cement"]  # nearest built-in surface by μ, ascending
    p = a.provenance
    assert p["dataset_size"] == len(x) and sum(p["split"]) == len(x)
    assert 1 <= p["epochs_run"] <= 150 and p["cross_validation"] is None
    assert p["test_metrics"]["rmse"] < 0.15
    mu = a.predict(x)
    assert np.median(mu[y > 0.5]) > np.median(mu[y < 0.5]) + 0.3
    # A model trained here runs in the Estimator like the committed one.
    r = tf.simulate(30.0, seed=55)
    assert tf.Estimator(a).process(r["radial_mps2"], r["strain_ue"])


def test_explicit_surface_names_and_cross_validation(dataset):
    x, y = dataset
    names = ["snow" if v < 0.5 else "dry" for v in y]
    m = tf.train(x, y, names, max_epochs=40, folds=3, seed=1)
    assert m.surfaces == ["snow", "dry"]
    assert m.provenance["cross_validation"]["folds"] == 3
