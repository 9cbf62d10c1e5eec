//! What to simulate: speed profile, road, tire, sensor, nuisance ranges, seed.

use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::road::{PAPER_SNOW_LENGTH_M, PAPER_SNOW_START_M, Road};
use crate::surface::SurfaceTable;

/// Standard gravity, m/s².
pub const STANDARD_GRAVITY_MPS2: f64 = 9.80665;

/// Converts km/h to m/s.
#[inline]
pub fn kmh_to_mps(speed_kmh: f64) -> f64 {
    speed_kmh / 3.6
}

/// When a braking manoeuvre begins.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum BrakeStart {
    /// When the contact centre reaches this road position, m.
    AtPosition {
        /// Road position, m.
        position_m: f64,
    },
    /// At this time since the start of the run, s.
    AtTime {
        /// Time, s.
        time_s: f64,
    },
}

/// Vehicle speed over the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SpeedProfile {
    /// Constant speed.
    Constant {
        /// Speed, m/s.
        speed_mps: f64,
    },
    /// Constant speed `initial_mps` until `start`, then braking at `mu * g` of the surface
    /// under the contact patch (ABS-limited steady deceleration, the paper's definition of
    /// μ), reached after a linear brake-force rise over `ramp_s`.
    Braking {
        /// Speed before braking, m/s.
        initial_mps: f64,
        /// When braking starts.
        start: BrakeStart,
        /// Brake-force rise time (0 = a step), s.
        ramp_s: f64,
    },
}

/// What happens when a braking run reaches standstill.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum StopBehaviour {
    /// The iterator ends at the first sample with zero speed.
    End,
    /// The wheel stands still and samples continue until `duration_s`.
    Hold,
}

/// Tire geometry, load and the rigid-road contact-patch shape (nominal values; the nuisance
/// draw perturbs them per run).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TireParams {
    /// Rolling circumference (distance per revolution), m. 205/55R16: 1.99 m.
    pub rolling_circumference_m: f64,
    /// Radius of the inner liner at the sensor, m.
    pub liner_radius_m: f64,
    /// Static vertical wheel load, N (paper: about 4000 N, half load).
    pub static_load_n: f64,
    /// Inflation pressure, kPa.
    pub inflation_kpa: f64,
    /// Contact length on a rigid road at `static_load_n` and `inflation_kpa`, m.
    pub contact_length_m: f64,
    /// Contact length ∝ (load / static load)^this.
    pub contact_load_exponent: f64,
    /// Contact length ∝ (inflation / nominal inflation)^(−this).
    pub contact_pressure_exponent: f64,
    /// Half-width of the leading-edge liner transition on a rigid road, m.
    pub edge_transition_m: f64,
    /// Distance of the sharp edge pulse's centre outside the transition centre, in units of
    /// the transition half-width.
    pub pulse_offset_widths: f64,
    /// Half-width of the sharp edge pulse, in units of the transition half-width.
    pub pulse_half_width_widths: f64,
    /// Share of the liner curvature missing in the patch that the free part of the
    /// circumference takes up uniformly (raising the off-patch level slightly); the rest
    /// returns in the edge pulses and tails.
    pub closure_global_share: f64,
}

impl Default for TireParams {
    fn default() -> Self {
        TireParams {
            rolling_circumference_m: 1.99,
            liner_radius_m: 0.30,
            static_load_n: 4000.0,
            inflation_kpa: 230.0,
            contact_length_m: 0.12,
            contact_load_exponent: 0.7,
            contact_pressure_exponent: 0.7,
            edge_transition_m: 0.008,
            pulse_offset_widths: 1.0,
            pulse_half_width_widths: 1.8,
            closure_global_share: 0.4,
        }
    }
}

impl TireParams {
    /// Effective rolling radius, m.
    #[inline]
    pub fn rolling_radius_m(&self) -> f64 {
        self.rolling_circumference_m / std::f64::consts::TAU
    }
}

/// Vehicle data used for load transfer while braking (the sensor wheel is a front wheel).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleParams {
    /// Vehicle mass, kg (paper: VW Magotan, 1625 kg).
    pub mass_kg: f64,
    /// Centre-of-gravity height, m.
    pub cg_height_m: f64,
    /// Wheelbase, m.
    pub wheelbase_m: f64,
    /// Apply longitudinal load transfer to the (front) sensor wheel when braking.
    pub load_transfer: bool,
}

impl Default for VehicleParams {
    fn default() -> Self {
        VehicleParams {
            mass_kg: 1625.0,
            cg_height_m: 0.55,
            wheelbase_m: 2.80,
            load_transfer: true,
        }
    }
}

/// ADXL372-like accelerometer and the strain-gauge channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorParams {
    /// Accelerometer noise density, g/√Hz (ADXL372 datasheet: about 5.3 mg/√Hz).
    pub noise_density_g_per_rthz: f64,
    /// Noise bandwidth, Hz (capped at half the sample rate).
    pub noise_bandwidth_hz: f64,
    /// Accelerometer scale factor (1 = ideal; the nuisance draw perturbs it).
    pub gain: f64,
    /// Size of one count, m/s² (ADXL372: 100 mg/LSB).
    pub lsb_mps2: f64,
    /// Largest magnitude in counts before clipping (±200 g → 2000).
    pub clip_counts: i16,
    /// Strain-gauge noise, µε rms.
    pub strain_noise_ue: f64,
    /// Strain gauge + bridge amplifier bandwidth (one-pole), Hz.
    pub strain_bandwidth_hz: f64,
}

impl Default for SensorParams {
    fn default() -> Self {
        SensorParams {
            noise_density_g_per_rthz: 5.3e-3,
            noise_bandwidth_hz: 3200.0,
            gain: 1.0,
            lsb_mps2: 0.1 * STANDARD_GRAVITY_MPS2,
            clip_counts: 2000,
            strain_noise_ue: 2.0,
            strain_bandwidth_hz: 1500.0,
        }
    }
}

impl SensorParams {
    /// Accelerometer white-noise rms, m/s², at a given sample rate.
    pub fn noise_rms_mps2(&self, sample_rate_hz: f64) -> f64 {
        self.noise_density_g_per_rthz
            * STANDARD_GRAVITY_MPS2
            * self.noise_bandwidth_hz.min(0.5 * sample_rate_hz).sqrt()
    }
}

/// Tread-block / texture vibration and carcass ringing (cement values; surfaces scale them).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VibrationParams {
    /// Radial vibration rms in the patch on cement at 20 km/h, m/s².
    pub radial_rms_ref_mps2: f64,
    /// Centre frequency of the texture/belt band, Hz.
    pub texture_centre_hz: f64,
    /// Quality factor of the texture band.
    pub texture_q: f64,
    /// Tread-block pitch along the circumference, m (tone at v / pitch).
    pub tread_pitch_m: f64,
    /// Share of the vibration variance in the tread-block tone (rest: texture band).
    pub tread_tone_share: f64,
    /// Vibration envelope outside the patch (carcass ringing), relative to in-patch.
    pub envelope_baseline: f64,
    /// Length over which the envelope decays beyond each edge, m.
    pub envelope_taper_m: f64,
    /// Tangential vibration rms / radial.
    pub tangential_ratio: f64,
    /// Lateral vibration rms / radial.
    pub lateral_ratio: f64,
}

impl Default for VibrationParams {
    fn default() -> Self {
        VibrationParams {
            radial_rms_ref_mps2: 20.0,
            texture_centre_hz: 1800.0,
            texture_q: 0.8,
            tread_pitch_m: 0.03,
            tread_tone_share: 0.3,
            envelope_baseline: 0.2,
            envelope_taper_m: 0.08,
            tangential_ratio: 0.6,
            lateral_ratio: 0.3,
        }
    }
}

/// Strain model: bending of the liner plus membrane tension in the patch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StrainParams {
    /// Bending strain per unit of lost normalised curvature (flat patch → this value), µε.
    pub bending_ue: f64,
    /// Membrane tension strain in the patch at static load, µε.
    pub membrane_ue: f64,
    /// Share of the sharp edge pulse the gauge sees (its length averages the pulse).
    pub gauge_pulse_share: f64,
}

impl Default for StrainParams {
    fn default() -> Self {
        StrainParams {
            bending_ue: 800.0,
            membrane_ue: 150.0,
            gauge_pulse_share: 0.5,
        }
    }
}

/// Ranges of the nuisance parameters drawn once per run (uniform, relative ±range unless
/// noted). `enabled = false` uses every nominal value (calibration).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Nuisance {
    /// Master switch.
    pub enabled: bool,
    /// Contact length, relative (docs/method.md §5: ±15 %).
    pub contact_length_rel: f64,
    /// Pass-to-pass contact-length jitter, relative.
    pub contact_length_pass_rel: f64,
    /// Static load, relative.
    pub load_rel: f64,
    /// Inflation pressure, relative.
    pub pressure_rel: f64,
    /// Edge transition width, relative (leading and trailing drawn independently).
    pub edge_width_rel: f64,
    /// Pulse offset and half-width, relative.
    pub pulse_geometry_rel: f64,
    /// Sharp-pulse fraction, absolute ±.
    pub sharp_fraction_abs: f64,
    /// Shoulder length, relative.
    pub shoulder_rel: f64,
    /// Texture centre frequency and Q, relative.
    pub vibration_spectrum_rel: f64,
    /// Vibration rms, relative.
    pub vibration_gain_rel: f64,
    /// Vibration speed exponent, absolute ±.
    pub vibration_exponent_abs: f64,
    /// Tread pitch, relative.
    pub tread_pitch_rel: f64,
    /// Sensor noise density, relative.
    pub noise_rel: f64,
    /// Accelerometer gain, relative.
    pub sensor_gain_rel: f64,
    /// Strain sensitivity, relative.
    pub strain_gain_rel: f64,
    /// Draw each surface's μ from N(mu, mu_sd) of the table.
    pub draw_mu: bool,
}

impl Nuisance {
    /// Everything at nominal values (for calibration and unit tests).
    pub const fn off() -> Nuisance {
        Nuisance {
            enabled: false,
            ..Nuisance::DEFAULT
        }
    }

    const DEFAULT: Nuisance = Nuisance {
        enabled: true,
        contact_length_rel: 0.15,
        contact_length_pass_rel: 0.01,
        load_rel: 0.10,
        pressure_rel: 0.10,
        edge_width_rel: 0.30,
        pulse_geometry_rel: 0.25,
        sharp_fraction_abs: 0.08,
        shoulder_rel: 0.25,
        vibration_spectrum_rel: 0.30,
        vibration_gain_rel: 0.25,
        vibration_exponent_abs: 0.25,
        tread_pitch_rel: 0.10,
        noise_rel: 0.25,
        sensor_gain_rel: 0.03,
        strain_gain_rel: 0.10,
        draw_mu: true,
    };
}

impl Default for Nuisance {
    /// On, with the docs/method.md §5 ranges (dataset generation).
    fn default() -> Self {
        Nuisance::DEFAULT
    }
}

/// Everything that defines one simulated run. Same scenario (including `seed`) → bit-identical
/// output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    /// Sample rate of every channel, Hz (paper: 8000).
    pub sample_rate_hz: f64,
    /// Length of the run, s (a braking run with [`StopBehaviour::End`] may end earlier).
    pub duration_s: f64,
    /// Speed profile.
    pub speed: SpeedProfile,
    /// Road.
    pub road: Road,
    /// Road position of the contact centre at t = 0, m.
    pub start_position_m: f64,
    /// Seed of every random draw (nuisance, phase, noise).
    pub seed: u64,
    /// Sensor angle from the contact centre at t = 0, rad (None: drawn from the seed).
    pub initial_angle_rad: Option<f64>,
    /// Nuisance ranges.
    pub nuisance: Nuisance,
    /// Tire.
    pub tire: TireParams,
    /// Vehicle.
    pub vehicle: VehicleParams,
    /// Sensor.
    pub sensor: SensorParams,
    /// Vibration.
    pub vibration: VibrationParams,
    /// Strain.
    pub strain: StrainParams,
    /// Surface table.
    pub surfaces: SurfaceTable,
    /// What a braking run does at standstill.
    pub on_stop: StopBehaviour,
    /// Completed pass truths kept until taken (older ones are dropped and counted).
    pub pass_buffer: usize,
}

impl Scenario {
    /// Constant speed on a road, paper tire and sensor, nuisance on.
    pub fn constant(speed_mps: f64, road: Road, duration_s: f64, seed: u64) -> Scenario {
        Scenario {
            sample_rate_hz: 8000.0,
            duration_s,
            speed: SpeedProfile::Constant { speed_mps },
            road,
            start_position_m: 0.0,
            seed,
            initial_angle_rad: None,
            nuisance: Nuisance::default(),
            tire: TireParams::default(),
            vehicle: VehicleParams::default(),
            sensor: SensorParams::default(),
            vibration: VibrationParams::default(),
            strain: StrainParams::default(),
            surfaces: SurfaceTable::default(),
            on_stop: StopBehaviour::End,
            pass_buffer: 4096,
        }
    }

    /// The paper's constant-speed test: [`Road::paper_site`] from 0 m, long enough to cross
    /// the snow and 6 m of cement after it. Nuisance on.
    pub fn paper_constant(speed_kmh: f64, seed: u64) -> Scenario {
        let v = kmh_to_mps(speed_kmh);
        let distance_m = PAPER_SNOW_START_M + PAPER_SNOW_LENGTH_M + 6.0;
        let duration_s = if v > 0.0 { distance_m / v } else { 1.0 };
        Scenario::constant(v, Road::paper_site(), duration_s, seed)
    }

    /// The paper's braking test: brakes applied 3.2 m before the snow (the paper's Fig. 7
    /// at 35 km/h meets the snow 0.38 s after the cones), run ends at standstill (or after
    /// 30 s). Nuisance on.
    pub fn paper_braking(v0_kmh: f64, seed: u64) -> Scenario {
        let mut s = Scenario::constant(0.0, Road::paper_site(), 30.0, seed);
        s.speed = SpeedProfile::Braking {
            initial_mps: kmh_to_mps(v0_kmh),
            start: BrakeStart::AtPosition {
                position_m: PAPER_SNOW_START_M - 3.2,
            },
            ramp_s: 0.0,
        };
        s
    }

    /// The same scenario with every nuisance parameter at its nominal value.
    pub fn without_nuisance(mut self) -> Scenario {
        self.nuisance = Nuisance::off();
        self
    }

    /// The same scenario with another seed.
    pub fn with_seed(mut self, seed: u64) -> Scenario {
        self.seed = seed;
        self
    }

    /// The same run seen from a wheel `offset_m` behind the front axle (the wheelbase for a
    /// rear wheel): it starts that much further back, so it meets every road feature later.
    ///
    /// The simulator has no vehicle model (each wheel brakes at μ·g of its own surface), so
    /// the rear wheel replays the front wheel's run delayed by the offset: it brakes at the
    /// same road position and reaches the same surfaces at the same speed. Braking both axles
    /// at the same moment instead would stop a rear wheel that brakes on cement before it ever
    /// reaches the paper's snow. A constant-speed run is lengthened by the time the offset
    /// takes, so the rear wheel covers the front wheel's road. The braking load transfer is a
    /// front-wheel model, so a wheel behind the axle runs without it.
    pub fn behind_front_axle(mut self, offset_m: f64) -> Scenario {
        if offset_m <= 0.0 {
            return self;
        }
        self.start_position_m -= offset_m;
        if let SpeedProfile::Constant { speed_mps } = self.speed {
            self.duration_s += offset_m / speed_mps.max(0.1);
        }
        self.vehicle.load_transfer = false;
        self
    }

    /// The run as wheel `wheel` sees it (0 front left, 1 front right, 2 rear left, 3 rear
    /// right): a rear wheel is [`Scenario::behind_front_axle`] by the vehicle's wheelbase.
    pub fn for_wheel(self, wheel: u8) -> Scenario {
        let offset_m = if wheel >= 2 {
            self.vehicle.wheelbase_m
        } else {
            0.0
        };
        self.behind_front_axle(offset_m)
    }

    /// Number of samples the run produces at most.
    pub fn max_samples(&self) -> u64 {
        (self.duration_s * self.sample_rate_hz).floor() as u64
    }

    pub(crate) fn validate(&self) -> Result<(), SimError> {
        fn check(
            field: &'static str,
            value: f64,
            ok: bool,
            reason: &'static str,
        ) -> Result<(), SimError> {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(SimError::InvalidScenario {
                    field,
                    value,
                    reason,
                })
            }
        }
        let fs = self.sample_rate_hz;
        check(
            "sample_rate_hz",
            fs,
            fs >= 1000.0,
            "must be at least 1000 Hz",
        )?;
        check(
            "duration_s",
            self.duration_s,
            self.duration_s >= 0.0,
            "must be >= 0",
        )?;
        check(
            "start_position_m",
            self.start_position_m,
            true,
            "must be finite",
        )?;
        match self.speed {
            SpeedProfile::Constant { speed_mps } => {
                check(
                    "speed.speed_mps",
                    speed_mps,
                    (0.0..=100.0).contains(&speed_mps),
                    "must be in [0, 100] m/s",
                )?;
            }
            SpeedProfile::Braking {
                initial_mps,
                start,
                ramp_s,
            } => {
                check(
                    "speed.initial_mps",
                    initial_mps,
                    (0.0..=100.0).contains(&initial_mps),
                    "must be in [0, 100] m/s",
                )?;
                check("speed.ramp_s", ramp_s, ramp_s >= 0.0, "must be >= 0")?;
                match start {
                    BrakeStart::AtPosition { position_m } => {
                        check("speed.start.position_m", position_m, true, "must be finite")?
                    }
                    BrakeStart::AtTime { time_s } => {
                        check("speed.start.time_s", time_s, time_s >= 0.0, "must be >= 0")?
                    }
                }
            }
        }
        if let Some(a) = self.initial_angle_rad {
            check("initial_angle_rad", a, true, "must be finite")?;
        }
        let t = &self.tire;
        check(
            "tire.rolling_circumference_m",
            t.rolling_circumference_m,
            (0.5..=5.0).contains(&t.rolling_circumference_m),
            "must be in [0.5, 5] m",
        )?;
        check(
            "tire.liner_radius_m",
            t.liner_radius_m,
            t.liner_radius_m > 0.0 && t.liner_radius_m <= t.rolling_radius_m(),
            "must be in (0, rolling radius]",
        )?;
        check(
            "tire.static_load_n",
            t.static_load_n,
            t.static_load_n > 0.0,
            "must be > 0",
        )?;
        check(
            "tire.inflation_kpa",
            t.inflation_kpa,
            t.inflation_kpa > 0.0,
            "must be > 0",
        )?;
        check(
            "tire.contact_length_m",
            t.contact_length_m,
            t.contact_length_m > 0.0 && t.contact_length_m < 0.2 * t.rolling_circumference_m,
            "must be in (0, circumference / 5)",
        )?;
        check(
            "tire.edge_transition_m",
            t.edge_transition_m,
            t.edge_transition_m > 0.0 && t.edge_transition_m < 0.25 * t.contact_length_m,
            "must be in (0, contact length / 4)",
        )?;
        check(
            "tire.pulse_offset_widths",
            t.pulse_offset_widths,
            (0.0..=4.0).contains(&t.pulse_offset_widths),
            "must be in [0, 4]",
        )?;
        check(
            "tire.pulse_half_width_widths",
            t.pulse_half_width_widths,
            (0.3..=6.0).contains(&t.pulse_half_width_widths),
            "must be in [0.3, 6]",
        )?;
        check(
            "tire.closure_global_share",
            t.closure_global_share,
            (0.0..=0.9).contains(&t.closure_global_share),
            "must be in [0, 0.9]",
        )?;
        check(
            "tire.contact_load_exponent",
            t.contact_load_exponent,
            (0.0..=2.0).contains(&t.contact_load_exponent),
            "must be in [0, 2]",
        )?;
        check(
            "tire.contact_pressure_exponent",
            t.contact_pressure_exponent,
            (0.0..=2.0).contains(&t.contact_pressure_exponent),
            "must be in [0, 2]",
        )?;
        let v = &self.vehicle;
        check("vehicle.mass_kg", v.mass_kg, v.mass_kg > 0.0, "must be > 0")?;
        check(
            "vehicle.cg_height_m",
            v.cg_height_m,
            v.cg_height_m >= 0.0,
            "must be >= 0",
        )?;
        check(
            "vehicle.wheelbase_m",
            v.wheelbase_m,
            v.wheelbase_m > 0.0,
            "must be > 0",
        )?;
        let s = &self.sensor;
        check(
            "sensor.noise_density_g_per_rthz",
            s.noise_density_g_per_rthz,
            s.noise_density_g_per_rthz >= 0.0,
            "must be >= 0",
        )?;
        check(
            "sensor.noise_bandwidth_hz",
            s.noise_bandwidth_hz,
            s.noise_bandwidth_hz >= 0.0,
            "must be >= 0",
        )?;
        check("sensor.gain", s.gain, s.gain > 0.0, "must be > 0")?;
        check(
            "sensor.lsb_mps2",
            s.lsb_mps2,
            s.lsb_mps2 > 0.0,
            "must be > 0",
        )?;
        check(
            "sensor.clip_counts",
            f64::from(s.clip_counts),
            s.clip_counts > 0,
            "must be > 0",
        )?;
        check(
            "sensor.strain_noise_ue",
            s.strain_noise_ue,
            s.strain_noise_ue >= 0.0,
            "must be >= 0",
        )?;
        check(
            "sensor.strain_bandwidth_hz",
            s.strain_bandwidth_hz,
            s.strain_bandwidth_hz > 0.0,
            "must be > 0",
        )?;
        let b = &self.vibration;
        check(
            "vibration.radial_rms_ref_mps2",
            b.radial_rms_ref_mps2,
            b.radial_rms_ref_mps2 >= 0.0,
            "must be >= 0",
        )?;
        check(
            "vibration.texture_centre_hz",
            b.texture_centre_hz,
            b.texture_centre_hz > 0.0 && b.texture_centre_hz < 0.45 * fs,
            "must be in (0, 0.45 fs)",
        )?;
        check(
            "vibration.texture_q",
            b.texture_q,
            b.texture_q > 0.1,
            "must be > 0.1",
        )?;
        check(
            "vibration.tread_pitch_m",
            b.tread_pitch_m,
            b.tread_pitch_m > 0.005,
            "must be > 5 mm",
        )?;
        check(
            "vibration.tread_tone_share",
            b.tread_tone_share,
            (0.0..=1.0).contains(&b.tread_tone_share),
            "must be in [0, 1]",
        )?;
        check(
            "vibration.envelope_baseline",
            b.envelope_baseline,
            (0.0..=1.0).contains(&b.envelope_baseline),
            "must be in [0, 1]",
        )?;
        check(
            "vibration.envelope_taper_m",
            b.envelope_taper_m,
            b.envelope_taper_m > 0.0 && b.envelope_taper_m < 0.5,
            "must be in (0, 0.5) m",
        )?;
        check(
            "vibration.tangential_ratio",
            b.tangential_ratio,
            b.tangential_ratio >= 0.0,
            "must be >= 0",
        )?;
        check(
            "vibration.lateral_ratio",
            b.lateral_ratio,
            b.lateral_ratio >= 0.0,
            "must be >= 0",
        )?;
        let e = &self.strain;
        check(
            "strain.bending_ue",
            e.bending_ue,
            e.bending_ue >= 0.0,
            "must be >= 0",
        )?;
        check(
            "strain.membrane_ue",
            e.membrane_ue,
            e.membrane_ue >= 0.0,
            "must be >= 0",
        )?;
        check(
            "strain.gauge_pulse_share",
            e.gauge_pulse_share,
            (0.0..=1.0).contains(&e.gauge_pulse_share),
            "must be in [0, 1]",
        )?;
        check(
            "pass_buffer",
            self.pass_buffer as f64,
            self.pass_buffer > 0,
            "must be > 0",
        )?;
        Ok(())
    }
}
