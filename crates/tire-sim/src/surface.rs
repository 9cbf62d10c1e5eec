//! Road surfaces and their parameter table (`surfaces.toml`, built in).

use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

use crate::error::SimError;

/// A kind of road surface. The paper measured [`Cement`](SurfaceKind::Cement) and
/// [`FreshSnow`](SurfaceKind::FreshSnow); the others are marked experimental in the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SurfaceKind {
    /// Dry cement pavement (paper: μ 0.75 ± 0.013).
    Cement,
    /// 50 mm of fresh snow on cement (paper: μ 0.23 ± 0.011).
    FreshSnow,
    /// Wet asphalt (experimental: literature values, not calibrated to the paper).
    WetAsphalt,
    /// Compacted snow (experimental).
    CompactedSnow,
    /// Ice (experimental).
    Ice,
}

impl SurfaceKind {
    /// Every surface kind, in table order.
    pub const ALL: [SurfaceKind; 5] = [
        SurfaceKind::Cement,
        SurfaceKind::FreshSnow,
        SurfaceKind::WetAsphalt,
        SurfaceKind::CompactedSnow,
        SurfaceKind::Ice,
    ];

    /// Index of this kind in [`SurfaceKind::ALL`] (and in per-surface arrays).
    #[inline]
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The snake_case name used in `surfaces.toml` and in data files.
    pub const fn name(self) -> &'static str {
        match self {
            SurfaceKind::Cement => "cement",
            SurfaceKind::FreshSnow => "fresh_snow",
            SurfaceKind::WetAsphalt => "wet_asphalt",
            SurfaceKind::CompactedSnow => "compacted_snow",
            SurfaceKind::Ice => "ice",
        }
    }
}

impl std::fmt::Display for SurfaceKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Physical parameters of one surface, relative to dry cement (see `surfaces.toml` and
/// docs/simulator.md for the equations each one enters).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceParams {
    /// True when the values are plausible literature figures, not the paper's measurements.
    pub experimental: bool,
    /// Friction coefficient (label, and the braking deceleration is `mu * g`).
    pub mu: f64,
    /// Run-to-run spread of `mu` (1 σ); drawn per run only when nuisance is on.
    pub mu_sd: f64,
    /// Contact length relative to the rigid-road contact length (snow sinkage: 2.06).
    pub contact_length_factor: f64,
    /// Share of the free liner curvature kept inside the patch: 0 = flattened (rigid road).
    pub patch_curvature_retained: f64,
    /// Leading-edge transition width relative to the rigid-road width.
    pub edge_width_factor_lead: f64,
    /// Trailing-edge transition width relative to the rigid-road width.
    pub edge_width_factor_trail: f64,
    /// Share of each edge's curvature excess in the sharp edge pulse (rest: shoulder).
    pub sharp_pulse_fraction: f64,
    /// Length of the broad ring-bending shoulder beyond each edge, m.
    pub shoulder_length_m: f64,
    /// Tread/texture vibration rms relative to cement at the same speed.
    pub vibration_gain: f64,
    /// Vibration rms grows as `(v / 20 km/h)^vibration_speed_exponent`.
    pub vibration_speed_exponent: f64,
    /// Corner frequency of the porous-medium low-pass on the vibration, Hz (0 = none).
    pub vibration_lowpass_hz: f64,
    /// The gauge's strain on this surface relative to what the retained liner curvature alone
    /// gives (1 = curvature only). A soft medium spreads the contact pressure and changes the
    /// tread shear, which the gauge also reads: the strain ratio and the radial acceleration's
    /// ratio need not move together. Optional in a table (default 1).
    #[serde(default = "unit_factor")]
    pub strain_factor: f64,
}

/// The default of [`SurfaceParams::strain_factor`].
fn unit_factor() -> f64 {
    1.0
}

impl SurfaceParams {
    /// Checks ranges; `surface` names the table entry in the error.
    fn validate(&self, surface: SurfaceKind) -> Result<(), SimError> {
        let checks: [(&'static str, f64, f64, f64); 12] = [
            ("mu", self.mu, 0.0, 2.0),
            ("mu_sd", self.mu_sd, 0.0, 0.5),
            (
                "contact_length_factor",
                self.contact_length_factor,
                0.2,
                5.0,
            ),
            (
                "patch_curvature_retained",
                self.patch_curvature_retained,
                0.0,
                0.95,
            ),
            (
                "edge_width_factor_lead",
                self.edge_width_factor_lead,
                0.2,
                6.0,
            ),
            (
                "edge_width_factor_trail",
                self.edge_width_factor_trail,
                0.2,
                6.0,
            ),
            ("sharp_pulse_fraction", self.sharp_pulse_fraction, 0.0, 1.0),
            ("shoulder_length_m", self.shoulder_length_m, 0.02, 0.6),
            ("vibration_gain", self.vibration_gain, 0.0, 10.0),
            (
                "vibration_speed_exponent",
                self.vibration_speed_exponent,
                0.0,
                4.0,
            ),
            (
                "vibration_lowpass_hz",
                self.vibration_lowpass_hz,
                0.0,
                1.0e5,
            ),
            ("strain_factor", self.strain_factor, 0.1, 5.0),
        ];
        for (field, value, min, max) in checks {
            if !(value.is_finite() && value >= min && value <= max) {
                return Err(SimError::SurfaceField {
                    surface,
                    field,
                    value,
                    min,
                    max,
                });
            }
        }
        Ok(())
    }
}

/// The per-surface parameter table. [`SurfaceTable::builtin`] is the committed
/// `surfaces.toml`; [`SurfaceTable::from_toml_str`] reads a user's own table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceTable {
    /// Dry cement (paper).
    pub cement: SurfaceParams,
    /// Fresh snow (paper).
    pub fresh_snow: SurfaceParams,
    /// Wet asphalt (experimental).
    pub wet_asphalt: SurfaceParams,
    /// Compacted snow (experimental).
    pub compacted_snow: SurfaceParams,
    /// Ice (experimental).
    pub ice: SurfaceParams,
}

/// The built-in table's TOML text.
pub const BUILTIN_SURFACES_TOML: &str = include_str!("surfaces.toml");

impl SurfaceTable {
    /// The committed table (`crates/tire-sim/src/surfaces.toml`), parsed once.
    pub fn builtin() -> &'static SurfaceTable {
        static TABLE: OnceLock<SurfaceTable> = OnceLock::new();
        TABLE.get_or_init(|| {
            // The file is compiled in and checked by a unit test; failing here is a build bug.
            SurfaceTable::from_toml_str(BUILTIN_SURFACES_TOML)
                .expect("built-in surfaces.toml is valid (tested)")
        })
    }

    /// Parses and validates a surface table in the `surfaces.toml` format.
    pub fn from_toml_str(text: &str) -> Result<SurfaceTable, SimError> {
        let table: SurfaceTable =
            toml::from_str(text).map_err(|e| SimError::SurfaceToml(Box::new(e)))?;
        for kind in SurfaceKind::ALL {
            table.get(kind).validate(kind)?;
        }
        Ok(table)
    }

    /// Parameters of one surface.
    #[inline]
    pub fn get(&self, kind: SurfaceKind) -> &SurfaceParams {
        match kind {
            SurfaceKind::Cement => &self.cement,
            SurfaceKind::FreshSnow => &self.fresh_snow,
            SurfaceKind::WetAsphalt => &self.wet_asphalt,
            SurfaceKind::CompactedSnow => &self.compacted_snow,
            SurfaceKind::Ice => &self.ice,
        }
    }

    /// Mutable parameters of one surface (for sensitivity studies).
    pub fn get_mut(&mut self, kind: SurfaceKind) -> &mut SurfaceParams {
        match kind {
            SurfaceKind::Cement => &mut self.cement,
            SurfaceKind::FreshSnow => &mut self.fresh_snow,
            SurfaceKind::WetAsphalt => &mut self.wet_asphalt,
            SurfaceKind::CompactedSnow => &mut self.compacted_snow,
            SurfaceKind::Ice => &mut self.ice,
        }
    }
}

impl Default for SurfaceTable {
    fn default() -> Self {
        *SurfaceTable::builtin()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_table_parses_and_marks_only_paper_surfaces_as_measured() {
        let t = SurfaceTable::from_toml_str(BUILTIN_SURFACES_TOML).unwrap();
        assert!(!t.cement.experimental && !t.fresh_snow.experimental);
        assert!(t.wet_asphalt.experimental && t.compacted_snow.experimental && t.ice.experimental);
        assert_eq!(t.cement.mu, 0.75);
        assert_eq!(t.fresh_snow.mu, 0.23);
        assert_eq!(t.fresh_snow.contact_length_factor, 2.06);
    }

    #[test]
    fn out_of_range_field_is_named_in_the_error() {
        let bad = BUILTIN_SURFACES_TOML.replacen("mu = 0.23", "mu = -1.0", 1);
        let err = SurfaceTable::from_toml_str(&bad).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("fresh_snow") && msg.contains("mu"), "{msg}");
    }

    #[test]
    fn a_table_without_strain_factor_reads_it_as_one_and_a_bad_one_is_named() {
        let older = BUILTIN_SURFACES_TOML.replace("strain_factor = 1.0\n", "");
        assert!(!older.contains("strain_factor ="));
        let t = SurfaceTable::from_toml_str(&older).unwrap();
        assert!(
            SurfaceKind::ALL
                .iter()
                .all(|k| t.get(*k).strain_factor == 1.0)
        );
        assert_eq!(&t, SurfaceTable::builtin());
        let bad = BUILTIN_SURFACES_TOML.replacen("strain_factor = 1.0", "strain_factor = 0.0", 1);
        let msg = SurfaceTable::from_toml_str(&bad).unwrap_err().to_string();
        assert!(
            msg.contains("cement") && msg.contains("strain_factor"),
            "{msg}"
        );
    }

    #[test]
    fn unknown_field_is_rejected() {
        let bad = BUILTIN_SURFACES_TOML.replacen("[ice]", "[ice]\nfoo = 1.0", 1);
        assert!(matches!(
            SurfaceTable::from_toml_str(&bad),
            Err(SimError::SurfaceToml(_))
        ));
    }
}
