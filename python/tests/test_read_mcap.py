"""read_mcap against the official PyPI `mcap` reader on a `tire sim --out` recording.

(test_mcap_reader.py, by the IO side, checks the recording itself against docs/protocol.md;
this file checks that `tirefriction.read_mcap` returns exactly what that reader sees.)
"""

import json
import struct

import numpy as np
import pytest
from mcap.reader import make_reader

import tirefriction as tf
from conftest import REPO

HEADER = struct.Struct("<BBHBBHHIBB")


@pytest.fixture(scope="module")
def official(sim_recording):
    frames, records, metadata = {}, {}, {}
    with open(sim_recording, "rb") as f:
        reader = make_reader(f)
        for m in reader.iter_metadata():
            metadata[m.name] = dict(m.metadata)
        for _, channel, message in reader.iter_messages():
            data = bytes(message.data)
            if channel.topic.endswith("/frames"):
                (_, _, node, wheel, flags, seq, rate, first, count, _) = HEADER.unpack_from(data, 0)
                s = [struct.unpack_from("<hhhh", data, 16 + 8 * i) for i in range(count)]
                frames.setdefault(channel.topic, []).append((seq, first, count, message.log_time, s, rate))
            else:
                records.setdefault(channel.topic, []).append((message.log_time, json.loads(data)))
    return frames, records, metadata


def test_frames_equal_the_official_reader(sim_recording, official):
    frames, _, _ = official
    ours = tf.read_mcap(sim_recording)
    assert sorted(t for t, c in ours.items() if c["kind"] == "frames") == sorted(frames)
    for topic, fs in frames.items():
        c = ours[topic]
        counts = np.array([smp[:3] for f in fs for smp in f[4]], dtype=np.int16)
        strain = np.array([smp[3] * 0.5 for f in fs for smp in f[4]])
        index = np.concatenate([np.arange(f[1], f[1] + f[2]) for f in fs])
        np.testing.assert_array_equal(c["accel_counts"], counts)
        np.testing.assert_array_equal(c["strain_ue"], strain)
        np.testing.assert_array_equal(c["sample_index"], index)
        np.testing.assert_array_equal(c["radial_mps2"], counts[:, 2] * np.float64(np.float32(0.980665)))
        np.testing.assert_array_equal(c["frame_sequence"], [f[0] for f in fs])
        np.testing.assert_array_equal(c["frame_log_time_ns"], [f[3] for f in fs])
        assert c["fs"] == fs[0][5] == 8000
        np.testing.assert_array_equal(c["time_s"], index / 8000.0)
        assert np.all(np.diff(c["sample_index"]) == 1)  # a complete stream


def test_json_channels_equal_the_official_reader(sim_recording, official):
    _, records, _ = official
    ours = tf.read_mcap(sim_recording)
    assert sorted(t for t, c in ours.items() if c["kind"] != "frames") == sorted(records)
    for topic, recs in records.items():
        c = ours[topic]
        np.testing.assert_array_equal(c["log_time_ns"], [t for t, _ in recs])
        np.testing.assert_array_equal(c["time_s"], [r["time_s"] for _, r in recs])
        if c["kind"] == "estimate":
            np.testing.assert_allclose(c["mu"], [r["mu"] for _, r in recs], rtol=1e-7)
            assert c["flag_names"] == [r["flag_names"] for _, r in recs]
            feats = [[r["features"][k] for k in ("speed_mps", "strain_peak_ue", "contact_length_m",
                                                   "accel_pp_mps2", "sigma_mps2")] for _, r in recs]
        else:
            feats = [[r[k] for k in ("speed_mps", "strain_peak_ue", "contact_length_m",
                                     "accel_pp_mps2", "sigma_mps2")] for _, r in recs]
        np.testing.assert_allclose(c["features"], feats, rtol=1e-7)


def test_metadata_equals_the_official_reader_and_reproduces_the_run(sim_recording, official):
    _, _, metadata = official
    ours = tf.read_mcap_metadata(sim_recording)
    assert ours == metadata
    assert "simulated" in ours["tire_sim"]["note"]
    # The stored scenario re-simulates the recorded wheel bit for bit (counts on the wire).
    truth = tf.simulate(scenario=ours["tire_sim"]["scenario_FL"])
    fl = tf.read_mcap(sim_recording)["/tire/FL/frames"]
    np.testing.assert_array_equal(truth["accel_counts"], fl["accel_counts"])


def test_estimator_on_recorded_frames_reproduces_the_recorded_estimates(sim_recording):
    # `tire sim` ran the same tire_nn::Estimator while recording, so the estimates must agree
    # bit for bit. (This fails if the `tire` binary and the installed wheel were built from
    # different checkouts: scripts/test-all.sh builds both from one tree.)
    ch = tf.read_mcap(sim_recording)
    fr, rec = ch["/tire/FL/frames"], ch["/tire/FL/estimate"]
    est = tf.Estimator(tf.Model.load(REPO / "models" / "default.json"), fs=fr["fs"])
    ests = est.process(fr["radial_mps2"], fr["strain_ue"], saturated=fr["saturated"],
                       sample_index=fr["sample_index"])
    assert len(ests) == len(rec["mu"]) > 3
    np.testing.assert_array_equal(np.float32([e.mu for e in ests]), np.float32(rec["mu"]))
    np.testing.assert_array_equal([e.flags for e in ests], rec["flags"])
