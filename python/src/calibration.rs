//! Per-installation calibration (`tirefriction.calibrate`, `Calibration`): the reference
//! curves of `tire_nn::Calibration`, fitted on runs driven on the reference surface.

use std::path::PathBuf;

use pyo3::prelude::*;
use tire_dsp::FeatureChain;
use tire_nn::{CalibrationRecord, Model as RustModel};

use crate::dsp::{ArrayIn, chain_config, contiguous, same_length};
use crate::errors;
use crate::nn::Model;

/// A wheel's calibration: the level of ``eps_peak``, ``W``, ``A_pp`` and ``sigma`` on the
/// reference surface as power laws over speed (docs/calibration.md). Pass it to
/// ``Estimator(..., calibration=cal)``.
#[pyclass(module = "tirefriction", frozen)]
#[derive(Clone)]
pub struct Calibration {
    /// The record (curves, surface, circumference, provenance).
    pub inner: CalibrationRecord,
}

#[pymethods]
impl Calibration {
    /// Reads and validates a calibration file.
    ///
    /// Raises:
    ///     CalibrationFormatError: unreadable file, bad JSON, or an invalid field; ``.path``
    ///         and ``.field`` name where.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        CalibrationRecord::load(&path)
            .map(|inner| Self { inner })
            .map_err(errors::calibration_file)
    }

    /// Writes the calibration as JSON (docs/calibration.md).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.inner.save(&path).map_err(errors::calibration_file)
    }

    /// The calibration file's JSON text.
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// Passes the curves were fitted from.
    #[getter]
    fn passes(&self) -> u32 {
        self.inner.calibration.passes
    }

    /// True when the speed exponents were fitted (two or more speeds).
    #[getter]
    fn exponents_fitted(&self) -> bool {
        self.inner.calibration.exponents_fitted
    }

    /// Reference surface.
    #[getter]
    fn surface(&self) -> String {
        self.inner.surface.clone()
    }

    /// Slowest and fastest pass kept, m/s.
    #[getter]
    fn speed_range_mps(&self) -> (f32, f32) {
        let r = self.inner.calibration.speed_range_mps;
        (r[0], r[1])
    }

    /// Reference levels ``(eps_peak µε, W m, A_pp m/s², sigma m/s²)`` at ``speed_mps``.
    fn reference(&self, speed_mps: f32) -> (f32, f32, f32, f32) {
        let r = self.inner.calibration.reference(speed_mps);
        (r[0], r[1], r[2], r[3])
    }

    fn __repr__(&self) -> String {
        format!("Calibration({})", self.inner.summary())
    }
}

/// Fits a wheel's calibration on runs driven on the reference surface.
///
/// Args:
///     runs: sequence of ``(radial_mps2, strain_ue)`` array pairs, one per drive (any speeds
///         in 10–50 km/h; about 20 s at two speeds or 40 s at one is enough).
///     fs: sample rate, Hz.
///     circumference_m: rolling circumference, m (default 1.99).
///     surface: the surface driven; only a rigid, high-μ one (``"cement"``) is a reference.
///     model: the :class:`Model` whose prior the fit uses (default: ``Model.default()``).
///
/// Raises:
///     CalibrationError: the runs cannot support a calibration; the message names what is
///         missing (passes, speeds) or which feature contradicts a high-μ surface (e.g. a
///         contact patch as long as on snow). ``.reason`` is a short kind.
#[pyfunction]
#[pyo3(signature = (runs, *, fs = 8000.0, circumference_m = None, surface = "cement", model = None))]
pub fn calibrate(
    py: Python<'_>,
    runs: Vec<(ArrayIn<'_>, ArrayIn<'_>)>,
    fs: f64,
    circumference_m: Option<f64>,
    surface: &str,
    model: Option<&Model>,
) -> PyResult<Calibration> {
    if surface != "cement" {
        return Err(errors::calibration_msg(
            "surface",
            format!(
                "surface {surface:?}: the reference must be a rigid, high-μ surface like the \
                 model's (\"cement\")"
            ),
        ));
    }
    let model: RustModel = match model {
        Some(m) => m.inner.clone(),
        None => Model::embedded_default()?,
    };
    let config = chain_config(fs, circumference_m, 51, 2)?;
    let mut passes = Vec::new();
    for (k, (radial, strain)) in runs.iter().enumerate() {
        same_length(radial.len()?, strain.len()?, &format!("calibrate: run {k}"))?;
        let radial = contiguous(radial);
        let strain = contiguous(strain);
        let mut chain = FeatureChain::new(&config).map_err(errors::config)?;
        py.detach(|| {
            let values = tire_dsp::Values {
                radial_mps2: &radial[..],
                strain_ue: &strain[..],
            };
            chain.push_samples(&values, |_, p| {
                if p.flags.trusted() {
                    passes.push(p.features);
                }
            });
        });
    }
    let cal =
        tire_nn::Calibration::fit(&passes, config.circumference_m, &model.calibration_prior())
            .map_err(errors::calibration)?;
    let mut record = CalibrationRecord::new(cal, surface, config.circumference_m);
    record.source = format!(
        "tirefriction {} calibrate() on {} run(s)",
        env!("CARGO_PKG_VERSION"),
        runs.len()
    );
    record.created_utc = tire_nn::train::utc_timestamp();
    Ok(Calibration { inner: record })
}

/// Registers this module's items.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Calibration>()?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    Ok(())
}
