"""Savitzky–Golay against scipy: coefficients, interior and the streaming filter."""

from fractions import Fraction

import numpy as np
import pytest
from scipy.signal import savgol_coeffs as sp_coeffs
from scipy.signal import savgol_filter

import tirefriction as tf

PAIRS = [(5, 2), (7, 3), (11, 0), (21, 4), (31, 1), (51, 2), (51, 3), (101, 2), (151, 2)]


def exact_weights(window, order):
    """Least-squares smoothing weights in exact rational arithmetic (normal equations)."""
    m = window // 2
    xs = range(-m, m + 1)
    n = order + 1
    a = [[sum(Fraction(x) ** (i + j) for x in xs) for j in range(n)] + [Fraction(int(i == k)) for k in range(n)]
         for i in range(n)]
    for c in range(n):
        pivot = a[c][c]
        a[c] = [v / pivot for v in a[c]]
        for r in range(n):
            if r != c and a[r][c] != 0:
                f = a[r][c]
                a[r] = [u - f * v for u, v in zip(a[r], a[c])]
    inv0 = [a[0][n + j] for j in range(n)]
    return np.array([float(sum(inv0[j] * Fraction(x) ** j for j in range(n))) for x in xs])


def random_walk(n=6000, seed=3):
    return np.cumsum(np.random.default_rng(seed).normal(size=n)) + 250.0


@pytest.mark.parametrize("window,order", PAIRS)
def test_coefficients_equal_scipy(window, order):
    ours = tf.savgol_coeffs(window, order)
    assert ours.dtype == np.float64 and ours.shape == (window,)
    np.testing.assert_allclose(ours, sp_coeffs(window, order), rtol=0, atol=1e-12)


@pytest.mark.parametrize("window,order", [(5, 2), (21, 4), (51, 2), (51, 3)])
@pytest.mark.parametrize("use", ["conv", "dot"])
def test_derivative_coefficients_equal_scipy(window, order, use):
    ours = tf.savgol_coeffs(window, order, deriv=1, delta=0.125, use=use)
    np.testing.assert_allclose(ours, sp_coeffs(window, order, deriv=1, delta=0.125, use=use),
                               rtol=0, atol=1e-11)


@pytest.mark.parametrize("window,order", [(51, 2), (201, 4), (255, 5), (101, 6)])
def test_coefficients_equal_exact_rational_weights(window, order):
    # At long windows and higher orders scipy's lstsq drifts (1.2e-10 at (201, 4)); the
    # exact rational solution is the better oracle there.
    w = exact_weights(window, order)
    np.testing.assert_allclose(tf.savgol_coeffs(window, order), w, rtol=0, atol=1e-14)
    x = random_walk(3000)
    np.testing.assert_allclose(tf.savgol(x, window, order), np.convolve(x, w[::-1], mode="valid"),
                               rtol=1e-11, atol=0)


def test_spec_exact_figures_of_51_2():
    c = tf.savgol_coeffs(51, 2)
    assert c[25] == pytest.approx(float(Fraction(1949, 44149)), abs=1e-15)
    assert c[0] == pytest.approx(float(Fraction(-24, 901)), abs=1e-15)
    assert c.sum() == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize("window,order", PAIRS)
def test_interior_equals_scipy(window, order):
    x = random_walk()
    m = window // 2
    ours = tf.savgol(x, window, order)
    assert ours.shape == (len(x) - window + 1,)
    ref = savgol_filter(x, window, order)[m:len(x) - m]
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=0)


def test_interior_accepts_lists_ints_and_strided_views():
    x = random_walk(400)
    np.testing.assert_array_equal(tf.savgol(x[::2]), tf.savgol(np.ascontiguousarray(x[::2])))
    ints = np.arange(100, dtype=np.int32) ** 2
    np.testing.assert_allclose(tf.savgol(list(ints), 11, 2), tf.savgol(ints.astype(float), 11, 2))
    assert tf.savgol(np.ones(10), 51, 2).shape == (0,)


@pytest.mark.parametrize("window,order", PAIRS)
def test_streaming_equals_scipy_interior_in_any_chunking(window, order):
    x = random_walk()
    ref = savgol_filter(x, window, order)[window // 2:len(x) - window // 2]
    one = tf.SavitzkyGolay(window, order)
    assert one.delay == (window - 1) // 2
    np.testing.assert_allclose(one.process(x), ref, rtol=1e-9, atol=0)

    rng = np.random.default_rng(window * 100 + order)
    chunked = tf.SavitzkyGolay(window, order)
    cuts = np.sort(rng.choice(np.arange(1, len(x)), size=40, replace=False))
    out = np.concatenate([chunked.process(c) for c in np.split(x, cuts)])
    np.testing.assert_array_equal(out, one.__class__(window, order).process(x))


def test_push_returns_none_until_the_window_is_full_then_lags_by_delay():
    sg = tf.SavitzkyGolay(51, 2)
    x = random_walk(200)
    outs = [sg.push(v) for v in x]
    assert all(o is None for o in outs[:50]) and outs[50] is not None
    ref = savgol_filter(x, 51, 2)
    # The output of push k (k >= 50) is the smoothed sample k - delay.
    for k in (50, 120, 199):
        assert outs[k] == pytest.approx(ref[k - sg.delay], rel=1e-12)
    sg.reset()
    assert sg.push(1.0) is None


def test_a_polynomial_of_the_fit_order_passes_unchanged():
    t = np.arange(300, dtype=float)
    x = 3.0 - 0.2 * t + 0.004 * t**2 - 1e-5 * t**3
    m = 25
    np.testing.assert_allclose(tf.savgol(x, 51, 3), x[m:-m], rtol=1e-10)


@pytest.mark.parametrize("window,order,kind", [(50, 2, "even_window"), (5, 5, "order_too_high"),
                                               (301, 2, "window_too_large")])
def test_invalid_configuration_raises_config_error(window, order, kind):
    for call in (lambda: tf.savgol_coeffs(window, order), lambda: tf.savgol(np.zeros(400), window, order),
                 lambda: tf.SavitzkyGolay(window, order)):
        with pytest.raises(tf.ConfigError) as e:
            call()
        assert e.value.kind == kind
        assert isinstance(e.value, tf.TireFrictionError)


@pytest.mark.parametrize("window,order", [(5, 2), (51, 2), (51, 4), (101, 2), (255, 3)])
def test_out_gives_the_fresh_result_bit_for_bit_and_returns_out(window, order):
    x = random_walk(5000)
    fresh = tf.savgol(x, window, order)
    # Reused for every call: stale contents must not leak into the result.
    out = np.full(len(x) - window + 1, np.nan)
    for _ in range(2):
        got = tf.savgol(x, window, order, out=out)
        assert got is out
        np.testing.assert_array_equal(out, fresh)
    # The exact integer path fills `out` too.
    counts = (x * 50).astype(np.int16)
    np.testing.assert_array_equal(tf.savgol(counts, window, order, out=out), tf.savgol(counts, window, order))


def test_large_fresh_outputs_equal_scipy_and_out_on_both_paths():
    # Outputs of 256 KiB and more are faulted in before the filter writes them (Linux,
    # `fresh.rs`; from 1 MiB in a mapping of their own): new mappings and reused heap blocks
    # alike must give the same values. 300 000 outputs take the mapping, 40 000 the heap.
    for n in (300_000, 40_000):
        _large_fresh_outputs_equal_scipy_and_out(n)


def _large_fresh_outputs_equal_scipy_and_out(n):
    x = random_walk(n, seed=11)
    m = 25
    ref = savgol_filter(x, 51, 2)[m:len(x) - m]
    counts = np.clip(x * 20, -32768, 32767).astype(np.int16)
    ref_counts = savgol_filter(counts.astype(np.float64), 51, 2)[m:len(x) - m]
    out = np.full(len(x) - 50, np.nan)
    for _ in range(3):
        fresh = tf.savgol(x, 51, 2)
        np.testing.assert_allclose(fresh, ref, rtol=1e-9, atol=0)
        np.testing.assert_array_equal(tf.savgol(x, 51, 2, out=out), fresh)
        exact = tf.savgol(counts, 51, 2)
        np.testing.assert_allclose(exact, ref_counts, rtol=0, atol=1e-6)
        del fresh, exact


@pytest.mark.parametrize("outputs", [131_071, 131_072, 262_144 + 1, 262_144 + 131_072, 524_288 - 1, 600_000])
def test_outputs_in_their_own_mapping_are_whole_writable_and_outlive_their_views(outputs):
    # Outputs of 1 MiB and more get a mapping of their own (huge pages, `fresh.rs`), sized by
    # how full its last 2 MiB unit is: each size here sits on one side of a rounding rule.
    x = random_walk(outputs + 50, seed=outputs)
    ref = tf.savgol(x, 51, 2, out=np.empty(outputs))
    y = tf.savgol(x, 51, 2)
    assert y.shape == (outputs,) and y.dtype == np.float64 and y.flags.writeable
    np.testing.assert_array_equal(y, ref)
    counts = np.clip(x * 20, -32768, 32767).astype(np.int16)
    np.testing.assert_array_equal(tf.savgol(counts, 51, 2), tf.savgol(counts, 51, 2, out=np.empty(outputs)))
    # A view keeps the memory alive after the array itself is gone; writes go through.
    tail = y[-1000:]
    head = y[:1000].copy()
    del y
    for _ in range(3):
        tf.savgol(x, 51, 2)  # fresh mappings made and freed around the view
    np.testing.assert_array_equal(tail, ref[-1000:])
    tail[:] = 1.5
    assert np.all(tail == 1.5)
    np.testing.assert_array_equal(head, ref[:1000])


def test_a_reused_output_mapping_holds_only_the_new_values():
    # A freed output's mapping is kept for the next output of its mapped size (`fresh.rs`),
    # holding the old values: every new output must overwrite all of them, on both paths,
    # also when the new output is shorter than the old one within the same mapped size, and
    # when a NaN sends part of the input to the FIR instead of the sliding sums.
    n = 480_000
    for i, length in enumerate([n, n, n - 3000, n, n - 1]):
        x = random_walk(length, seed=100 + i) * (1 + i)
        if i == 3:
            x[length // 2] = np.nan
        ref = tf.savgol(x, 51, 2, out=np.full(length - 50, np.nan))
        got = tf.savgol(x, 51, 2)
        assert got.shape == ref.shape
        np.testing.assert_array_equal(got, ref)
        counts = np.clip(x[np.isfinite(x)] * 20, -32768, 32767).astype(np.int16)
        np.testing.assert_array_equal(
            tf.savgol(counts, 51, 4), tf.savgol(counts, 51, 4, out=np.full(len(counts) - 50, np.nan))
        )
        del got  # its mapping goes back for the next round


def test_a_bad_out_is_refused_and_left_unwritten():
    x = random_walk(400)
    n = len(x) - 51 + 1
    for bad in (np.zeros(n + 1), np.zeros(n - 1)):
        with pytest.raises(ValueError, match="out: .*values, the output has"):
            tf.savgol(x, 51, 2, out=bad)
        assert not bad.any()
    strided = np.zeros(2 * n)[::2]
    with pytest.raises(ValueError, match="out: not C-contiguous"):
        tf.savgol(x, 51, 2, out=strided)
    frozen = np.zeros(n)
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match="out: not writable"):
        tf.savgol(x, 51, 2, out=frozen)
    with pytest.raises(TypeError):
        tf.savgol(x, 51, 2, out=np.zeros(n, dtype=np.float32))
