"""Damaged recordings through the Python package: always a ``RecordingError`` naming the file,
never an abort, within an address-space limit of a small multiple of the file size; what was
read before the damage comes with the exception (``.partial``). Recordings are ``tire sim
--out`` runs (simulated data), truncated, with bytes flipped, garbage inserted and record
lengths forged."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import tirefriction as tf

MAGIC = b"\x89MCAP0\r\n"


def _records(b: bytes) -> list[int]:
    """Offsets of the top-level records after the magic."""
    out, at = [], 8
    while at + 9 <= len(b):
        out.append(at)
        (n,) = struct.unpack_from("<Q", b, at + 1)
        if at + 9 + n > len(b):
            break
        at += 9 + n
    return out


def _damaged(clean: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    b = bytearray(clean)
    kind = ["truncate", "flip", "insert", "forge"][rng.integers(4)]
    if kind == "truncate":
        del b[rng.integers(len(b)):]
    elif kind == "flip":
        for at in rng.integers(len(b), size=rng.integers(1, 40)):
            b[at] ^= int(rng.integers(1, 256))
    elif kind == "insert":
        at = int(rng.integers(len(b) + 1))
        b[at:at] = rng.integers(256, size=rng.integers(1, 300), dtype=np.uint8).tobytes()
    else:
        at = int(rng.choice(_records(clean)))
        forged = [2**64 - 1, 2**63, 0x7878787878787878, int(rng.integers(2**62))][rng.integers(4)]
        b[at + 1:at + 9] = struct.pack("<Q", forged)
    return kind, bytes(b)


# Runs in a child process whose address space is capped (RLIMIT_AS) at what the interpreter
# already holds plus 32 MiB plus 4 x the largest file: an allocation sized by a forged length
# fails there instead of succeeding lazily, and an abort would show as the child's exit code.
CHILD = textwrap.dedent(
    """
    import json, resource, sys
    import numpy
    import tirefriction as tf
    warm_up, paths = sys.argv[1], sys.argv[2:]
    # Lazy imports (numpy's array API) happen here, before the limit.
    tf.read_mcap(warm_up)
    tf.read_mcap_metadata(warm_up)
    largest = max(__import__("os").path.getsize(p) for p in paths)
    with open("/proc/self/status") as f:
        vm = next(int(l.split()[1]) * 1024 for l in f if l.startswith("VmSize:"))
    limit = vm + 32 * 2**20 + 4 * largest
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    out = []
    for p in paths:
        for reader in (tf.read_mcap, tf.read_mcap_metadata):
            try:
                reader(p)
                out.append([reader.__name__, "ok", ""])
            except tf.RecordingError as e:
                out.append([reader.__name__, type(e).__name__, str(e), e.path, e.offset_bytes])
            except BaseException as e:
                out.append([reader.__name__, type(e).__name__, str(e)])
    print(json.dumps({"limit": limit, "vm": vm, "results": out}))
    """
)


def _read_in_limited_child(warm_up, paths):
    r = subprocess.run([sys.executable, "-c", CHILD, str(warm_up), *map(str, paths)],
                       capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, f"child died ({r.returncode}): {r.stderr[-2000:]}"
    return json.loads(r.stdout)


def test_the_magic_then_garbage_is_a_recording_error_not_an_abort(sim_recording, tmp_path):
    g = tmp_path / "g.mcap"
    g.write_bytes(MAGIC + b"x" * 1000)
    got = _read_in_limited_child(sim_recording, [g])
    for name, cls, msg, path, offset in got["results"]:
        assert cls == "RecordingError", (name, cls, msg)
        assert path == str(g) and str(g) in msg and "unreadable from byte" in msg
        assert offset == 17  # the magic and the forged record's opcode and length


def test_damaged_recordings_raise_recording_error_within_a_memory_limit(sim_recording, tmp_path):
    clean = sim_recording.read_bytes()
    rng = np.random.default_rng(18)
    paths, kinds = [], []
    for k in range(60):
        kind, b = _damaged(clean, rng)
        p = tmp_path / f"d{k}.mcap"
        p.write_bytes(b)
        paths.append(p)
        kinds.append(kind)
    got = _read_in_limited_child(sim_recording, paths)
    results = got["results"]
    assert len(results) == 2 * len(paths)
    errors = 0
    for i, row in enumerate(results):
        path = paths[i // 2]
        assert row[1] in ("ok", "RecordingError"), (kinds[i // 2], row)
        if row[1] == "RecordingError":
            errors += 1
            assert row[3] == str(path) and str(path) in row[2], row
    # Most damage is detected (a flip inside a message can pass: frames carry their own CRC and
    # are counted as rejected instead).
    assert errors >= len(paths) // 2, results
    print(f"address-space limit {got['limit'] - got['vm']} bytes above the interpreter's; "
          f"{errors} of {len(results)} reads raised RecordingError, the rest returned")


def test_what_was_read_before_the_damage_comes_with_the_error(sim_recording, tmp_path):
    clean = sim_recording.read_bytes()
    full = tf.read_mcap(sim_recording)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(clean[: len(clean) * 3 // 5])
    with pytest.raises(tf.RecordingError) as e:
        tf.read_mcap(cut)
    assert e.value.path == str(cut)
    assert 0 < e.value.offset_bytes <= len(clean) * 3 // 5
    partial = e.value.partial
    frames = [t for t, c in partial.items() if c["kind"] == "frames"]
    assert frames
    for t in frames:
        n = len(partial[t]["sample_index"])
        assert 0 < n <= len(full[t]["sample_index"])
        np.testing.assert_array_equal(partial[t]["sample_index"], full[t]["sample_index"][:n])
        np.testing.assert_array_equal(partial[t]["strain_ue"], full[t]["strain_ue"][:n])
    # The metadata record is written first: it survives the cut too.
    with pytest.raises(tf.RecordingError) as m:
        tf.read_mcap_metadata(cut)
    assert m.value.partial == tf.read_mcap_metadata(sim_recording)


def test_plot_of_a_damaged_recording_exits_2_with_the_error(tmp_path):
    g = tmp_path / "g.mcap"
    g.write_bytes(MAGIC + b"x" * 1000)
    r = subprocess.run([sys.executable, "-m", "tirefriction", "plot", str(g), "-o",
                        str(tmp_path / "fig.png")], capture_output=True, text=True, timeout=300,
                       env={**os.environ, "MPLBACKEND": "Agg"})
    assert r.returncode == 2, r.stderr
    assert f"error: recording {g}: unreadable from byte 17" in r.stderr
    assert "Traceback" not in r.stderr
