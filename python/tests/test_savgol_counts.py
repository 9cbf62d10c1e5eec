"""``tirefriction.savgol`` on integer sensor counts (the exact integer path) against scipy."""

import numpy as np
import pytest
from scipy.signal import savgol_filter

import tirefriction as tf
from test_savgol import exact_weights

PAIRS = [(5, 2), (11, 0), (21, 4), (31, 1), (51, 2), (51, 3), (101, 5), (201, 2), (255, 3)]


def counts(n=20000, seed=5):
    """A 12-bit-like count walk with full-scale excursions (values an ADXL372 can report)."""
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.integers(-40, 41, size=n)) % 4001 - 2000
    x[::997] = 32767  # full-scale spikes exercise the overflow bounds
    x[500::1013] = -32768
    return x.astype(np.int16)


@pytest.mark.parametrize("window,order", PAIRS)
@pytest.mark.parametrize("dtype", [np.int16, np.int32, np.int64])
def test_integer_counts_equal_scipy_interior(window, order, dtype):
    x = counts()
    m = window // 2
    ours = tf.savgol(x.astype(dtype), window, order)
    if order >= 5:
        # scipy's lstsq weights drift at high orders (1.6e-9 relative at (101, 5)); the exact
        # rational weights are the better oracle there.
        ref = np.convolve(x.astype(np.float64), exact_weights(window, order)[::-1], mode="valid")
    else:
        ref = savgol_filter(x.astype(np.float64), window, order)[m:len(x) - m]
    assert ours.dtype == np.float64 and ours.shape == ref.shape
    # Exact rational result rounded once vs scipy's float64 convolution.
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12 * 32768 * 8)


def test_integer_path_is_exact_where_float_rounds():
    # A constant full-scale signal: every SG window reproduces it exactly.
    x = np.full(1000, -32768, dtype=np.int16)
    assert np.all(tf.savgol(x, 51, 2) == -32768.0)


def test_integer_and_float_inputs_agree_and_strided_views_work():
    x = counts(5000)
    a = tf.savgol(x, 51, 2)
    b = tf.savgol(x.astype(np.float64), 51, 2)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    view = counts(10000)[::2]
    np.testing.assert_allclose(tf.savgol(view, 51, 2),
                               tf.savgol(np.ascontiguousarray(view), 51, 2), rtol=0, atol=0)


def test_wide_integers_outside_16_bits_take_the_float_path():
    x = counts(3000).astype(np.int64) * 1000  # ±3.3e7: not a 16-bit count
    m = 25
    ref = savgol_filter(x.astype(np.float64), 51, 2)[m:len(x) - m]
    np.testing.assert_allclose(tf.savgol(x, 51, 2), ref, rtol=1e-9, atol=0)


def test_short_integer_input_gives_empty_output():
    assert tf.savgol(np.zeros(10, dtype=np.int16), 51, 2).shape == (0,)
