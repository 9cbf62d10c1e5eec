//! Sensor installations: everything that differs from one tire, gauge and car to the next and
//! that the paper does not pin down, drawn once per installation (the per-run [`Nuisance`]
//! draw then varies each run around it).
//!
//! A model trained on one installation learns its absolute levels (the strain gauge's gain
//! above all); training on many, each expressed relative to its own calibration drive, teaches
//! the net the surface's *ratios* instead. docs/simulator.md lists the ranges and why.
//!
//! [`Nuisance`]: crate::Nuisance

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::scenario::Scenario;

/// One installation: multipliers and values applied on top of the nominal paper tire.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Installation {
    /// Rolling circumference, m (nominal 205/55R16: 1.99). The liner radius scales with it.
    pub rolling_circumference_m: f64,
    /// Static wheel load relative to the paper's 4000 N.
    pub load_factor: f64,
    /// Inflation pressure relative to the nominal 230 kPa.
    pub pressure_factor: f64,
    /// Accelerometer scale factor (1 = ideal).
    pub accel_gain: f64,
    /// Strain channel gain (gauge factor × placement × bridge amplifier), relative.
    pub strain_gain: f64,
    /// Vibration rms relative to the nominal tread.
    pub vibration_gain: f64,
    /// Texture-band centre frequency, Hz (nominal 1800).
    pub texture_centre_hz: f64,
    /// Texture-band quality factor (nominal 0.8).
    pub texture_q: f64,
    /// Share of the liner curvature fresh snow leaves in the patch (nominal 0.70): it sets
    /// the snow/cement strain ratio, which the paper does not publish.
    pub snow_curvature_retained: f64,
    /// Fresh snow's contact-length factor (paper: 2.06, +105.8 %).
    pub snow_contact_factor: f64,
    /// Fresh snow's vibration gain relative to cement (nominal 0.5; with its low-pass, σ
    /// falls by the paper's 60–73 %).
    pub snow_vibration_gain: f64,
    /// Fresh snow's porous low-pass corner, Hz (nominal 1000).
    pub snow_lowpass_hz: f64,
    /// Edge-transition width multiplier on every surface (edge shape).
    pub edge_width_factor: f64,
    /// Fresh snow's strain relative to what its retained curvature gives (nominal 1): the
    /// snow/cement strain ratio moves apart from the radial acceleration's ratio.
    #[serde(default = "nominal_snow_strain_factor")]
    pub snow_strain_factor: f64,
}

/// The nominal [`Installation::snow_strain_factor`].
fn nominal_snow_strain_factor() -> f64 {
    1.0
}

impl Default for Installation {
    /// The nominal paper tire: every factor 1, the built-in surface table.
    fn default() -> Self {
        Self {
            rolling_circumference_m: 1.99,
            load_factor: 1.0,
            pressure_factor: 1.0,
            accel_gain: 1.0,
            strain_gain: 1.0,
            vibration_gain: 1.0,
            texture_centre_hz: 1800.0,
            texture_q: 0.8,
            snow_curvature_retained: 0.70,
            snow_contact_factor: 2.06,
            snow_vibration_gain: 0.50,
            snow_lowpass_hz: 1000.0,
            edge_width_factor: 1.0,
            snow_strain_factor: nominal_snow_strain_factor(),
        }
    }
}

/// Ranges an installation is drawn from: `[low, high]`, uniform (log-uniform for the gains).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InstallationSpread {
    /// Rolling circumference, m.
    pub rolling_circumference_m: [f64; 2],
    /// Load factor.
    pub load_factor: [f64; 2],
    /// Pressure factor.
    pub pressure_factor: [f64; 2],
    /// Accelerometer gain (log-uniform).
    pub accel_gain: [f64; 2],
    /// Strain gain (log-uniform).
    pub strain_gain: [f64; 2],
    /// Vibration gain (log-uniform).
    pub vibration_gain: [f64; 2],
    /// Texture centre, Hz.
    pub texture_centre_hz: [f64; 2],
    /// Texture Q.
    pub texture_q: [f64; 2],
    /// Snow curvature retained.
    pub snow_curvature_retained: [f64; 2],
    /// Snow contact factor.
    pub snow_contact_factor: [f64; 2],
    /// Snow vibration gain.
    pub snow_vibration_gain: [f64; 2],
    /// Snow low-pass corner, Hz.
    pub snow_lowpass_hz: [f64; 2],
    /// Edge width factor.
    pub edge_width_factor: [f64; 2],
    /// Snow strain factor (log-uniform).
    #[serde(default = "default_snow_strain_factor")]
    pub snow_strain_factor: [f64; 2],
}

/// The training range of [`InstallationSpread::snow_strain_factor`].
fn default_snow_strain_factor() -> [f64; 2] {
    [0.7, 1.4]
}

impl Default for InstallationSpread {
    /// The training ranges: wide where the paper is silent (circumference 1.8–2.3 m, strain
    /// gain ×0.3–3, snow strain ratio, vibration spectrum, edge shape), centred on the paper's
    /// published ratios (W +105.8 %, σ −60–73 %) with a spread around them.
    fn default() -> Self {
        Self {
            rolling_circumference_m: [1.8, 2.3],
            load_factor: [0.8, 1.25],
            pressure_factor: [0.85, 1.15],
            accel_gain: [0.9, 1.1],
            strain_gain: [0.3, 3.0],
            vibration_gain: [0.6, 1.6],
            texture_centre_hz: [1200.0, 2400.0],
            texture_q: [0.5, 1.3],
            snow_curvature_retained: [0.45, 0.85],
            snow_contact_factor: [1.8, 2.35],
            snow_vibration_gain: [0.35, 0.65],
            snow_lowpass_hz: [700.0, 1400.0],
            edge_width_factor: [0.75, 1.35],
            snow_strain_factor: default_snow_strain_factor(),
        }
    }
}

impl Installation {
    /// Draws an installation from `spread` with `seed`.
    pub fn draw(spread: &InstallationSpread, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x1A57_A11A_7105_0000);
        let mut uniform = |r: [f64; 2]| r[0] + (r[1] - r[0]) * rng.random::<f64>();
        let log_uniform =
            |r: [f64; 2], u: &mut dyn FnMut([f64; 2]) -> f64| u([r[0].ln(), r[1].ln()]).exp();
        let s = spread;
        Self {
            rolling_circumference_m: uniform(s.rolling_circumference_m),
            load_factor: uniform(s.load_factor),
            pressure_factor: uniform(s.pressure_factor),
            accel_gain: log_uniform(s.accel_gain, &mut uniform),
            strain_gain: log_uniform(s.strain_gain, &mut uniform),
            vibration_gain: log_uniform(s.vibration_gain, &mut uniform),
            texture_centre_hz: uniform(s.texture_centre_hz),
            texture_q: uniform(s.texture_q),
            snow_curvature_retained: uniform(s.snow_curvature_retained),
            snow_contact_factor: uniform(s.snow_contact_factor),
            snow_vibration_gain: uniform(s.snow_vibration_gain),
            snow_lowpass_hz: uniform(s.snow_lowpass_hz),
            edge_width_factor: uniform(s.edge_width_factor),
            // Drawn last: the draws above stay what they were before this field existed.
            snow_strain_factor: log_uniform(s.snow_strain_factor, &mut uniform),
        }
    }

    /// Applies the installation to a scenario built on the nominal tire.
    pub fn apply(&self, scenario: &mut Scenario) {
        let nominal = crate::TireParams::default();
        let size = self.rolling_circumference_m / nominal.rolling_circumference_m;
        let t = &mut scenario.tire;
        t.rolling_circumference_m = self.rolling_circumference_m;
        t.liner_radius_m = nominal.liner_radius_m * size;
        t.static_load_n = nominal.static_load_n * self.load_factor;
        t.inflation_kpa = nominal.inflation_kpa * self.pressure_factor;
        // A larger tire at the same load flattens over a longer chord (contact length grows
        // roughly with the radius); the load and pressure exponents act on top through the
        // simulator's own laws, relative to the new static load and pressure.
        t.contact_length_m = nominal.contact_length_m
            * size.sqrt()
            * self.load_factor.powf(t.contact_load_exponent)
            * self.pressure_factor.powf(-t.contact_pressure_exponent);
        t.edge_transition_m = nominal.edge_transition_m * self.edge_width_factor;
        scenario.sensor.gain *= self.accel_gain;
        scenario.strain.bending_ue *= self.strain_gain;
        scenario.strain.membrane_ue *= self.strain_gain;
        scenario.sensor.strain_noise_ue *= self.strain_gain;
        scenario.vibration.radial_rms_ref_mps2 *= self.vibration_gain;
        scenario.vibration.texture_centre_hz = self.texture_centre_hz;
        scenario.vibration.texture_q = self.texture_q;
        let snow = &mut scenario.surfaces.fresh_snow;
        snow.patch_curvature_retained = self.snow_curvature_retained;
        snow.contact_length_factor = self.snow_contact_factor;
        snow.vibration_gain = self.snow_vibration_gain;
        snow.vibration_lowpass_hz = self.snow_lowpass_hz;
        snow.strain_factor = self.snow_strain_factor;
    }
}
