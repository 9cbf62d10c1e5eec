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
        }
    }
}

/// `core::error::Error` (no_std), so callers can `?` it into `Box<dyn Error>` and chain it as a
/// source in their own error types.
impl core::error::Error for ConfigError {}
