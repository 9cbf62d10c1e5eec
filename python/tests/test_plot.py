"""`python -m tirefriction plot RUN.mcap -o fig.png` writes a real picture."""

import subprocess
import sys

import numpy as np
import pytest


def test_plot_command_writes_a_non_blank_png(sim_recording, tmp_path):
    out = tmp_path / "fig.png"
    r = subprocess.run([sys.executable, "-m", "tirefriction", "plot", str(sim_recording), "-o", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image as mpimg

    img = mpimg.imread(out)
    assert img.ndim == 3 and img.shape[0] > 800 and img.shape[1] > 800
    rgb = img[..., :3]
    assert rgb.var() > 1e-3
    colours = np.unique((rgb.reshape(-1, 3) * 255).astype(np.uint8), axis=0)
    assert len(colours) > 50  # lines, markers, shading and text, not a flat canvas
    # Snow shading (light blue, #9ecae1 at alpha 0.35 over white) covers a visible area.
    shade = np.all(np.abs(rgb - np.array([0.86, 0.93, 0.96])) < 0.04, axis=-1)
    assert shade.mean() > 0.005


def test_plot_library_call_and_wheel_choice(sim_recording, tmp_path):
    from tirefriction.plot import load_wheel, plot_recording, surface_spans

    run = load_wheel(str(sim_recording), "FR")
    assert run.topic == "/tire/FR/frames" and run.truth is not None
    spans = surface_spans(run.truth)
    assert [s[2] for s in spans] == ["fresh_snow"]
    out = plot_recording(str(sim_recording), str(tmp_path / "fr.png"), wheel="FR")
    assert (tmp_path / "fr.png").stat().st_size > 10_000 and out.endswith("fr.png")


def test_plot_command_fails_cleanly_on_a_bad_file(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"nope")
    r = subprocess.run([sys.executable, "-m", "tirefriction", "plot", str(bad), "-o", str(tmp_path / "x.png")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "error:" in r.stderr and str(bad) in r.stderr
