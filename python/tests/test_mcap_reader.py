"""The official PyPI `mcap` reader reads every channel of a recording made by `tire sim --out`.

The raw frame channels are decoded here from docs/protocol.md alone (struct layout and a
table-driven CRC-32C written in this file), so this is also a second, independent reader of
the frame format. All data are simulated (tire-sim).
"""
import json
import math
import os
import pathlib
import shutil
import struct
import subprocess

import pytest
from mcap.reader import make_reader

REPO = pathlib.Path(__file__).resolve().parents[2]
HEADER = struct.Struct("<BBHBBHHIBB")  # docs/protocol.md, bytes 0..15


def tire_binary() -> str:
    candidates = []
    if os.environ.get("TIRE_BIN_DIR"):
        candidates.append(pathlib.Path(os.environ["TIRE_BIN_DIR"]) / "tire")
    if os.environ.get("CARGO_TARGET_DIR"):
        candidates.append(pathlib.Path(os.environ["CARGO_TARGET_DIR"]) / "debug" / "tire")
    candidates.append(REPO / "target" / "debug" / "tire")
    for c in candidates:
        if c.is_file():
            return str(c)
    found = shutil.which("tire")
    if found:
        return found
    pytest.fail(f"`tire` binary not found (tried {candidates}); run `cargo build -p tire-cli`")


def _crc32c_table():
    table = []
    for n in range(256):
        c = n
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table.append(c)
    return table


CRC_TABLE = _crc32c_table()


def crc32c(data: bytes) -> int:
    crc = 0xFFFFFFFF
    for b in data:
        crc = CRC_TABLE[(crc ^ b) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


def test_crc32c_check_value():
    assert crc32c(b"123456789") == 0xE3069283


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    cmd = [
        tire_binary(), "sim", "--out", str(path), "--wheels", "4", "--braking",
        "--speed-kmh", "35", "--seed", "3", "--model", str(REPO / "models" / "default.json"),
    ]
    subprocess.run(cmd, check=True, cwd=REPO, capture_output=True, timeout=300)
    return path


def read_all(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        messages = [(s, c, m) for s, c, m in reader.iter_messages()]
    return summary, metadata, messages


def test_every_channel_is_read_and_has_messages(recording):
    summary, metadata, messages = read_all(recording)
    topics = sorted(c.topic for c in summary.channels.values())
    wheels = ["FL", "FR", "RL", "RR"]
    assert topics == sorted(f"/tire/{w}/{k}" for w in wheels for k in ("frames", "features", "estimate"))
    counts = summary.statistics.channel_message_counts
    by_topic = {c.topic: counts.get(cid, 0) for cid, c in summary.channels.items()}
    assert all(n > 0 for n in by_topic.values()), by_topic
    seen = {}
    for _, channel, _ in messages:
        seen[channel.topic] = seen.get(channel.topic, 0) + 1
    assert seen == by_topic
    assert "simulated" in metadata["tire_sim"]["note"]
    assert "scenario_FL" in metadata["tire_sim"]


def test_frames_decode_from_the_protocol_document(recording):
    _, _, messages = read_all(recording)
    per_wheel = {}
    for schema, channel, message in messages:
        if not channel.topic.endswith("/frames"):
            continue
        assert channel.message_encoding == "x-tire-frame-v1"
        assert schema.name == "tire_io.Frame.v1"
        data = bytes(message.data)
        (version, data_id, node_id, wheel, flags, sequence, rate, first, count, reserved) = \
            HEADER.unpack_from(data, 0)
        assert (version, data_id, reserved) == (1, 1, 0)
        assert 1 <= count <= 27 and len(data) == 16 + 8 * count + 4
        assert struct.unpack_from("<I", data, len(data) - 4)[0] == crc32c(data[:-4])
        assert rate == 8000
        assert channel.topic == f"/tire/{['FL', 'FR', 'RL', 'RR'][wheel]}/frames"
        assert message.sequence == sequence
        # log time = acquisition time of the frame's last sample on the run clock
        assert message.log_time == pytest.approx((first + count) / rate * 1e9, abs=2)
        samples = [struct.unpack_from("<hhhh", data, 16 + 8 * i) for i in range(count)]
        assert all(-2048 <= a <= 2047 for s in samples for a in s[:3])
        per_wheel.setdefault(wheel, []).append((sequence, first, count, node_id, samples))
    assert sorted(per_wheel) == [0, 1, 2, 3]
    for wheel, frames in per_wheel.items():
        # Sequence counters and sample counters prove the stream is complete.
        for (s0, f0, n0, _, _), (s1, f1, _, _, _) in zip(frames, frames[1:]):
            assert s1 == (s0 + 1) % 65536
            assert f1 == f0 + n0
        assert frames[0][0] == 0 and frames[0][1] == 0
        assert len({f[3] for f in frames}) == 1
        # Physics sanity on the radial axis (counts of 0.1 g): positive toward the axis,
        # about v^2/r off the patch at 35 km/h on a 0.30 m liner (~32 g) early in the run.
        z = sorted(s[2] for f in frames[:60] for s in f[4])
        median_g = z[len(z) // 2] * 0.1
        assert 20 < median_g < 45, median_g


def schema_props(schema_json):
    return schema_json["properties"], set(schema_json["required"])


def check_against_schema(record, schema_json):
    props, required = schema_props(schema_json)
    assert required <= set(record), (required, record)
    assert set(record) <= set(props), set(record) - set(props)
    for key, value in record.items():
        kind = props[key]["type"]
        if kind == "number":
            assert isinstance(value, (int, float)) and math.isfinite(value), (key, value)
        elif kind == "integer":
            assert isinstance(value, int), (key, value)
        elif kind == "object":
            check_against_schema(value, props[key])
        elif kind == "array":
            assert isinstance(value, list)


def test_json_channels_match_their_json_schema(recording):
    _, _, messages = read_all(recording)
    n = {"features": 0, "estimate": 0}
    mus = []
    for schema, channel, message in messages:
        kind = channel.topic.rsplit("/", 1)[1]
        if kind == "frames":
            continue
        assert channel.message_encoding == "json"
        assert schema.encoding == "jsonschema"
        schema_json = json.loads(schema.data)
        record = json.loads(message.data)
        check_against_schema(record, schema_json)
        if kind == "estimate":
            assert 0.0 <= record["mu"] <= 1.0
            assert 0.0 <= record["confidence"] <= 1.0
            mus.append((record["wheel"], record["mu"], "VALID" in record["flag_names"]))
        n[kind] += 1
    assert n["features"] == n["estimate"] > 0
    # Every wheel crosses the paper's snow patch while braking: some valid estimates should
    # be low (snow) and some high (cement). Loose bounds; the numbers are simulated.
    valid = [mu for _, mu, ok in mus if ok]
    assert min(valid) < 0.4 and max(valid) > 0.6, valid


def unpack_layout2(data, count):
    """Samples of a layout-2 frame (docs/protocol.md section 7): (radial counts, strain µε)."""
    def sign12(v):
        return v - 4096 if v >= 2048 else v
    out = []
    for i in range(count):
        b0, b1, b2 = data[16 + 3 * i: 19 + 3 * i]
        w = b0 | (b1 << 8) | (b2 << 16)
        out.append((sign12(w & 0xFFF), sign12(w >> 12)))
    return out


def frames_by_wheel(path):
    _, _, messages = read_all(path)
    per_wheel = {}
    for _, channel, message in messages:
        if channel.topic.endswith("/frames"):
            data = bytes(message.data)
            header = HEADER.unpack_from(data, 0)
            assert struct.unpack_from("<I", data, len(data) - 4)[0] == crc32c(data[:-4])
            per_wheel.setdefault(header[3], []).append((header, data))
    return per_wheel


@pytest.fixture(scope="module")
def layout_pair(tmp_path_factory):
    """The same simulated drive recorded in layout 1 and in layout 2."""
    d = tmp_path_factory.mktemp("layouts")
    paths = {}
    for layout in ("1", "2"):
        paths[layout] = d / f"layout{layout}.mcap"
        cmd = [
            tire_binary(), "sim", "--out", str(paths[layout]), "--layout", layout,
            "--speed-kmh", "30", "--seed", "5", "--duration-s", "1.0",
            "--model", str(REPO / "models" / "default.json"),
        ]
        subprocess.run(cmd, check=True, cwd=REPO, capture_output=True, timeout=300)
    return paths


def test_layout2_frames_decode_from_the_protocol_document(layout_pair):
    one = frames_by_wheel(layout_pair["1"])[0]
    two = frames_by_wheel(layout_pair["2"])[0]
    radial1, strain1, radial2, strain2 = [], [], [], []
    for (version, data_id, _, _, _, _, _, _, count, _), data in one:
        assert data_id == 1
        for x, y, z, e in (struct.unpack_from("<hhhh", data, 16 + 8 * i) for i in range(count)):
            radial1.append(z)
            strain1.append(e * 0.5)
    for i, ((version, data_id, _, _, flags, seq, _, first, count, _), data) in enumerate(two):
        assert (version, data_id) == (1, 2)
        assert len(data) == 16 + 3 * count + 4
        if i < len(two) - 1:
            assert count == 74 and len(data) + 2 == 244  # COBS byte + delimiter: one notification
        for r, e in unpack_layout2(data, count):
            radial2.append(r)
            strain2.append(float(e))
    # Same drive: the radial counts are identical; strain differs only by the rounding
    # (0.5 µε vs 1 µε steps of the same value: at most 0.25 + 0.5 µε).
    assert len(radial1) == len(radial2) > 7000
    assert radial1 == radial2
    assert max(abs(a - b) for a, b in zip(strain1, strain2)) <= 0.75
    assert max(abs(e) for e in strain2) > 300  # the strain channel is really there


def test_read_mcap_reports_the_layout_and_no_xy_for_layout2(layout_pair):
    import numpy as np
    import tirefriction as tf

    frames = tf.read_mcap(layout_pair["2"])["/tire/FL/frames"]
    assert set(frames["frame_data_id"].tolist()) == {2}
    assert np.isnan(frames["accel_mps2"][:, :2]).all()
    assert np.isfinite(frames["radial_mps2"]).all()
    assert (frames["accel_counts"][:, :2] == 0).all()
    full = tf.read_mcap(layout_pair["1"])["/tire/FL/frames"]
    assert set(full["frame_data_id"].tolist()) == {1}
    np.testing.assert_array_equal(full["radial_mps2"], frames["radial_mps2"])
    est1 = tf.read_mcap(layout_pair["1"])["/tire/FL/estimate"]["mu"]
    est2 = tf.read_mcap(layout_pair["2"])["/tire/FL/estimate"]["mu"]
    assert len(est1) == len(est2) > 3
    assert np.max(np.abs(est1 - est2)) <= 0.02
