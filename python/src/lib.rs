//! Python bindings for the tire-friction chain (`tirefriction._tirefriction`).
use pyo3::prelude::*;

/// The compiled core of the `tirefriction` package.
#[pymodule]
fn _tirefriction(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
