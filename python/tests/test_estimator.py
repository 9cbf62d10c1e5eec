"""The per-wheel chain: streaming invariance, agreement of the entry points, simulator truth."""

import numpy as np
import pytest

import tirefriction as tf


@pytest.fixture(scope="module")
def braking_run():
    # The paper's braking test from 35 km/h across 5 m of fresh snow (simulated data).
    return tf.simulate(35.0, braking=True, seed=11)


def as_tuple(e):
    return (e.time_s, e.mu, e.confidence, e.flags, tuple(e.features), e.patch.entry_s, e.patch.exit_s)


def test_chunked_process_equals_one_call(braking_run):
    r = braking_run
    whole = tf.Estimator().process(r["radial_mps2"], r["strain_ue"])
    assert len(whole) >= 5
    rng = np.random.default_rng(7)
    n = len(r["radial_mps2"])
    cuts = np.sort(rng.choice(np.arange(1, n), size=300, replace=False))
    est = tf.Estimator()
    chunked = []
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, n]):
        chunked += est.process(r["radial_mps2"][a:b], r["strain_ue"][a:b])
    assert [as_tuple(e) for e in chunked] == [as_tuple(e) for e in whole]
    assert est.samples_seen == n
    # One sample at a time too (first 2 s, to keep the test quick).
    k = 16000
    est1 = tf.Estimator()
    single = [e for i in range(k) for e in est1.process(r["radial_mps2"][i:i + 1], r["strain_ue"][i:i + 1])]
    ref = tf.Estimator().process(r["radial_mps2"][:k], r["strain_ue"][:k])
    assert [as_tuple(e) for e in single] == [as_tuple(e) for e in ref]


def test_the_block_path_equals_the_sample_by_sample_path(braking_run):
    # Two float arrays take the block path (values read straight into the chain's blocks);
    # a sample_index array takes the path that pushes one sample at a time. Same estimates.
    r = braking_run
    n = len(r["radial_mps2"])
    block = tf.Estimator().process(r["radial_mps2"], r["strain_ue"])
    single = tf.Estimator().process(r["radial_mps2"], r["strain_ue"], sample_index=np.arange(n))
    assert len(block) >= 5
    assert [as_tuple(e) for e in block] == [as_tuple(e) for e in single]


def test_estimates_follow_the_surface_truth(braking_run):
    r = braking_run
    ests = tf.Estimator().process(r["radial_mps2"], r["strain_ue"], saturated=r["saturated"])
    truth_mu = []
    for e in ests:
        k = int(round(0.5 * (e.patch.entry_s + e.patch.exit_s) * r["fs"]))
        truth_mu.append(r["mu"][k])
    valid = [(e.mu, t) for e, t in zip(ests, truth_mu) if e.valid]
    cement = [mu for mu, t in valid if t > 0.5]
    snow = [mu for mu, t in valid if t < 0.5]
    assert cement and snow, (cement, snow)
    assert np.median(cement) > 0.6 and np.median(snow) < 0.4
    assert not ests[0].valid and "NO_PERIOD" in ests[0].flag_names  # first pass: no speed yet


def test_extract_features_equals_the_estimators_features(braking_run):
    r = braking_run
    f = tf.extract_features(r["radial_mps2"], r["strain_ue"])
    ests = tf.Estimator().process(r["radial_mps2"], r["strain_ue"])
    trusted = np.array([e.features for e in ests if e.patch.trusted])
    assert f.shape == trusted.shape and f.shape[1] == len(tf.FEATURE_NAMES)
    np.testing.assert_array_equal(f, trusted)
    everything = tf.extract_features(r["radial_mps2"], r["strain_ue"], trusted_only=False)
    assert len(everything) == len(ests)


def test_contact_patches_match_simulator_truth():
    r = tf.simulate(20.0, road="cement", duration_s=4.0, seed=4, nuisance=False)
    patches = tf.detect_contact_patches(r["radial_mps2"], fs=r["fs"])
    entry, exit_ = r["passes"]["entry_s"], r["passes"]["exit_s"]
    assert len(patches) >= len(entry) - 2  # the last pass or two are cut by the end of the run
    errs = []
    for p in patches:
        k = np.argmin(np.abs(entry - p.entry_s))
        errs += [p.entry_s - entry[k], p.exit_s - exit_[k]]
    # tire-dsp's contract against simulator truth (docs/method.md §4): median |error| <= 1 sample,
    # every error <= 3 samples (the 99th percentile bound, on this short run).
    dt = 1.0 / r["fs"]
    assert np.median(np.abs(errs)) <= dt, np.median(np.abs(errs))
    assert np.max(np.abs(errs)) <= 3 * dt, np.max(np.abs(errs))
    periods = [p.period_s for p in patches if p.period_s is not None]
    assert np.median(periods) == pytest.approx(1.99 / (20 / 3.6), rel=0.02)


def test_external_speed_sets_v(braking_run):
    r = braking_run
    f = tf.extract_features(r["radial_mps2"], r["strain_ue"], speed_mps=r["speed_mps"])
    assert len(f) > 0
    assert np.all(f[:, 0] > 0) and np.all(f[:, 0] <= r["speed_mps"].max() + 1e-4)
    g = tf.extract_features(r["radial_mps2"], r["strain_ue"], speed_mps=9.0)
    np.testing.assert_allclose(g[:, 0], 9.0, rtol=1e-6)


def test_a_gap_in_sample_index_invalidates_only_the_revolution_it_touches(braking_run):
    r = braking_run
    n = len(r["radial_mps2"])
    idx = np.arange(n, dtype=np.int64)
    ref = tf.Estimator().process(r["radial_mps2"], r["strain_ue"], sample_index=idx)
    # Drop 400 samples in the middle of the run.
    keep = np.ones(n, bool)
    lost = slice(n // 3, n // 3 + 400)
    keep[lost] = False
    est = tf.Estimator()
    got = est.process(r["radial_mps2"][keep], r["strain_ue"][keep], sample_index=idx[keep])
    assert est.samples_seen == n  # time advanced over the gap
    t_gap = (n // 3) / r["fs"]
    after = [e for e in got if e.time_s > t_gap]
    assert after and not after[0].valid
    assert {"GAP", "NO_PERIOD"} & set(after[0].flag_names)
    # Estimates whose pass ended well before the gap are untouched.
    before_ref = [as_tuple(e) for e in ref if e.time_s < t_gap - 0.05]
    before_got = [as_tuple(e) for e in got if e.time_s < t_gap - 0.05]
    assert before_got == before_ref
    # Duplicated samples are skipped.
    dup = np.r_[idx[:1000], idx[900:]]
    est2 = tf.Estimator()
    got2 = est2.process(r["radial_mps2"][dup], r["strain_ue"][dup], sample_index=dup)
    assert [as_tuple(e) for e in got2] == [as_tuple(e) for e in ref]


def test_flags_are_exposed_as_intflag(braking_run):
    r = braking_run
    ests = tf.Estimator().process(r["radial_mps2"], r["strain_ue"])
    for e in ests:
        flag = tf.EstimateFlag(e.flags)
        assert bool(flag & tf.EstimateFlag.VALID) == e.valid
        assert sorted(f.name for f in tf.EstimateFlag if f in flag) == sorted(e.flag_names)


def test_bad_estimator_configuration_raises_config_error():
    with pytest.raises(tf.ConfigError) as e:
        tf.Estimator(fs=0.0)
    assert e.value.kind == "sample_rate"
    with pytest.raises(tf.ConfigError):
        tf.Estimator(circumference_m=-1.0)
    with pytest.raises(ValueError):
        tf.Estimator().process(np.zeros(10), np.zeros(9))


@pytest.mark.parametrize(
    "frame_flag, expected",
    [(0x10, "SENSOR_FAULT"), (0x08, "SENSOR_FAULT"), (0x01, "SATURATED"), (0x02, "CLIPPED")],
)
def test_a_source_flag_in_a_pass_flags_it_and_the_next_never_valid(frame_flag, expected):
    # Constant 40 km/h on cement (simulated); the frame flags byte of docs/protocol.md §2 on
    # 27 samples (one frame) inside one contact patch.
    r = tf.simulate(40.0, seed=5)
    clean = tf.Estimator().process(r["radial_mps2"], r["strain_ue"])
    k = len(clean) // 2
    assert all(e.valid for e in clean[k - 1 : k + 3])
    mid = int(0.5 * (clean[k].patch.entry_s + clean[k].patch.exit_s) * r["fs"])
    flags = np.zeros(len(r["radial_mps2"]), np.uint8)
    flags[mid : mid + 27] = frame_flag
    got = tf.Estimator().process(r["radial_mps2"], r["strain_ue"], source_flags=flags)
    assert len(got) == len(clean)
    for i, (g, c) in enumerate(zip(got, clean)):
        if i in (k, k + 1):
            assert not g.valid and expected in g.flag_names, (i, g.flag_names)
        else:
            assert g.flags == c.flags, (i, g.flag_names, c.flag_names)
    with pytest.raises(ValueError):
        tf.Estimator().process(r["radial_mps2"], r["strain_ue"], source_flags=flags[:10])
