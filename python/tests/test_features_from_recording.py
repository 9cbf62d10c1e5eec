"""features_from_recording against the `tire dataset --recording` CSV and the simulator's truth.

A `tire sim --out` recording (simulated data, cement then fresh snow) is labelled from the
scenario its metadata carries: the simulator is re-run from it in Python to get every true pass.
"""

import csv
import json
import subprocess

import numpy as np
import pytest

import tirefriction as tf
from conftest import REPO


@pytest.fixture(scope="module")
def drive(tire_bin, tmp_path_factory):
    d = tmp_path_factory.mktemp("field")
    path = d / "drive_py.mcap"
    subprocess.run(
        [tire_bin, "sim", "--out", str(path), "--wheels", "1", "--speed-kmh", "30",
         "--duration-s", "4", "--road", "cement@0,fresh_snow@12", "--frames-only", "--seed", "4"],
        check=True, cwd=REPO, capture_output=True, timeout=600,
    )
    scenario = tf.read_mcap_metadata(path)["tire_sim"]["scenario_FL"]
    p = tf.simulate(scenario=scenario)["passes"]
    truth = [
        {"entry_s": p["entry_s"][i], "exit_s": p["exit_s"][i], "mu": p["mu"][i],
         "speed_mps": p["speed_mps"][i], "contact_length_m": p["contact_length_m"][i],
         "surface": tf.SURFACE_NAMES[p["surface_index"][i]]}
        for i in range(len(p["entry_s"]))
    ]
    labels = d / "drive_py.labels.csv"
    rows = ["wheel,start_s,end_s,surface,mu"]
    for surface in ("cement", "fresh_snow"):
        on = [p for p in truth if p["surface"] == surface]
        rows.append(f"FL,{on[0]['entry_s'] - 0.005},{on[-1]['exit_s'] + 0.005},{surface},{on[0]['mu']}")
    labels.write_text("\n".join(rows) + "\n")
    out = d / "ds.csv"
    subprocess.run(
        [tire_bin, "dataset", "--recording", str(path), "--labels", str(labels), "--out", str(out)],
        check=True, cwd=REPO, capture_output=True, timeout=600,
    )
    with open(out, newline="") as f:
        table = list(csv.DictReader(f))
    return path, labels, truth, table


def test_columns_equal_the_cli_csv(drive):
    path, labels, _, table = drive
    got = tf.features_from_recording(path, labels)
    assert len(table) >= 10
    assert len(got["mu"]) == len(table)
    # The CSV holds the shortest text that reads back to the same bits: f32 for the features
    # and mu, f64 for the times.
    for name in ("V_mps", "eps_peak_ue", "W_m", "A_pp_mps2", "sigma_mps2", "mu"):
        want = np.array([np.float32(r[name]) for r in table], dtype=np.float64)
        np.testing.assert_array_equal(got[name], want, err_msg=name)
    for name in ("entry_s", "exit_s"):
        np.testing.assert_array_equal(got[name], [float(r[name]) for r in table], err_msg=name)
    for name in ("surface", "wheel", "group", "condition"):
        assert got[name] == [r[name] for r in table], name
    assert set(got["group"]) == {"drive_py"}
    np.testing.assert_array_equal(
        got["features"], np.column_stack([got[n] for n in ("V_mps", "eps_peak_ue", "W_m", "A_pp_mps2", "sigma_mps2")])
    )
    c = got["counts"]["FL"]
    assert c["kept"] == len(table)
    assert c["passes"] == c["kept"] + c["untrusted"] + c["too_slow"] + c["unlabelled"] + c["straddling"]


def test_labels_and_features_agree_with_the_simulators_truth(drive):
    path, labels, truth, _ = drive
    got = tf.features_from_recording(path, [labels])
    v_error = []
    for i, entry in enumerate(got["entry_s"]):
        t = min(truth, key=lambda p: abs(p["entry_s"] - entry))
        assert abs(t["entry_s"] - entry) < 1e-3
        assert got["surface"][i] == t["surface"]
        assert got["mu"][i] == pytest.approx(t["mu"], abs=1e-7)
        # Features are measured by the chain, not copied from the truth. V is the circumference
        # over the entry-to-entry period, so the first pass on a surface with another contact
        # length is off by a few % (its entry edge moved); elsewhere it is within a few ‰.
        v_error.append(abs(got["V_mps"][i] / t["speed_mps"] - 1.0))
        assert got["W_m"][i] != t["contact_length_m"]
    assert max(v_error) < 0.08
    assert np.median(v_error) < 0.005
    assert {"cement", "fresh_snow"} <= set(got["surface"])


def test_a_bad_label_file_names_file_line_and_field(drive, tmp_path):
    path, *_ = drive
    bad = tmp_path / "bad.csv"
    bad.write_text("wheel,start_s,end_s,surface,mu\nFL,0,1,cement,0.7\nFL,2,3,snow,seven\n")
    with pytest.raises(ValueError, match=r"bad\.csv:3: field `mu`"):
        tf.features_from_recording(path, bad)
    with pytest.raises(tf.RecordingError, match="missing.mcap"):
        tf.features_from_recording(tmp_path / "missing.mcap", _ok(tmp_path))


def _ok(tmp_path):
    p = tmp_path / "ok.csv"
    p.write_text("wheel,start_s,end_s,surface,mu\nFL,0,1,cement,0.7\n")
    return p


def test_rows_against_a_calibration_carry_its_reference_as_the_cli_writes_it(drive, tire_bin, tmp_path):
    path, labels, _, _ = drive
    with open(REPO / "models" / "default.json") as f:
        record = json.load(f)["reference"]["default_calibration"]
    record["wheel"] = "FL"
    cal_path = tmp_path / "FL.json"
    cal_path.write_text(json.dumps(record))
    cal = tf.Calibration.load(cal_path)
    out = tmp_path / "ds_cal.csv"
    subprocess.run(
        [tire_bin, "dataset", "--recording", str(path), "--labels", str(labels),
         "--calibration", str(cal_path), "--out", str(out)],
        check=True, cwd=REPO, capture_output=True, timeout=600,
    )
    with open(out, newline="") as f:
        table = list(csv.DictReader(f))
    got = tf.features_from_recording(path, labels, calibration=cal)
    plain = tf.features_from_recording(path, labels)
    assert np.isnan(plain["ref_W_m"]).all()
    v = got["V_mps"]
    for k, name in enumerate(("ref_eps_peak_ue", "ref_W_m", "ref_A_pp_mps2", "ref_sigma_mps2")):
        want = np.array([np.float32(r[name]) for r in table], dtype=np.float64)
        np.testing.assert_array_equal(got[name], want, err_msg=name)
        # Oracle: the file's power law, scale · (V / 10 m/s)^exponent.
        c = record["features"][k]
        np.testing.assert_allclose(got[name], c["scale"] * (v / 10.0) ** c["exponent"], rtol=1e-5)
    with pytest.raises(ValueError, match="wheel FL is labelled but no --calibration is for it"):
        other = dict(record, wheel="FR")
        p = tmp_path / "FR.json"
        p.write_text(json.dumps(other))
        tf.features_from_recording(path, labels, calibration=[tf.Calibration.load(p)])
