//! One Python exception class per Rust error kind, all deriving from `TireFrictionError`.
//!
//! The structured fields of the Rust errors travel as attributes of the exception instance
//! (`field`, `path`, `topic`, …), so callers can act on them without parsing messages.

use std::path::Path;

use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::{PyErr, create_exception};

create_exception!(
    tirefriction,
    TireFrictionError,
    PyException,
    "Base class of every error raised by tirefriction."
);
create_exception!(
    tirefriction,
    ConfigError,
    TireFrictionError,
    "A signal-chain configuration was rejected (even window, order >= window, window above the \
     capacity, bad sample rate or circumference). Attribute `kind` names the rule."
);
create_exception!(
    tirefriction,
    ModelFormatError,
    TireFrictionError,
    "A model file could not be read, parsed or validated. Attributes: `path` (the file) and \
     `field` (JSON path of the offending field, or None)."
);
create_exception!(
    tirefriction,
    ProtocolError,
    TireFrictionError,
    "A sensor frame did not parse (bad CRC, length, version, data id, sample range). \
     Attributes: `topic`, `sequence` and `partial` (what was read before, or None) when the \
     frame came from a recording."
);
create_exception!(
    tirefriction,
    RecordingError,
    TireFrictionError,
    "An MCAP recording could not be opened or read, or one of its JSON records did not \
     parse. Attributes: `path`; `topic` when a message was at fault; `offset_bytes` where a \
     damaged file became unreadable; `partial`: what was read before the error, in the shape \
     the function returns (None when nothing was read)."
);
create_exception!(
    tirefriction,
    SimulationError,
    TireFrictionError,
    "The simulator rejected a scenario, a road or a surface table. Attribute `field` names \
     the scenario field when there is one."
);
create_exception!(
    tirefriction,
    TrainingError,
    TireFrictionError,
    "Training could not run (too few vectors, a degenerate feature, a bad label, a bad \
     setting). Attributes: `row` or `feature` when the trainer named one."
);

create_exception!(
    tirefriction,
    CalibrationError,
    TireFrictionError,
    "Reference runs cannot support a calibration: too few passes, or levels that contradict a \
     rigid high-mu surface (e.g. recorded on snow). Attribute `reason` names the kind \
     (`too_few_passes`, `contact_length`, `centripetal_ratio`, `exponent`, `scatter`, \
     `non_positive_feature`, `surface`, `prior`)."
);
create_exception!(
    tirefriction,
    CalibrationFormatError,
    TireFrictionError,
    "A calibration file could not be read, parsed or validated, or does not fit the model. \
     Attributes: `path` and `field` (JSON path, or None)."
);

/// Value of an exception attribute.
enum Attr {
    /// A string, or None.
    Text(Option<String>),
    /// An integer.
    Int(u64),
}

impl From<Option<String>> for Attr {
    fn from(v: Option<String>) -> Self {
        Attr::Text(v)
    }
}

/// Builds an exception of class `E` with `message` and sets `attrs` on the instance.
fn with_attrs<E: pyo3::PyTypeInfo>(message: String, attrs: Vec<(&str, Attr)>) -> PyErr {
    let err = PyErr::new::<E, _>(message);
    Python::attach(|py| {
        let value = err.value(py);
        for (name, v) in attrs {
            // Setting an attribute on a fresh exception instance cannot fail in practice;
            // if it did, the message still says everything.
            let _ = match v {
                Attr::Text(t) => value.setattr(name, t),
                Attr::Int(i) => value.setattr(name, i),
            };
        }
    });
    err
}

/// `tire_dsp::ConfigError` → `ConfigError` (attribute `kind`).
pub fn config(e: tire_dsp::ConfigError) -> PyErr {
    let kind = match e {
        tire_dsp::ConfigError::EvenWindow { .. } => "even_window",
        tire_dsp::ConfigError::WindowTooLarge { .. } => "window_too_large",
        tire_dsp::ConfigError::OrderTooHigh { .. } => "order_too_high",
        tire_dsp::ConfigError::IntegerOrderTooHigh { .. } => "integer_order_too_high",
        tire_dsp::ConfigError::IntegerOverflow { .. } => "integer_overflow",
        tire_dsp::ConfigError::SampleRate { .. } => "sample_rate",
        tire_dsp::ConfigError::Circumference { .. } => "circumference",
        tire_dsp::ConfigError::SaturationLevel { .. } => "saturation_level",
        tire_dsp::ConfigError::MaxAcceleration { .. } => "max_accel_mps2",
        tire_dsp::ConfigError::OutOfRange { .. } => "out_of_range",
    };
    with_attrs::<ConfigError>(e.to_string(), vec![("kind", Some(kind.to_owned()).into())])
}

/// A configuration rule checked on the Python side (same class as the Rust ones).
pub fn config_msg(kind: &str, message: String) -> PyErr {
    with_attrs::<ConfigError>(message, vec![("kind", Some(kind.to_owned()).into())])
}

/// `tire_nn::ModelError` → `ModelFormatError` (attributes `path`, `field`).
pub fn model(e: tire_nn::ModelError) -> PyErr {
    let path = match &e {
        tire_nn::ModelError::Read { path, .. }
        | tire_nn::ModelError::Write { path, .. }
        | tire_nn::ModelError::Parse { path, .. }
        | tire_nn::ModelError::Invalid { path, .. } => path.display().to_string(),
    };
    let field = e.field().map(str::to_owned);
    with_attrs::<ModelFormatError>(
        e.to_string(),
        vec![("path", Some(path).into()), ("field", field.into())],
    )
}

/// `tire_sim::SimError` → `SimulationError` (attribute `field`).
pub fn sim(e: tire_sim::SimError) -> PyErr {
    let field = match &e {
        tire_sim::SimError::InvalidScenario { field, .. } => Some((*field).to_owned()),
        tire_sim::SimError::SurfaceField { surface, field, .. } => {
            Some(format!("surfaces.{surface}.{field}"))
        }
        tire_sim::SimError::InvalidRoad { index, .. } => Some(format!("road[{index}]")),
        _ => None,
    };
    with_attrs::<SimulationError>(e.to_string(), vec![("field", field.into())])
}

/// A scenario problem found by the bindings (unknown surface name, bad JSON, …).
pub fn sim_msg(field: &str, message: String) -> PyErr {
    with_attrs::<SimulationError>(message, vec![("field", Some(field.to_owned()).into())])
}

/// `tire_nn::train::TrainError` → `TrainingError` (attributes `row`, `feature`).
pub fn train(e: tire_nn::train::TrainError) -> PyErr {
    use tire_nn::train::TrainError as T;
    let mut attrs = vec![("row", Attr::Text(None)), ("feature", Attr::Text(None))];
    match &e {
        T::BadLabel { row, .. } => attrs[0].1 = Attr::Int(*row as u64),
        T::DegenerateFeature { feature } => attrs[1].1 = Some((*feature).to_owned()).into(),
        _ => {}
    }
    with_attrs::<TrainingError>(e.to_string(), attrs)
}

/// `tire_io::record::ReplayError` → `ProtocolError` for a bad frame, `RecordingError` for
/// everything else (attributes `path`, `topic`, `sequence`).
pub fn replay(path: &Path, e: tire_io::record::ReplayError) -> PyErr {
    use tire_io::record::ReplayError as R;
    let p = Some(path.display().to_string());
    // `Open` and `Damaged` name the file themselves.
    let message = if e.is_fatal() {
        e.to_string()
    } else {
        format!("{}: {e}", path.display())
    };
    match &e {
        R::BadFrame {
            topic, sequence, ..
        } => with_attrs::<ProtocolError>(
            message,
            vec![
                ("path", p.into()),
                ("topic", Some(topic.clone()).into()),
                ("sequence", Attr::Int(u64::from(*sequence))),
                ("partial", Attr::Text(None)),
            ],
        ),
        R::BadJson { topic, .. } | R::NonFinite { topic, .. } => with_attrs::<RecordingError>(
            message,
            vec![
                ("path", p.into()),
                ("topic", Some(topic.clone()).into()),
                ("offset_bytes", Attr::Text(None)),
                ("partial", Attr::Text(None)),
            ],
        ),
        R::Open { .. } => with_attrs::<RecordingError>(
            message,
            vec![
                ("path", p.into()),
                ("topic", Attr::Text(None)),
                ("offset_bytes", Attr::Text(None)),
                ("partial", Attr::Text(None)),
            ],
        ),
        R::Damaged { offset_bytes, .. } => with_attrs::<RecordingError>(
            message,
            vec![
                ("path", p.into()),
                ("topic", Attr::Text(None)),
                ("offset_bytes", Attr::Int(*offset_bytes)),
                ("partial", Attr::Text(None)),
            ],
        ),
    }
}

/// A recording problem found outside the reader itself (e.g. while turning a recording into
/// training rows): `RecordingError` naming the file, with no byte offset or partial result.
pub fn recording_msg(path: &Path, message: String) -> PyErr {
    with_attrs::<RecordingError>(
        message,
        vec![
            ("path", Some(path.display().to_string()).into()),
            ("topic", Attr::Text(None)),
            ("offset_bytes", Attr::Text(None)),
            ("partial", Attr::Text(None)),
        ],
    )
}

/// `tire_nn::CalibrationError` → `CalibrationError` (attribute `reason`).
pub fn calibration(e: tire_nn::CalibrationError) -> PyErr {
    use tire_nn::CalibrationError as C;
    let reason = match e {
        C::TooFewPasses { .. } => "too_few_passes",
        C::NonPositiveFeature { .. } => "non_positive_feature",
        C::ContactLength { .. } => "contact_length",
        C::CentripetalRatio { .. } => "centripetal_ratio",
        C::Exponent { .. } => "exponent",
        C::Scatter { .. } => "scatter",
        C::InvalidPrior => "prior",
    };
    calibration_msg(reason, e.to_string())
}

/// A calibration problem found by the bindings (e.g. a non-reference surface).
pub fn calibration_msg(reason: &str, message: String) -> PyErr {
    with_attrs::<CalibrationError>(message, vec![("reason", Some(reason.to_owned()).into())])
}

/// `tire_nn::CalibrationFileError` → `CalibrationFormatError` (attributes `path`, `field`).
pub fn calibration_file(e: tire_nn::CalibrationFileError) -> PyErr {
    use tire_nn::CalibrationFileError as F;
    let path = match &e {
        F::Read { path, .. }
        | F::Write { path, .. }
        | F::Parse { path, .. }
        | F::Invalid { path, .. } => path.display().to_string(),
    };
    let field = e.field().map(str::to_owned);
    with_attrs::<CalibrationFormatError>(
        e.to_string(),
        vec![("path", Some(path).into()), ("field", field.into())],
    )
}

/// Registers the exception classes on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("TireFrictionError", py.get_type::<TireFrictionError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("ModelFormatError", py.get_type::<ModelFormatError>())?;
    m.add("ProtocolError", py.get_type::<ProtocolError>())?;
    m.add("RecordingError", py.get_type::<RecordingError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("TrainingError", py.get_type::<TrainingError>())?;
    m.add("CalibrationError", py.get_type::<CalibrationError>())?;
    m.add(
        "CalibrationFormatError",
        py.get_type::<CalibrationFormatError>(),
    )?;
    Ok(())
}
