//! The values drawn once per run: nuisance factors and each surface's μ.

use std::f64::consts::{PI, TAU};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::scenario::Scenario;
use crate::surface::SurfaceKind;

/// The values drawn for one run (nominal ones when nuisance is off).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunParams {
    /// Sensor angle from the contact centre at t = 0, rad, in [−π, π).
    pub initial_angle_rad: f64,
    /// Contact-length factor (nuisance ±15 %).
    pub contact_length_scale: f64,
    /// Static wheel load, N.
    pub static_load_n: f64,
    /// Inflation pressure, kPa.
    pub inflation_kpa: f64,
    /// Leading-edge width factor.
    pub lead_width_scale: f64,
    /// Trailing-edge width factor.
    pub trail_width_scale: f64,
    /// Pulse offset and half-width factor.
    pub pulse_geometry_scale: f64,
    /// Added to every surface's sharp-pulse fraction.
    pub sharp_fraction_delta: f64,
    /// Shoulder-length factor.
    pub shoulder_scale: f64,
    /// Texture band centre, Hz.
    pub texture_centre_hz: f64,
    /// Texture band Q.
    pub texture_q: f64,
    /// Vibration rms factor.
    pub vibration_gain_scale: f64,
    /// Added to every surface's vibration speed exponent.
    pub vibration_exponent_delta: f64,
    /// Tread pitch, m.
    pub tread_pitch_m: f64,
    /// Accelerometer noise rms, m/s².
    pub noise_rms_mps2: f64,
    /// Accelerometer gain.
    pub sensor_gain: f64,
    /// Strain sensitivity factor.
    pub strain_gain: f64,
    /// μ of every surface, indexed by [`SurfaceKind::index`].
    pub mu: [f64; 5],
}

impl RunParams {
    /// Draws the run's values from the scenario's seed (stream 0), nominal ones for every
    /// factor whose nuisance is off. Every draw is made either way, so that switching one
    /// nuisance off does not change the others.
    pub(super) fn draw(sc: &Scenario) -> RunParams {
        let mut draw = ChaCha8Rng::seed_from_u64(sc.seed);
        draw.set_stream(0);
        let n = &sc.nuisance;
        let on = n.enabled;
        let angle0: f64 = draw.random::<f64>() * TAU - PI;
        RunParams {
            initial_angle_rad: sc.initial_angle_rad.map(wrap_angle).unwrap_or(angle0),
            contact_length_scale: uniform(&mut draw, on, n.contact_length_rel),
            static_load_n: sc.tire.static_load_n * uniform(&mut draw, on, n.load_rel),
            inflation_kpa: sc.tire.inflation_kpa * uniform(&mut draw, on, n.pressure_rel),
            lead_width_scale: uniform(&mut draw, on, n.edge_width_rel),
            trail_width_scale: uniform(&mut draw, on, n.edge_width_rel),
            pulse_geometry_scale: uniform(&mut draw, on, n.pulse_geometry_rel),
            sharp_fraction_delta: offset(&mut draw, on, n.sharp_fraction_abs),
            shoulder_scale: uniform(&mut draw, on, n.shoulder_rel),
            texture_centre_hz: sc.vibration.texture_centre_hz
                * uniform(&mut draw, on, n.vibration_spectrum_rel),
            texture_q: sc.vibration.texture_q * uniform(&mut draw, on, n.vibration_spectrum_rel),
            vibration_gain_scale: uniform(&mut draw, on, n.vibration_gain_rel),
            vibration_exponent_delta: offset(&mut draw, on, n.vibration_exponent_abs),
            tread_pitch_m: sc.vibration.tread_pitch_m * uniform(&mut draw, on, n.tread_pitch_rel),
            noise_rms_mps2: sc.sensor.noise_rms_mps2(sc.sample_rate_hz)
                * uniform(&mut draw, on, n.noise_rel),
            sensor_gain: sc.sensor.gain * uniform(&mut draw, on, n.sensor_gain_rel),
            strain_gain: uniform(&mut draw, on, n.strain_gain_rel),
            mu: SurfaceKind::ALL.map(|kind| {
                let p = sc.surfaces.get(kind);
                let z: f64 = draw.sample(StandardNormal);
                if on && n.draw_mu {
                    (p.mu + p.mu_sd * z).max(0.01)
                } else {
                    p.mu
                }
            }),
        }
    }
}

pub(super) fn uniform(rng: &mut ChaCha8Rng, on: bool, rel: f64) -> f64 {
    // Always consume the draw so that the stream does not depend on `enabled`.
    let u: f64 = rng.random::<f64>() * 2.0 - 1.0;
    if on { 1.0 + rel * u } else { 1.0 }
}

fn offset(rng: &mut ChaCha8Rng, on: bool, abs: f64) -> f64 {
    let u: f64 = rng.random::<f64>() * 2.0 - 1.0;
    if on { abs * u } else { 0.0 }
}

fn wrap_angle(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
}
