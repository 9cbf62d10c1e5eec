"""The paper's figures from a recording: ``python -m tirefriction plot RUN.mcap -o fig.png``.

One PNG with three panels, all computed by the Rust chain (``Estimator``) on the recorded
frames of one wheel:

(a) raw and smoothed radial acceleration over a few revolutions on the first surface, with
    the contact-patch entry/exit the chain found, the peak strain, A_pp and W marked (the
    paper's Fig. 5);
(b) A_pp and sigma per revolution across the surface change (Fig. 7);
(c) the μ estimate against the reference μ of the surface under the tire (Fig. 10).

The reference μ and the surface sections come from the simulator itself: ``tire sim --out``
stores each wheel's scenario as MCAP metadata, and :func:`tirefriction.simulate` re-runs it
bit for bit. Every figure says that the data are simulated.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

import tirefriction as tf

SIMULATED_NOTE = "Data are simulated (tire-sim): no public in-tire recording exists."


@dataclass
class WheelRun:
    """One wheel of a recording, run through the chain."""

    topic: str
    fs: float
    sample_index: np.ndarray
    radial_mps2: np.ndarray
    strain_ue: np.ndarray
    estimates: list
    truth: Optional[dict[str, Any]]


def load_wheel(path: str, wheel: Optional[str] = None, model: Optional[tf.Model] = None) -> WheelRun:
    """Reads one wheel's frames, runs the Estimator on them, and re-simulates the truth."""
    channels = tf.read_mcap(path)
    frames = sorted(t for t, c in channels.items() if c["kind"] == "frames")
    if not frames:
        raise tf.RecordingError(f"{path}: no /tire/W/frames channel in this recording")
    if wheel is None:
        topic = frames[0]
    else:
        topic = f"/tire/{wheel}/frames"
        if topic not in channels:
            raise tf.RecordingError(f"{path}: no channel {topic} (have {', '.join(frames)})")
    c = channels[topic]
    estimator = tf.Estimator(model, fs=c["fs"])
    estimates = estimator.process(
        c["radial_mps2"],
        c["strain_ue"],
        saturated=c["saturated"],
        sample_index=c["sample_index"],
        source_flags=c["source_flags"],
    )
    name = topic.split("/")[2]
    scenario = tf.read_mcap_metadata(path).get("tire_sim", {}).get(f"scenario_{name}")
    truth = tf.simulate(scenario=scenario) if scenario else None
    return WheelRun(topic, c["fs"], c["sample_index"], c["radial_mps2"], c["strain_ue"], estimates, truth)


def surface_spans(truth: dict[str, Any]) -> list[tuple[float, float, str]]:
    """(start_s, end_s, surface) of every stretch whose surface differs from the first one."""
    idx = truth["surface_index"]
    t = truth["time_s"]
    names = truth["surface_names"]
    change = np.flatnonzero(np.diff(idx.astype(int))) + 1
    bounds = np.concatenate([[0], change, [len(idx)]])
    spans = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        if idx[a] != idx[0]:
            spans.append((float(t[a]), float(t[b - 1]), names[int(idx[a])]))
    return spans


def _shade(ax, spans, label=True):
    for k, (a, b, name) in enumerate(spans):
        ax.axvspan(a, b, color="#9ecae1", alpha=0.35, lw=0,
                   label=f"{name.replace('_', ' ')} section" if label and k == 0 else None)


def _fig5(ax, run: WheelRun, spans):
    """Raw vs smoothed radial over three revolutions on the first surface."""
    first_change = spans[0][0] if spans else np.inf
    t0 = run.sample_index[0] / run.fs
    # Three consecutive trusted passes, well before any surface change.
    ok = [e for e in run.estimates if e.patch.trusted and e.patch.exit_s + t0 < first_change - 0.05]
    chosen = ok[1:4] if len(ok) >= 4 else ok[:3]
    if not chosen:
        ax.text(0.5, 0.5, "no trusted contact-patch pass to show", ha="center", transform=ax.transAxes)
        return
    period = chosen[0].patch.period_s or (chosen[0].patch.duration_s * 15)
    a = chosen[0].patch.entry_s - 0.35 * period
    b = chosen[-1].patch.exit_s + 0.35 * period
    time = run.sample_index / run.fs - t0
    sel = (time >= a) & (time <= b)
    m = 25  # (51 - 1) / 2: the smoothed interior sample k belongs to raw sample k + m
    smooth = tf.savgol(run.radial_mps2, 51, 2)
    t_smooth = time[m:m + len(smooth)]
    ssel = (t_smooth >= a) & (t_smooth <= b)
    ax.plot(time[sel] + t0, run.radial_mps2[sel], color="0.65", lw=0.6, label="raw radial")
    ax.plot(t_smooth[ssel] + t0, smooth[ssel], color="C0", lw=1.4, label="Savitzky–Golay (51, 2)")
    ax2 = ax.twinx()
    ax2.plot(time[sel] + t0, run.strain_ue[sel], color="C1", lw=0.8, alpha=0.8, label="strain")
    ax2.set_ylabel("strain (µε)", color="C1")
    for k, e in enumerate(chosen):
        p = e.patch
        ax.axvline(p.entry_s + t0, color="C2", ls="--", lw=1, label="entry" if k == 0 else None)
        ax.axvline(p.exit_s + t0, color="C3", ls="--", lw=1, label="exit" if k == 0 else None)
        dur = p.duration_s
        w = (time >= p.entry_s - dur) & (time <= p.exit_s + dur)
        ws = (t_smooth >= p.entry_s - dur) & (t_smooth <= p.exit_s + dur)
        i_peak = np.flatnonzero(w)[np.argmax(np.abs(run.strain_ue[w]))]
        ax2.plot(time[i_peak] + t0, run.strain_ue[i_peak], "v", color="C1", ms=7,
                 label="peak strain ε_peak" if k == 0 else None)
        hi, lo = float(smooth[ws].max()), float(smooth[ws].min())
        x = p.exit_s + 0.6 * dur + t0
        ax.annotate("", xy=(x, lo), xytext=(x, hi), arrowprops=dict(arrowstyle="<->", color="C4"))
        ax.text(x, 0.5 * (hi + lo), f" A_pp\n {hi - lo:.0f} m/s²", color="C4", fontsize=7, va="center")
        y = lo - 0.08 * (hi - lo)
        ax.annotate("", xy=(p.entry_s + t0, y), xytext=(p.exit_s + t0, y),
                    arrowprops=dict(arrowstyle="<->", color="C5"))
        w_mm = 1e3 * e.features[2]
        ax.text(0.5 * (p.entry_s + p.exit_s) + t0, y - 0.06 * (hi - lo), f"W {w_mm:.0f} mm",
                color="C5", fontsize=7, ha="center", va="top")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("radial acceleration (m/s²)")
    ax.set_title("(a) raw vs smoothed radial acceleration, contact-patch edges (cf. paper Fig. 5)")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=7,
              frameon=False)


def _fig7(ax, run: WheelRun, spans):
    """A_pp and sigma per revolution across the surface change."""
    t0 = run.sample_index[0] / run.fs
    es = run.estimates
    t = np.array([e.patch.entry_s + t0 for e in es])
    f = np.array([e.features for e in es]).reshape(-1, 5)
    trusted = np.array([e.patch.trusted for e in es], dtype=bool)
    _shade(ax, spans)
    ax.plot(t, f[:, 3], "-", color="C0", lw=1)
    ax.plot(t[trusted], f[trusted, 3], "o", color="C0", ms=5, label="A_pp (m/s²)")
    ax.plot(t[~trusted], f[~trusted, 3], "o", mfc="none", color="C0", ms=6,
            label="A_pp, pass not trusted (gap/no speed)")
    ax.set_ylabel("A_pp (m/s²)", color="C0")
    ax2 = ax.twinx()
    ax2.plot(t, f[:, 4], "-", color="C3", lw=1)
    ax2.plot(t[trusted], f[trusted, 4], "s", color="C3", ms=5, label="sigma (m/s²)")
    ax2.plot(t[~trusted], f[~trusted, 4], "s", mfc="none", color="C3", ms=6,
             label="sigma, pass not trusted")
    ax2.set_ylabel("sigma (m/s²)", color="C3")
    ax.set_xlabel("time of patch entry (s)")
    ax.set_title("(b) A_pp and sigma per revolution across the surface change (cf. paper Fig. 7)")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper right")


def _fig10(ax, run: WheelRun, spans):
    """μ estimate vs reference μ over time."""
    t0 = run.sample_index[0] / run.fs
    _shade(ax, spans)
    if run.truth is not None:
        ax.plot(run.truth["time_s"], run.truth["mu"], color="k", lw=1.5, drawstyle="steps-post",
                label="reference μ (simulator truth)")
    valid = [e for e in run.estimates if e.valid]
    flagged = [e for e in run.estimates if not e.valid]
    ax.plot([e.time_s + t0 for e in valid], [e.mu for e in valid], "o", color="C2", ms=5,
            label="μ estimate (VALID)")
    ax.plot([e.time_s + t0 for e in flagged], [e.mu for e in flagged], "x", color="C3", ms=6,
            label="μ estimate (flagged, not trusted)")
    ax.set_ylim(0, 1)
    ax.set_xlabel("time (s)  [estimate time = end of its pass window]")
    ax.set_ylabel("friction coefficient μ (–)")
    ax.set_title("(c) μ estimate vs reference μ (cf. paper Fig. 10)")
    ax.legend(fontsize=7, loc="lower left")


def plot_recording(path: str, out: str, wheel: Optional[str] = None, model: Optional[str] = None,
                   dpi: int = 120) -> str:
    """Writes the three-panel figure of ``path`` (one wheel) to ``out``; returns ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = load_wheel(path, wheel, tf.Model.load(model) if model else None)
    spans = surface_spans(run.truth) if run.truth is not None else []
    fig, axes = plt.subplots(3, 1, figsize=(11, 12), constrained_layout=True)
    _fig5(axes[0], run, spans)
    _fig7(axes[1], run, spans)
    _fig10(axes[2], run, spans)
    name = run.topic.split("/")[2]
    fig.suptitle(f"{os.path.basename(path)} — wheel {name} — SIMULATED DATA", fontsize=12)
    note = SIMULATED_NOTE
    if run.truth is None:
        note += " This recording carries no scenario metadata: no reference μ, no surface shading."
    fig.text(0.01, 0.002, note, fontsize=8, style="italic")
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
