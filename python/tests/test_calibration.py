"""tirefriction.calibrate / Calibration / Estimator(calibration=...) on simulated runs."""

import numpy as np
import pytest

import tirefriction as tf


def drive(speed_kmh, road="cement", seconds=10.0, seed=5):
    r = tf.simulate(speed_kmh, road=road, duration_s=seconds, seed=seed)
    return (r["radial_mps2"], r["strain_ue"])


@pytest.fixture(scope="module")
def cement_cal():
    # 20 s at two speeds on cement (simulated data).
    return tf.calibrate([drive(20.0), drive(40.0)])


def test_two_speeds_fit_the_exponents_and_the_repr_says_from_what(cement_cal):
    cal = cement_cal
    assert cal.exponents_fitted
    assert cal.passes >= 16
    assert "passes" in repr(cal) and "cement" in repr(cal)
    lo, hi = cal.speed_range_mps
    assert lo < 20 / 3.6 * 1.05 and hi > 40 / 3.6 * 0.95
    eps, w, app, sigma = cal.reference(10.0)
    assert 0.05 < w < 0.25 and app > 0 and sigma > 0 and eps > 0


def test_save_load_round_trip(cement_cal, tmp_path):
    p = tmp_path / "cal.json"
    cement_cal.save(p)
    back = tf.Calibration.load(p)
    assert back.to_json() == cement_cal.to_json()


def test_a_snow_drive_is_rejected_with_a_reason():
    with pytest.raises(tf.CalibrationError) as e:
        tf.calibrate([drive(20.0, road="fresh_snow"), drive(40.0, road="fresh_snow")])
    assert e.value.reason in {"contact_length", "centripetal_ratio", "exponent"}
    assert "snow" in str(e.value) or "V^" in str(e.value)


def test_too_little_driving_names_what_is_missing():
    with pytest.raises(tf.CalibrationError) as e:
        tf.calibrate([drive(20.0, seconds=3.0)])
    assert e.value.reason == "too_few_passes"
    assert "16 needed" in str(e.value)


def test_a_bad_calibration_file_names_the_field(cement_cal, tmp_path):
    p = tmp_path / "bad.json"
    p.write_text(cement_cal.to_json().replace('"reference_speed_mps": 10.0', '"reference_speed_mps": 3.0'))
    with pytest.raises(tf.CalibrationFormatError) as e:
        tf.Calibration.load(p)
    assert e.value.field == "reference_speed_mps"


def test_the_estimator_applies_the_calibration(cement_cal):
    r = tf.simulate(35.0, braking=True, seed=11)
    with_cal = tf.Estimator(calibration=cement_cal).process(r["radial_mps2"], r["strain_ue"])
    default = tf.Estimator().process(r["radial_mps2"], r["strain_ue"])
    # Same chain, same features; only the reference differs.
    assert len(with_cal) == len(default)
    assert [tuple(e.features) for e in with_cal] == [tuple(e.features) for e in default]
    assert any(e.valid for e in with_cal)
    # The new flag exists with its reserved bit, and a calibrated estimator never sets it.
    assert tf.EstimateFlag.UNCALIBRATED == 1 << 12
    assert not any("UNCALIBRATED" in e.flag_names for e in with_cal)
