"""The float64 ``savgol`` kernels (scalar, AVX2, AVX-512, NEON): equal to each other bit for
bit and to scipy, on every length a block kernel can trip over and on non-finite input."""

import numpy as np
import pytest
from scipy.ndimage import convolve1d
from scipy.signal import savgol_coeffs, savgol_filter

import tirefriction as tf
from tirefriction import _tirefriction as ext
from test_savgol import exact_weights

KERNELS = ext._savgol_kernels()
VECTOR_KERNELS = [k for k in KERNELS if k != "scalar"]
# Windows of 25 and more with orders up to 3 take the sliding-moment form, of 31 and more with
# orders 4 and 5 the quartic one, the rest the FIR.
PAIRS = [(1, 0), (3, 1), (5, 2), (7, 3), (11, 0), (21, 4), (23, 3), (25, 2), (29, 4), (31, 1),
         (31, 4), (51, 2), (51, 3), (51, 4), (51, 5),
         (75, 0), (75, 1), (101, 2), (101, 4), (101, 5), (151, 2), (201, 3), (255, 3)]
# Outputs per FIR block are 32 (AVX2, NEON) and 128 (AVX-512), per sliding-moment block 512
# (quartic 128) and span 2048 (512): lengths around those multiples, and lengths with no
# output or a single one.
EXTRA = [-1, 0, 1, 2, 31, 32, 33, 63, 64, 65, 127, 128, 129, 255, 256, 257, 511, 512, 513, 1001,
         1023, 1024, 1025, 2047, 2048, 2049, 4096 + 77]


def signal(n, seed=11):
    """Zero-mean noise on a slow wave: outputs cross zero, so agreement is judged against
    the signal's scale, as rounding is."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    return 50.0 * np.sin(2 * np.pi * t / 900.0) + rng.normal(scale=3.0, size=n)


def test_the_scalar_kernel_is_always_available_and_savgol_uses_the_first_listed():
    assert KERNELS[-1] == "scalar"
    x = signal(5000)
    np.testing.assert_array_equal(tf.savgol(x, 51, 2), ext._savgol_with_kernel(x, 51, 2, KERNELS[0]))


@pytest.mark.parametrize("window,order", PAIRS)
@pytest.mark.parametrize("kernel", VECTOR_KERNELS)
def test_vector_kernels_equal_the_scalar_kernel_bit_for_bit_at_every_length(window, order, kernel):
    x = signal(window + max(EXTRA) + 1)
    for extra in EXTRA:
        n = window + extra
        if n < 0:
            continue
        a = ext._savgol_with_kernel(x[:n], window, order, kernel)
        b = ext._savgol_with_kernel(x[:n], window, order, "scalar")
        assert a.shape == (max(n - window + 1, 0),)
        np.testing.assert_array_equal(a, b, err_msg=f"n = {n}")


@pytest.mark.parametrize("window,order", PAIRS)
@pytest.mark.parametrize("kernel", KERNELS)
def test_every_kernel_equals_scipy_on_the_interior(window, order, kernel):
    x = signal(20011)
    m = window // 2
    ours = ext._savgol_with_kernel(x, window, order, kernel)
    ref = savgol_filter(x, window, order)[m:len(x) - m]
    assert ours.shape == ref.shape
    scale = np.max(np.abs(ref))
    # 1e-9 of the signal's scale; scipy's own least-squares weights limit it at high orders.
    assert np.max(np.abs(ours - ref)) <= 1e-9 * scale


@pytest.mark.parametrize("kernel", KERNELS)
def test_tiny_inputs_give_no_output_or_one(kernel):
    assert ext._savgol_with_kernel(np.zeros(0), 51, 2, kernel).shape == (0,)
    assert ext._savgol_with_kernel(np.ones(50), 51, 2, kernel).shape == (0,)
    x = signal(51)
    one = ext._savgol_with_kernel(x, 51, 2, kernel)
    assert one.shape == (1,)
    assert one[0] == pytest.approx(np.dot(savgol_coeffs(51, 2, use="dot"), x), rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("window,order", [(51, 2), (101, 2), (201, 3), (51, 4), (101, 5)])
def test_non_finite_samples_spread_exactly_as_in_scipys_convolution(kernel, window, order):
    x = signal(6000)
    x[[100, 700, 701, 5990]] = [np.nan, np.inf, -np.inf, np.inf]
    x[1500] = np.inf
    x[1520] = np.inf  # two infinities of one sign in one window
    m = window // 2
    ours = ext._savgol_with_kernel(x, window, order, kernel)
    ref = convolve1d(x, savgol_coeffs(window, order), mode="constant")[m:len(x) - m]
    for test in (np.isnan, np.isposinf, np.isneginf):
        np.testing.assert_array_equal(test(ours), test(ref))
    finite = np.isfinite(ref)
    assert finite.sum() > 4000
    np.testing.assert_allclose(ours[finite], ref[finite], rtol=0, atol=1e-9 * np.max(np.abs(ref[finite])))
    np.testing.assert_array_equal(ours, ext._savgol_with_kernel(x, window, order, "scalar"))


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("order", [2, 4])
def test_huge_samples_keep_the_sliding_moments_finite(kernel, order):
    x = signal(5000)
    x[2500] = 1e200  # kᵖ·x would overflow in the running sums; its block takes the FIR
    m = 50
    ours = ext._savgol_with_kernel(x, 101, order, kernel)
    ref = convolve1d(x, savgol_coeffs(101, order), mode="constant")[m:len(x) - m]
    assert np.all(np.isfinite(ours))
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-9 * np.max(np.abs(signal(5000))))


def test_an_unknown_kernel_is_a_config_error():
    with pytest.raises(tf.ConfigError) as e:
        ext._savgol_with_kernel(np.zeros(100), 51, 2, "sse9")
    assert e.value.kind == "kernel"


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("window,order", [(25, 2), (51, 2), (255, 3), (31, 4), (51, 4), (255, 5)])
def test_sliding_moments_round_at_the_inputs_scale_over_long_arrays(kernel, window, order):
    # A large offset under the signal (sums far above the output's variation) and a
    # sample-rate alternation the filter all but cancels (outputs far below the inputs):
    # the slid sums must stay within 1e-9 of the inputs' scale from scipy over many blocks.
    n = 200_003
    rng = np.random.default_rng(5)
    offset = 1e4 + signal(n)
    alternating = 1e3 * (-1.0) ** np.arange(n) + rng.normal(scale=1e-3, size=n)
    m = window // 2
    for x in (offset, alternating):
        ours = ext._savgol_with_kernel(x, window, order, kernel)
        if order < 4:
            ref = savgol_filter(x, window, order)[m:n - m]
        else:
            # scipy's least-squares weights drift by up to 1.4e-8 of the scale at (255, 5):
            # the exact rational weights are the oracle there.
            ref = np.convolve(x, exact_weights(window, order)[::-1], mode="valid")
        assert np.max(np.abs(ours - ref)) <= 1e-9 * np.max(np.abs(x))
