//! `[chain]` and `[chain.edges]`: serde mirrors of [`tire_dsp::ChainConfig`] and
//! [`tire_dsp::EdgeConfig`], so the no_std chain needs no serde. Their defaults are the
//! chain's own, taken through `From`; `tire_dsp` judges the values ([`super::Config::validate`]
//! names the field).

use serde::Deserialize;

/// `[chain]`: the serde mirror of [`tire_dsp::ChainConfig`], every field optional with the
/// chain's own default; `tire_dsp` validates it ([`super::Config::validate`] names the field).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChainSettings {
    /// Sample rate of every channel, Hz.
    pub sample_rate_hz: f32,
    /// Savitzky–Golay window, samples (odd).
    pub smoothing_window: usize,
    /// Savitzky–Golay polynomial order (< window).
    pub smoothing_order: usize,
    /// Rolling circumference used to turn the revolution period into speed, m.
    pub circumference_m: f32,
    /// |raw radial| at or above this marks the sample clipped, m/s².
    pub clip_level_mps2: f32,
    /// Bound of the revolution-period check, m/s².
    pub max_accel_mps2: f32,
    /// `[chain.edges]`: the contact-patch edge detector.
    pub edges: EdgeSettings,
}

/// `[chain.edges]`: the serde mirror of [`tire_dsp::EdgeConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EdgeSettings {
    /// Edge-timing derivative window as a fraction of the patch duration.
    pub window_fraction: f32,
    /// Largest edge-timing derivative window, samples (odd).
    pub max_window: usize,
    /// Pass detection depth as a fraction of the centripetal level.
    pub detect_fraction: f32,
    /// Off-patch level tracker time constant as a fraction of the revolution period.
    pub level_tau_fraction: f32,
    /// Remove the edge-timing window bias with a running mean edge shape.
    pub bias_correction: bool,
    /// Time the edges on the strain channel where it is clear of its noise.
    pub strain_edges: bool,
}

/// `Default` from the chain's type and `From` both ways, field by field: one list of fields
/// per mirror, so a field added to one side and not the other fails to compile.
macro_rules! mirror {
    ($mirror:ty, $chain:ty, [$($field:ident),*], [$($nested:ident),*]) => {
        impl Default for $mirror {
            fn default() -> Self {
                <$chain>::default().into()
            }
        }

        impl From<$chain> for $mirror {
            fn from(c: $chain) -> Self {
                Self {
                    $($field: c.$field,)*
                    $($nested: c.$nested.into(),)*
                }
            }
        }

        impl From<$mirror> for $chain {
            fn from(c: $mirror) -> Self {
                Self {
                    $($field: c.$field,)*
                    $($nested: c.$nested.into(),)*
                }
            }
        }
    };
}

mirror!(
    ChainSettings,
    tire_dsp::ChainConfig,
    [
        sample_rate_hz,
        smoothing_window,
        smoothing_order,
        circumference_m,
        clip_level_mps2,
        max_accel_mps2
    ],
    [edges]
);

mirror!(
    EdgeSettings,
    tire_dsp::EdgeConfig,
    [
        window_fraction,
        max_window,
        detect_fraction,
        level_tau_fraction,
        bias_correction,
        strain_edges
    ],
    []
);
