//! [`FeatureChain`]: the per-wheel streaming chain smoothing → edges → features.

use crate::edges::{ContactPatch, EdgeConfig, EdgeDetector};
use crate::error::ConfigError;
use crate::features::{FeatureExtractor, FeatureVector};
use crate::history::{History, sample_bits};
use crate::savgol::{DEFAULT_MAX_WINDOW, SavGol, SavGolCoeffs, check_window};

/// Standard gravity, m/s².
pub const STANDARD_GRAVITY_MPS2: f32 = 9.80665;

/// Configuration of a [`FeatureChain`]. `Default` gives the SPEC values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainConfig {
    /// Sample rate, Hz (8000).
    pub sample_rate_hz: f32,
    /// Savitzky–Golay window, samples, odd (51).
    pub smoothing_window: usize,
    /// Savitzky–Golay polynomial order, `< smoothing_window` (2).
    pub smoothing_order: usize,
    /// Rolling circumference for `V` = circumference / revolution period, m (1.99).
    pub circumference_m: f32,
    /// |raw radial| at or above this marks the sample clipped, m/s². Default: the ADXL372
    /// range, 2000 counts × 0.980665 m/s² less half a count (1960.84).
    pub clip_level_mps2: f32,
    /// Edge-timing derivative window as a fraction of the patch duration (0.35).
    pub edge_window_fraction: f32,
    /// Largest edge-timing derivative window, samples (odd).
    pub edge_window_max: usize,
    /// Pass detection depth as a fraction of the measured centripetal level (0.15).
    pub detect_fraction: f32,
    /// Off-patch level tracker time constant as a fraction of the revolution period (1/24).
    pub level_tau_fraction: f32,
    /// Remove the edge-timing window bias with a running mean edge shape (true).
    pub edge_bias_correction: bool,
    /// Time the edges on the strain channel where it is clear of its noise, the radial
    /// definition kept through the running mean radial shape (true).
    pub strain_edges: bool,
}

impl Default for ChainConfig {
    fn default() -> Self {
        Self {
            sample_rate_hz: 8000.0,
            smoothing_window: 51,
            smoothing_order: 2,
            circumference_m: 1.99,
            clip_level_mps2: 1999.5 * 0.980665,
            edge_window_fraction: 0.35,
            edge_window_max: 255,
            detect_fraction: 0.15,
            level_tau_fraction: 1.0 / 24.0,
            edge_bias_correction: true,
            strain_edges: true,
        }
    }
}

impl ChainConfig {
    /// Checks every field; the chain calls this in [`FeatureChain::new`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.sample_rate_hz.is_finite() && self.sample_rate_hz > 0.0) {
            return Err(ConfigError::SampleRate {
                hz: self.sample_rate_hz,
            });
        }
        if !(self.circumference_m.is_finite() && self.circumference_m > 0.0) {
            return Err(ConfigError::Circumference {
                m: self.circumference_m,
            });
        }
        if !(self.clip_level_mps2.is_finite() && self.clip_level_mps2 > 0.0) {
            return Err(ConfigError::SaturationLevel {
                mps2: self.clip_level_mps2,
            });
        }
        check_window(
            self.smoothing_window,
            self.smoothing_order,
            DEFAULT_MAX_WINDOW,
        )
    }
}

/// One input sample of one wheel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Radial acceleration, m/s², positive toward the wheel axis (≈ +v²/r off the patch).
    pub radial_mps2: f32,
    /// Strain, µε.
    pub strain_ue: f32,
    /// The source reports this sample saturated (e.g. ADXL372 at ±200 g).
    pub saturated: bool,
}

bitflags::bitflags! {
    /// Condition flags of a [`Pass`]. Features of a pass that is not [`trusted`](Self::trusted)
    /// must not be used as if they were fine. [`Display`](core::fmt::Display) writes the names of
    /// the set bits (`GAP | NO_PERIOD`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
    pub struct PassFlags: u8 {
        /// A sample in the pass window was marked saturated by the source.
        const SATURATED = 1;
        /// A gap (or the chain start) cuts the pass window: features are not trusted.
        const GAP = 1 << 1;
        /// No previous entry (first pass, or the first after a gap): no period.
        const NO_PERIOD = 1 << 2;
        /// A raw sample in the pass window reached [`ChainConfig::clip_level_mps2`].
        const CLIPPED = 1 << 3;
        /// A non-finite input (NaN/±∞) in the pass window was replaced by the previous value.
        const NON_FINITE = 1 << 4;
        /// No speed available (no period and no external speed): `V` and `W` are 0.
        const NO_SPEED = 1 << 5;
        /// `V` is the external speed given by [`FeatureChain::set_external_speed`].
        const EXTERNAL_SPEED = 1 << 6;
    }
}

impl PassFlags {
    /// No flag set.
    pub const NONE: Self = Self::empty();

    /// Flags that make the features untrustworthy.
    pub const UNTRUSTED: Self = Self::SATURATED
        .union(Self::GAP)
        .union(Self::CLIPPED)
        .union(Self::NON_FINITE)
        .union(Self::NO_SPEED);

    /// True when no flag of [`UNTRUSTED`](Self::UNTRUSTED) is set.
    #[inline]
    pub const fn trusted(self) -> bool {
        !self.intersects(Self::UNTRUSTED)
    }
}

impl core::fmt::Display for PassFlags {
    /// The names of the set bits joined by ` | ` (empty when none is set).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        bitflags::parser::to_writer(self, f)
    }
}

/// Everything the chain knows about one pass through the contact patch.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pass {
    /// Edge times and levels.
    pub patch: ContactPatch,
    /// The five features (SPEC §3, SI units).
    pub features: FeatureVector,
    /// Conditions under which they were measured.
    pub flags: PassFlags,
}

/// Length of the delay line aligning strain and sample bits with the smoothed output.
const DELAY_RING: usize = 256;

/// The per-wheel chain: Savitzky–Golay smoothing → contact-patch edges → five features.
///
/// Fixed arrays only (about 110 KB, mostly the one-second [`History`]); nothing allocates
/// after construction and no input makes it panic.
#[derive(Debug, Clone)]
pub struct FeatureChain {
    config: ChainConfig,
    coeffs: SavGolCoeffs<f32, DEFAULT_MAX_WINDOW>,
    smoother: SavGol<f32, DEFAULT_MAX_WINDOW>,
    delay_strain: [f32; DELAY_RING],
    delay_bits: [u8; DELAY_RING],
    history: History,
    detector: EdgeDetector,
    extractor: FeatureExtractor,
    next_index: u64,
    last_raw: f32,
    last_strain: f32,
    external_speed_mps: Option<f32>,
    /// Previous revolution-mean speed and the time it refers to (mid-revolution), for the
    /// deceleration-aware speed at the pass.
    prev_speed: Option<(f64, f64)>,
}

impl FeatureChain {
    /// Builds the chain (coefficients computed here).
    pub fn new(config: &ChainConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let coeffs = SavGolCoeffs::new(config.smoothing_window, config.smoothing_order)?;
        let smoother = SavGol::new(&coeffs);
        let detector = EdgeDetector::new(EdgeConfig {
            sample_rate_hz: config.sample_rate_hz,
            circumference_m: config.circumference_m,
            edge_window_fraction: config.edge_window_fraction,
            max_edge_window: config.edge_window_max.max(7),
            detect_fraction: config.detect_fraction,
            level_tau_fraction: config.level_tau_fraction,
            bias_correction: config.edge_bias_correction,
            strain_edges: config.strain_edges,
        });
        Ok(Self {
            config: *config,
            coeffs,
            smoother,
            delay_strain: [0.0; DELAY_RING],
            delay_bits: [0; DELAY_RING],
            history: History::new(),
            detector,
            extractor: FeatureExtractor,
            next_index: 0,
            last_raw: 0.0,
            last_strain: 0.0,
            external_speed_mps: None,
            prev_speed: None,
        })
    }

    /// The configuration the chain was built with.
    pub fn config(&self) -> &ChainConfig {
        &self.config
    }

    /// Smoothing lag, samples: a sample pushed now is smoothed `(W−1)/2` pushes later. Passes
    /// come out one patch length plus about one smoothing window after their exit.
    pub fn delay_samples(&self) -> usize {
        self.coeffs.delay_samples()
    }

    /// Index the next pushed sample will get (samples since start, gaps included).
    pub fn sample_index(&self) -> u64 {
        self.next_index
    }

    /// The edge detector (levels it has measured).
    pub fn detector(&self) -> &EdgeDetector {
        &self.detector
    }

    /// Use `speed_mps` for `V` (e.g. wheel speed from CAN) instead of circumference / period;
    /// `None` goes back to the tire's own period.
    pub fn set_external_speed(&mut self, speed_mps: Option<f32>) {
        self.external_speed_mps = speed_mps.filter(|v| v.is_finite() && *v >= 0.0);
    }

    /// `missing_samples` samples were lost: time advances, smoothing restarts, the pass in
    /// progress is dropped and the next pass has no period. Only the revolution the gap
    /// touches is affected.
    pub fn gap(&mut self, missing_samples: u64) {
        if missing_samples == 0 {
            return;
        }
        self.next_index = self.next_index.saturating_add(missing_samples);
        self.smoother.reset();
        self.detector.invalidate();
        self.prev_speed = None;
    }

    /// Back to the freshly constructed state (time restarts at 0).
    pub fn reset(&mut self) {
        self.smoother.reset();
        self.history.clear();
        self.history = History::new();
        self.detector.reset();
        self.next_index = 0;
        self.last_raw = 0.0;
        self.last_strain = 0.0;
        self.prev_speed = None;
    }

    /// Feeds one sample; returns a pass when one has just been completed (at most one).
    pub fn push(&mut self, sample: Sample) -> Option<Pass> {
        let n = self.next_index;
        self.next_index += 1;
        let mut bits = 0u8;
        let raw = if sample.radial_mps2.is_finite() {
            self.last_raw = sample.radial_mps2;
            sample.radial_mps2
        } else {
            bits |= sample_bits::NON_FINITE;
            self.last_raw
        };
        let strain = if sample.strain_ue.is_finite() {
            self.last_strain = sample.strain_ue;
            sample.strain_ue
        } else {
            bits |= sample_bits::NON_FINITE;
            self.last_strain
        };
        if sample.saturated {
            bits |= sample_bits::SATURATED;
        }
        if raw.abs() >= self.config.clip_level_mps2 {
            bits |= sample_bits::CLIPPED;
        }
        let slot = (n as usize) % DELAY_RING;
        self.delay_strain[slot] = strain;
        self.delay_bits[slot] = bits;

        let y = self.smoother.process(&self.coeffs, raw)?;
        let m = self.coeffs.delay_samples() as u64;
        let c = n - m;
        let raw_c = self.smoother.centre().unwrap_or(raw);
        let cslot = (c as usize) % DELAY_RING;
        self.history.write(
            c,
            raw_c,
            y,
            self.delay_strain[cslot],
            self.delay_bits[cslot],
        );
        let det = self.detector.push(&self.history, c)?;
        Some(self.assemble(det))
    }

    /// Speed at the pass from the tire itself. `circumference / period` is the mean speed over
    /// the last revolution, i.e. the speed half a revolution *before* the entry; braking at
    /// 0.75 g that lags the speed at the patch by up to 15 % at 10 km/h. With two successive
    /// revolutions the deceleration is known and the speed is carried forward to the patch
    /// centre (a no-op at constant speed).
    fn tire_speed(&mut self, patch: &ContactPatch) -> Option<f32> {
        let t = patch.period_s.filter(|t| *t > 0.0)?;
        let v = self.config.circumference_m as f64 / t;
        let t_mid = patch.entry_s - 0.5 * t;
        let t_pass = 0.5 * (patch.entry_s + patch.exit_s);
        let v_pass = match self.prev_speed {
            Some((t0, v0)) if t_mid > t0 => {
                let accel = (v - v0) / (t_mid - t0);
                // More than 1.5 g is no tire on a road: a missed pass or a glitch, not braking.
                if accel.abs() <= 1.5 * STANDARD_GRAVITY_MPS2 as f64 {
                    (v + accel * (t_pass - t_mid)).max(0.5 * v)
                } else {
                    v
                }
            }
            _ => v,
        };
        self.prev_speed = Some((t_mid, v));
        Some(v_pass as f32)
    }

    fn assemble(&mut self, det: crate::edges::DetectedPass) -> Pass {
        let mut flags = PassFlags::NONE;
        if !det.window_complete {
            flags |= PassFlags::GAP;
        }
        let patch = det.patch;
        let own = self.tire_speed(&patch);
        if patch.period_s.is_none() {
            self.prev_speed = None;
        }
        let speed = match self.external_speed_mps {
            Some(v) => {
                flags |= PassFlags::EXTERNAL_SPEED;
                Some(v)
            }
            None => own,
        };
        if patch.period_s.is_none() {
            flags |= PassFlags::NO_PERIOD;
        }
        if speed.is_none() {
            flags |= PassFlags::NO_SPEED;
        }
        let (features, bits) = self.extractor.extract_with_bits(
            &self.history,
            det.window_start,
            det.window_end,
            patch.duration_s(),
            speed,
        );
        if bits.0 & sample_bits::SATURATED != 0 {
            flags |= PassFlags::SATURATED;
        }
        if bits.0 & sample_bits::CLIPPED != 0 {
            flags |= PassFlags::CLIPPED;
        }
        if bits.0 & sample_bits::NON_FINITE != 0 {
            flags |= PassFlags::NON_FINITE;
        }
        Pass {
            patch,
            features,
            flags,
        }
    }
}
