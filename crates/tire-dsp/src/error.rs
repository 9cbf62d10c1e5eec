//! Configuration errors (small `Copy` enum with a real `Display`; no_std).

use core::fmt;

/// Why a filter, detector or chain configuration was rejected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ConfigError {
    /// Savitzky–Golay windows must be odd so the smoothed sample sits at the window centre.
    EvenWindow {
        /// The rejected window length, samples.
        window: usize,
    },
    /// The window does not fit the fixed capacity chosen at compile time.
    WindowTooLarge {
        /// The rejected window length, samples.
        window: usize,
        /// The capacity (const generic) of the filter type.
        max: usize,
    },
    /// A least-squares polynomial fit needs more points than coefficients.
    OrderTooHigh {
        /// The rejected polynomial order.
        order: usize,
        /// The window it was asked for.
        window: usize,
    },
    /// The exact integer path supports polynomial orders up to this maximum.
    IntegerOrderTooHigh {
        /// The rejected polynomial order.
        order: usize,
        /// Largest supported order.
        max: usize,
    },
    /// The exact integer combination could overflow `i128` for 16-bit inputs.
    IntegerOverflow {
        /// Window length, samples.
        window: usize,
        /// Polynomial order.
        order: usize,
    },
    /// The sample rate must be finite and positive.
    SampleRate {
        /// The rejected sample rate, Hz.
        hz: f32,
    },
    /// The rolling circumference must be finite and positive.
    Circumference {
        /// The rejected circumference, m.
        m: f32,
    },
    /// The saturation level must be finite and positive.
    SaturationLevel {
        /// The rejected level, m/s².
        mps2: f32,
    },
    /// The acceleration bound of the period check must be finite and positive.
    MaxAcceleration {
        /// The rejected bound, m/s².
        mps2: f32,
    },
    /// An edge-detector setting outside its range.
    OutOfRange {
        /// The field, as its path in [`ChainConfig`](crate::ChainConfig)
        /// (`edges.detect_fraction`).
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// The accepted range, in words.
        expected: &'static str,
    },
}

impl ConfigError {
    /// The [`ChainConfig`](crate::ChainConfig) field the error is about, as its path
    /// (`smoothing_window`, `edges.max_window`): for a caller that names the setting in its
    /// own configuration file.
    pub fn field(&self) -> &'static str {
        match *self {
            Self::EvenWindow { .. } | Self::WindowTooLarge { .. } => "smoothing_window",
            Self::OrderTooHigh { .. } | Self::IntegerOrderTooHigh { .. } => "smoothing_order",
            Self::IntegerOverflow { .. } => "smoothing_window",
            Self::SampleRate { .. } => "sample_rate_hz",
            Self::Circumference { .. } => "circumference_m",
            Self::SaturationLevel { .. } => "clip_level_mps2",
            Self::MaxAcceleration { .. } => "max_accel_mps2",
            Self::OutOfRange { field, .. } => field,
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::EvenWindow { window } => {
                write!(f, "Savitzky–Golay window must be odd, got {window} samples")
            }
            Self::WindowTooLarge { window, max } => {
                write!(
                    f,
                    "window of {window} samples exceeds this filter's capacity of {max}"
                )
            }
            Self::OrderTooHigh { order, window } => write!(
                f,
                "polynomial order {order} needs a window longer than {order} samples, got {window}"
            ),
            Self::IntegerOrderTooHigh { order, max } => write!(
                f,
                "the exact integer path supports polynomial orders up to {max}, got {order}"
            ),
            Self::IntegerOverflow { window, order } => write!(
                f,
                "exact integer Savitzky–Golay ({window}, {order}) could overflow i128 for 16-bit input"
            ),
            Self::SampleRate { hz } => write!(f, "sample rate must be finite and > 0 Hz, got {hz}"),
            Self::Circumference { m } => {
                write!(f, "rolling circumference must be finite and > 0 m, got {m}")
            }
            Self::SaturationLevel { mps2 } => {
                write!(
                    f,
                    "saturation level must be finite and > 0 m/s², got {mps2}"
                )
            }
            Self::MaxAcceleration { mps2 } => {
                write!(
                    f,
                    "period-check acceleration bound must be finite and > 0 m/s², got {mps2}"
                )
            }
            Self::OutOfRange {
                field,
                value,
                expected,
            } => write!(f, "{field} must be {expected}, got {value}"),
        }
    }
}

/// `core::error::Error` (no_std), so callers can `?` it into `Box<dyn Error>` and chain it as a
/// source in their own error types.
impl core::error::Error for ConfigError {}
