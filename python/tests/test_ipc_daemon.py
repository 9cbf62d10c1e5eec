"""The daemon binary on its built-in simulated pty node, subscribed from Python with the
official PyPI iceoryx2 client through ``tirefriction.ipc``.

The run is the paper's site at a constant 30 km/h (simulated data). Ground truth is
kinematic: the contact centre starts at 0 m and moves at v = 30/3.6 m/s, the snow lies from
10 m to 15 m (tire-sim's ``PAPER_SNOW_START_M`` / ``PAPER_SNOW_LENGTH_M``), so a pass whose
entry lies inside [10/v, 15/v] is on snow.
"""

from __future__ import annotations

import ctypes
import importlib.util
import json
import os
import pathlib
import subprocess
import sys
import time

import pytest

iox2 = pytest.importorskip("iceoryx2")

REPO = pathlib.Path(__file__).resolve().parents[2]
SPEED_MPS = 30.0 / 3.6
SNOW_START_S = 10.0 / SPEED_MPS
SNOW_END_S = 15.0 / SPEED_MPS
MARGIN_S = 0.03


def load_ipc():
    """``tirefriction.ipc`` needs no compiled module; load it from the source tree when the
    installed package (or its extension) is not importable."""
    try:
        from tirefriction import ipc  # noqa: PLC0415

        return ipc
    except ImportError:
        path = REPO / "python" / "tirefriction" / "ipc.py"
        spec = importlib.util.spec_from_file_location("tirefriction_ipc", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules["tirefriction_ipc"] = module
        spec.loader.exec_module(module)
        return module


ipc = load_ipc()


def daemon_binary() -> pathlib.Path:
    explicit = os.environ.get("TIRE_DAEMON_BIN")
    if explicit:
        return pathlib.Path(explicit)
    subprocess.run(
        ["cargo", "build", "-q", "-p", "tire-daemon"], cwd=REPO, check=True
    )
    meta = subprocess.run(
        ["cargo", "metadata", "--no-deps", "--format-version", "1"],
        cwd=REPO,
        check=True,
        capture_output=True,
        text=True,
    )
    return pathlib.Path(json.loads(meta.stdout)["target_directory"]) / "debug" / "tire-daemon"


def test_ctypes_mirror_matches_the_rust_layout():
    E = ipc.EstimatePayload
    assert E.type_name() == "tire_friction::FrictionEstimate::v1"
    assert iox2.get_type_name(E) == E.type_name()
    assert (iox2.get_type_name(ipc.DaemonStatus)) == "tire_friction::DaemonStatus::v3"
    offsets = {name: getattr(E, name).offset for name, _ in E._fields_}
    assert offsets == {
        "sensor_time_ns": 0,
        "monotonic_ns": 8,
        "sequence": 16,
        "wheel": 24,
        "flags": 28,
        "mu": 32,
        "confidence": 36,
        "speed_mps": 40,
        "strain_peak_ue": 44,
        "contact_length_m": 48,
        "accel_pp_mps2": 52,
        "sigma_mps2": 56,
        "reserved": 60,
    }
    assert ipc.WheelStatus.rejected_frames.offset == 16
    assert ipc.WheelStatus.last_mu.offset == 64
    assert ipc.WheelStatus.configured.offset == 76
    assert ipc.WheelStatus.implausible.offset == 80
    assert ipc.WheelStatus.cobs_errors.offset == 88
    assert ipc.WheelStatus.implausible_periods.offset == 176
    assert ctypes.sizeof(ipc.WheelStatus) == 184
    assert ipc.DaemonStatus.wheels.offset == 32


def test_python_subscriber_sees_cement_snow_cement_from_the_daemon(tmp_path):
    service = f"tire-pytest/{os.getpid()}/{time.monotonic_ns()}"
    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    # Subscribe first: the daemon opens the same service with the same settings.
    subscriber = ipc.subscribe(node, service)
    listener = ipc.listen(node, service)
    status_subscriber = ipc.subscribe_status(node, service + "/status")

    config = tmp_path / "daemon.toml"
    config.write_text(
        f'[model]\npath = "{REPO / "models" / "default.json"}"\n'
        f'[publish]\nservice = "{service}"\nstatus_service = "{service}/status"\n'
        '[[wheel]]\nname = "FL"\nindex = 0\n'
        'source = { kind = "sim", scenario = "paper-constant", speed_kmh = 30.0, seed = 31 }\n'
    )
    daemon = subprocess.Popen(
        [str(daemon_binary()), "--config", str(config), "--duration", "6"],
        stderr=subprocess.PIPE,
        text=True,
    )
    estimates = []
    statuses = []
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            listener.timed_wait(iox2.Duration.from_millis(200))
            estimates.extend(ipc.receive_all(subscriber))
            statuses.extend(ipc.receive_all(status_subscriber))
            if daemon.poll() is not None:
                estimates.extend(ipc.receive_all(subscriber))
                break
        _, stderr = daemon.communicate(timeout=10)
    finally:
        if daemon.poll() is None:
            daemon.terminate()
            daemon.wait(timeout=10)
    assert daemon.returncode == 0, stderr

    report = "\n".join(repr(e) for e in estimates)
    assert [e.sequence for e in estimates] == list(range(len(estimates))), report
    assert all(e.wheel == 0 for e in estimates)
    assert len(estimates) >= 8, report

    cement = [
        e for e in estimates if e.valid and e.sensor_time_s < SNOW_START_S - MARGIN_S
    ]
    assert len(cement) >= 2, report
    assert all(abs(e.mu - 0.75) <= 0.08 for e in cement), report

    snow = [
        e
        for e in estimates
        if SNOW_START_S + MARGIN_S < e.sensor_time_s < SNOW_END_S - MARGIN_S
    ]
    assert len(snow) >= 2, report
    assert snow[0].mu <= 0.4, report
    assert all(abs(e.mu - 0.23) <= 0.03 for e in snow[1:]), report

    after = [e for e in estimates if e.valid and e.sensor_time_s > SNOW_END_S + 0.1]
    assert after and all(abs(e.mu - 0.75) <= 0.08 for e in after), report

    assert statuses, "status service delivered nothing"
    last = statuses[-1]
    assert last.wheel_count == 1 and last.wheels[0].configured == 1
    assert last.wheels[0].passes == len(estimates)
    assert last.wheels[0].crc_errors == 0


def test_flag_bits_match_the_estimator_flags_of_the_extension():
    try:
        from tirefriction import EstimateFlag  # noqa: PLC0415
    except ImportError:
        pytest.skip("compiled tirefriction extension not built")
    # One spelling everywhere: the IPC mirror names every bit of the extension's flag type the
    # same way, and has only STALE (the daemon's own) beyond it.
    mirrored = {name: bit for bit, name in ipc.Flags.NAMES if bit != ipc.Flags.STALE}
    assert mirrored == {f.name: f.value for f in EstimateFlag}
