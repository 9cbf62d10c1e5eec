"""Shared fixtures: the repository root, the `tire` binary and a `tire sim --out` recording."""

from __future__ import annotations

import os
import pathlib
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


def _build_tire() -> pathlib.Path | None:
    """Builds `tire` with cargo (a no-op when fresh); None if cargo is not installed."""
    cargo = shutil.which("cargo")
    if cargo is None:
        return None
    subprocess.run([cargo, "build", "-q", "-p", "tire-cli", "--bin", "tire"], cwd=REPO, check=True,
                   timeout=1800)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return target / "debug" / "tire"


@pytest.fixture(scope="session")
def tire_bin() -> str:
    """`tire` from TIRE_BIN_DIR (set by scripts/test-all.sh), else built here with cargo."""
    if os.environ.get("TIRE_BIN_DIR"):
        path = pathlib.Path(os.environ["TIRE_BIN_DIR"]) / "tire"
        if path.is_file():
            return str(path)
        pytest.fail(f"TIRE_BIN_DIR is set but {path} does not exist")
    built = _build_tire()
    if built is not None and built.is_file():
        return str(built)
    found = shutil.which("tire")
    if found:
        return found
    pytest.skip("no `tire` binary: TIRE_BIN_DIR unset, cargo not installed, none on PATH")


@pytest.fixture(scope="session")
def sim_recording(tire_bin, tmp_path_factory) -> pathlib.Path:
    """Two wheels braking from 35 km/h across the paper's snow patch (simulated data)."""
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    subprocess.run(
        [tire_bin, "sim", "--out", str(path), "--wheels", "2", "--braking", "--speed-kmh", "35",
         "--seed", "5", "--model", str(REPO / "models" / "default.json")],
        check=True, cwd=REPO, capture_output=True, timeout=600,
    )
    return path
