//! The JSON calibration file (`std`): one file per wheel, versioned, validated field by field.
//!
//! docs/calibration.md documents the schema. As for the model file, every error names the file
//! and the field (a JSON path such as `features[2].scale`), so a daemon handed a bad
//! calibration stops at start-up with a message the operator can act on.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::json_file::{self, FileProblem, JsonFileError};

use crate::calibration::{
    Calibration, REFERENCE_SPEED_MPS, REFERENCED, REFERENCED_NAMES, ReferenceCurve,
};

/// Value of the `format` field.
pub const CALIBRATION_FORMAT_NAME: &str = "tire-friction-calibration";
/// The one `format_version` this build reads and writes.
pub const CALIBRATION_FORMAT_VERSION: u32 = 1;
/// Units of the referenced features, in [`REFERENCED_NAMES`] order.
pub const REFERENCED_UNITS: [&str; REFERENCED] = ["µε", "m", "m/s²", "m/s²"];

/// A calibration file that could not be read, parsed, validated or written.
pub type CalibrationFileError = JsonFileError<CalibrationProblem>;

/// What is wrong with a field of a calibration file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationProblem {
    /// `format` is not [`CALIBRATION_FORMAT_NAME`].
    #[error("expected \"{CALIBRATION_FORMAT_NAME}\", found {found:?}")]
    Format {
        /// The value found.
        found: String,
    },
    /// `format_version` is not one this build reads.
    #[error(
        "unsupported format version {found} (this build reads version {CALIBRATION_FORMAT_VERSION})"
    )]
    Version {
        /// The value found.
        found: u32,
    },
    /// A name or unit differs from what the feature order requires.
    #[error("expected {expected:?}, found {found:?}")]
    Name {
        /// Required value.
        expected: &'static str,
        /// Value found.
        found: String,
    },
    /// A list has the wrong number of entries.
    #[error("expected {expected} entries, found {found}")]
    Length {
        /// Entries required.
        expected: usize,
        /// Entries present.
        found: usize,
    },
    /// A number is NaN or infinite.
    #[error("not a finite number")]
    NonFinite,
    /// A number outside its range.
    #[error("{value} is outside {range}")]
    Range {
        /// Value found.
        value: f32,
        /// Accepted range.
        range: &'static str,
    },
}

impl FileProblem for CalibrationProblem {
    const FILE: &'static str = "calibration file";
}

/// One referenced feature's curve, as serialised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurveSpec {
    /// Feature name (`eps_peak`, `W`, `A_pp`, `sigma`, in that order).
    pub name: String,
    /// Unit of `scale`.
    pub unit: String,
    /// Level at `reference_speed_mps`, in `unit`.
    pub scale: f32,
    /// Speed exponent.
    pub exponent: f32,
    /// Rms of the log-residual of the fit.
    pub residual_rms: f32,
}

/// The whole calibration file, as serialised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    /// Always [`CALIBRATION_FORMAT_NAME`].
    pub format: String,
    /// Always [`CALIBRATION_FORMAT_VERSION`].
    pub format_version: u32,
    /// Wheel the calibration was made for (e.g. `"FL"`), or empty.
    #[serde(default)]
    pub wheel: String,
    /// Reference surface it was driven on (e.g. `"cement"`).
    pub surface: String,
    /// Rolling circumference the chain measured V and W with, m (0: not recorded).
    pub rolling_circumference_m: f32,
    /// Speed the curves are normalised at, m/s (always 10 in this version).
    pub reference_speed_mps: f32,
    /// Slowest and fastest pass kept, m/s.
    pub speed_range_mps: [f32; 2],
    /// Passes fitted.
    pub passes: u32,
    /// True when the exponents were fitted (two or more speeds), false when from the prior.
    pub exponents_fitted: bool,
    /// The four curves.
    pub features: Vec<CurveSpec>,
    /// Where the calibration came from (tool, input), free text.
    #[serde(default)]
    pub source: String,
    /// UTC creation time, RFC 3339.
    #[serde(default)]
    pub created_utc: String,
}

/// A validated calibration file: the curves plus what the file says about them.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationRecord {
    /// The curves.
    pub calibration: Calibration,
    /// Wheel name (may be empty).
    pub wheel: String,
    /// Reference surface.
    pub surface: String,
    /// Rolling circumference used, m (0: not recorded).
    pub rolling_circumference_m: f32,
    /// Provenance text.
    pub source: String,
    /// Creation time.
    pub created_utc: String,
}

type Result<T> = std::result::Result<T, CalibrationFileError>;

impl CalibrationFile {
    /// Validates every field; `path` only labels errors.
    pub fn validate(&self, path: &Path) -> Result<CalibrationRecord> {
        let err = |field: String, problem| CalibrationFileError::Invalid {
            path: path.to_path_buf(),
            field,
            problem,
        };
        let finite = |field: String, v: f32| {
            if v.is_finite() {
                Ok(v)
            } else {
                Err(err(field, CalibrationProblem::NonFinite))
            }
        };
        let positive = |field: String, v: f32| {
            let v = finite(field.clone(), v)?;
            if v > 0.0 {
                Ok(v)
            } else {
                Err(err(
                    field,
                    CalibrationProblem::Range {
                        value: v,
                        range: "(0, ∞)",
                    },
                ))
            }
        };
        if self.format != CALIBRATION_FORMAT_NAME {
            return Err(err(
                "format".into(),
                CalibrationProblem::Format {
                    found: self.format.clone(),
                },
            ));
        }
        if self.format_version != CALIBRATION_FORMAT_VERSION {
            return Err(err(
                "format_version".into(),
                CalibrationProblem::Version {
                    found: self.format_version,
                },
            ));
        }
        let circumference = finite(
            "rolling_circumference_m".into(),
            self.rolling_circumference_m,
        )?;
        if !(circumference == 0.0 || (0.5..=5.0).contains(&circumference)) {
            return Err(err(
                "rolling_circumference_m".into(),
                CalibrationProblem::Range {
                    value: circumference,
                    range: "0 or [0.5, 5] m",
                },
            ));
        }
        let v0 = finite("reference_speed_mps".into(), self.reference_speed_mps)?;
        if v0 != REFERENCE_SPEED_MPS {
            return Err(err(
                "reference_speed_mps".into(),
                CalibrationProblem::Range {
                    value: v0,
                    range: "{10} (this version)",
                },
            ));
        }
        let lo = positive("speed_range_mps[0]".into(), self.speed_range_mps[0])?;
        let hi = positive("speed_range_mps[1]".into(), self.speed_range_mps[1])?;
        if lo > hi {
            return Err(err(
                "speed_range_mps".into(),
                CalibrationProblem::Range {
                    value: lo,
                    range: "[0, speed_range_mps[1]]",
                },
            ));
        }
        if self.features.len() != REFERENCED {
            return Err(err(
                "features".into(),
                CalibrationProblem::Length {
                    expected: REFERENCED,
                    found: self.features.len(),
                },
            ));
        }
        let mut curves = [ReferenceCurve::default(); REFERENCED];
        for (k, f) in self.features.iter().enumerate() {
            let at = |name: &str| format!("features[{k}].{name}");
            for (field, expected, found) in [
                ("name", REFERENCED_NAMES[k], &f.name),
                ("unit", REFERENCED_UNITS[k], &f.unit),
            ] {
                if found != expected {
                    return Err(err(
                        at(field),
                        CalibrationProblem::Name {
                            expected,
                            found: found.clone(),
                        },
                    ));
                }
            }
            let exponent = finite(at("exponent"), f.exponent)?;
            if exponent.abs() > 5.0 {
                return Err(err(
                    at("exponent"),
                    CalibrationProblem::Range {
                        value: exponent,
                        range: "[-5, 5]",
                    },
                ));
            }
            let residual = finite(at("residual_rms"), f.residual_rms)?;
            if residual < 0.0 {
                return Err(err(
                    at("residual_rms"),
                    CalibrationProblem::Range {
                        value: residual,
                        range: "[0, ∞)",
                    },
                ));
            }
            curves[k] = ReferenceCurve {
                scale: positive(at("scale"), f.scale)?,
                exponent,
                residual_rms: residual,
            };
        }
        Ok(CalibrationRecord {
            calibration: Calibration {
                curves,
                speed_range_mps: [lo, hi],
                passes: self.passes,
                exponents_fitted: self.exponents_fitted,
            },
            wheel: self.wheel.clone(),
            surface: self.surface.clone(),
            rolling_circumference_m: circumference,
            source: self.source.clone(),
            created_utc: self.created_utc.clone(),
        })
    }
}

impl CalibrationRecord {
    /// A record of a freshly fitted calibration.
    pub fn new(calibration: Calibration, surface: &str, rolling_circumference_m: f32) -> Self {
        Self {
            calibration,
            wheel: String::new(),
            surface: surface.to_owned(),
            rolling_circumference_m,
            source: String::new(),
            created_utc: String::new(),
        }
    }

    /// Reads and validates a calibration file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        Self::from_json(&json_file::read(path)?, path)
    }

    /// Parses and validates calibration JSON; `path` only labels errors.
    pub fn from_json(text: &str, path: &Path) -> Result<Self> {
        let file: CalibrationFile = json_file::parse(text, path)?;
        file.validate(path)
    }

    /// The serialisable form.
    pub fn to_file(&self) -> CalibrationFile {
        let c = &self.calibration;
        CalibrationFile {
            format: CALIBRATION_FORMAT_NAME.to_owned(),
            format_version: CALIBRATION_FORMAT_VERSION,
            wheel: self.wheel.clone(),
            surface: self.surface.clone(),
            rolling_circumference_m: self.rolling_circumference_m,
            reference_speed_mps: REFERENCE_SPEED_MPS,
            speed_range_mps: c.speed_range_mps,
            passes: c.passes,
            exponents_fitted: c.exponents_fitted,
            features: (0..REFERENCED)
                .map(|k| CurveSpec {
                    name: REFERENCED_NAMES[k].to_owned(),
                    unit: REFERENCED_UNITS[k].to_owned(),
                    scale: c.curves[k].scale,
                    exponent: c.curves[k].exponent,
                    residual_rms: c.curves[k].residual_rms,
                })
                .collect(),
            source: self.source.clone(),
            created_utc: self.created_utc.clone(),
        }
    }

    /// Pretty-printed JSON.
    pub fn to_json(&self) -> String {
        json_file::to_pretty(&self.to_file())
    }

    /// Writes the calibration as pretty JSON.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        json_file::write(path.as_ref(), &self.to_json())
    }

    /// One line saying what was fitted from what.
    pub fn summary(&self) -> String {
        let c = &self.calibration;
        format!(
            "calibration on {} from {} passes at {:.0}–{:.0} km/h ({}): eps_peak {:.0} µε, W {:.3} m, \
             A_pp {:.0} m/s², sigma {:.2} m/s² at {:.0} km/h",
            if self.surface.is_empty() {
                "?"
            } else {
                &self.surface
            },
            c.passes,
            c.speed_range_mps[0] * 3.6,
            c.speed_range_mps[1] * 3.6,
            if c.exponents_fitted {
                "speed exponents fitted"
            } else {
                "one speed: exponents from the prior"
            },
            c.curves[0].scale,
            c.curves[1].scale,
            c.curves[2].scale,
            c.curves[3].scale,
            REFERENCE_SPEED_MPS * 3.6,
        )
    }
}
