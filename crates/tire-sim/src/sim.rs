//! The streaming simulator.

use std::collections::VecDeque;
use std::f64::consts::{PI, TAU};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::road::RoadCursor;
use crate::scenario::{BrakeStart, STANDARD_GRAVITY_MPS2, Scenario, SpeedProfile, StopBehaviour};
use crate::shape::{EdgeShape, PatchProfile};
use crate::surface::SurfaceKind;

/// Reference speed of the vibration law, m/s (20 km/h, where the paper quotes σ).
const VIBRATION_REF_MPS: f64 = 20.0 / 3.6;

/// One sample of every channel plus its ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimSample {
    /// Sample number since the start of the run.
    pub index: u64,
    /// Time since the start of the run, s (`index / sample_rate_hz`).
    pub time_s: f64,
    /// Measured acceleration, m/s² (quantised and clipped: `accel_counts × lsb`):
    /// `[x tangential (rotation direction), y lateral, z radial (positive toward the axis)]`.
    pub accel_mps2: [f32; 3],
    /// ADXL372 output counts, same axis order, clipped to ±`clip_counts`.
    pub accel_counts: [i16; 3],
    /// Strain of the inner liner, µε (tension positive).
    pub strain_ue: f32,
    /// Truth: vehicle speed, m/s.
    pub speed_mps: f32,
    /// Truth: surface under the contact centre.
    pub surface: SurfaceKind,
    /// Truth: friction coefficient of that surface (this run's draw).
    pub mu: f32,
    /// True when any axis clipped at this sample.
    pub saturated: bool,
    /// Truth: noise-free, vibration-free, unquantised radial acceleration, m/s².
    pub radial_clean_mps2: f32,
    /// Truth: the sensor lies between the true entry and exit of a pass.
    pub in_patch: bool,
}

/// Ground truth of one contact-patch pass, available once the sensor has left the patch.
///
/// `entry_s` is the instant of steepest fall of the noise-free radial acceleration at the
/// leading edge, `exit_s` the steepest rise at the trailing edge (docs/method.md §3); by construction
/// the distance rolled between them is the contact length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PassTruth {
    /// Number of this pass in the run (0 = the first complete pass).
    pub index: u64,
    /// True entry time, s since the start of the run.
    pub entry_s: f64,
    /// True exit time, s.
    pub exit_s: f64,
    /// Contact length, m (road distance rolled between entry and exit).
    pub contact_length_m: f32,
    /// Vehicle speed when the sensor crossed the contact centre, m/s.
    pub speed_mps: f32,
    /// Surface under the sensor's tread element during the pass.
    pub surface: SurfaceKind,
    /// Its friction coefficient.
    pub mu: f32,
    /// Road position of the sensor's tread element (contact centre at mid-pass), m.
    pub footprint_m: f64,
    /// Vertical wheel load during the pass (static + braking load transfer), N.
    pub load_n: f32,
}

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

/// RBJ band-pass biquad, normalised so that white unit-variance input gives unit variance.
#[derive(Debug, Clone, Copy)]
struct Biquad {
    b0: f64,
    b2: f64,
    a1: f64,
    a2: f64,
    x1: f64,
    x2: f64,
    y1: f64,
    y2: f64,
}

impl Biquad {
    fn band_pass(centre_hz: f64, q: f64, fs: f64) -> Biquad {
        let w0 = TAU * centre_hz / fs;
        let alpha = w0.sin() / (2.0 * q);
        let a0 = 1.0 + alpha;
        let mut f = Biquad {
            b0: alpha / a0,
            b2: -alpha / a0,
            a1: -2.0 * w0.cos() / a0,
            a2: (1.0 - alpha) / a0,
            x1: 0.0,
            x2: 0.0,
            y1: 0.0,
            y2: 0.0,
        };
        // Output variance for white input = Σ h²; measure it on the impulse response.
        let mut probe = f;
        let mut energy = 0.0;
        for i in 0..32768 {
            let y = probe.step(if i == 0 { 1.0 } else { 0.0 });
            energy += y * y;
        }
        let g = 1.0 / energy.sqrt();
        f.b0 *= g;
        f.b2 *= g;
        f
    }

    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        let y = self.b0 * x + self.b2 * self.x2 - self.a1 * self.y1 - self.a2 * self.y2;
        self.x2 = self.x1;
        self.x1 = x;
        self.y2 = self.y1;
        self.y1 = y;
        y
    }
}

/// cos and sin of a small angle by Taylor series (|a| ≤ 0.4 rad: error < 1e-10; the
/// simulator's increments are ≤ 0.03 rad for the wheel, error < 1e-16).
#[inline]
fn small_cos_sin(a: f64) -> (f64, f64) {
    let a2 = a * a;
    let c = 1.0 - a2 / 2.0 * (1.0 - a2 / 12.0 * (1.0 - a2 / 30.0 * (1.0 - a2 / 56.0)));
    let s = a * (1.0 - a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0 * (1.0 - a2 / 72.0))));
    (c, s)
}

/// A unit phasor advanced by rotation (no per-sample transcendental calls).
#[derive(Debug, Clone, Copy)]
struct Phasor {
    c: f64,
    s: f64,
}

impl Phasor {
    fn at(angle: f64) -> Phasor {
        let (s, c) = angle.sin_cos();
        Phasor { c, s }
    }

    #[inline]
    fn rotate(&mut self, da: f64) {
        let (dc, ds) = if da.abs() <= 0.4 {
            small_cos_sin(da)
        } else {
            let (s, c) = da.sin_cos();
            (c, s)
        };
        let c = self.c * dc - self.s * ds;
        let s = self.s * dc + self.c * ds;
        // One Newton step back onto the unit circle keeps hours of rotation exact to 1e-15.
        let k = 1.5 - 0.5 * (c * c + s * s);
        self.c = c * k;
        self.s = s * k;
    }
}

/// Everything that is constant during one pass.
#[derive(Debug, Clone, Copy)]
struct PassState {
    profile: PatchProfile,
    half_len: f64,
    contact_length: f64,
    surface: SurfaceKind,
    mu: f64,
    footprint: f64,
    load: f64,
    /// Vibration rms at the pass speed, m/s².
    vib_rms: f64,
    /// One-pole coefficient of the porous-medium low-pass (1 = none).
    vib_alpha: f64,
    strain_bend: f64,
    strain_membrane: f64,
    /// Whether the entry of this pass is still ahead (only then the pass is complete).
    tracking: bool,
    entry_s: Option<f64>,
    centre_speed: f64,
}

/// The streaming simulator: an iterator of [`SimSample`] with O(1) memory (no allocation per
/// sample). Completed [`PassTruth`]s queue up in a bounded buffer; take them with
/// [`Simulator::pop_pass`] or [`Simulator::take_passes`].
#[derive(Debug, Clone)]
pub struct Simulator {
    sc: Scenario,
    params: RunParams,
    fs: f64,
    dt: f64,
    max_samples: u64,
    rolling_radius: f64,
    // kinematic state
    index: u64,
    position_m: f64,
    speed_mps: f64,
    angle: f64,
    wheel: Phasor,
    brake_start_s: Option<f64>,
    decel_mps2: f64,
    finished: bool,
    centre_cursor: RoadCursor,
    footprint_cursor: RoadCursor,
    pass: PassState,
    next_pass_index: u64,
    // signal state
    noise_rng: ChaCha8Rng,
    shape_rng: ChaCha8Rng,
    texture: [Biquad; 3],
    tread: Phasor,
    vib_lp: [f64; 3],
    strain_lp: f64,
    strain_alpha: f64,
    passes: VecDeque<PassTruth>,
    passes_dropped: u64,
}

fn uniform(rng: &mut ChaCha8Rng, on: bool, rel: f64) -> f64 {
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

impl Simulator {
    /// Validates the scenario and draws the run's nuisance values.
    pub fn new(scenario: &Scenario) -> Result<Simulator, SimError> {
        scenario.validate()?;
        let sc = scenario.clone();
        let mut draw = ChaCha8Rng::seed_from_u64(sc.seed);
        draw.set_stream(0);
        let n = &sc.nuisance;
        let on = n.enabled;
        let angle0: f64 = draw.random::<f64>() * TAU - PI;
        let initial_angle_rad = sc.initial_angle_rad.map(wrap_angle).unwrap_or(angle0);
        let contact_length_scale = uniform(&mut draw, on, n.contact_length_rel);
        let static_load_n = sc.tire.static_load_n * uniform(&mut draw, on, n.load_rel);
        let inflation_kpa = sc.tire.inflation_kpa * uniform(&mut draw, on, n.pressure_rel);
        let lead_width_scale = uniform(&mut draw, on, n.edge_width_rel);
        let trail_width_scale = uniform(&mut draw, on, n.edge_width_rel);
        let pulse_geometry_scale = uniform(&mut draw, on, n.pulse_geometry_rel);
        let sharp_fraction_delta = offset(&mut draw, on, n.sharp_fraction_abs);
        let shoulder_scale = uniform(&mut draw, on, n.shoulder_rel);
        let texture_centre_hz =
            sc.vibration.texture_centre_hz * uniform(&mut draw, on, n.vibration_spectrum_rel);
        let texture_q = sc.vibration.texture_q * uniform(&mut draw, on, n.vibration_spectrum_rel);
        let vibration_gain_scale = uniform(&mut draw, on, n.vibration_gain_rel);
        let vibration_exponent_delta = offset(&mut draw, on, n.vibration_exponent_abs);
        let tread_pitch_m = sc.vibration.tread_pitch_m * uniform(&mut draw, on, n.tread_pitch_rel);
        let noise_rms_mps2 =
            sc.sensor.noise_rms_mps2(sc.sample_rate_hz) * uniform(&mut draw, on, n.noise_rel);
        let sensor_gain = sc.sensor.gain * uniform(&mut draw, on, n.sensor_gain_rel);
        let strain_gain = uniform(&mut draw, on, n.strain_gain_rel);
        let mut mu = [0.0; 5];
        for kind in SurfaceKind::ALL {
            let p = sc.surfaces.get(kind);
            let z: f64 = draw.sample(StandardNormal);
            mu[kind.index()] = if on && n.draw_mu {
                (p.mu + p.mu_sd * z).max(0.01)
            } else {
                p.mu
            };
        }
        let params = RunParams {
            initial_angle_rad,
            contact_length_scale,
            static_load_n,
            inflation_kpa,
            lead_width_scale,
            trail_width_scale,
            pulse_geometry_scale,
            sharp_fraction_delta,
            shoulder_scale,
            texture_centre_hz,
            texture_q,
            vibration_gain_scale,
            vibration_exponent_delta,
            tread_pitch_m,
            noise_rms_mps2,
            sensor_gain,
            strain_gain,
            mu,
        };
        let fs = sc.sample_rate_hz;
        let texture_centre = texture_centre_hz.min(0.45 * fs);
        let texture = [Biquad::band_pass(texture_centre, texture_q, fs); 3];
        let mut noise_rng = ChaCha8Rng::seed_from_u64(sc.seed);
        noise_rng.set_stream(1);
        let mut shape_rng = ChaCha8Rng::seed_from_u64(sc.seed);
        shape_rng.set_stream(2);
        let speed_mps = match sc.speed {
            SpeedProfile::Constant { speed_mps } => speed_mps,
            SpeedProfile::Braking { initial_mps, .. } => initial_mps,
        };
        let rolling_radius = sc.tire.rolling_radius_m();
        let strain_alpha = 1.0 - (-TAU * sc.sensor.strain_bandwidth_hz / fs).exp();
        let centre_cursor = RoadCursor::new(&sc.road, sc.start_position_m);
        let footprint0 = sc.start_position_m - initial_angle_rad * rolling_radius;
        let footprint_cursor = RoadCursor::new(&sc.road, footprint0);
        let max_samples = sc.max_samples();
        let placeholder = PassState {
            profile: PatchProfile::new(
                &EdgeShape {
                    w: 0.01,
                    pulse_offset: 0.0,
                    pulse_half: 0.01,
                    sharp_fraction: 0.0,
                    shoulder: 0.1,
                },
                &EdgeShape {
                    w: 0.01,
                    pulse_offset: 0.0,
                    pulse_half: 0.01,
                    sharp_fraction: 0.0,
                    shoulder: 0.1,
                },
                0.05,
                0.0,
                0.0,
                2.0,
            ),
            half_len: 0.05,
            contact_length: 0.1,
            surface: SurfaceKind::Cement,
            mu: 0.0,
            footprint: 0.0,
            load: 0.0,
            vib_rms: 0.0,
            vib_alpha: 1.0,
            strain_bend: 0.0,
            strain_membrane: 0.0,
            tracking: false,
            entry_s: None,
            centre_speed: 0.0,
        };
        let pass_buffer = sc.pass_buffer;
        let mut sim = Simulator {
            params,
            fs,
            dt: 1.0 / fs,
            max_samples,
            rolling_radius,
            index: 0,
            position_m: sc.start_position_m,
            speed_mps,
            angle: initial_angle_rad,
            wheel: Phasor::at(initial_angle_rad),
            brake_start_s: None,
            decel_mps2: 0.0,
            finished: false,
            centre_cursor,
            footprint_cursor,
            pass: placeholder,
            next_pass_index: 0,
            noise_rng,
            shape_rng,
            texture,
            tread: Phasor::at(0.0),
            vib_lp: [0.0; 3],
            strain_lp: 0.0,
            strain_alpha,
            passes: VecDeque::with_capacity(pass_buffer),
            passes_dropped: 0,
            sc,
        };
        sim.setup_pass(footprint0);
        // A pass whose entry is already behind the sensor at t = 0 is incomplete: no truth.
        sim.pass.tracking = sim.angle < -sim.pass.half_len / sim.rolling_radius;
        Ok(sim)
    }

    /// The scenario being simulated.
    pub fn scenario(&self) -> &Scenario {
        &self.sc
    }

    /// The values drawn for this run.
    pub fn params(&self) -> &RunParams {
        &self.params
    }

    /// Completed passes not yet taken.
    pub fn pending_passes(&self) -> impl ExactSizeIterator<Item = &PassTruth> {
        self.passes.iter()
    }

    /// Oldest completed pass not yet taken.
    pub fn pop_pass(&mut self) -> Option<PassTruth> {
        self.passes.pop_front()
    }

    /// All completed passes not yet taken (allocates; call it outside hot loops).
    pub fn take_passes(&mut self) -> Vec<PassTruth> {
        self.passes.drain(..).collect()
    }

    /// Passes dropped because the buffer (`Scenario::pass_buffer`) was full.
    pub fn passes_dropped(&self) -> u64 {
        self.passes_dropped
    }

    /// Road position of the contact centre now, m.
    pub fn position_m(&self) -> f64 {
        self.position_m
    }

    /// Sets up the pass whose tread element touches the road at `footprint`.
    fn setup_pass(&mut self, footprint: f64) {
        let sc = &self.sc;
        let p = &self.params;
        let surface = self.footprint_cursor.surface_at(&sc.road, footprint);
        let sp = sc.surfaces.get(surface);
        let tire = &sc.tire;
        // Front-wheel load transfer while braking: ΔF = m a h / (2 wheelbase).
        let transfer = if sc.vehicle.load_transfer {
            sc.vehicle.mass_kg * self.decel_mps2 * sc.vehicle.cg_height_m
                / (2.0 * sc.vehicle.wheelbase_m)
        } else {
            0.0
        };
        let load = p.static_load_n + transfer;
        let jitter = uniform(
            &mut self.shape_rng,
            sc.nuisance.enabled,
            sc.nuisance.contact_length_pass_rel,
        );
        let rigid = tire.contact_length_m
            * (load / tire.static_load_n).powf(tire.contact_load_exponent)
            * (tire.inflation_kpa / p.inflation_kpa).powf(tire.contact_pressure_exponent);
        let contact_length = rigid * sp.contact_length_factor * p.contact_length_scale * jitter;
        let half_len = 0.5 * contact_length;
        // Higher pressure = stiffer carcass = sharper edges.
        let stiffness = (tire.inflation_kpa / p.inflation_kpa).sqrt();
        let w0 = tire.edge_transition_m * stiffness;
        let sharp = (sp.sharp_pulse_fraction + p.sharp_fraction_delta).clamp(0.0, 0.9);
        // Keep every shoulder clear of the top of the wheel, where the next pass is set up.
        let max_shoulder = (0.85 * PI * self.rolling_radius - half_len).max(0.05);
        let shoulder = (sp.shoulder_length_m * p.shoulder_scale).min(max_shoulder);
        let edge = |width_factor: f64, scale: f64| {
            // The transition must stay well inside the half patch.
            let w = (w0 * width_factor * scale).min(0.35 * half_len);
            EdgeShape {
                w,
                pulse_offset: w * tire.pulse_offset_widths * p.pulse_geometry_scale,
                pulse_half: w * tire.pulse_half_width_widths * p.pulse_geometry_scale,
                sharp_fraction: sharp,
                shoulder,
            }
        };
        let lead = edge(sp.edge_width_factor_lead, p.lead_width_scale);
        let trail = edge(sp.edge_width_factor_trail, p.trail_width_scale);
        let depth = 1.0 - sp.patch_curvature_retained;
        let profile = PatchProfile::new(
            &lead,
            &trail,
            half_len,
            depth,
            tire.closure_global_share,
            tire.rolling_circumference_m,
        );
        let exponent = (sp.vibration_speed_exponent + p.vibration_exponent_delta).max(0.0);
        let vib_rms = sc.vibration.radial_rms_ref_mps2
            * sp.vibration_gain
            * p.vibration_gain_scale
            * (self.speed_mps / VIBRATION_REF_MPS).powf(exponent);
        let vib_alpha = if sp.vibration_lowpass_hz > 0.0 {
            1.0 - (-TAU * sp.vibration_lowpass_hz / self.fs).exp()
        } else {
            1.0
        };
        let strain_bend = sc.strain.bending_ue * p.strain_gain;
        let strain_membrane = sc.strain.membrane_ue * p.strain_gain * load / tire.static_load_n;
        self.pass = PassState {
            profile,
            half_len,
            contact_length,
            surface,
            mu: p.mu[surface.index()],
            footprint,
            load,
            vib_rms,
            vib_alpha,
            strain_bend,
            strain_membrane,
            tracking: true,
            entry_s: None,
            centre_speed: self.speed_mps,
        };
    }

    #[inline]
    fn normal(&mut self) -> f64 {
        self.noise_rng.sample(StandardNormal)
    }

    /// Produces the sample at the current state (index, time, angle, speed).
    #[inline]
    fn emit(&mut self, surface_now: SurfaceKind) -> SimSample {
        let g0 = STANDARD_GRAVITY_MPS2;
        let r_l = self.sc.tire.liner_radius_m;
        let big_r = self.rolling_radius;
        let v = self.speed_mps;
        let omega = v / big_r;
        let a_c = omega * omega * r_l;
        let x = -self.angle * big_r;
        let pass = self.pass;
        let (g, gate, pulse, shoulder, env) = if pass.profile.in_support(x) {
            let pt = pass.profile.eval(x);
            let y = x.abs() - pass.half_len;
            let taper = self.sc.vibration.envelope_taper_m;
            let w = if y <= 0.0 {
                1.0
            } else if y < taper {
                let t = y / taper;
                1.0 - t * t * (3.0 - 2.0 * t)
            } else {
                0.0
            };
            (pt.g, pt.gate, pt.pulse, pt.shoulder, w)
        } else {
            (pass.profile.level, 0.0, 0.0, 0.0, 0.0)
        };
        let base = self.sc.vibration.envelope_baseline;
        let env = base + (1.0 - base) * env;
        let (cphi, sphi) = (self.wheel.c, self.wheel.s);
        let a_b = self.decel_mps2;
        // Specific force in the sensor frame (kinematic acceleration minus gravity).
        let radial_clean = a_c * g + g0 * cphi - a_b * sphi;
        // Polar kinematics of the deflected liner: a_θ = 2 ṙ ω, with dr/dφ ≈ r φ · depth.
        let tangential_clean =
            -2.0 * a_c * pass.profile.depth * gate * (x / big_r) + g0 * sphi + a_b * cphi
                - a_b * r_l / big_r;
        let lateral_clean = 0.02 * a_c * gate;

        // Vibration: texture band + tread-block tone, enveloped, porous low-pass.
        let pitch = self.params.tread_pitch_m;
        self.tread.rotate(TAU * v / pitch * self.dt);
        let share = self.sc.vibration.tread_tone_share;
        let tone_k = share.sqrt() / 0.625f64.sqrt();
        let tex_k = (1.0 - share).sqrt();
        let (tc, ts) = (self.tread.c, self.tread.s);
        let tone_r = tone_k * (ts + tc * ts);
        let tone_t = tone_k * (tc + 0.5 * (tc * tc - ts * ts));
        let amp = pass.vib_rms * env;
        let n0 = self.normal();
        let n1 = self.normal();
        let n2 = self.normal();
        let raw_vib = [
            amp * (tex_k * self.texture[0].step(n0) + tone_r),
            amp * self.sc.vibration.tangential_ratio * (tex_k * self.texture[1].step(n1) + tone_t),
            amp * self.sc.vibration.lateral_ratio * self.texture[2].step(n2),
        ];
        for (lp, x) in self.vib_lp.iter_mut().zip(raw_vib) {
            *lp += pass.vib_alpha * (x - *lp);
        }

        let analog = [
            tangential_clean + self.vib_lp[1],
            lateral_clean + self.vib_lp[2],
            radial_clean + self.vib_lp[0],
        ];
        let noise = self.params.noise_rms_mps2;
        let gain = self.params.sensor_gain;
        let lsb = self.sc.sensor.lsb_mps2;
        let clip = i32::from(self.sc.sensor.clip_counts);
        let mut counts = [0i16; 3];
        let mut accel = [0f32; 3];
        let mut saturated = false;
        for axis in 0..3 {
            let value = gain * (analog[axis] + noise * self.normal());
            let c = (value / lsb).round();
            let c = if c.is_finite() { c as i32 } else { 0 };
            if c.abs() > clip {
                saturated = true;
            }
            let c = c.clamp(-clip, clip);
            counts[axis] = c as i16;
            accel[axis] = (f64::from(c) * lsb) as f32;
        }

        // Strain: liner bending (tension where flattened, compression at the sharp edge
        // bends, the gauge length averaging the sharp pulse) plus membrane tension.
        let bend = pass.profile.depth * gate - self.sc.strain.gauge_pulse_share * pulse - shoulder;
        let strain_true = pass.strain_bend * bend + pass.strain_membrane * gate;
        self.strain_lp += self.strain_alpha * (strain_true - self.strain_lp);
        let strain = self.strain_lp + self.sc.sensor.strain_noise_ue * self.normal();

        let phi_in = pass.half_len / big_r;
        SimSample {
            index: self.index,
            time_s: self.index as f64 / self.fs,
            accel_mps2: accel,
            accel_counts: counts,
            strain_ue: strain as f32,
            speed_mps: v as f32,
            surface: surface_now,
            mu: self.params.mu[surface_now.index()] as f32,
            saturated,
            radial_clean_mps2: radial_clean as f32,
            in_patch: self.angle.abs() <= phi_in && v > 0.0,
        }
    }

    /// Advances speed, distance and wheel angle by one sample period; records pass truths.
    #[inline]
    fn advance(&mut self, surface_now: SurfaceKind) {
        let t = self.index as f64 / self.fs;
        if let SpeedProfile::Braking { start, ramp_s, .. } = self.sc.speed {
            if self.brake_start_s.is_none() {
                let go = match start {
                    BrakeStart::AtPosition { position_m } => self.position_m >= position_m,
                    BrakeStart::AtTime { time_s } => t >= time_s,
                };
                if go {
                    self.brake_start_s = Some(t);
                }
            }
            if let Some(t0) = self.brake_start_s {
                let ramp = if ramp_s > 0.0 {
                    ((t - t0) / ramp_s).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                self.decel_mps2 =
                    self.params.mu[surface_now.index()] * STANDARD_GRAVITY_MPS2 * ramp;
            }
        }
        let v0 = self.speed_mps;
        let a = self.decel_mps2;
        let dt = self.dt;
        let (v1, ds) = if v0 - a * dt <= 0.0 && a > 0.0 {
            (0.0, 0.5 * v0 * v0 / a)
        } else {
            let v1 = v0 - a * dt;
            (v1, 0.5 * (v0 + v1) * dt)
        };
        let dphi = ds / self.rolling_radius;
        let phi0 = self.angle;
        let phi1 = phi0 + dphi;
        self.speed_mps = v1;
        self.position_m += ds;
        self.wheel.rotate(dphi);
        let cross = |target: f64| t + dt * (target - phi0) / (phi1 - phi0);
        if self.pass.tracking && dphi > 0.0 {
            let phi_edge = self.pass.half_len / self.rolling_radius;
            if phi0 < -phi_edge && phi1 >= -phi_edge {
                self.pass.entry_s = Some(cross(-phi_edge));
            }
            if phi0 < 0.0 && phi1 >= 0.0 {
                let f = -phi0 / (phi1 - phi0);
                self.pass.centre_speed = v0 + f * (v1 - v0);
            }
            if phi0 < phi_edge && phi1 >= phi_edge {
                if let Some(entry_s) = self.pass.entry_s {
                    let truth = PassTruth {
                        index: self.next_pass_index,
                        entry_s,
                        exit_s: cross(phi_edge),
                        contact_length_m: self.pass.contact_length as f32,
                        speed_mps: self.pass.centre_speed as f32,
                        surface: self.pass.surface,
                        mu: self.pass.mu as f32,
                        footprint_m: self.pass.footprint,
                        load_n: self.pass.load as f32,
                    };
                    self.next_pass_index += 1;
                    if self.passes.len() == self.sc.pass_buffer {
                        self.passes.pop_front();
                        self.passes_dropped += 1;
                    }
                    self.passes.push_back(truth);
                }
                self.pass.tracking = false;
            }
        }
        if phi1 >= PI {
            // Top of the wheel: re-sync the phasor exactly and set up the next pass, whose
            // tread element will touch the road exactly π R further on (rolling, no slip).
            self.angle = phi1 - TAU;
            self.wheel = Phasor::at(self.angle);
            let footprint = self.position_m - self.angle * self.rolling_radius;
            self.setup_pass(footprint);
        } else {
            self.angle = phi1;
        }
    }
}

impl Iterator for Simulator {
    type Item = SimSample;

    #[inline]
    fn next(&mut self) -> Option<SimSample> {
        if self.finished || self.index >= self.max_samples {
            return None;
        }
        if self.speed_mps <= 0.0
            && self.brake_start_s.is_some()
            && self.sc.on_stop == StopBehaviour::End
        {
            self.finished = true;
            return None;
        }
        let surface_now = self
            .centre_cursor
            .surface_at(&self.sc.road, self.position_m);
        let sample = self.emit(surface_now);
        self.advance(surface_now);
        self.index += 1;
        Some(sample)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.max_samples.saturating_sub(self.index) as usize;
        if self.finished {
            (0, Some(0))
        } else if matches!(self.sc.speed, SpeedProfile::Braking { .. }) {
            (0, Some(left))
        } else {
            (left, Some(left))
        }
    }
}

/// A whole run collected into columns (convenience for analysis, tests and datasets).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SimRun {
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Time of each sample, s.
    pub time_s: Vec<f64>,
    /// Radial acceleration (quantised), m/s².
    pub radial_mps2: Vec<f32>,
    /// Tangential acceleration (quantised), m/s².
    pub tangential_mps2: Vec<f32>,
    /// Lateral acceleration (quantised), m/s².
    pub lateral_mps2: Vec<f32>,
    /// ADXL372 counts `[tangential, lateral, radial]`.
    pub accel_counts: Vec<[i16; 3]>,
    /// Strain, µε.
    pub strain_ue: Vec<f32>,
    /// Truth: speed, m/s.
    pub speed_mps: Vec<f32>,
    /// Truth: surface under the contact centre.
    pub surface: Vec<SurfaceKind>,
    /// Truth: μ under the contact centre.
    pub mu: Vec<f32>,
    /// Any axis clipped.
    pub saturated: Vec<bool>,
    /// Truth: noise-free radial acceleration, m/s².
    pub radial_clean_mps2: Vec<f32>,
    /// Truth: sensor inside a pass.
    pub in_patch: Vec<bool>,
    /// Truth of every complete pass.
    pub passes: Vec<PassTruth>,
    /// The run's drawn values.
    pub params: Option<RunParams>,
}

impl SimRun {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// True when the run has no samples.
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }
}

/// Runs a scenario to the end and collects every channel and every pass truth.
pub fn simulate(scenario: &Scenario) -> Result<SimRun, SimError> {
    let mut sim = Simulator::new(scenario)?;
    let n = sim.size_hint().1.unwrap_or(0);
    let mut run = SimRun {
        sample_rate_hz: scenario.sample_rate_hz,
        time_s: Vec::with_capacity(n),
        radial_mps2: Vec::with_capacity(n),
        tangential_mps2: Vec::with_capacity(n),
        lateral_mps2: Vec::with_capacity(n),
        accel_counts: Vec::with_capacity(n),
        strain_ue: Vec::with_capacity(n),
        speed_mps: Vec::with_capacity(n),
        surface: Vec::with_capacity(n),
        mu: Vec::with_capacity(n),
        saturated: Vec::with_capacity(n),
        radial_clean_mps2: Vec::with_capacity(n),
        in_patch: Vec::with_capacity(n),
        passes: Vec::new(),
        params: Some(*sim.params()),
    };
    while let Some(s) = sim.next() {
        run.time_s.push(s.time_s);
        run.tangential_mps2.push(s.accel_mps2[0]);
        run.lateral_mps2.push(s.accel_mps2[1]);
        run.radial_mps2.push(s.accel_mps2[2]);
        run.accel_counts.push(s.accel_counts);
        run.strain_ue.push(s.strain_ue);
        run.speed_mps.push(s.speed_mps);
        run.surface.push(s.surface);
        run.mu.push(s.mu);
        run.saturated.push(s.saturated);
        run.radial_clean_mps2.push(s.radial_clean_mps2);
        run.in_patch.push(s.in_patch);
        while let Some(p) = sim.pop_pass() {
            run.passes.push(p);
        }
    }
    run.passes.extend(sim.take_passes());
    Ok(run)
}
