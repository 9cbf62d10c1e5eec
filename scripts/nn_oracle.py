#!/usr/bin/env python3
"""numpy oracle for the tire-nn forward pass, clamping, out-of-domain flag and confidence.

Writes, under crates/tire-nn/tests/data/:
  oracle_model.json    a model file with seeded random weights and realistic bounds
                       (so the test does not change whenever models/default.json is retrained)
  oracle_vectors.json  feature vectors (inside, on and outside the bounds) with the numpy
                       results: mu, confidence, out_of_domain, clamped mask
and, with --model PATH, vectors for that model file instead (e.g. models/default.json).

The computation is float64 on the float32 values stored in the file, written straight from
docs/model-format.md, independently of the Rust code. The Rust test
(crates/tire-nn/tests/oracle.rs) must agree within 1e-6.

Usage (from the repo root):  .venv/bin/python scripts/nn_oracle.py
"""

import argparse
import json
import pathlib

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
DATA = ROOT / "crates" / "tire-nn" / "tests" / "data"
NAMES = ["V", "eps_peak", "W", "A_pp", "sigma"]
UNITS = ["m/s", "µε", "m", "m/s²", "m/s²"]


def f32(x):
    """Round to float32 and return a Python float that prints the exact float32 value."""
    return float(np.float32(x))


def fixture_model(rng):
    lo = np.array([2.5, 150.0, 0.08, 20.0, 0.3])
    hi = np.array([14.5, 900.0, 0.35, 1200.0, 25.0])
    w1 = rng.normal(0.0, 1.5, size=(7, 5))
    b1 = rng.normal(0.0, 0.5, size=7)
    w2 = rng.normal(0.0, 1.5, size=(1, 7))
    b2 = rng.normal(0.0, 0.5, size=1)
    classes = []
    for surface, mu, c in (("cement", 0.75, 0.35), ("snow", 0.23, 0.65)):
        classes.append(
            {
                "surface": surface,
                "mu": f32(mu),
                "count": 100,
                "centroid": [f32(c + d) for d in rng.normal(0, 0.05, 5)],
                "spread": [f32(s) for s in rng.uniform(0.05, 0.2, 5)],
            }
        )
    return {
        "format": "tire-friction-model",
        "format_version": 1,
        "features": [
            {"name": n, "unit": u, "min": f32(a), "max": f32(b)}
            for n, u, a, b in zip(NAMES, UNITS, lo, hi)
        ],
        "layers": [
            {
                "inputs": 5,
                "outputs": 7,
                "activation": "tanh",
                "weights": [[f32(v) for v in row] for row in w1],
                "biases": [f32(v) for v in b1],
            },
            {
                "inputs": 7,
                "outputs": 1,
                "activation": "sigmoid",
                "weights": [[f32(v) for v in row] for row in w2],
                "biases": [f32(v) for v in b2],
            },
        ],
        "confidence": {"free_distance": 3.5, "classes": classes},
        "provenance": {
            "created_utc": "1970-01-01T00:00:00Z",
            "trainer": "scripts/nn_oracle.py (random weights, not trained)",
            "simulator": "none",
            "dataset_seed": 0,
            "dataset_size": 0,
            "split": [0, 0, 0],
            "training_seed": 0,
            "optimizer": "none",
            "max_epochs": 0,
            "epochs_run": 0,
            "final_train_loss": 0.0,
            "final_validation_loss": 0.0,
            "test_metrics": {"rmse": 0.0, "r2": 0.0, "accuracy": 0.0},
            "cross_validation": None,
        },
    }


def arrays(model):
    f = lambda v: np.asarray(v, dtype=np.float32).astype(np.float64)  # noqa: E731
    lo = f([x["min"] for x in model["features"]])
    hi = f([x["max"] for x in model["features"]])
    h, o = model["layers"]
    assert h["activation"] == "tanh" and o["activation"] == "sigmoid"
    return (
        lo,
        hi,
        f(h["weights"]),
        f(h["biases"]),
        f(o["weights"])[0],
        f(o["biases"])[0],
        model["confidence"],
    )


def predict(model, x):
    """Forward pass + confidence for one raw feature vector x (float64 of float32 values)."""
    lo, hi, w1, b1, w2, b2, conf = arrays(model)
    z = (x - lo) / (hi - lo)
    mask = 0
    zc = z.copy()
    for i in range(5):
        if not (0.0 <= z[i] <= 1.0):
            zc[i] = min(max(z[i], 0.0), 1.0)
            mask |= 1 << i
    mu = 1.0 / (1.0 + np.exp(-(w2 @ np.tanh(w1 @ zc + b1) + b2)))
    mu_exact = float(mu)
    classes = sorted(conf["classes"], key=lambda c: c["mu"])
    d = min(np.max(np.abs((z - f64(c["centroid"])) / f64(c["spread"]))) for c in classes)
    excess = d - np.float32(conf["free_distance"])
    dist_score = 1.0 if excess <= 0 else np.exp(-0.5 * excess**2)
    mus = [float(np.float32(c["mu"])) for c in classes]
    # The margin is defined on the reported (float32) μ̂; near the boundary its slope is
    # 2/h ≈ 7.7 per unit μ, so using the float64 μ would turn a 1e-7 rounding into 1e-6.
    mu = float(np.float32(mu))
    if len(mus) < 2:
        margin = 1.0
    else:
        k = min(range(len(mus)), key=lambda i: (abs(mu - mus[i]), i))
        if mu >= mus[k]:
            nb = k + 1 if k + 1 < len(mus) else k - 1
        else:
            nb = k - 1 if k > 0 else k + 1
        r = abs(mu - mus[k]) / (0.5 * abs(mus[nb] - mus[k]))
        margin = max(0.0, 1.0 - r * r)
    return {
        "mu": mu_exact,
        "confidence": float(min(max(dist_score * margin, 0.0), 1.0)),
        "out_of_domain": mask != 0,
        "clamped": mask,
    }


def f64(v):
    return np.asarray(v, dtype=np.float32).astype(np.float64)


def vectors(model, rng, n):
    lo, hi = arrays(model)[:2]
    out = []
    for k in range(n):
        u = rng.uniform(0.0, 1.0, 5)
        if k % 5 == 3:  # some features outside the training range → clamped
            u = rng.uniform(-0.5, 1.5, 5)
        x = np.asarray(lo + u * (hi - lo), dtype=np.float32).astype(np.float64)
        if k % 17 == 0:  # exactly on a bound: normalises to exactly 0 or 1, not clamped
            x[k % 5] = (lo, hi)[k % 2][k % 5]
        row = {"features": [float(v) for v in x]}
        row.update(predict(model, x))
        out.append(row)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", type=pathlib.Path, help="model file to use instead of the fixture")
    ap.add_argument("--out", type=pathlib.Path, default=DATA / "oracle_vectors.json")
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--seed", type=int, default=20260314)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    if args.model:
        model = json.loads(args.model.read_text())
        model_name = str(args.model)
    else:
        model = fixture_model(rng)
        DATA.mkdir(parents=True, exist_ok=True)
        (DATA / "oracle_model.json").write_text(json.dumps(model, indent=2, ensure_ascii=False) + "\n")
        model_name = "oracle_model.json"
    doc = {
        "generator": "scripts/nn_oracle.py",
        "model": model_name,
        "seed": args.seed,
        "vectors": vectors(model, rng, args.count),
    }
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {len(doc['vectors'])} vectors to {args.out}")


if __name__ == "__main__":
    main()
