//! Savitzky–Golay smoothing, contact-patch edges and the five features (tire-dsp).

use std::borrow::Cow;

use numpy::ndarray::Array2;
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1, PyArrayMethods,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use tire_dsp::{
    ChainConfig, DEFAULT_MAX_WINDOW, FEATURE_COUNT, FeatureChain, PassFlags, Sample, SavGol,
    SavGolCoeffs, SlidingSavGolCoeffs,
};

use crate::errors;
use crate::fir::{Kernel, SymmetricFir};
use crate::fresh::{Mapping, Output};

/// Float64 coefficients with the crate's default capacity (windows up to 255 samples).
pub type Coeffs = SavGolCoeffs<f64, DEFAULT_MAX_WINDOW>;

/// An array-like of float64 accepted from Python (lists, any numeric dtype, any strides).
pub type ArrayIn<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;

/// The samples of `a` as one contiguous slice (borrowed when the array already is one).
pub fn contiguous<'a>(a: &'a ArrayIn<'_>) -> Cow<'a, [f64]> {
    match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    }
}

fn coeffs(window_length: usize, polyorder: usize) -> PyResult<Coeffs> {
    Coeffs::new(window_length, polyorder).map_err(errors::config)
}

/// Builds and validates a chain configuration from the Python keyword arguments.
pub fn chain_config(
    fs: f64,
    circumference_m: Option<f64>,
    window_length: usize,
    polyorder: usize,
) -> PyResult<ChainConfig> {
    let defaults = ChainConfig::default();
    let config = ChainConfig {
        sample_rate_hz: fs as f32,
        smoothing_window: window_length,
        smoothing_order: polyorder,
        circumference_m: circumference_m.map_or(defaults.circumference_m, |c| c as f32),
        ..defaults
    };
    config.validate().map_err(errors::config)?;
    Ok(config)
}

/// Checks that two channels have the same length.
pub fn same_length(a: usize, b: usize, what: &str) -> PyResult<()> {
    if a != b {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "{what}: radial has {a} samples but strain has {b}"
        )));
    }
    Ok(())
}

/// Savitzky–Golay filter coefficients, equal to ``scipy.signal.savgol_coeffs``.
///
/// Args:
///     window_length: odd window, samples (at most 255).
///     polyorder: polynomial order, ``< window_length``.
///     deriv: 0 for the smoothed value, 1 for the first derivative from the same fit.
///     delta: sample spacing for ``deriv=1`` (the slope is divided by it).
///     use: ``"conv"`` (scipy's default, for ``numpy.convolve``) or ``"dot"`` (oldest
///         sample first, for a dot product with the window).
///
/// Returns:
///     float64 array of ``window_length`` coefficients.
///
/// Raises:
///     ConfigError: even window, order too high, window above 255, or bad ``deriv``/``use``.
#[pyfunction]
#[pyo3(signature = (window_length, polyorder, deriv = 0, delta = 1.0, r#use = "conv"))]
fn savgol_coeffs<'py>(
    py: Python<'py>,
    window_length: usize,
    polyorder: usize,
    deriv: usize,
    delta: f64,
    r#use: &str,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let c = coeffs(window_length, polyorder)?;
    let mut h: Vec<f64> = match deriv {
        0 => c.smoothing().to_vec(),
        1 => c.slope().iter().map(|w| w / delta).collect(),
        _ => {
            return Err(errors::config_msg(
                "deriv",
                format!("deriv must be 0 or 1, got {deriv}"),
            ));
        }
    };
    match r#use {
        "dot" => {}
        // Convolution flips the kernel; the smoothing weights are symmetric, the slope
        // weights antisymmetric.
        "conv" => h.reverse(),
        other => {
            return Err(errors::config_msg(
                "use",
                format!("use must be \"conv\" or \"dot\", got {other:?}"),
            ));
        }
    }
    Ok(PyArray1::from_vec(py, h))
}

/// Savitzky–Golay smoothing of ``x``, interior only.
///
/// ``y[i]`` is the smoothed value at ``x[i + (window_length - 1) // 2]``; the output has
/// ``len(x) - window_length + 1`` samples (none if ``x`` is shorter than the window) and
/// equals ``scipy.signal.savgol_filter(x, window_length, polyorder)[m:-m]``. No edge
/// handling is invented: the streaming filter has none either.
///
/// Integer arrays (``int16``, or ``int32``/``int64`` whose values fit in 16 bits — sensor
/// counts) take the exact integer path: sliding window moments, O(1) per sample whatever the
/// window, the exact rational result rounded once to float64 (counts units). Any other input
/// is converted to float64 and filtered in floating point: for orders up to 3 and windows of
/// 25 or more by the window's sums slid one sample at a time (a cost independent of the
/// window, within about 1e-11 of the signal's scale of the direct dot product), for orders 4
/// and 5 and windows of 31 or more likewise with five sums in shorter blocks (a cost that
/// grows slowly with the window), otherwise by the direct form folded at the window centre;
/// with the fastest kernel this CPU has (AVX-512, AVX2 + FMA, NEON or scalar; all give the
/// same bits). It runs on the calling thread with the GIL released, so several arrays can be
/// filtered from several Python threads at once.
///
/// ``out``: a C-contiguous, writable float64 array of exactly the output's length to write
/// into and return instead of a new array, as numpy's ``out=``. Filtering many arrays of one
/// length into one buffer skips what fresh memory costs on first touch: the kernel maps its
/// pages when they are first written, which at W = 51 can take longer than the filter. (On
/// Linux a new output of 1 MiB or more gets a mapping of its own, advised as transparent huge
/// pages and mapped in one call, ``MADV_POPULATE_WRITE``, before the filter writes it; its
/// ``base`` is the mapping's owner. When the array and its views are gone the mapping is kept
/// for the next output of its size, as an allocator keeps a freed block (at most four
/// mappings, 64 MiB in all), so a loop of calls maps memory once. A new output of 256 KiB or
/// more on the heap that is not yet resident is mapped in one call too.)
///
/// Raises:
///     ConfigError: invalid window/order.
///     ValueError: ``out`` of the wrong length, not C-contiguous, or not writable.
///     TypeError: ``out`` not a float64 array.
#[pyfunction]
#[pyo3(signature = (x, window_length = 51, polyorder = 2, *, out = None))]
fn savgol<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    window_length: usize,
    polyorder: usize,
    out: Option<Bound<'py, PyArray1<f64>>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    match out {
        None => savgol_new(py, x, window_length, polyorder),
        Some(out) => {
            savgol_into(py, x, window_length, polyorder, &out)?;
            Ok(out)
        }
    }
}

/// `savgol` into a fresh array.
fn savgol_new<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    window_length: usize,
    polyorder: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let c = coeffs(window_length, polyorder)?;
    if let Some(y) = savgol_exact(py, x, window_length, polyorder) {
        return y.into_pyarray(py);
    }
    // Float input (or an order/window outside the integer path): floating point.
    let x: ArrayIn<'py> = x.extract()?;
    savgol_float(py, &x, &c, Kernel::best())
}

/// The exact integer path of `savgol` when `x` holds 16-bit counts and the window and order
/// allow it (an int16 array is read in place when contiguous); `None` otherwise.
fn savgol_exact(
    py: Python<'_>,
    x: &Bound<'_, PyAny>,
    window_length: usize,
    polyorder: usize,
) -> Option<Output> {
    if let Ok(a) = x.cast::<PyArray1<i16>>() {
        let r = a.readonly();
        let copied: Vec<i16>;
        let counts = match r.as_slice() {
            Ok(s) => s,
            Err(_) => {
                copied = r.as_array().iter().copied().collect();
                &copied
            }
        };
        py.detach(|| savgol_counts(counts, window_length, polyorder))
    } else {
        let counts = wide_counts(x)?;
        py.detach(|| savgol_counts(&counts, window_length, polyorder))
    }
}

/// `savgol` into the caller's `out` (checked: float64 by its type, then C-contiguous,
/// writable, and of the output's length); the same values as [`savgol_new`], bit for bit.
fn savgol_into<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    window_length: usize,
    polyorder: usize,
    out: &Bound<'py, PyArray1<f64>>,
) -> PyResult<()> {
    let bad_out = |why: String| pyo3::exceptions::PyValueError::new_err(format!("out: {why}"));
    let wrong_length = |n: usize| bad_out(format!("{} values, the output has {n}", out.len()));
    let c = coeffs(window_length, polyorder)?;
    if !out.is_c_contiguous() {
        return Err(bad_out("not C-contiguous".to_owned()));
    }
    // The input is taken (and borrowed) before `out` is borrowed for writing.
    enum Filtered<'py> {
        Exact(Output),
        Float(ArrayIn<'py>),
    }
    let input = match savgol_exact(py, x, window_length, polyorder) {
        Some(y) => Filtered::Exact(y),
        None => Filtered::Float(x.extract()?),
    };
    let mut guard = out
        .try_readwrite()
        .map_err(|e| bad_out(format!("not writable ({e})")))?;
    let slot = guard
        .as_slice_mut()
        .map_err(|_| bad_out("not C-contiguous".to_owned()))?;
    match input {
        Filtered::Exact(y) if slot.len() != y.as_slice().len() => {
            Err(wrong_length(y.as_slice().len()))
        }
        Filtered::Exact(y) => {
            slot.copy_from_slice(y.as_slice());
            Ok(())
        }
        Filtered::Float(x) => {
            let x = contiguous(&x);
            let fir = SymmetricFir::savgol(c.smoothing(), c.order());
            let kernel = Kernel::best();
            py.detach(|| fir.apply_into(kernel, &x, slot))
                .map_err(wrong_length)
        }
    }
}

/// The float64 path of `savgol` with one kernel, the GIL released.
fn savgol_float<'py>(
    py: Python<'py>,
    x: &ArrayIn<'py>,
    c: &Coeffs,
    kernel: Kernel,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let x = contiguous(x);
    let fir = SymmetricFir::savgol(c.smoothing(), c.order());
    let y = py.detach(|| {
        let n = fir.outputs(x.len());
        if let Some(mut m) = Mapping::new(n)
            && fir.apply_into(kernel, &x, m.as_mut_slice()).is_ok()
        {
            return Output::Mapped(m);
        }
        // Heap memory left uninitialised until the filter writes it.
        let mut y = Vec::new();
        crate::fresh::populate_spare(&mut y, n);
        fir.apply(kernel, &x, &mut y);
        Output::Heap(y)
    });
    y.into_pyarray(py)
}

/// Names of the float64 `savgol` kernels this CPU can run, fastest first (the first is the
/// one `savgol` uses). For tests and benchmarks.
#[pyfunction]
fn _savgol_kernels() -> Vec<&'static str> {
    Kernel::ALL
        .into_iter()
        .filter(|k| k.available())
        .map(Kernel::name)
        .collect()
}

/// `savgol` on float64 with a named kernel (one of `_savgol_kernels()`); every kernel gives
/// the same bits. For tests and benchmarks.
#[pyfunction]
#[pyo3(signature = (x, window_length, polyorder, kernel))]
fn _savgol_with_kernel<'py>(
    py: Python<'py>,
    x: ArrayIn<'py>,
    window_length: usize,
    polyorder: usize,
    kernel: &str,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let c = coeffs(window_length, polyorder)?;
    let k = Kernel::ALL
        .into_iter()
        .find(|k| k.available() && k.name() == kernel)
        .ok_or_else(|| {
            errors::config_msg(
                "kernel",
                format!("kernel {kernel:?} is not one of {:?}", _savgol_kernels()),
            )
        })?;
    savgol_float(py, &x, &c, k)
}

/// An `int32`/`int64` array narrowed to 16-bit counts, or `None` for any other input or a
/// value outside the `i16` range (then the float path takes it).
fn wide_counts(x: &Bound<'_, PyAny>) -> Option<Vec<i16>> {
    fn narrow<T: numpy::Element + Copy + TryInto<i16>>(
        a: &Bound<'_, PyArray1<T>>,
    ) -> Option<Vec<i16>> {
        let r = a.readonly();
        r.as_array().iter().map(|&v| v.try_into().ok()).collect()
    }
    if let Ok(a) = x.cast::<PyArray1<i32>>() {
        narrow(a)
    } else if let Ok(a) = x.cast::<PyArray1<i64>>() {
        narrow(a)
    } else {
        None
    }
}

/// The exact integer path for `savgol`; `None` when (window, order) is outside it.
fn savgol_counts(x: &[i16], window: usize, order: usize) -> Option<Output> {
    fn run<const P: usize>(x: &[i16], window: usize) -> Option<Output> {
        let c = SlidingSavGolCoeffs::<P>::new(window).ok()?;
        // Resident before the filter writes it (every value: `value_valid` writes one per
        // window). Zero from the kernel or the allocator, so nothing is written twice, or a
        // reused mapping's earlier values.
        let mut y = Output::new((x.len() + 1).saturating_sub(window));
        c.value_valid(x, 1.0, y.as_mut_slice());
        Some(y)
    }
    match order {
        0 => run::<0>(x, window),
        1 => run::<1>(x, window),
        2 => run::<2>(x, window),
        3 => run::<3>(x, window),
        4 => run::<4>(x, window),
        5 => run::<5>(x, window),
        _ => None,
    }
}

/// Streaming Savitzky–Golay filter (causal): one sample in, the smoothed sample
/// ``delay = (window_length - 1) // 2`` samples later out.
///
/// Chunked calls to :meth:`process` give the same output as one call on the whole signal,
/// and that output equals :func:`savgol` (the interior).
#[pyclass(module = "tirefriction")]
pub struct SavitzkyGolay {
    coeffs: Coeffs,
    state: SavGol<f64, DEFAULT_MAX_WINDOW>,
}

#[pymethods]
impl SavitzkyGolay {
    /// Empty filter; raises ConfigError on an invalid window/order.
    #[new]
    #[pyo3(signature = (window_length = 51, polyorder = 2))]
    fn new(window_length: usize, polyorder: usize) -> PyResult<Self> {
        let coeffs = coeffs(window_length, polyorder)?;
        let state = SavGol::new(&coeffs);
        Ok(Self { coeffs, state })
    }

    /// Pushes one sample; returns the smoothed value of the sample ``delay`` pushes ago, or
    /// None while the window is filling.
    fn push(&mut self, x: f64) -> Option<f64> {
        self.state.push(&self.coeffs, x)
    }

    /// Pushes every sample of ``x``; returns the smoothed outputs that became available
    /// (``len(x)`` of them once the window is full).
    fn process<'py>(&mut self, py: Python<'py>, x: ArrayIn<'py>) -> Bound<'py, PyArray1<f64>> {
        let x = contiguous(&x);
        let (coeffs, state) = (&self.coeffs, &mut self.state);
        let y = py.detach(|| {
            let mut y = vec![0.0; x.len()];
            let n = state.block(coeffs, &x, &mut y);
            y.truncate(n);
            y
        });
        y.into_pyarray(py)
    }

    /// Forgets all samples (e.g. after a gap in the stream).
    fn reset(&mut self) {
        self.state.reset();
    }

    /// Group delay, samples: ``(window_length - 1) // 2``.
    #[getter]
    fn delay(&self) -> usize {
        self.coeffs.delay_samples()
    }

    /// Window length, samples.
    #[getter]
    fn window_length(&self) -> usize {
        self.coeffs.window()
    }

    /// Polynomial order.
    #[getter]
    fn polyorder(&self) -> usize {
        self.coeffs.order()
    }

    /// Smoothing coefficients, oldest sample first (scipy ``use="dot"``).
    #[getter]
    fn coefficients<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.coeffs.smoothing())
    }

    fn __repr__(&self) -> String {
        format!(
            "SavitzkyGolay(window_length={}, polyorder={})",
            self.coeffs.window(),
            self.coeffs.order()
        )
    }
}

/// One pass of the sensor through the contact patch (times in s since the first sample).
#[pyclass(module = "tirefriction", frozen, get_all)]
#[derive(Clone)]
pub struct ContactPatch {
    /// Entry: steepest fall of the radial acceleration, s (sub-sample).
    pub entry_s: f64,
    /// Exit: steepest rise of the radial acceleration, s (sub-sample).
    pub exit_s: f64,
    /// Slope at the entry (negative), m/s³.
    pub entry_slope_mps3: f64,
    /// Slope at the exit (positive), m/s³.
    pub exit_slope_mps3: f64,
    /// Leading-edge pulse peak of the smoothed radial acceleration, m/s².
    pub entry_peak_mps2: f64,
    /// Trailing-edge pulse peak of the smoothed radial acceleration, m/s².
    pub exit_peak_mps2: f64,
    /// In-patch minimum of the smoothed radial acceleration, m/s².
    pub min_mps2: f64,
    /// Time since the previous entry, s (None for the first pass or after a gap).
    pub period_s: Option<f64>,
    /// Pass flags (tire-dsp ``PassFlags`` bits; see ``PASS_FLAG_BITS``).
    pub flags: u16,
}

impl ContactPatch {
    /// From the Rust patch and its pass flags.
    pub fn from_rust(p: &tire_dsp::ContactPatch, flags: PassFlags) -> Self {
        Self {
            entry_s: p.entry_s,
            exit_s: p.exit_s,
            entry_slope_mps3: f64::from(p.entry_slope_mps3),
            exit_slope_mps3: f64::from(p.exit_slope_mps3),
            entry_peak_mps2: f64::from(p.entry_peak_mps2),
            exit_peak_mps2: f64::from(p.exit_peak_mps2),
            min_mps2: f64::from(p.min_mps2),
            period_s: p.period_s,
            flags: flags.bits(),
        }
    }
}

#[pymethods]
impl ContactPatch {
    /// Time in the patch, ``exit_s - entry_s``, s.
    #[getter]
    fn duration_s(&self) -> f64 {
        self.exit_s - self.entry_s
    }

    /// True when the chain trusts the features of this pass (no gap, clipping, saturation,
    /// non-finite input, and a speed was known).
    #[getter]
    fn trusted(&self) -> bool {
        PassFlags::from_bits_retain(self.flags).trusted()
    }

    fn __repr__(&self) -> String {
        format!(
            "ContactPatch(entry_s={:.6}, exit_s={:.6}, duration_ms={:.3}, flags={:#04x})",
            self.entry_s,
            self.exit_s,
            1e3 * (self.exit_s - self.entry_s),
            self.flags
        )
    }
}

/// External speed: one value for the whole signal or one per sample.
#[derive(FromPyObject)]
pub enum SpeedIn<'py> {
    /// One speed, m/s.
    Scalar(f64),
    /// Speed per sample, m/s.
    PerSample(ArrayIn<'py>),
}

/// Runs `radial` (and `strain`) through a [`FeatureChain`], returning every pass.
fn run_chain(
    config: &ChainConfig,
    radial: &[f64],
    strain: Option<&[f64]>,
    speed: Option<&[f64]>,
) -> PyResult<Vec<tire_dsp::Pass>> {
    let mut chain = FeatureChain::new(config).map_err(errors::config)?;
    let mut passes = Vec::new();
    for (i, &r) in radial.iter().enumerate() {
        if let Some(v) = speed {
            let v = if v.len() == 1 { v[0] } else { v[i] };
            chain.set_external_speed(Some(v as f32));
        }
        let s = Sample {
            radial_mps2: r as f32,
            strain_ue: strain.map_or(0.0, |s| s[i] as f32),
            saturated: false,
            ..Default::default()
        };
        if let Some(p) = chain.push(s) {
            passes.push(p);
        }
    }
    Ok(passes)
}

/// Contact-patch passes found in a radial acceleration signal.
///
/// Args:
///     radial: radial acceleration, m/s², positive toward the wheel axis (≈ +v²/r off
///         the patch).
///     fs: sample rate, Hz.
///     circumference_m: rolling circumference, m (default 1.99); used for the speed that
///         sizes the detector's windows before the first revolution.
///     window_length, polyorder: the Savitzky–Golay smoothing (docs/method.md §3: 51, 2).
///
/// Returns:
///     list of :class:`ContactPatch`, in time order. A pass is reported about one patch
///     length plus one smoothing window after its exit, so a pass cut by the end of the
///     signal is not reported.
#[pyfunction]
#[pyo3(signature = (radial, fs = 8000.0, circumference_m = None, *, window_length = 51, polyorder = 2))]
fn detect_contact_patches<'py>(
    py: Python<'py>,
    radial: ArrayIn<'py>,
    fs: f64,
    circumference_m: Option<f64>,
    window_length: usize,
    polyorder: usize,
) -> PyResult<Vec<ContactPatch>> {
    let config = chain_config(fs, circumference_m, window_length, polyorder)?;
    let radial = contiguous(&radial);
    let passes = py.detach(|| run_chain(&config, &radial, None, None))?;
    Ok(passes
        .iter()
        .map(|p| ContactPatch::from_rust(&p.patch, p.flags))
        .collect())
}

/// The five features (``FEATURE_NAMES``) of every contact-patch pass, one row per pass.
///
/// Units: V m/s, eps_peak µε, W **m** (SI; the paper quotes mm), A_pp m/s², sigma m/s².
///
/// Args:
///     radial: radial acceleration, m/s².
///     strain: strain, µε (same length).
///     fs: sample rate, Hz.
///     circumference_m: rolling circumference for V = circumference / revolution period,
///         m (default 1.99).
///     speed_mps: external speed (wheel speed, CAN) overriding the tire's own period: one
///         float, or one value per sample.
///     window_length, polyorder: the Savitzky–Golay smoothing.
///     trusted_only: drop passes whose features the chain does not trust (the first pass
///         has no period hence no speed; a clipped or non-finite sample taints its pass).
///
/// Returns:
///     float64 array of shape (n, 5).
#[pyfunction]
#[pyo3(signature = (radial, strain, fs = 8000.0, circumference_m = None, speed_mps = None, *, window_length = 51, polyorder = 2, trusted_only = true))]
#[allow(clippy::too_many_arguments)]
fn extract_features<'py>(
    py: Python<'py>,
    radial: ArrayIn<'py>,
    strain: ArrayIn<'py>,
    fs: f64,
    circumference_m: Option<f64>,
    speed_mps: Option<SpeedIn<'py>>,
    window_length: usize,
    polyorder: usize,
    trusted_only: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let config = chain_config(fs, circumference_m, window_length, polyorder)?;
    same_length(radial.len(), strain.len(), "extract_features")?;
    let radial = contiguous(&radial);
    let strain = contiguous(&strain);
    let speed: Option<Cow<'_, [f64]>> = match &speed_mps {
        None => None,
        Some(SpeedIn::Scalar(v)) => Some(Cow::Owned(vec![*v])),
        Some(SpeedIn::PerSample(a)) => {
            if a.len() != radial.len() {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "extract_features: speed_mps has {} values but radial has {} samples",
                    a.len(),
                    radial.len()
                )));
            }
            Some(contiguous(a))
        }
    };
    let passes = py.detach(|| run_chain(&config, &radial, Some(&strain), speed.as_deref()))?;
    let rows: Vec<[f64; FEATURE_COUNT]> = passes
        .iter()
        .filter(|p| !trusted_only || p.flags.trusted())
        .map(|p| p.features.to_array().map(f64::from))
        .collect();
    let n = rows.len();
    let flat: Vec<f64> = rows.into_iter().flatten().collect();
    let a = Array2::from_shape_vec((n, FEATURE_COUNT), flat)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// Registers this module's items.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(savgol_coeffs, m)?)?;
    m.add_function(wrap_pyfunction!(savgol, m)?)?;
    m.add_function(wrap_pyfunction!(_savgol_kernels, m)?)?;
    m.add_function(wrap_pyfunction!(_savgol_with_kernel, m)?)?;
    m.add_function(wrap_pyfunction!(detect_contact_patches, m)?)?;
    m.add_function(wrap_pyfunction!(extract_features, m)?)?;
    m.add_class::<SavitzkyGolay>()?;
    m.add_class::<ContactPatch>()?;
    m.add(
        "FEATURE_NAMES",
        PyTuple::new(m.py(), tire_dsp::FEATURE_NAMES)?,
    )?;
    m.add(
        "FEATURE_UNITS",
        PyTuple::new(m.py(), tire_dsp::FEATURE_UNITS)?,
    )?;
    m.add(
        "PASS_FLAG_BITS",
        PassFlags::all()
            .iter_names()
            .map(|(n, f)| (n, f.bits()))
            .collect::<Vec<_>>(),
    )?;
    Ok(())
}
