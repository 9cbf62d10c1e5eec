//! Errors of the simulator (all raised at construction; the sample path cannot fail).

use crate::surface::SurfaceKind;

/// Why a scenario or a surface table was rejected.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A scenario parameter is outside its valid range.
    #[error("scenario field `{field}` = {value} is invalid: {reason}")]
    InvalidScenario {
        /// Dotted path of the field, e.g. `tire.liner_radius_m`.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What the field must satisfy.
        reason: &'static str,
    },
    /// A road definition is unusable.
    #[error("road segment {index}: {reason}")]
    InvalidRoad {
        /// Index of the offending segment.
        index: usize,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A surface table field is outside its valid range.
    #[error("surface table: `{surface}.{field}` = {value} is outside [{min}, {max}]")]
    SurfaceField {
        /// Table entry.
        surface: SurfaceKind,
        /// Field name.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// Smallest accepted value.
        min: f64,
        /// Largest accepted value.
        max: f64,
    },
    /// The surface table is not valid TOML for the expected layout (the message names the
    /// key and line).
    #[error("surface table: {0}")]
    SurfaceToml(Box<toml::de::Error>),
}
