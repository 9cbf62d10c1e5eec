//! The model file, the per-wheel `Estimator` and the trainer (tire-nn).

use std::path::{Path, PathBuf};

use numpy::ndarray::{Array1, Array2};
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArrayLike1, PyArrayLikeDyn, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tire_dsp::{FEATURE_COUNT, FeatureVector};
use tire_nn::train::{LabelledVector, TrainConfig};
use tire_nn::{EstimateFlags, FrictionEstimate, Prediction};

use crate::dsp::{ArrayIn, ContactPatch, chain_config, contiguous, same_length};
use crate::errors;

fn value_error(message: String) -> PyErr {
    pyo3::exceptions::PyValueError::new_err(message)
}

/// Feature rows from a (5,) or (n, 5) array-like; `true` when the input was one row.
fn feature_rows(
    features: &PyArrayLikeDyn<'_, f64, AllowTypeChange>,
) -> PyResult<(Vec<[f32; 5]>, bool)> {
    let a = features.as_array();
    let shape = a.shape().to_vec();
    let (n, single) = match shape.as_slice() {
        [k] if *k == FEATURE_COUNT => (1, true),
        [n, k] if *k == FEATURE_COUNT => (*n, false),
        _ => {
            return Err(value_error(format!(
                "features must have shape (5,) or (n, 5) in FEATURE_NAMES order, got {shape:?}"
            )));
        }
    };
    let flat: Vec<f32> = a.iter().map(|&x| x as f32).collect();
    let rows = (0..n)
        .map(|r| {
            let mut row = [0.0f32; FEATURE_COUNT];
            row.copy_from_slice(&flat[r * FEATURE_COUNT..(r + 1) * FEATURE_COUNT]);
            row
        })
        .collect();
    Ok((rows, single))
}

/// A trained 5-7-1 friction model: weights, the training bounds (min–max normalisation and
/// out-of-domain test), the confidence model and the provenance of the model file.
#[pyclass(module = "tirefriction", frozen)]
#[derive(Clone)]
pub struct Model {
    /// The validated Rust model.
    pub inner: tire_nn::Model,
}

impl Model {
    /// The committed default model, built into the extension (`tire_nn::Model::builtin`).
    pub fn embedded_default() -> PyResult<tire_nn::Model> {
        tire_nn::Model::builtin().map_err(errors::model)
    }

    fn predictions(&self, py: Python<'_>, rows: &[[f32; 5]]) -> Vec<Prediction> {
        let net = self.inner.network;
        py.detach(|| {
            rows.iter()
                .map(|r| net.predict(&tire_dsp::FeatureVector::from_array(*r)))
                .collect()
        })
    }
}

#[pymethods]
impl Model {
    /// Reads and validates a model file (JSON, docs/model-format.md).
    ///
    /// Raises:
    ///     ModelFormatError: unreadable file, bad JSON, or an invalid field; ``.path`` and
    ///         ``.field`` name where.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        tire_nn::Model::load(&path)
            .map(|inner| Self { inner })
            .map_err(errors::model)
    }

    /// The committed ``models/default.json``, embedded in the extension when it was built
    /// (works wherever the wheel is installed).
    #[staticmethod]
    fn default() -> PyResult<Self> {
        Self::embedded_default().map(|inner| Self { inner })
    }

    /// Parses and validates model JSON text; ``path`` only labels errors.
    #[staticmethod]
    #[pyo3(signature = (text, path = "<string>"))]
    fn from_json(text: &str, path: &str) -> PyResult<Self> {
        tire_nn::Model::from_json(text, Path::new(path))
            .map(|inner| Self { inner })
            .map_err(errors::model)
    }

    /// The model as pretty JSON (the model-file format).
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// Writes the model file.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.inner.save(path).map_err(errors::model)
    }

    /// Estimated μ for one feature vector (shape (5,), returns a float) or for many
    /// (shape (n, 5), returns an (n,) array). Features in ``FEATURE_NAMES`` order and SI
    /// units (W in m). Features outside the training bounds are clamped before the net.
    fn predict<'py>(
        &self,
        py: Python<'py>,
        features: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (rows, single) = feature_rows(&features)?;
        let mu: Vec<f64> = self
            .predictions(py, &rows)
            .iter()
            .map(|p| f64::from(p.mu))
            .collect();
        if single {
            Ok(mu[0].into_pyobject(py)?.into_any())
        } else {
            Ok(mu.into_pyarray(py).into_any())
        }
    }

    /// Confidence in [0, 1] for each feature vector (float for shape (5,), array for (n, 5)).
    fn confidence<'py>(
        &self,
        py: Python<'py>,
        features: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (rows, single) = feature_rows(&features)?;
        let c: Vec<f64> = self
            .predictions(py, &rows)
            .iter()
            .map(|p| f64::from(p.confidence))
            .collect();
        if single {
            Ok(c[0].into_pyobject(py)?.into_any())
        } else {
            Ok(c.into_pyarray(py).into_any())
        }
    }

    /// True where a feature vector lies outside the training bounds (or is not finite):
    /// bool for shape (5,), bool array for (n, 5).
    fn out_of_domain<'py>(
        &self,
        py: Python<'py>,
        features: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (rows, single) = feature_rows(&features)?;
        let ood: Vec<bool> = self
            .predictions(py, &rows)
            .iter()
            .map(|p| p.out_of_domain)
            .collect();
        if single {
            Ok(pyo3::types::PyBool::new(py, ood[0]).to_owned().into_any())
        } else {
            Ok(ood.into_pyarray(py).into_any())
        }
    }

    /// Everything the network says about (n, 5) features, as a dict of arrays: ``mu``,
    /// ``confidence``, ``out_of_domain``, ``clamped_features`` (bit i = feature i clamped)
    /// and ``distance`` (RMS z-distance to the nearest training class).
    fn predict_details<'py>(
        &self,
        py: Python<'py>,
        features: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (rows, _) = feature_rows(&features)?;
        let p = self.predictions(py, &rows);
        let d = PyDict::new(py);
        d.set_item(
            "mu",
            p.iter()
                .map(|p| f64::from(p.mu))
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "confidence",
            p.iter()
                .map(|p| f64::from(p.confidence))
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "out_of_domain",
            p.iter()
                .map(|p| p.out_of_domain)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "clamped_features",
            p.iter()
                .map(|p| p.clamped_features)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "distance",
            p.iter()
                .map(|p| f64::from(p.distance))
                .collect::<Vec<_>>()
                .into_pyarray(py),
        )?;
        Ok(d)
    }

    /// Lower training bound of each feature (maps to 0), ``FEATURE_NAMES`` order.
    #[getter]
    fn feature_min<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner
            .network
            .bounds()
            .min
            .map(f64::from)
            .to_vec()
            .into_pyarray(py)
    }

    /// Upper training bound of each feature (maps to 1), ``FEATURE_NAMES`` order.
    #[getter]
    fn feature_max<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner
            .network
            .bounds()
            .max
            .map(f64::from)
            .to_vec()
            .into_pyarray(py)
    }

    /// Weights as float64 arrays: ``hidden_weights`` (7, 5), ``hidden_biases`` (7,),
    /// ``output_weights`` (7,), ``output_bias`` (float). Hidden tanh, output sigmoid.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let w = self.inner.network.weights();
        let d = PyDict::new(py);
        let hw: Vec<f64> = w
            .hidden_weights
            .iter()
            .flatten()
            .map(|&x| f64::from(x))
            .collect();
        let hw = Array2::from_shape_vec((w.hidden_weights.len(), FEATURE_COUNT), hw)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        d.set_item("hidden_weights", hw.into_pyarray(py))?;
        d.set_item(
            "hidden_biases",
            Array1::from_iter(w.hidden_biases.iter().map(|&x| f64::from(x))).into_pyarray(py),
        )?;
        d.set_item(
            "output_weights",
            Array1::from_iter(w.output_weights.iter().map(|&x| f64::from(x))).into_pyarray(py),
        )?;
        d.set_item("output_bias", f64::from(w.output_bias))?;
        Ok(d)
    }

    /// Surface names of the confidence classes, ascending μ.
    #[getter]
    fn surfaces(&self) -> Vec<String> {
        self.inner.surfaces.clone()
    }

    /// Where the model came from (the file's ``provenance`` section) as a dict.
    #[getter]
    fn provenance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.inner.provenance)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    fn __repr__(&self) -> String {
        let m = &self.inner.provenance.test_metrics;
        format!(
            "Model(surfaces={:?}, test_rmse={:.4}, trainer={:?})",
            self.inner.surfaces, m.rmse, self.inner.provenance.trainer
        )
    }
}

/// One friction estimate, one per contact-patch pass (tire revolution).
#[pyclass(module = "tirefriction", frozen)]
pub struct Estimate {
    inner: FrictionEstimate,
}

#[pymethods]
impl Estimate {
    /// When the estimate became available: samples pushed so far / fs, s (gaps included).
    #[getter]
    fn time_s(&self) -> f64 {
        self.inner.time_s
    }
    /// Estimated μ in [0, 1].
    #[getter]
    fn mu(&self) -> f64 {
        f64::from(self.inner.mu)
    }
    /// Confidence in [0, 1].
    #[getter]
    fn confidence(&self) -> f64 {
        f64::from(self.inner.confidence)
    }
    /// True when the estimate can be trusted (the VALID flag).
    #[getter]
    fn valid(&self) -> bool {
        self.inner.flags.is_valid()
    }
    /// Flag bits (``EstimateFlag``; ``ESTIMATE_FLAG_BITS`` lists them).
    #[getter]
    fn flags(&self) -> u16 {
        self.inner.flags.bits()
    }
    /// Names of the set flags.
    #[getter]
    fn flag_names(&self) -> Vec<&'static str> {
        self.inner.flags.iter_names().map(|(n, _)| n).collect()
    }
    /// True when a feature lay outside the training bounds (it was clamped).
    #[getter]
    fn out_of_domain(&self) -> bool {
        self.inner.flags.contains(EstimateFlags::OUT_OF_DOMAIN)
    }
    /// The five features the net saw (before clamping), ``FEATURE_NAMES`` order, SI.
    #[getter]
    fn features<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner
            .features
            .to_array()
            .map(f64::from)
            .to_vec()
            .into_pyarray(py)
    }
    /// Bit i set when feature i was clamped into the training bounds.
    #[getter]
    fn clamped_features(&self) -> u8 {
        self.inner.clamped_features
    }
    /// The contact patch the features came from.
    #[getter]
    fn patch(&self) -> ContactPatch {
        ContactPatch::from_rust(&self.inner.patch, pass_flags_of(self.inner.flags))
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }

    fn __repr__(&self) -> String {
        format!(
            "Estimate(time_s={:.4}, mu={:.3}, confidence={:.3}, flags={})",
            self.inner.time_s,
            self.inner.mu,
            self.inner.confidence,
            self.flag_names().join("|")
        )
    }
}

/// The chain's pass flags reconstructed from the estimate flags they were mapped to.
fn pass_flags_of(f: EstimateFlags) -> tire_dsp::PassFlags {
    use tire_dsp::PassFlags as P;
    let mut p = P::NONE;
    for (e, q) in [
        (EstimateFlags::SATURATED, P::SATURATED),
        (EstimateFlags::CLIPPED, P::CLIPPED),
        (EstimateFlags::GAP, P::GAP),
        (EstimateFlags::NO_SPEED, P::NO_SPEED),
        (EstimateFlags::NON_FINITE, P::NON_FINITE),
        (EstimateFlags::EXTERNAL_SPEED, P::EXTERNAL_SPEED),
        (EstimateFlags::NO_PERIOD, P::NO_PERIOD),
        (EstimateFlags::SENSOR_FAULT, P::SENSOR_FAULT),
        (EstimateFlags::IMPLAUSIBLE_PERIOD, P::IMPLAUSIBLE_PERIOD),
        (EstimateFlags::UNVERIFIED_PERIOD, P::UNVERIFIED_PERIOD),
    ] {
        if f.contains(e) {
            p |= q;
        }
    }
    p
}

/// THE per-wheel chain (``tire_nn::Estimator``, the same code the daemon and the ``tire``
/// tool run): Savitzky–Golay smoothing → contact-patch edges → five features → 5-7-1 net →
/// μ, confidence and trust flags, one :class:`Estimate` per revolution.
///
/// It is streaming: feed a recording in chunks of any size and the estimates are the same
/// as for one call on the whole recording.
#[pyclass(module = "tirefriction")]
pub struct Estimator {
    inner: Box<tire_nn::Estimator>,
    /// Next expected sample counter when the caller passes `sample_index`.
    next_index: Option<i64>,
    fs: f64,
}

#[pymethods]
impl Estimator {
    /// Args:
    ///     model: a :class:`Model` (default: ``Model.default()``).
    ///     fs: sample rate, Hz.
    ///     circumference_m: rolling circumference for V, m (default 1.99).
    ///     window_length, polyorder: Savitzky–Golay smoothing (docs/method.md §3: 51, 2).
    ///     min_confidence: confidence below which an estimate is not VALID (default 0.5).
    ///     calibration: this installation's :class:`Calibration` (``calibrate`` or
    ///         ``Calibration.load``); without one the model's default calibration (the
    ///         nominal simulated tire) is used and passes it cannot stand behind are flagged
    ///         UNCALIBRATED.
    #[new]
    #[pyo3(signature = (model = None, fs = 8000.0, circumference_m = None, *, window_length = 51, polyorder = 2, min_confidence = None, calibration = None))]
    fn new(
        model: Option<&Model>,
        fs: f64,
        circumference_m: Option<f64>,
        window_length: usize,
        polyorder: usize,
        min_confidence: Option<f32>,
        calibration: Option<&crate::calibration::Calibration>,
    ) -> PyResult<Self> {
        let model = match model {
            Some(m) => m.inner.clone(),
            None => Model::embedded_default()?,
        };
        let network = model
            .network_for(calibration.map(|c| &c.inner.calibration))
            .map_err(|e| {
                errors::calibration_file(tire_nn::CalibrationFileError::Invalid {
                    path: std::path::PathBuf::from("<calibration>"),
                    field: ".".to_owned(),
                    problem: tire_nn::CalibrationProblem::Format {
                        found: e.to_string(),
                    },
                })
            })?;
        let config = chain_config(fs, circumference_m, window_length, polyorder)?;
        let mut inner = tire_nn::Estimator::new(network, &config).map_err(errors::config)?;
        if let Some(c) = min_confidence {
            inner = inner.with_min_confidence(c);
        }
        Ok(Self {
            inner: Box::new(inner),
            next_index: None,
            fs,
        })
    }

    /// Feeds samples; returns the estimates completed by them.
    ///
    /// Args:
    ///     radial: radial acceleration, m/s² (positive toward the wheel axis).
    ///     strain: strain, µε (same length).
    ///     saturated: optional bool per sample, the source marked it saturated.
    ///     source_flags: optional frame flags byte per sample (docs/protocol.md §2, e.g.
    ///         ``read_mcap``'s ``source_flags``), mapped exactly as the daemon maps them:
    ///         ``ACCEL_SATURATED`` saturates, ``STRAIN_CLIPPED`` clips, ``SENSOR_FAULT`` and
    ///         ``SOURCE_OVERRUN`` mean the source does not stand behind the sample (the
    ///         estimate resting on it carries SENSOR_FAULT and is never VALID).
    ///     sample_index: optional sample counter per sample (e.g. ``read_mcap``'s
    ///         ``sample_index``). A jump forward is a gap: time advances and the revolution
    ///         it touches is flagged GAP; a sample at or before one already seen (duplicate,
    ///         reordered) is skipped.
    #[pyo3(signature = (radial, strain, saturated = None, sample_index = None, source_flags = None))]
    fn process<'py>(
        &mut self,
        py: Python<'py>,
        radial: ArrayIn<'py>,
        strain: ArrayIn<'py>,
        saturated: Option<PyArrayLike1<'py, bool, AllowTypeChange>>,
        sample_index: Option<PyArrayLike1<'py, i64, AllowTypeChange>>,
        source_flags: Option<PyArrayLike1<'py, u8, AllowTypeChange>>,
    ) -> PyResult<Vec<Estimate>> {
        same_length(radial.len(), strain.len(), "Estimator.process")?;
        let n = radial.len();
        for (what, len) in [
            ("saturated", saturated.as_ref().map(|a| a.len())),
            ("sample_index", sample_index.as_ref().map(|a| a.len())),
            ("source_flags", source_flags.as_ref().map(|a| a.len())),
        ] {
            if let Some(len) = len
                && len != n
            {
                return Err(value_error(format!(
                    "Estimator.process: {what} has {len} values but radial has {n} samples"
                )));
            }
        }
        let radial = contiguous(&radial);
        let strain = contiguous(&strain);
        let saturated: Option<Vec<bool>> = saturated.map(|a| a.as_array().to_vec());
        let index: Option<Vec<i64>> = sample_index.map(|a| a.as_array().to_vec());
        let source_flags: Option<Vec<u8>> = source_flags.map(|a| a.as_array().to_vec());
        let est = &mut self.inner;
        let next_index = &mut self.next_index;
        let out = py.detach(|| {
            let mut out = Vec::new();
            if index.is_none() && saturated.is_none() && source_flags.is_none() {
                // The common call (two float arrays): the chain a block at a time.
                let values = tire_dsp::Values {
                    radial_mps2: &radial[..],
                    strain_ue: &strain[..],
                };
                est.push_samples(&values, |_, e| out.push(Estimate { inner: e }));
                return out;
            }
            for i in 0..n {
                if let Some(idx) = &index {
                    let k = idx[i];
                    if let Some(expected) = *next_index {
                        if k < expected {
                            continue;
                        }
                        if k > expected {
                            est.gap((k - expected) as u64);
                        }
                    }
                    *next_index = Some(k + 1);
                }
                let flags = tire_io::FrameFlags(source_flags.as_ref().map_or(0, |f| f[i]));
                let s = flags.chain_sample(
                    radial[i] as f32,
                    strain[i] as f32,
                    saturated.as_ref().is_some_and(|s| s[i]),
                    false,
                );
                if let Some(e) = est.push(s) {
                    out.push(Estimate { inner: e });
                }
            }
            out
        });
        Ok(out)
    }

    /// ``missing_samples`` samples were lost: time advances and only the revolution the gap
    /// touches is invalidated.
    fn gap(&mut self, missing_samples: u64) {
        self.inner.gap(missing_samples);
        if let Some(k) = self.next_index.as_mut() {
            *k += missing_samples as i64;
        }
    }

    /// Use an external speed (wheel speed, CAN), m/s, for V; None returns to the tire's own
    /// revolution period.
    #[pyo3(signature = (speed_mps))]
    fn set_external_speed(&mut self, speed_mps: Option<f32>) {
        self.inner.set_external_speed(speed_mps);
    }

    /// Back to the freshly constructed state (time restarts at 0).
    fn reset(&mut self) {
        self.inner.reset();
        self.next_index = None;
    }

    /// Smoothing lag, samples.
    #[getter]
    fn delay(&self) -> usize {
        self.inner.delay_samples()
    }

    /// Samples consumed so far (gaps included).
    #[getter]
    fn samples_seen(&self) -> u64 {
        self.inner.chain().sample_index()
    }

    /// Sample rate, Hz.
    #[getter]
    fn fs(&self) -> f64 {
        self.fs
    }

    /// Confidence below which an estimate is not VALID.
    #[getter]
    fn min_confidence(&self) -> f32 {
        self.inner.min_confidence()
    }

    fn __repr__(&self) -> String {
        format!(
            "Estimator(fs={}, samples_seen={})",
            self.fs,
            self.inner.chain().sample_index()
        )
    }
}

/// The built-in surface nearest to a label, by nominal μ (for training without names).
fn nearest_surface(mu: f32) -> &'static str {
    let table = tire_sim::SurfaceTable::builtin();
    tire_sim::SurfaceKind::ALL
        .iter()
        .min_by(|a, b| {
            let da = (table.get(**a).mu - f64::from(mu)).abs();
            let db = (table.get(**b).mu - f64::from(mu)).abs();
            da.total_cmp(&db)
        })
        .map_or("unknown", |k| k.name())
}

/// Trains a 5-7-1 model with the trainer of ``tire train`` (``tire_nn::train``): Adam on
/// MSE with early stopping, seeded Xavier initialisation, the 70/10/20 split, bounds and
/// confidence classes from the training split, weights chosen on the validation split, test
/// metrics and (with ``folds >= 3``) k-fold cross-validation in the provenance.
///
/// Args:
///     features: (n, 5) in ``FEATURE_NAMES`` order, SI (W in m).
///     labels: (n,) true μ in (0, 1).
///     surfaces: optional surface name per row (confidence classes). Default: the built-in
///         surface with the nearest nominal μ (cement 0.75, fresh_snow 0.23, …).
///     seed, max_epochs, learning_rate, batch_size, split, folds, early_stop_delta,
///     early_stop_patience, threads: the trainer settings (defaults = ``tire train``'s).
///     dataset_seed: recorded in the provenance only.
///
/// Raises:
///     TrainingError: too few rows, a constant feature, a label outside (0, 1), bad settings.
#[pyfunction]
#[pyo3(signature = (features, labels, surfaces = None, *, seed = 1, max_epochs = 500, learning_rate = 1e-3, batch_size = 8, split = (0.7, 0.1, 0.2), folds = 10, early_stop_delta = 1e-5, early_stop_patience = 20, threads = None, dataset_seed = 0))]
#[allow(clippy::too_many_arguments)]
fn train<'py>(
    py: Python<'py>,
    features: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    labels: ArrayIn<'py>,
    surfaces: Option<Vec<String>>,
    seed: u64,
    max_epochs: usize,
    learning_rate: f64,
    batch_size: usize,
    split: (f64, f64, f64),
    folds: usize,
    early_stop_delta: f64,
    early_stop_patience: usize,
    threads: Option<usize>,
    dataset_seed: u64,
) -> PyResult<Model> {
    let (rows, single) = feature_rows(&features)?;
    if single {
        return Err(value_error("features must have shape (n, 5)".to_owned()));
    }
    let labels = contiguous(&labels);
    if labels.len() != rows.len() {
        return Err(value_error(format!(
            "train: {} feature rows but {} labels",
            rows.len(),
            labels.len()
        )));
    }
    if let Some(s) = &surfaces
        && s.len() != rows.len()
    {
        return Err(value_error(format!(
            "train: {} feature rows but {} surface names",
            rows.len(),
            s.len()
        )));
    }
    let data: Vec<LabelledVector> = rows
        .iter()
        .zip(labels.iter())
        .enumerate()
        .map(|(i, (r, &mu))| LabelledVector {
            features: FeatureVector::from_array(*r),
            mu: mu as f32,
            surface: surfaces
                .as_ref()
                .map_or_else(|| nearest_surface(mu as f32).to_owned(), |s| s[i].clone()),
        })
        .collect();
    let defaults = TrainConfig::default();
    let config = TrainConfig {
        learning_rate,
        max_epochs,
        batch_size,
        early_stop_delta,
        early_stop_patience,
        split: [split.0, split.1, split.2],
        folds,
        seed,
        threads: threads.unwrap_or(defaults.threads).max(1),
        progress: false,
        ..defaults
    };
    let model = py.detach(|| train_model(&data, &config, dataset_seed))?;
    Ok(Model { inner: model })
}

/// Trains, cross-validates and packages the model file, as `tire train` does.
fn train_model(
    data: &[LabelledVector],
    config: &TrainConfig,
    dataset_seed: u64,
) -> PyResult<tire_nn::Model> {
    let origin = tire_nn::train::DataOrigin {
        trainer: format!(
            "tire-nn {} via tirefriction (Python)",
            env!("CARGO_PKG_VERSION")
        ),
        simulator: "caller-supplied features (tirefriction.train)".to_owned(),
        dataset_seed,
    };
    tire_nn::train::train_model(data, config, origin)
        .map(|t| t.model)
        .map_err(errors::train)
}

/// Registers this module's items.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add_class::<Estimate>()?;
    m.add_class::<Estimator>()?;
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add(
        "ESTIMATE_FLAG_BITS",
        EstimateFlags::all()
            .iter_names()
            .map(|(n, f)| (n, f.bits()))
            .collect::<Vec<_>>(),
    )?;
    m.add("DEFAULT_MIN_CONFIDENCE", tire_nn::DEFAULT_MIN_CONFIDENCE)?;
    Ok(())
}
