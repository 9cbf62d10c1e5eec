#!/usr/bin/env python3
"""scipy oracle for tire-dsp's Savitzky–Golay filters.

Writes crates/tire-dsp/tests/data/savgol_oracle.json, which the Rust tests compare against:
  * savgol_coeffs(W, p, deriv=d, use="dot") for the windows of docs/method.md §3 and a few harder ones, and
    the same weights in exact rational arithmetic (scipy itself drifts at high orders),
  * savgol_filter on a seeded random walk (float) and on a seeded integer-count walk
    (ADXL372-like counts, clipped to ±2000), value and first derivative.

Run from the repo root:  .venv/bin/python scripts/savgol_oracle.py
"""
import json
import pathlib
from fractions import Fraction

import numpy as np
import scipy
from scipy.signal import savgol_coeffs, savgol_filter

SEED = 20261214
OUT = pathlib.Path(__file__).resolve().parent.parent / "crates/tire-dsp/tests/data/savgol_oracle.json"

COEFF_CASES = [(5, 2), (21, 4), (51, 2), (51, 3), (7, 0), (31, 6), (101, 8), (255, 4)]
FILTER_CASES = [(5, 2), (21, 4), (51, 2), (51, 3)]


def exact_coeffs(w: int, p: int, d: int) -> list:
    """Exact least-squares weights (rational arithmetic, then rounded once to float).

    Solves the normal equations H c = e_d, H[i][j] = sum_k k^(i+j) over k = -m..m, exactly;
    the weight of offset k is d! * sum_j c_j k^j. Needed because scipy's floating-point lstsq
    loses accuracy at high orders (about 1e-11 at (31, 6) and 7e-5 at (101, 8)).
    """
    m = w // 2
    ks = range(-m, m + 1)
    n = p + 1
    a = [[Fraction(sum(k ** (i + j) for k in ks)) for j in range(n)] + [Fraction(int(i == d))]
         for i in range(n)]
    for col in range(n):
        piv = next(r for r in range(col, n) if a[r][col] != 0)
        a[col], a[piv] = a[piv], a[col]
        for r in range(n):
            if r != col and a[r][col] != 0:
                f = a[r][col] / a[col][col]
                a[r] = [x - f * y for x, y in zip(a[r], a[col])]
    c = [a[i][n] / a[i][i] for i in range(n)]
    fact = 1 if d == 0 else d
    return [float(fact * sum(c[j] * Fraction(k) ** j for j in range(n))) for k in ks]


def main() -> None:
    rng = np.random.default_rng(SEED)
    walk = np.cumsum(rng.normal(0.0, 1.0, 2000)) * 10.0 + 300.0
    counts = np.clip(np.cumsum(rng.integers(-40, 41, 2000)) + 200, -2000, 2000).astype(np.int64)

    coeffs = []
    for w, p in COEFF_CASES:
        for d in (0, 1):
            c = savgol_coeffs(w, p, deriv=d, use="dot")
            coeffs.append({"window": w, "order": p, "deriv": d, "coeffs": c.tolist(),
                           "exact": exact_coeffs(w, p, d)})

    filters = []
    for w, p in FILTER_CASES:
        for d in (0, 1):
            filters.append({
                "window": w, "order": p, "deriv": d,
                "walk": savgol_filter(walk, w, p, deriv=d).tolist(),
                "counts": savgol_filter(counts.astype(np.float64), w, p, deriv=d).tolist(),
            })

    doc = {
        "generator": "scripts/savgol_oracle.py",
        "scipy": scipy.__version__,
        "numpy": np.__version__,
        "seed": SEED,
        "note": "coeffs in use='dot' order (oldest sample first); filter outputs are "
                "savgol_filter(mode='interp'), compare on the interior only",
        "walk": walk.tolist(),
        "counts": counts.tolist(),
        "coeffs": coeffs,
        "filters": filters,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(doc))
    print(f"wrote {OUT} ({OUT.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
