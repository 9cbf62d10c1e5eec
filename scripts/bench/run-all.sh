#!/usr/bin/env bash
# Regenerates every number in docs/performance.md (and nothing else writes them).
#
#   scripts/bench/run-all.sh            # all sections, about 15–35 min on a 2-core box (build included)
#
# Sections: criterion benches (benches/stages.rs, benches/chain.rs), the cross-process
# latency pair (synthetic and pipeline), the daemon under load (60 s, normal, --realtime and
# three read budgets),
# the Python comparison.
# Raw results go to $RESULTS (default $CARGO_TARGET_DIR/bench-results); collect.py turns
# them into docs/performance.md. All signals are simulated (tire-sim).
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$ROOT/target}
RESULTS=${RESULTS:-$CARGO_TARGET_DIR/bench-results}
JOBS=${JOBS:-1}
PY=${PY:-$ROOT/.venv/bin/python}
BIN=$CARGO_TARGET_DIR/release
rm -rf "$RESULTS" && mkdir -p "$RESULTS"
export CRITERION_HOME=$RESULTS/criterion

machine() { # key=value JSON of the box, at start and end
  "$PY" - "$@" <<'PYEOF'
import json, os, subprocess, sys, datetime
path, phase = sys.argv[1], sys.argv[2]
m = json.load(open(path)) if os.path.exists(path) else {}
load = open("/proc/loadavg").read().split()[:3]
if phase == "start":
    model = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
    m.update(date=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M"),
             cores=os.cpu_count(), cpu_model=model, load_start=" ".join(load),
             commit=subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
                    + (" (+uncommitted changes)" if subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True).stdout.strip() else ""),
             rustc=subprocess.run(["rustc", "--version"], capture_output=True, text=True).stdout.strip())
else:
    m["load_end"] = " ".join(load)
json.dump(m, open(path, "w"), indent=2)
PYEOF
}
machine "$RESULTS/machine.json" start

echo "== build (bench profile)" >&2
cargo build -j "$JOBS" --profile bench -p tire-friction --benches --examples
cargo build -j "$JOBS" --profile bench -p tire-daemon --bin tire-daemon

echo "== criterion" >&2
cargo bench -j "$JOBS" -p tire-friction --bench stages -- --warm-up-time 1 --measurement-time 2
cargo bench -j "$JOBS" -p tire-friction --bench chain -- --warm-up-time 1 --measurement-time 2
cargo bench -j "$JOBS" -p tire-io --features sim --bench codec -- --warm-up-time 1 --measurement-time 2 decode_stream
"$BIN/examples/chain-compare" --out "$RESULTS/chain_compare.json"
"$BIN/examples/wake-cost" --out "$RESULTS/wake_cost.json"

# Starts the subscriber, waits for its "ready", then runs the publisher.
latency_pair() { # name label publisher-args...
  local name=$1 label=$2; shift 2
  local svc="bench/latency/$name/$$"
  coproc SUB { exec "$BIN/examples/latency-subscriber" --service "$svc" --label "$label" \
      --out "$RESULTS/latency_${name}_sub.json" --idle-exit-ms 3000; }
  read -r ready <&"${SUB[0]}"
  [ "$ready" = ready ] || { echo "subscriber did not start" >&2; exit 1; }
  "$BIN/examples/latency-publisher" "$1" --service "$svc" "${@:2}" --out "$RESULTS/latency_${name}_pub.json"
  wait "$SUB_PID"
}
echo "== latency: synthetic publish -> receive" >&2
latency_pair synthetic publish_to_receive synthetic --count 10000 --interval-us 1000
echo "== latency: the same at the estimates' pace (one every 36 ms: the subscriber idle between)" >&2
latency_pair synthetic_idle publish_to_receive_idle synthetic --count 500 --interval-us 36000
echo "== latency: daemon per-wheel path at sensor pace" >&2
latency_pair pipeline last_sample_to_receive pipeline --wheels 4 --speed-kmh 50 --duration-s 30

echo "== daemon under load (60 s, then 60 s with --realtime, then 60 s each with a 5, a 10 and a 14 ms (the largest accepted) read budget, then 60 s with a 10 ms idle hold; then the read floor)" >&2
"$PY" scripts/bench/daemon_load.py --bin-dir "$BIN" --duration-s 60 --model "$ROOT/models/default.json" \
  --out "$RESULTS/daemon_load.json"
"$PY" scripts/bench/daemon_load.py --bin-dir "$BIN" --duration-s 60 --model "$ROOT/models/default.json" \
  --realtime --out "$RESULTS/daemon_load_realtime.json"
"$PY" scripts/bench/daemon_load.py --bin-dir "$BIN" --duration-s 60 --model "$ROOT/models/default.json" \
  --read-budget-ms 5 --out "$RESULTS/daemon_load_budget.json"
"$PY" scripts/bench/daemon_load.py --bin-dir "$BIN" --duration-s 60 --model "$ROOT/models/default.json" \
  --read-budget-ms 10 --out "$RESULTS/daemon_load_budget_10ms.json"
"$PY" scripts/bench/daemon_load.py --bin-dir "$BIN" --duration-s 60 --model "$ROOT/models/default.json" \
  --read-budget-ms 14 --out "$RESULTS/daemon_load_budget_14ms.json"
"$PY" scripts/bench/daemon_load.py --bin-dir "$BIN" --duration-s 60 --model "$ROOT/models/default.json" \
  --idle-hold-ms 10 --out "$RESULTS/daemon_load_idle_hold_10ms.json"
echo "== the floor: the daemon's poller and serial reads alone on the same ptys (60 s)" >&2
"$PY" scripts/bench/daemon_load.py --bin-dir "$BIN" --duration-s 60 --floor --out "$RESULTS/daemon_load_floor.json"

echo "== python comparison" >&2
# The package under test is this tree's: (re)install it into the venv first.
"$PY" -m pip install --quiet "$ROOT/python" || echo "pip install ./python failed" >&2
if "$PY" -c "import tirefriction, scipy, numpy" 2>/dev/null; then
  "$PY" scripts/bench/python_compare.py --repeats 5 --out "$RESULTS/python_compare.json"
else
  echo "tirefriction/scipy/numpy not importable with $PY: Python comparison skipped (reported as missing)" >&2
fi

machine "$RESULTS/machine.json" end
"$PY" scripts/bench/collect.py "$RESULTS" docs/performance.md
echo "results in $RESULTS; wrote docs/performance.md" >&2
