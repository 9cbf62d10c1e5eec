//! The streaming simulator: kinematics, the pass set-up at the top of every revolution, and
//! the sample synthesis (docs/simulator.md has the equations).

mod params;
mod run;
mod signal;

use std::collections::VecDeque;
use std::f64::consts::{PI, TAU};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

pub use params::RunParams;
pub use run::{SimRun, simulate};

use crate::error::SimError;
use crate::road::RoadCursor;
use crate::scenario::{BrakeStart, STANDARD_GRAVITY_MPS2, Scenario, SpeedProfile, StopBehaviour};
use crate::shape::{EdgeShape, PatchProfile};
use crate::surface::SurfaceKind;
use params::uniform;
use signal::{Biquad, Phasor};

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

impl PassState {
    /// Stands in until the first real pass is set up (a flat, short patch; never emitted).
    fn placeholder() -> Self {
        let flat = EdgeShape {
            w: 0.01,
            pulse_offset: 0.0,
            pulse_half: 0.01,
            sharp_fraction: 0.0,
            shoulder: 0.1,
        };
        PassState {
            profile: PatchProfile::new(&flat, &flat, 0.05, 0.0, 0.0, 2.0),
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
        }
    }
}

/// The pass profile where the sensor is (see [`PatchProfile::eval`]) and the vibration
/// envelope there.
#[derive(Debug, Clone, Copy)]
struct PatchShape {
    g: f64,
    gate: f64,
    pulse: f64,
    shoulder: f64,
    envelope: f64,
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

impl Simulator {
    /// Validates the scenario and draws the run's nuisance values.
    pub fn new(scenario: &Scenario) -> Result<Simulator, SimError> {
        scenario.validate()?;
        let sc = scenario.clone();
        let params = RunParams::draw(&sc);
        let initial_angle_rad = params.initial_angle_rad;
        let fs = sc.sample_rate_hz;
        let texture_centre = params.texture_centre_hz.min(0.45 * fs);
        let texture = [Biquad::band_pass(texture_centre, params.texture_q, fs); 3];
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
        let mut sim = Simulator {
            params,
            fs,
            dt: 1.0 / fs,
            max_samples: sc.max_samples(),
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
            pass: PassState::placeholder(),
            next_pass_index: 0,
            noise_rng,
            shape_rng,
            texture,
            tread: Phasor::at(0.0),
            vib_lp: [0.0; 3],
            strain_lp: 0.0,
            strain_alpha,
            passes: VecDeque::with_capacity(sc.pass_buffer),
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
        let strain_bend = sc.strain.bending_ue * p.strain_gain * sp.strain_factor;
        let strain_membrane =
            sc.strain.membrane_ue * p.strain_gain * sp.strain_factor * load / tire.static_load_n;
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
        let shape = self.patch_shape(x);
        let (cphi, sphi) = (self.wheel.c, self.wheel.s);
        let a_b = self.decel_mps2;
        // Specific force in the sensor frame (kinematic acceleration minus gravity).
        let radial_clean = a_c * shape.g + g0 * cphi - a_b * sphi;
        // Polar kinematics of the deflected liner: a_θ = 2 ṙ ω, with dr/dφ ≈ r φ · depth.
        let tangential_clean =
            -2.0 * a_c * pass.profile.depth * shape.gate * (x / big_r) + g0 * sphi + a_b * cphi
                - a_b * r_l / big_r;
        let lateral_clean = 0.02 * a_c * shape.gate;
        self.vibrate(shape.envelope);
        let analog = [
            tangential_clean + self.vib_lp[1],
            lateral_clean + self.vib_lp[2],
            radial_clean + self.vib_lp[0],
        ];
        let (counts, accel, saturated) = self.measure(analog);
        let strain = self.strain(&shape);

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

    /// The pass profile at road offset `x` from the contact centre, with the vibration
    /// envelope (baseline off the patch, full inside, a smooth taper in between).
    #[inline]
    fn patch_shape(&self, x: f64) -> PatchShape {
        let pass = &self.pass;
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
        PatchShape {
            g,
            gate,
            pulse,
            shoulder,
            envelope: base + (1.0 - base) * env,
        }
    }

    /// Vibration: texture band + tread-block tone, enveloped, porous low-pass (into `vib_lp`,
    /// radial, tangential, lateral).
    #[inline]
    fn vibrate(&mut self, envelope: f64) {
        let v = self.speed_mps;
        let pitch = self.params.tread_pitch_m;
        self.tread.rotate(TAU * v / pitch * self.dt);
        let share = self.sc.vibration.tread_tone_share;
        let tone_k = share.sqrt() / 0.625f64.sqrt();
        let tex_k = (1.0 - share).sqrt();
        let (tc, ts) = (self.tread.c, self.tread.s);
        let tone_r = tone_k * (ts + tc * ts);
        let tone_t = tone_k * (tc + 0.5 * (tc * tc - ts * ts));
        let amp = self.pass.vib_rms * envelope;
        let n0 = self.normal();
        let n1 = self.normal();
        let n2 = self.normal();
        let raw_vib = [
            amp * (tex_k * self.texture[0].step(n0) + tone_r),
            amp * self.sc.vibration.tangential_ratio * (tex_k * self.texture[1].step(n1) + tone_t),
            amp * self.sc.vibration.lateral_ratio * self.texture[2].step(n2),
        ];
        let alpha = self.pass.vib_alpha;
        for (lp, x) in self.vib_lp.iter_mut().zip(raw_vib) {
            *lp += alpha * (x - *lp);
        }
    }

    /// The accelerometer: gain, noise, quantisation to counts and clipping, per axis
    /// (tangential, lateral, radial). Returns the counts, their value in m/s² and whether
    /// any axis clipped.
    #[inline]
    fn measure(&mut self, analog: [f64; 3]) -> ([i16; 3], [f32; 3], bool) {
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
        (counts, accel, saturated)
    }

    /// Strain: liner bending (tension where flattened, compression at the sharp edge bends,
    /// the gauge length averaging the sharp pulse) plus membrane tension, low-passed by the
    /// bridge, plus noise; µε.
    #[inline]
    fn strain(&mut self, shape: &PatchShape) -> f64 {
        let pass = &self.pass;
        let bend = pass.profile.depth * shape.gate
            - self.sc.strain.gauge_pulse_share * shape.pulse
            - shape.shoulder;
        let strain_true = pass.strain_bend * bend + pass.strain_membrane * shape.gate;
        self.strain_lp += self.strain_alpha * (strain_true - self.strain_lp);
        self.strain_lp + self.sc.sensor.strain_noise_ue * self.normal()
    }

    /// Advances speed, distance and wheel angle by one sample period; records pass truths.
    #[inline]
    fn advance(&mut self, surface_now: SurfaceKind) {
        let t = self.index as f64 / self.fs;
        self.update_braking(t, surface_now);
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
        if self.pass.tracking && dphi > 0.0 {
            self.track_pass(t, [phi0, phi1], [v0, v1]);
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

    /// Starts braking when the profile says so, and sets the deceleration: μ·g of the
    /// surface under the tire, ramped in over `ramp_s`.
    #[inline]
    fn update_braking(&mut self, t: f64, surface_now: SurfaceKind) {
        let SpeedProfile::Braking { start, ramp_s, .. } = self.sc.speed else {
            return;
        };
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
            self.decel_mps2 = self.params.mu[surface_now.index()] * STANDARD_GRAVITY_MPS2 * ramp;
        }
    }

    /// Notes the entry, centre speed and exit of the tracked pass crossed during the step
    /// from angle `phi[0]` at speed `v[0]` (time `t`) to `phi[1]`, `v[1]`; queues its truth at
    /// the exit.
    #[inline]
    fn track_pass(&mut self, t: f64, [phi0, phi1]: [f64; 2], [v0, v1]: [f64; 2]) {
        let dt = self.dt;
        let cross = |target: f64| t + dt * (target - phi0) / (phi1 - phi0);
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
