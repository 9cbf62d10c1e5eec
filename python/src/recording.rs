//! Reading MCAP recordings (tire-io `Replay`) into numpy arrays.

use std::collections::BTreeMap;
use std::path::PathBuf;

use numpy::IntoPyArray;
use numpy::ndarray::Array2;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tire_io::Frame;
use tire_io::record::{Replay, ReplayError, ReplayItem};
use tire_io::records::{EstimateRecord, FeatureRecord};

use crate::errors;

/// Samples and frame headers of one `/tire/W/frames` topic.
#[derive(Default)]
struct FrameColumns {
    wheel: u8,
    node_id: u16,
    sample_rate_hz: u16,
    sample_index: Vec<i64>,
    accel_counts: Vec<i16>,
    /// Per sample: whether its frame's layout carries x and y (layout 1).
    has_xy: Vec<bool>,
    strain_ue: Vec<f64>,
    saturated: Vec<bool>,
    source_flags: Vec<u8>,
    frame_sequence: Vec<u16>,
    frame_first_sample: Vec<i64>,
    frame_flags: Vec<u8>,
    frame_data_id: Vec<u8>,
    frame_sample_count: Vec<u8>,
    frame_log_time_ns: Vec<u64>,
    frame_publish_time_ns: Vec<u64>,
    /// Unwrapping of the 32-bit sample counter.
    last_counter: Option<u32>,
    wraps: i64,
}

impl FrameColumns {
    fn append(&mut self, log_time_ns: u64, publish_time_ns: u64, frame: &Frame) {
        let h = &frame.header;
        self.wheel = h.wheel.0;
        self.node_id = h.node_id;
        self.sample_rate_hz = h.sample_rate_hz;
        // The counter wraps at 2³² (6.2 days at 8 kHz); a large backward step is a wrap,
        // a small one a reordered or repeated frame.
        if let Some(last) = self.last_counter
            && h.first_sample < last
            && last - h.first_sample > u32::MAX / 2
        {
            self.wraps += 1;
        }
        self.last_counter = Some(h.first_sample);
        let first = i64::from(h.first_sample) + (self.wraps << 32);
        let has_xy = frame.layout().carries_xy();
        for (k, s) in frame.samples().iter().enumerate() {
            self.sample_index.push(first + k as i64);
            self.accel_counts.extend_from_slice(&s.accel_counts);
            self.has_xy.push(has_xy);
            self.strain_ue.push(f64::from(s.strain_ue()));
            // Per sample, as the daemon and `tire sim` feed the chain (the frame's
            // ACCEL_SATURATED flag stays available in `frame_flags`).
            self.saturated.push(s.accel_saturated());
            self.source_flags.push(h.flags.bits());
        }
        self.frame_sequence.push(h.sequence);
        self.frame_first_sample.push(first);
        self.frame_flags.push(h.flags.bits());
        self.frame_data_id.push(h.data_id);
        self.frame_sample_count.push(h.sample_count);
        self.frame_log_time_ns.push(log_time_ns);
        self.frame_publish_time_ns.push(publish_time_ns);
    }

    fn into_dict(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let d = PyDict::new(py);
        let fs = f64::from(self.sample_rate_hz.max(1));
        let n = self.sample_index.len();
        d.set_item("kind", "frames")?;
        d.set_item("wheel", self.wheel)?;
        d.set_item("node_id", self.node_id)?;
        d.set_item("fs", fs)?;
        let time_s: Vec<f64> = self.sample_index.iter().map(|&i| i as f64 / fs).collect();
        d.set_item("time_s", time_s.into_pyarray(py))?;
        // Layout 2 does not carry x and y: NaN in m/s² (the counts hold 0 there).
        let accel_mps2: Vec<f64> = self
            .accel_counts
            .iter()
            .enumerate()
            .map(|(i, &c)| {
                if i % 3 < 2 && !self.has_xy[i / 3] {
                    f64::NAN
                } else {
                    f64::from(c) * f64::from(tire_io::protocol::ACCEL_MPS2_PER_COUNT)
                }
            })
            .collect();
        let radial: Vec<f64> = accel_mps2.iter().skip(2).step_by(3).copied().collect();
        let shape_err = |e: numpy::ndarray::ShapeError| {
            pyo3::exceptions::PyRuntimeError::new_err(e.to_string())
        };
        d.set_item(
            "accel_counts",
            Array2::from_shape_vec((n, 3), self.accel_counts)
                .map_err(shape_err)?
                .into_pyarray(py),
        )?;
        d.set_item(
            "accel_mps2",
            Array2::from_shape_vec((n, 3), accel_mps2)
                .map_err(shape_err)?
                .into_pyarray(py),
        )?;
        d.set_item("radial_mps2", radial.into_pyarray(py))?;
        d.set_item("sample_index", self.sample_index.into_pyarray(py))?;
        d.set_item("strain_ue", self.strain_ue.into_pyarray(py))?;
        d.set_item("saturated", self.saturated.into_pyarray(py))?;
        d.set_item("source_flags", self.source_flags.into_pyarray(py))?;
        d.set_item("frame_sequence", self.frame_sequence.into_pyarray(py))?;
        d.set_item(
            "frame_first_sample",
            self.frame_first_sample.into_pyarray(py),
        )?;
        d.set_item("frame_flags", self.frame_flags.into_pyarray(py))?;
        d.set_item("frame_data_id", self.frame_data_id.into_pyarray(py))?;
        d.set_item(
            "frame_sample_count",
            self.frame_sample_count.into_pyarray(py),
        )?;
        d.set_item("frame_log_time_ns", self.frame_log_time_ns.into_pyarray(py))?;
        d.set_item(
            "frame_publish_time_ns",
            self.frame_publish_time_ns.into_pyarray(py),
        )?;
        Ok(d)
    }
}

/// The five feature columns of feature records, `(n, 5)` in `FEATURE_NAMES` order.
fn feature_matrix<'py>(
    py: Python<'py>,
    records: &[&FeatureRecord],
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let flat: Vec<f64> = records
        .iter()
        .flat_map(|r| r.to_array().map(f64::from))
        .collect();
    Ok(Array2::from_shape_vec((records.len(), 5), flat)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?
        .into_pyarray(py))
}

fn features_dict<'py>(
    py: Python<'py>,
    rows: &[(u64, FeatureRecord)],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("kind", "features")?;
    set_column(&d, "time_s", rows, |_, r| r.time_s)?;
    set_column(&d, "speed_mps", rows, |_, r| f64::from(r.speed_mps))?;
    set_column(&d, "strain_peak_ue", rows, |_, r| {
        f64::from(r.strain_peak_ue)
    })?;
    set_column(&d, "contact_length_m", rows, |_, r| {
        f64::from(r.contact_length_m)
    })?;
    set_column(&d, "accel_pp_mps2", rows, |_, r| f64::from(r.accel_pp_mps2))?;
    set_column(&d, "sigma_mps2", rows, |_, r| f64::from(r.sigma_mps2))?;
    let recs: Vec<&FeatureRecord> = rows.iter().map(|(_, r)| r).collect();
    d.set_item("features", feature_matrix(py, &recs)?)?;
    set_column(&d, "flags", rows, |_, r| r.flags)?;
    set_column(&d, "wheel", rows, |_, r| r.wheel)?;
    set_column(&d, "log_time_ns", rows, |t, _| t)?;
    Ok(d)
}

/// Puts one numpy column of `rows` (log time, record) under `key`.
fn set_column<'py, R, T: numpy::Element>(
    d: &Bound<'py, PyDict>,
    key: &str,
    rows: &[(u64, R)],
    value: impl Fn(u64, &R) -> T,
) -> PyResult<()> {
    let column: Vec<T> = rows.iter().map(|(t, r)| value(*t, r)).collect();
    d.set_item(key, column.into_pyarray(d.py()))
}

fn estimates_dict<'py>(
    py: Python<'py>,
    rows: &[(u64, EstimateRecord)],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("kind", "estimate")?;
    set_column(&d, "time_s", rows, |_, r| r.time_s)?;
    set_column(&d, "mu", rows, |_, r| f64::from(r.mu))?;
    set_column(&d, "confidence", rows, |_, r| f64::from(r.confidence))?;
    set_column(&d, "flags", rows, |_, r| r.flags)?;
    d.set_item(
        "flag_names",
        rows.iter()
            .map(|(_, r)| r.flag_names.clone())
            .collect::<Vec<_>>(),
    )?;
    let recs: Vec<&FeatureRecord> = rows.iter().map(|(_, r)| &r.features).collect();
    d.set_item("features", feature_matrix(py, &recs)?)?;
    set_column(&d, "wheel", rows, |_, r| r.wheel)?;
    set_column(&d, "log_time_ns", rows, |t, _| t)?;
    Ok(d)
}

enum Topic {
    Frames(Box<FrameColumns>),
    Features(Vec<(u64, FeatureRecord)>),
    Estimate(Vec<(u64, EstimateRecord)>),
}

/// Reads every tire-io channel of an MCAP recording into numpy arrays.
///
/// Returns:
///     dict topic → dict. ``/tire/W/frames``: ``kind="frames"``, ``wheel``, ``node_id``,
///     ``fs``; per sample ``sample_index`` (the node's counter, unwrapped), ``time_s``
///     (= sample_index / fs), ``accel_counts`` (n, 3) int16, ``accel_mps2`` (n, 3),
///     ``radial_mps2``, ``strain_ue``, ``saturated``, ``source_flags`` (the flags byte of
///     the sample's frame, for ``Estimator.process``); per frame ``frame_sequence``,
///     ``frame_first_sample``, ``frame_flags``, ``frame_data_id`` (the frame layout, 1 or
///     2; layout 2 carries no x/y: their counts read 0 and ``accel_mps2`` NaN),
///     ``frame_sample_count``,
///     ``frame_log_time_ns``, ``frame_publish_time_ns``. ``/tire/W/features``:
///     ``kind="features"``, ``time_s``, one column per feature, ``features`` (n, 5),
///     ``flags``, ``wheel``, ``log_time_ns``. ``/tire/W/estimate``: ``kind="estimate"``,
///     ``time_s``, ``mu``, ``confidence``, ``flags``, ``flag_names``, ``features`` (n, 5),
///     ``wheel``, ``log_time_ns``. Every topic carries ``rejected``: messages refused and
///     skipped (corrupt frame, bad JSON, a NaN/∞ number). Samples are in file order; gaps show in
///     ``sample_index`` (pass it to ``Estimator.process``).
///
/// Args:
///     path: the recording.
///     strict: raise on the first bad message instead of counting and skipping it.
///
/// Raises:
///     RecordingError: the file cannot be opened, or is damaged or not MCAP
///         (``.offset_bytes``: where it became unreadable); with ``strict``, also a JSON
///         record that does not parse or holds NaN/∞ (``.topic``). ``.partial`` holds what
///         was read before the error, in the shape returned here.
///     ProtocolError: with ``strict``, a frame message that does not parse (``.topic``,
///         ``.sequence``, ``.partial``).
#[pyfunction]
#[pyo3(signature = (path, strict = false))]
fn read_mcap(py: Python<'_>, path: PathBuf, strict: bool) -> PyResult<Bound<'_, PyDict>> {
    let mut rejected: BTreeMap<String, u64> = BTreeMap::new();
    let (topics, failure) = py.detach(|| {
        let mut topics: BTreeMap<String, Topic> = BTreeMap::new();
        let replay = match Replay::open(&path) {
            Ok(r) => r,
            Err(e) => return (topics, Some(e)),
        };
        for item in replay {
            let m = match item {
                Ok(m) => m,
                // A bad message (corrupt frame, bad JSON, NaN/∞ record) is refused at the
                // boundary, counted on its topic and skipped, unless the caller is strict;
                // the replay goes on with the next message, so nothing else is lost.
                Err(
                    ReplayError::BadFrame { topic, .. }
                    | ReplayError::BadJson { topic, .. }
                    | ReplayError::NonFinite { topic, .. },
                ) if !strict => {
                    *rejected.entry(topic).or_insert(0u64) += 1;
                    continue;
                }
                // Damage (or a strict refusal) ends the reading; what came before is kept
                // for the exception's `partial`.
                Err(e) => return (topics, Some(e)),
            };
            let entry = topics.entry(m.topic.clone());
            match m.item {
                ReplayItem::Frame(f) => {
                    if let Topic::Frames(c) = entry.or_insert_with(|| Topic::Frames(Box::default()))
                    {
                        c.append(m.log_time_ns, m.publish_time_ns, &f);
                    }
                }
                ReplayItem::Features(r) => {
                    if let Topic::Features(v) = entry.or_insert_with(|| Topic::Features(Vec::new()))
                    {
                        v.push((m.log_time_ns, r));
                    }
                }
                ReplayItem::Estimate(r) => {
                    if let Topic::Estimate(v) = entry.or_insert_with(|| Topic::Estimate(Vec::new()))
                    {
                        v.push((m.log_time_ns, r));
                    }
                }
            }
        }
        (topics, None)
    });
    let out = PyDict::new(py);
    for (topic, t) in topics {
        let d = match t {
            Topic::Frames(c) => c.into_dict(py)?,
            Topic::Features(v) => features_dict(py, &v)?,
            Topic::Estimate(v) => estimates_dict(py, &v)?,
        };
        d.set_item("rejected", rejected.remove(&topic).unwrap_or(0))?;
        out.set_item(topic, d)?;
    }
    // Topics whose every message was refused still say so.
    for (topic, n) in rejected {
        let d = PyDict::new(py);
        let kind = topic.rsplit('/').next().unwrap_or("").to_owned();
        d.set_item("kind", kind)?;
        d.set_item("rejected", n)?;
        out.set_item(topic, d)?;
    }
    match failure {
        None => Ok(out),
        Some(e) => Err(with_partial(py, errors::replay(&path, e), &out)),
    }
}

/// Puts what was read before an error on the exception (`partial`), unless nothing was.
fn with_partial(py: Python<'_>, err: PyErr, partial: &Bound<'_, PyDict>) -> PyErr {
    if !partial.is_empty() {
        // Setting an attribute on a fresh exception cannot fail in practice; the message
        // still says everything if it did.
        let _ = err.value(py).setattr("partial", partial);
    }
    err
}

/// The metadata records of an MCAP recording: ``{name: {key: value}}``.
///
/// ``tire sim --out`` writes one named ``"tire_sim"`` with a ``note`` (data are simulated),
/// the ``command`` and ``scenario_W`` per wheel: the full scenario as JSON, which
/// ``simulate(scenario=...)`` turns back into the exact run with its ground truth.
///
/// Raises:
///     RecordingError: the file cannot be opened or is damaged (``.offset_bytes``; the
///         metadata read before the damage in ``.partial``).
#[pyfunction]
fn read_mcap_metadata(
    py: Python<'_>,
    path: PathBuf,
) -> PyResult<BTreeMap<String, BTreeMap<String, String>>> {
    match py.detach(|| tire_io::record::read_metadata(&path)) {
        Ok(m) => Ok(m),
        Err((e, partial)) => {
            let partial = partial.into_pyobject(py)?;
            Err(with_partial(py, errors::replay(&path, e), &partial))
        }
    }
}

/// One label file or several.
#[derive(FromPyObject)]
enum LabelFiles {
    One(PathBuf),
    Many(Vec<PathBuf>),
}

/// One calibration or several (one per wheel).
#[derive(FromPyObject)]
enum Calibrations<'py> {
    One(PyRef<'py, crate::calibration::Calibration>),
    Many(Vec<PyRef<'py, crate::calibration::Calibration>>),
}

/// Dataset rows from a recording's raw frames and a label file, as ``tire dataset
/// --recording PATH --labels LABELS`` writes them: one entry per kept pass, in the CSV's
/// columns (numbers as float64/int64 arrays, text as lists of str), plus ``features`` (n×5,
/// ``FEATURE_NAMES`` order) and ``counts`` (per wheel: passes found, kept and dropped).
///
/// ``labels`` is a label file (or a list of them; see docs/field-data.md): CSV with columns
/// ``wheel,start_s,end_s,surface,mu`` in sensor time, optionally ``recording``. The work is
/// done by the same Rust code as the command (``tire_cli::field``). Raises
/// ``RecordingError`` for an unreadable recording and ``ValueError`` naming file, line and
/// field for a bad label file.
///
/// ``calibration`` (a ``Calibration`` or a list, one per wheel, as ``tire dataset
/// --calibration``): the rows then carry each wheel's reference in ``ref_eps_peak_ue``,
/// ``ref_W_m``, ``ref_A_pp_mps2`` and ``ref_sigma_mps2`` (NaN without one), and a labelled
/// wheel no calibration is for raises ``ValueError``.
#[pyfunction]
#[pyo3(signature = (path, labels, *, min_speed_kmh = None, calibration = None))]
fn features_from_recording<'py>(
    py: Python<'py>,
    path: PathBuf,
    labels: LabelFiles,
    min_speed_kmh: Option<f64>,
    calibration: Option<Calibrations<'py>>,
) -> PyResult<Bound<'py, PyDict>> {
    use tire_cli::CliError;
    use tire_cli::dataset::DatasetConfig;
    let labels = match labels {
        LabelFiles::One(p) => vec![p],
        LabelFiles::Many(v) => v,
    };
    let config = DatasetConfig::default();
    let min_speed = min_speed_kmh.unwrap_or(config.min_speed_kmh);
    let recordings = [path.clone()];
    let mut calibrations = tire_cli::field::WheelCalibrations::default();
    let given = match calibration {
        None => Vec::new(),
        Some(Calibrations::One(c)) => vec![c],
        Some(Calibrations::Many(v)) => v,
    };
    for (k, c) in given.into_iter().enumerate() {
        calibrations
            .insert(PathBuf::from(format!("calibration[{k}]")), c.inner.clone())
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    }
    let result = py.detach(|| {
        tire_cli::field::dataset_from_recordings(
            &recordings,
            &labels,
            &config.chain,
            &calibrations,
            min_speed,
        )
    });
    let (rows, outcomes) = result.map_err(|e| match e {
        CliError::Csv { .. } | CliError::Usage(_) => {
            pyo3::exceptions::PyValueError::new_err(e.to_string())
        }
        other => errors::recording_msg(&path, other.to_string()),
    })?;
    let d = PyDict::new(py);
    let f64s = |f: &dyn Fn(&tire_cli::dataset::DatasetRow) -> f64| -> Vec<f64> {
        rows.iter().map(f).collect()
    };
    d.set_item(
        "run",
        rows.iter()
            .map(|r| i64::from(r.run))
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "run_seed",
        rows.iter()
            .map(|r| r.run_seed)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    d.set_item(
        "condition",
        rows.iter().map(|r| r.condition.clone()).collect::<Vec<_>>(),
    )?;
    d.set_item("nominal_kmh", f64s(&|r| r.nominal_kmh).into_pyarray(py))?;
    d.set_item(
        "surface",
        rows.iter().map(|r| r.surface.clone()).collect::<Vec<_>>(),
    )?;
    d.set_item("entry_s", f64s(&|r| r.entry_s).into_pyarray(py))?;
    d.set_item("exit_s", f64s(&|r| r.exit_s).into_pyarray(py))?;
    for (k, name) in ["V_mps", "eps_peak_ue", "W_m", "A_pp_mps2", "sigma_mps2"]
        .iter()
        .enumerate()
    {
        d.set_item(
            *name,
            f64s(&|r| f64::from(r.features.to_array()[k])).into_pyarray(py),
        )?;
    }
    for (k, name) in tire_cli::dataset::CSV_REFERENCE_COLUMNS.iter().enumerate() {
        d.set_item(
            *name,
            f64s(&|r| r.reference.map_or(f64::NAN, |x| f64::from(x[k]))).into_pyarray(py),
        )?;
    }
    d.set_item("mu", f64s(&|r| f64::from(r.mu)).into_pyarray(py))?;
    d.set_item(
        "true_speed_mps",
        f64s(&|r| f64::from(r.true_speed_mps)).into_pyarray(py),
    )?;
    d.set_item(
        "true_contact_length_m",
        f64s(&|r| f64::from(r.true_contact_length_m)).into_pyarray(py),
    )?;
    d.set_item("true_entry_s", f64s(&|r| r.true_entry_s).into_pyarray(py))?;
    d.set_item("true_exit_s", f64s(&|r| r.true_exit_s).into_pyarray(py))?;
    d.set_item(
        "wheel",
        rows.iter().map(|r| r.wheel.clone()).collect::<Vec<_>>(),
    )?;
    d.set_item(
        "group",
        rows.iter().map(|r| r.group.clone()).collect::<Vec<_>>(),
    )?;
    let mut features = Array2::<f64>::zeros((rows.len(), 5));
    for (i, r) in rows.iter().enumerate() {
        for (k, x) in r.features.to_array().iter().enumerate() {
            features[[i, k]] = f64::from(*x);
        }
    }
    d.set_item("features", features.into_pyarray(py))?;
    let counts = PyDict::new(py);
    for o in &outcomes {
        for (wheel, c) in &o.passes {
            let w = PyDict::new(py);
            w.set_item("passes", c.passes)?;
            w.set_item("kept", c.kept)?;
            w.set_item("untrusted", c.untrusted)?;
            w.set_item("too_slow", c.too_slow)?;
            w.set_item("unlabelled", c.unlabelled)?;
            w.set_item("straddling", c.straddling)?;
            counts.set_item(wheel.short_name().to_string(), w)?;
        }
    }
    d.set_item("counts", counts)?;
    Ok(d)
}

/// Registers this module's items.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(features_from_recording, m)?)?;
    m.add_function(wrap_pyfunction!(read_mcap, m)?)?;
    m.add_function(wrap_pyfunction!(read_mcap_metadata, m)?)?;
    Ok(())
}
