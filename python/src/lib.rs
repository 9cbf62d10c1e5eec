//! Python bindings for the tire-friction chain (`tirefriction._tirefriction`).
//!
//! A thin layer: every computation is a call into the core crates (`tire-dsp`, `tire-nn`,
//! `tire-sim`, `tire-io`), which know nothing of Python. Arrays cross as numpy float64 (the
//! chain itself runs in f32, as on the ECU); long loops release the GIL.

mod calibration;
mod dsp;
mod errors;
mod fir;
mod fresh;
mod nn;
mod recording;
mod sim;

use pyo3::prelude::*;

/// The compiled core of the `tirefriction` package.
#[pymodule]
fn _tirefriction(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    dsp::register(m)?;
    nn::register(m)?;
    calibration::register(m)?;
    sim::register(m)?;
    recording::register(m)?;
    Ok(())
}
