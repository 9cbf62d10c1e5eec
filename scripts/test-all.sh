#!/usr/bin/env bash
# Runs every check this project has, on a fresh machine: formatting, clippy, doc links, all
# Rust tests, then the Python package built and installed into a venv and its pytest suite
# (which uses scipy, numpy, the PyPI mcap reader and the iceoryx2 Python client as oracles).
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=${VENV:-.venv}
# Binaries land in cargo's target directory (CARGO_TARGET_DIR when set).
TARGET=${CARGO_TARGET_DIR:-target}
case "$TARGET" in /*) ;; *) TARGET="$PWD/$TARGET" ;; esac
step() { printf '\n==> %s\n' "$*"; }

step "python venv ($VENV) with the test oracles"
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --upgrade pip
"$VENV/bin/python" -m pip install --quiet \
    "maturin>=1.8,<2" pytest numpy scipy matplotlib "mcap>=1.1" "iceoryx2==0.10.0" \
    "dbus-fast>=2,<6"

step "system packages for the BLE feature (libdbus-1-dev, pkg-config, dbus-daemon)"
# bluer links libdbus-1; the BLE tests run a private dbus-daemon. Installed only when missing.
if ! pkg-config --exists dbus-1 2>/dev/null || ! command -v dbus-daemon >/dev/null; then
    if [ "$(id -u)" = 0 ]; then
        apt-get update -qq >/dev/null
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libdbus-1-dev pkg-config \
            dbus-daemon >/dev/null
    else
        echo "missing libdbus-1-dev / pkg-config / dbus-daemon and not root: install them" >&2
        exit 1
    fi
fi

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy (all targets, warnings are errors)"
cargo clippy --workspace --all-targets -- -D warnings
cargo clippy -p tire-daemon --all-targets --features ble -- -D warnings

step "cargo doc (broken intra-doc links are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet

step "no_std builds (tire-dsp, tire-nn, tire-io without their std features)"
cargo check -p tire-dsp -p tire-nn -p tire-io --no-default-features

step "cargo build (binaries the Python tests drive)"
cargo build --workspace --bins

step "cargo test --workspace"
# The Python tests below start the daemon and the `tire` tool from $TARGET/debug.
PATH="$PWD/$VENV/bin:$PATH" cargo test --workspace --no-fail-fast

step "cargo test -p tire-daemon --features ble (BLE source against a fake BlueZ)"
# The fake BlueZ runs on the venv's python3 (dbus-fast).
PATH="$PWD/$VENV/bin:$PATH" cargo test -p tire-daemon --features ble --no-fail-fast

step "pip install ./python (builds the extension with maturin)"
"$VENV/bin/python" -m pip install --quiet --force-reinstall --no-deps ./python

step "pytest python/tests"
TIRE_BIN_DIR="$TARGET/debug" TIRE_DAEMON_BIN="$TARGET/debug/tire-daemon" \
    "$VENV/bin/python" -m pytest -q python/tests
