#!/usr/bin/env python3
"""Same process, same arrays: the `tirefriction` package against what a user would write
with numpy/scipy instead.

1. ``tirefriction.savgol`` vs ``scipy.signal.savgol_filter`` (window 51, order 2) on one
   simulated minute of radial acceleration (float64: the slid window sums), and on the same
   minute's radial ADXL372 counts (int16 into tirefriction's exact integer path, the same
   counts as float64 into scipy). Then, on the 20 km/h float64 minute, every (window, order)
   of ``SWEEP``: the goal (≥ 10×, agreement ≤ 1e-9 of the output's scale) holds for all of
   them or it is reported missed where it does not.
2. ``tirefriction.Estimator.process`` (THE Rust chain) vs a straightforward numpy/scipy
   implementation of the same chain: savgol_filter, find_peaks-style contact-patch edges on
   the SG derivative, numpy features over the pass window (patch ± one patch length), and a
   numpy 5-7-1 forward pass with the committed model's weights and bounds.

Timings are thread CPU time (``time.thread_time_ns``), medians over repeats, A and B interleaved in every repeat so both see the same
machine load. All signals are simulated (tire-sim via ``tirefriction.simulate``).
Writes a JSON summary (``--out``) for ``scripts/bench/collect.py``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import scipy
from scipy.signal import find_peaks, savgol_filter

import tirefriction as tf

try:  # the package re-exports the compiled names; fall back to the extension module
    _ext = tf._tirefriction
except AttributeError:  # pragma: no cover
    _ext = tf


def _get(name):
    obj = getattr(tf, name, None)
    return obj if obj is not None else getattr(_ext, name)


savgol = _get("savgol")
Estimator = _get("Estimator")
Model = _get("Model")
simulate = _get("simulate")
_savgol_kernels = getattr(_ext, "_savgol_kernels", lambda: ["folded"])

CIRCUMFERENCE_M = 1.99
LINER_RADIUS_M = 0.30


def patchy_road(length_m: float):
    """Cement with a 10 m fresh-snow patch every 40 m (as benches/common/mod.rs)."""
    segs, start = [], 0.0
    while start < length_m + 40.0:
        segs += [(start, "cement"), (start + 30.0, "fresh_snow")]
        start += 40.0
    return segs


def _attr(obj, name):
    v = getattr(obj, name)
    return v() if callable(v) else v


def default_reference(path):
    """The net's input transform of a model file (docs/model-format.md): for a
    reference-relative model, every feature but V divided by its default calibration's
    reference `scale · (V / reference_speed)^exponent`; an absolute model's inputs are the
    features themselves."""
    doc = json.loads(Path(path).read_text())
    if doc.get("inputs") != "reference_relative":
        return lambda f: f
    cal = doc["reference"]["default_calibration"]

    def relative(f):
        v = f[:, :1]
        ref = np.concatenate(
            [c["scale"] * (v / cal["reference_speed_mps"]) ** c["exponent"] for c in cal["features"]],
            axis=1,
        )
        return np.concatenate([v, f[:, 1:] / ref], axis=1)

    return relative


def numpy_chain(radial, strain, fs, weights, fmin, fmax, inputs, window=51, order=2):
    """The chain as a numpy/scipy user would write it. Returns (entry_s, mu) per pass;
    `inputs` maps the features to the net's inputs (`default_reference`)."""
    y = savgol_filter(radial, window, order)
    slope = savgol_filter(radial, window, order, deriv=1) * fs  # m/s³
    resid = radial - y
    centripetal = float(np.median(y))  # ≈ v²/r off the patch
    v_guess = np.sqrt(max(centripetal, 3.0) * LINER_RADIUS_M)
    rev = CIRCUMFERENCE_M / v_guess * fs  # samples per revolution
    reach = int(0.3 / v_guess * fs)  # 0.3 m of rolling either side of the dip centre
    # Patch centres: the dips of the smoothed signal, one per revolution.
    centres, _ = find_peaks(-y, prominence=0.25 * centripetal, distance=max(1, int(0.6 * rev)))

    def vertex(d, i):
        if 0 < i < len(d) - 1:
            a, b, c = d[i - 1], d[i], d[i + 1]
            den = a - 2 * b + c
            if den != 0:
                return i + 0.5 * (a - c) / den
        return float(i)

    entries, exits = [], []
    for c in centres:
        lo, hi = max(1, c - reach), min(len(y) - 2, c + reach)
        if c - lo < 2 or hi - c < 2:
            continue
        e = lo + int(np.argmin(slope[lo:c]))
        x = c + int(np.argmax(slope[c:hi]))
        entries.append(vertex(-slope, e))
        exits.append(vertex(slope, x))
    entries, exits = np.array(entries), np.array(exits)
    feats, times = [], []
    for k in range(1, len(entries)):
        period_s = (entries[k] - entries[k - 1]) / fs
        v = CIRCUMFERENCE_M / period_s
        p = exits[k] - entries[k]
        a, b = int(np.floor(entries[k] - p)), int(np.ceil(exits[k] + p)) + 1
        if a < 0 or b > len(y):
            continue
        feats.append([
            v,
            np.max(np.abs(strain[a:b])),
            p / fs * v,
            np.ptp(y[a:b]),
            np.std(resid[a:b]),
        ])
        times.append(entries[k] / fs)
    if not feats:
        return np.array([]), np.array([])
    f = inputs(np.asarray(feats))
    z = np.clip((f - fmin) / (fmax - fmin), 0.0, 1.0)
    h = np.tanh(z @ weights["hidden_weights"].T + weights["hidden_biases"])
    mu = 1.0 / (1.0 + np.exp(-(h @ weights["output_weights"] + weights["output_bias"])))
    return np.asarray(times), mu


SWEEP = [(5, 2), (11, 2), (21, 2), (51, 2), (51, 4), (101, 2), (101, 4), (255, 3)]


def savgol_windows(x, repeats):
    """Float64 `savgol` against scipy at each (window, order) of SWEEP, same array."""
    n, rows = len(x), {}
    for w, p in SWEEP:
        t_tf, t_sp = [], []
        for _ in range(repeats):
            dt, y_tf = timed(savgol, x, w, p)
            t_tf.append(dt)
            dt, y_sp = timed(savgol_filter, x, w, p)
            t_sp.append(dt)
        m = w // 2
        ref = y_sp[m:n - m]
        med_tf, med_sp = statistics.median(t_tf), statistics.median(t_sp)
        rows[f"{w},{p}"] = {
            "window": w,
            "polyorder": p,
            "tirefriction_ns_per_sample": med_tf / n,
            "scipy_ns_per_sample": med_sp / n,
            "ratio_scipy_over_tirefriction": med_sp / med_tf,
            "max_rel_diff_interior": float(np.max(np.abs(y_tf - ref)) / np.max(np.abs(ref))),
        }
    return rows


def timed(fn, *args):
    """Thread CPU time of one call, ns (the box is shared: wall time would measure the
    scheduler; the Rust code runs on this thread even with the GIL released)."""
    t0 = time.thread_time_ns()
    out = fn(*args)
    return time.thread_time_ns() - t0, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="JSON summary path")
    ap.add_argument("--repeats", type=int, default=11)
    ap.add_argument("--duration-s", type=float, default=60.0)
    args = ap.parse_args()

    result = {
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "python": sys.version.split()[0],
        "tirefriction": getattr(tf, "__version__", "?"),
        "repeats": args.repeats,
        "data": "simulated (tire-sim via tirefriction.simulate), nuisance on",
        "savgol": {},
        "chain": {},
    }
    model = Model.default()
    # The same file `Model.default()` embeds (crates/tire-nn: models/default.json).
    inputs = default_reference(Path(__file__).resolve().parents[2] / "models" / "default.json")
    weights = _attr(model, "weights")
    fmin, fmax = np.asarray(_attr(model, "feature_min")), np.asarray(_attr(model, "feature_max"))

    for kmh in (20.0, 50.0):
        v = kmh / 3.6
        run = simulate(kmh, duration_s=args.duration_s, road=patchy_road(v * args.duration_s), seed=7)
        radial = np.ascontiguousarray(run["radial_mps2"], dtype=np.float64)
        strain = np.ascontiguousarray(run["strain_ue"], dtype=np.float64)
        fs = float(run["fs"])
        n = len(radial)
        key = f"{kmh:g}kmh"

        # 1. Savitzky–Golay, interior compared for agreement. Two inputs, each given to both
        #    sides: the float64 radial acceleration (floating point), and the radial ADXL372
        #    counts as int16 (tirefriction's exact integer path) — scipy gets the same counts
        #    as float64, which is what a scipy user has to pass.
        counts = np.ascontiguousarray(run["accel_counts"][:, 2], dtype=np.int16)
        counts_f64 = counts.astype(np.float64)
        t_tf, t_sp, t_tfi, t_spi, t_out = [], [], [], [], []
        # `out=`: one output buffer reused by every repeat (the fresh-array calls above pay
        # the first touch of new memory; scipy's savgol_filter has no such parameter).
        buf = np.empty(n - 50)
        for _ in range(args.repeats):
            dt, y_tf = timed(savgol, radial, 51, 2)
            t_tf.append(dt)
            dt, y_out = timed(lambda a: savgol(a, 51, 2, out=buf), radial)
            t_out.append(dt)
            dt, y_sp = timed(savgol_filter, radial, 51, 2)
            t_sp.append(dt)
            dt, yi_tf = timed(savgol, counts, 51, 2)
            t_tfi.append(dt)
            dt, yi_sp = timed(savgol_filter, counts_f64, 51, 2)
            t_spi.append(dt)
        m = 25
        agree = float(np.max(np.abs(y_tf - y_sp[m:n - m])))
        agree_i = float(np.max(np.abs(yi_tf - yi_sp[m:n - m])))
        med_tf, med_sp = statistics.median(t_tf), statistics.median(t_sp)
        med_tfi, med_spi = statistics.median(t_tfi), statistics.median(t_spi)
        med_out = statistics.median(t_out)
        assert np.array_equal(y_out, y_tf), "savgol out= differs from the fresh result"
        result["savgol"][key] = {
            "samples": n,
            "kernel": _savgol_kernels()[0],
            "tirefriction_ns_per_sample": med_tf / n,
            "scipy_ns_per_sample": med_sp / n,
            "ratio_scipy_over_tirefriction": med_sp / med_tf,
            "max_abs_diff_interior": agree,
            "max_rel_diff_interior": agree / float(np.max(np.abs(y_sp[m:n - m]))),
            "counts_tirefriction_ns_per_sample": med_tfi / n,
            "counts_scipy_ns_per_sample": med_spi / n,
            "counts_ratio_scipy_over_tirefriction": med_spi / med_tfi,
            "counts_max_abs_diff_interior": agree_i,
            "out_tirefriction_ns_per_sample": med_out / n,
            "out_ratio_scipy_over_tirefriction": med_sp / med_out,
        }

        # 1b. The other windows and orders `savgol` takes, float64, on the 20 km/h minute.
        if kmh == 20.0:
            result["savgol_windows"] = savgol_windows(radial, args.repeats)

        # 2. The whole chain.
        t_est, t_np = [], []
        est_out = np_out = None
        for _ in range(args.repeats):
            est = Estimator(model)
            dt, est_out = timed(est.process, radial, strain)
            t_est.append(dt)
            dt, np_out = timed(numpy_chain, radial, strain, fs, weights, fmin, fmax, inputs)
            t_np.append(dt)
        rust_t = np.array([_attr(e, "patch").entry_s for e in est_out])
        rust_mu = np.array([_attr(e, "mu") for e in est_out])
        np_t, np_mu = np_out
        # Sanity, not a requirement: passes matched by entry time within 2 ms.
        dmu = []
        for t, mu in zip(np_t, np_mu):
            if len(rust_t):
                i = int(np.argmin(np.abs(rust_t - t)))
                if abs(rust_t[i] - t) < 2e-3:
                    dmu.append(abs(rust_mu[i] - mu))
        med_est, med_np = statistics.median(t_est), statistics.median(t_np)
        result["chain"][key] = {
            "samples": n,
            "estimator_ns_per_sample": med_est / n,
            "numpy_ns_per_sample": med_np / n,
            "estimator_samples_per_s": n / (med_est * 1e-9),
            "ratio_numpy_over_estimator": med_np / med_est,
            "estimates_rust": len(est_out),
            "estimates_numpy": int(len(np_mu)),
            "matched_passes": len(dmu),
            "median_abs_mu_diff_matched": float(np.median(dmu)) if dmu else None,
        }
        print(f"{key}: savgol float {result['savgol'][key]['ratio_scipy_over_tirefriction']:.2f}x, "
              f"int16 counts {result['savgol'][key]['counts_ratio_scipy_over_tirefriction']:.2f}x, "
              f"chain {result['chain'][key]['ratio_numpy_over_estimator']:.2f}x", file=sys.stderr)

    text = json.dumps(result, indent=2)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
