//! The in-tire signal simulator (tire-sim) with its ground truth.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use tire_sim::{Road, RoadSegment, Scenario, SurfaceKind};

use crate::errors;

/// A road given from Python: a preset/surface name, or `(start_m, surface)` segments.
#[derive(FromPyObject)]
enum RoadIn {
    /// `"paper_site"` or a surface name (uniform road).
    Name(String),
    /// Segments `(start_m, surface_name)`, strictly increasing starts.
    Segments(Vec<(f64, String)>),
}

fn surface(name: &str) -> PyResult<SurfaceKind> {
    SurfaceKind::ALL
        .into_iter()
        .find(|k| k.name() == name)
        .ok_or_else(|| {
            let known: Vec<&str> = SurfaceKind::ALL.iter().map(|k| k.name()).collect();
            errors::sim_msg(
                "road",
                format!("unknown surface {name:?}; known: {}", known.join(", ")),
            )
        })
}

fn road(r: &RoadIn) -> PyResult<Road> {
    match r {
        RoadIn::Name(n) if n == "paper_site" => Ok(Road::paper_site()),
        RoadIn::Name(n) => Ok(Road::uniform(surface(n)?)),
        RoadIn::Segments(segs) => {
            let segments = segs
                .iter()
                .map(|(start_m, s)| {
                    Ok(RoadSegment {
                        start_m: *start_m,
                        surface: surface(s)?,
                    })
                })
                .collect::<PyResult<Vec<_>>>()?;
            Road::new(segments).map_err(errors::sim)
        }
    }
}

fn json_to_py<'py>(py: Python<'py>, v: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Simulates an in-tire sensor run (all data simulated: there is no public recording).
///
/// Args:
///     speed_kmh: constant speed, or the initial speed with ``braking=True``, km/h.
///     braking: brake at μ·g of the surface under the tire, from 3.2 m before the paper
///         site's snow, until standstill (the paper's braking test).
///     duration_s: length of the run, s (default: cross the paper site's snow and 6 m
///         beyond at constant speed; up to 30 s or standstill when braking).
///     road: ``"paper_site"`` (cement, 5 m of fresh snow from 10 m, cement), a surface
///         name (``"cement"``, ``"fresh_snow"``, ``"wet_asphalt"``, ``"compacted_snow"``,
///         ``"ice"``) for a uniform road, or a list of ``(start_m, surface)`` segments.
///     seed: every random draw (nuisance, phase, noise); same seed → same run.
///     nuisance: randomise tire/sensor nuisance parameters (off = nominal tire).
///     fs: sample rate, Hz.
///     scenario: a full ``tire_sim::Scenario`` as JSON text (overrides everything else);
///         the returned ``"scenario"`` key has this form.
///
/// Returns:
///     dict of numpy arrays, one value per sample: ``time_s``, ``radial_mps2``,
///     ``tangential_mps2``, ``lateral_mps2``, ``accel_counts`` (n, 3) int16 ADXL372 counts
///     (x tangential, y lateral, z radial), ``strain_ue``, ``saturated``; ground truth
///     ``speed_mps``, ``mu``, ``surface_index`` (into ``surface_names``), ``in_patch``,
///     ``radial_clean_mps2``; ``passes`` (dict of arrays, one per true contact-patch pass:
///     ``entry_s``, ``exit_s``, ``contact_length_m``, ``speed_mps``, ``mu``,
///     ``surface_index``, ``footprint_m``, ``load_n``); ``fs``; ``scenario`` (JSON text) and
///     ``params`` (the run's drawn nuisance values).
///
/// Raises:
///     SimulationError: an invalid scenario, road or surface name (``.field`` says which).
#[pyfunction]
#[pyo3(signature = (speed_kmh = 20.0, *, braking = false, duration_s = None, road = None, seed = 0, nuisance = true, fs = 8000.0, scenario = None))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    speed_kmh: f64,
    braking: bool,
    duration_s: Option<f64>,
    road: Option<RoadIn>,
    seed: u64,
    nuisance: bool,
    fs: f64,
    scenario: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario: Scenario = match scenario {
        Some(text) => serde_json::from_str(text)
            .map_err(|e| errors::sim_msg("scenario", format!("scenario JSON: {e}")))?,
        None => {
            let mut s = if braking {
                Scenario::paper_braking(speed_kmh, seed)
            } else {
                Scenario::paper_constant(speed_kmh, seed)
            };
            if let Some(r) = &road {
                s.road = self::road(r)?;
                if !braking && duration_s.is_none() {
                    // A uniform or custom road has no snow to cross: default to 2 s.
                    s.duration_s = 2.0;
                }
            }
            if let Some(d) = duration_s {
                s.duration_s = d;
            }
            s.sample_rate_hz = fs;
            if !nuisance {
                s = s.without_nuisance();
            }
            s
        }
    };
    let run = py
        .detach(|| tire_sim::simulate(&scenario))
        .map_err(errors::sim)?;

    let d = PyDict::new(py);
    let f64s = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
    d.set_item("fs", run.sample_rate_hz)?;
    d.set_item("time_s", PyArray1::from_slice(py, &run.time_s))?;
    d.set_item("radial_mps2", f64s(&run.radial_mps2).into_pyarray(py))?;
    d.set_item(
        "tangential_mps2",
        f64s(&run.tangential_mps2).into_pyarray(py),
    )?;
    d.set_item("lateral_mps2", f64s(&run.lateral_mps2).into_pyarray(py))?;
    let counts: Vec<i16> = run.accel_counts.iter().flatten().copied().collect();
    let counts = Array2::from_shape_vec((run.accel_counts.len(), 3), counts)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    d.set_item("accel_counts", counts.into_pyarray(py))?;
    d.set_item("strain_ue", f64s(&run.strain_ue).into_pyarray(py))?;
    d.set_item("saturated", PyArray1::from_slice(py, &run.saturated))?;
    d.set_item("speed_mps", f64s(&run.speed_mps).into_pyarray(py))?;
    d.set_item("mu", f64s(&run.mu).into_pyarray(py))?;
    let idx: Vec<u8> = run.surface.iter().map(|s| s.index() as u8).collect();
    d.set_item("surface_index", idx.into_pyarray(py))?;
    let names: Vec<&str> = SurfaceKind::ALL.iter().map(|k| k.name()).collect();
    d.set_item("surface_names", PyTuple::new(py, names)?)?;
    d.set_item("in_patch", PyArray1::from_slice(py, &run.in_patch))?;
    d.set_item(
        "radial_clean_mps2",
        f64s(&run.radial_clean_mps2).into_pyarray(py),
    )?;

    let p = PyDict::new(py);
    let passes = &run.passes;
    p.set_item(
        "entry_s",
        passes
            .iter()
            .map(|t| t.entry_s)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    p.set_item(
        "exit_s",
        passes
            .iter()
            .map(|t| t.exit_s)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    p.set_item(
        "contact_length_m",
        passes
            .iter()
            .map(|t| f64::from(t.contact_length_m))
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    p.set_item(
        "speed_mps",
        passes
            .iter()
            .map(|t| f64::from(t.speed_mps))
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    p.set_item(
        "mu",
        passes
            .iter()
            .map(|t| f64::from(t.mu))
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    p.set_item(
        "surface_index",
        passes
            .iter()
            .map(|t| t.surface.index() as u8)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    p.set_item(
        "footprint_m",
        passes
            .iter()
            .map(|t| t.footprint_m)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    p.set_item(
        "load_n",
        passes
            .iter()
            .map(|t| f64::from(t.load_n))
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item("passes", p)?;

    let text = serde_json::to_string(&scenario)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    d.set_item("scenario", text)?;
    match &run.params {
        Some(params) => d.set_item("params", json_to_py(py, params)?)?,
        None => d.set_item("params", py.None())?,
    }
    Ok(d)
}

/// Registers this module's items.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add(
        "SURFACE_NAMES",
        PyTuple::new(m.py(), SurfaceKind::ALL.iter().map(|k| k.name()))?,
    )?;
    Ok(())
}
