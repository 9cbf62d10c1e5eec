"""Each Rust error kind is its own exception class; the simulator's truth and determinism."""

import json

import numpy as np
import pytest

import tirefriction as tf

CLASSES = [tf.ConfigError, tf.ModelFormatError, tf.ProtocolError, tf.RecordingError,
           tf.SimulationError, tf.TrainingError]


def test_every_error_class_derives_from_one_base_and_is_distinct():
    assert len(set(CLASSES)) == len(CLASSES)
    for c in CLASSES:
        assert issubclass(c, tf.TireFrictionError) and issubclass(c, Exception)
        assert c.__module__ == "tirefriction" and c.__doc__
        others = [o for o in CLASSES if o is not c]
        assert not any(issubclass(c, o) for o in others)


def test_simulation_errors_name_the_field():
    with pytest.raises(tf.SimulationError) as e:
        tf.simulate(20.0, road="gravel")
    assert e.value.field == "road" and "gravel" in str(e.value)
    with pytest.raises(tf.SimulationError) as e:
        tf.simulate(20.0, road=[(0.0, "cement"), (0.0, "ice")])
    assert e.value.field == "road[1]"
    with pytest.raises(tf.SimulationError) as e:
        tf.simulate(20.0, duration_s=-1.0)
    assert e.value.field is not None
    with pytest.raises(tf.SimulationError):
        tf.simulate(scenario="{not json")


def test_training_error_on_too_few_rows():
    with pytest.raises(tf.TrainingError):
        tf.train(np.ones((3, 5)), np.full(3, 0.5), folds=0)
    x = np.random.default_rng(0).uniform(1, 2, size=(40, 5))
    with pytest.raises(tf.TrainingError) as e:
        tf.train(x, np.full(40, 1.5), folds=0)
    assert e.value.row == 0


def test_recording_and_protocol_errors(tmp_path):
    not_mcap = tmp_path / "x.mcap"
    not_mcap.write_bytes(b"this is not an mcap file" * 10)
    with pytest.raises(tf.RecordingError) as e:
        tf.read_mcap(not_mcap)
    assert e.value.path == str(not_mcap)
    with pytest.raises(tf.RecordingError):
        tf.read_mcap(tmp_path / "missing.mcap")

    # A frame channel whose message is not a valid frame (bad CRC): written with the
    # official PyPI writer so that only the frame, not the container, is broken.
    from mcap.writer import Writer

    bad = tmp_path / "bad_frame.mcap"
    with open(bad, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema(name="tire_io.Frame.v1", encoding="x-tire-frame-v1", data=b"layout")
        cid = w.register_channel(topic="/tire/FL/frames", message_encoding="x-tire-frame-v1", schema_id=sid)
        frame = bytes([1, 1, 1, 0, 0, 0, 0, 0, 0x40, 0x1F, 0, 0, 0, 0, 1, 0]) + bytes(8) + b"\xde\xad\xbe\xef"
        w.add_message(channel_id=cid, log_time=1, data=frame, publish_time=1, sequence=7)
        w.finish()
    with pytest.raises(tf.ProtocolError) as e:
        tf.read_mcap(bad, strict=True)
    assert e.value.topic == "/tire/FL/frames" and e.value.sequence == 7
    assert "CRC" in str(e.value) or "crc" in str(e.value)
    # Not strict (default): the corrupt frame is counted and skipped.
    assert tf.read_mcap(bad)["/tire/FL/frames"] == {"kind": "frames", "rejected": 1}


def test_simulation_is_deterministic_and_its_scenario_reproduces_it():
    a = tf.simulate(30.0, seed=9)
    b = tf.simulate(30.0, seed=9)
    c = tf.simulate(scenario=a["scenario"])
    d = tf.simulate(30.0, seed=10)
    for k in ("radial_mps2", "strain_ue", "mu", "accel_counts"):
        np.testing.assert_array_equal(a[k], b[k])
        np.testing.assert_array_equal(a[k], c[k])
    assert not np.array_equal(a["radial_mps2"], d["radial_mps2"])
    assert json.loads(a["scenario"])["seed"] == 9


def test_simulation_truth_is_consistent():
    r = tf.simulate(20.0, seed=2)  # paper site: cement, 5 m fresh snow from 10 m, cement
    n = len(r["time_s"])
    assert all(len(r[k]) == n for k in ("radial_mps2", "strain_ue", "mu", "surface_index", "in_patch"))
    assert r["accel_counts"].shape == (n, 3) and r["accel_counts"].dtype == np.int16
    np.testing.assert_allclose(r["radial_mps2"], r["accel_counts"][:, 2] * 0.980665, rtol=1e-6)
    names = r["surface_names"]
    snow = r["surface_index"] == names.index("fresh_snow")
    assert snow.any() and not snow[0]
    assert set(np.unique(np.round(r["mu"][snow], 3))) != set(np.unique(np.round(r["mu"][~snow], 3)))
    # About 5 m of snow at 20 km/h: 0.9 s.
    assert snow.sum() / r["fs"] == pytest.approx(5.0 / (20 / 3.6), rel=0.05)
    p = r["passes"]
    assert np.all(p["exit_s"] > p["entry_s"]) and len(p["entry_s"]) >= 9
    # Off the patch the radial channel reads about v^2 / r at the liner (0.30 m).
    off = ~r["in_patch"]
    assert np.median(r["radial_mps2"][off]) == pytest.approx((20 / 3.6) ** 2 / 0.30, rel=0.2)


def test_bad_json_records_are_skipped_and_counted_or_raised_when_strict(tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "nan.mcap"
    good = {"wheel": 0, "node_id": 1, "time_s": 0.5, "speed_mps": 9.7, "strain_peak_ue": 800.0,
            "contact_length_m": 0.11, "accel_pp_mps2": 500.0, "sigma_mps2": 40.0, "flags": 0}
    bad = dict(good, time_s=0.7, sigma_mps2=1e39)  # overflows f32 to infinity
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema(name="tire_io.FeatureRecord", encoding="jsonschema", data=b"{}")
        cid = w.register_channel(topic="/tire/FL/features", message_encoding="json", schema_id=sid)
        for k, rec in enumerate([good, bad, good]):
            w.add_message(channel_id=cid, log_time=k, data=json.dumps(rec).encode(), publish_time=k)
        w.finish()
    ch = tf.read_mcap(path)["/tire/FL/features"]
    assert ch["rejected"] == 1
    assert len(ch["time_s"]) == 2 and np.all(np.isfinite(ch["features"]))
    with pytest.raises(tf.RecordingError) as e:
        tf.read_mcap(path, strict=True)
    assert e.value.topic == "/tire/FL/features"
