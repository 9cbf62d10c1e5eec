//! [`FeatureChain`]: the per-wheel streaming chain smoothing → edges → features.

use crate::edges::{ContactPatch, EdgeConfig, EdgeDetector};
use crate::error::ConfigError;
use crate::features::{FeatureExtractor, FeatureVector};
use crate::history::{History, sample_bits};
use crate::period::{MAX_ACCEL_G, PeriodCheck, PeriodVerdict};
use crate::real::dot_sliding;
use crate::savgol::{DEFAULT_MAX_WINDOW, SavGol, SavGolCoeffs, check_window};

/// Standard gravity, m/s².
pub const STANDARD_GRAVITY_MPS2: f32 = 9.80665;

/// Configuration of a [`FeatureChain`]. `Default` gives the values of docs/method.md.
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
    /// Largest longitudinal acceleration the wheel can have, m/s²: the bound of the
    /// revolution-period check ([`PeriodCheck`], 1.2 g).
    pub max_accel_mps2: f32,
    /// The contact-patch edge detector.
    pub edges: EdgeConfig,
}

impl Default for ChainConfig {
    fn default() -> Self {
        Self {
            sample_rate_hz: 8000.0,
            smoothing_window: 51,
            smoothing_order: 2,
            circumference_m: 1.99,
            clip_level_mps2: 1999.5 * 0.980665,
            max_accel_mps2: MAX_ACCEL_G * STANDARD_GRAVITY_MPS2,
            edges: EdgeConfig::default(),
        }
    }
}

impl ChainConfig {
    /// Checks every field, once; [`FeatureChain::new`] calls it. The error's
    /// [`field`](ConfigError::field) names the field (`smoothing_window`,
    /// `edges.detect_fraction`).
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
        if !(self.max_accel_mps2.is_finite() && self.max_accel_mps2 > 0.0) {
            return Err(ConfigError::MaxAcceleration {
                mps2: self.max_accel_mps2,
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
        )?;
        self.edges.validate()
    }
}

/// One input sample of one wheel, with what its source says about it. A receiver of sensor
/// frames builds it with `tire_io::RawSample::chain_sample`, which maps the frame flags of
/// docs/protocol.md §2 onto the three booleans.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Radial acceleration, m/s², positive toward the wheel axis (≈ +v²/r off the patch).
    pub radial_mps2: f32,
    /// Strain, µε.
    pub strain_ue: f32,
    /// The source reports this sample saturated (e.g. ADXL372 at ±200 g).
    pub saturated: bool,
    /// The source reports the strain of this sample clipped (its amplifier or number range).
    pub strain_clipped: bool,
    /// The source does not stand behind this sample (its self-test or supply monitor
    /// reports a fault, or it dropped samples around it).
    pub source_fault: bool,
}

bitflags::bitflags! {
    /// Condition flags of a [`Pass`]. Features of a pass that is not [`trusted`](Self::trusted)
    /// must not be used as if they were fine. [`Display`](core::fmt::Display) writes the names of
    /// the set bits (`GAP | NO_PERIOD`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
    pub struct PassFlags: u16 {
        /// A sample in the pass window was marked saturated by the source.
        const SATURATED = 1;
        /// A gap (or the chain start) cuts the pass window: features are not trusted.
        const GAP = 1 << 1;
        /// No previous entry (first pass, or the first after a gap): no period.
        const NO_PERIOD = 1 << 2;
        /// A raw sample in the pass window reached [`ChainConfig::clip_level_mps2`] (one
        /// beyond [`IMPOSSIBLE_CLIP_FACTOR`] times it was replaced by the previous value), or
        /// the source marked the strain of one clipped.
        const CLIPPED = 1 << 3;
        /// A non-finite input (NaN/±∞) in the pass window was replaced by the previous value.
        const NON_FINITE = 1 << 4;
        /// No speed available (no period and no external speed): `V` and `W` are 0.
        const NO_SPEED = 1 << 5;
        /// `V` is the external speed given by [`FeatureChain::set_external_speed`].
        const EXTERNAL_SPEED = 1 << 6;
        /// The source marked a sample of the pass window faulty ([`Sample::source_fault`]).
        const SENSOR_FAULT = 1 << 7;
        /// The revolution period contradicts the wheel's recent history by more than braking
        /// or accelerating at [`ChainConfig::max_accel_mps2`] allows (a missed or spurious
        /// pass; see [`PeriodCheck`]), or lies outside 0.5–1.6 of the last entry-to-entry
        /// interval that was a revolution (a missed pass at low speed, which the 1.2 g bound allows over two
        /// revolutions). Set only when `V` comes from the period.
        const IMPLAUSIBLE_PERIOD = 1 << 8;
        /// The revolution period could not be checked: no earlier period since the chain
        /// started (or a disagreeing pair). Set only when `V` comes from the period.
        const UNVERIFIED_PERIOD = 1 << 9;
    }
}

impl PassFlags {
    /// No flag set.
    pub const NONE: Self = Self::empty();

    /// Flags of samples in a pass window. When `V` comes from the period, the flags of every
    /// sample from the window start of the pass that starts the period to the window end of
    /// this pass are set too: its `V` (and so `W`) rests on that entry and on the detector
    /// having seen every pass in between.
    pub const SAMPLE_CONDITIONS: Self = Self::SATURATED
        .union(Self::CLIPPED)
        .union(Self::NON_FINITE)
        .union(Self::SENSOR_FAULT);

    /// Flags that make the features untrustworthy.
    pub const UNTRUSTED: Self = Self::SAMPLE_CONDITIONS
        .union(Self::GAP)
        .union(Self::NO_SPEED)
        .union(Self::IMPLAUSIBLE_PERIOD)
        .union(Self::UNVERIFIED_PERIOD);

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
    /// The five features (docs/method.md, SI units).
    pub features: FeatureVector,
    /// Conditions under which they were measured.
    pub flags: PassFlags,
}

/// The pass flags of a set of sample condition bits.
fn conditions_of(bits: u8) -> PassFlags {
    let mut flags = PassFlags::NONE;
    for (bit, flag) in [
        (sample_bits::SATURATED, PassFlags::SATURATED),
        (sample_bits::CLIPPED, PassFlags::CLIPPED),
        (sample_bits::NON_FINITE, PassFlags::NON_FINITE),
        (sample_bits::SOURCE_FAULT, PassFlags::SENSOR_FAULT),
    ] {
        if bits & bit != 0 {
            flags |= flag;
        }
    }
    flags
}

/// A block of input samples for [`FeatureChain::push_samples`]: a slice of [`Sample`]s,
/// two arrays of values ([`Values`]), or any source that makes them by position (tire-io's
/// `ChainBlock`: a frame's wire counts).
pub trait Samples {
    /// How many samples the block holds.
    fn count(&self) -> usize;

    /// The sample at `i`, `i < count()`.
    fn sample(&self, i: usize) -> Sample;

    /// The radial and strain values of the `radial.len()` samples from `start` on into
    /// `radial` and `strain` (of equal length, within the block); true when any of those
    /// samples carries a flag (`saturated`, `strain_clipped`, `source_fault`). The default
    /// reads them with [`sample`](Self::sample); a source that holds the values in arrays
    /// copies them in one go. An implementation must agree with `sample`: the same values,
    /// and true whenever one of the samples carries a flag, or the chain drops that flag (on
    /// a true, the chain reads the block again sample by sample).
    #[inline(always)]
    fn values(&self, start: usize, radial: &mut [f32], strain: &mut [f32]) -> bool {
        let mut flagged = false;
        for (k, (r, s)) in radial.iter_mut().zip(strain).enumerate() {
            let x = self.sample(start + k);
            *r = x.radial_mps2;
            *s = x.strain_ue;
            flagged |= x.saturated | x.strain_clipped | x.source_fault;
        }
        flagged
    }
}

impl Samples for [Sample] {
    #[inline(always)]
    fn count(&self) -> usize {
        self.len()
    }

    #[inline(always)]
    fn sample(&self, i: usize) -> Sample {
        self[i]
    }
}

/// Two arrays of values as a block of [`Samples`] with no flags: radial acceleration, m/s²,
/// and strain, µε, the shorter length of the two (e.g. the Python package's float64 arrays).
#[derive(Debug, Clone, Copy)]
pub struct Values<'a, T> {
    /// Radial acceleration, m/s².
    pub radial_mps2: &'a [T],
    /// Strain, µε.
    pub strain_ue: &'a [T],
}

macro_rules! values_of {
    ($t:ty) => {
        impl Samples for Values<'_, $t> {
            #[inline(always)]
            fn count(&self) -> usize {
                self.radial_mps2.len().min(self.strain_ue.len())
            }

            #[inline(always)]
            fn sample(&self, i: usize) -> Sample {
                Sample {
                    radial_mps2: self.radial_mps2[i] as f32,
                    strain_ue: self.strain_ue[i] as f32,
                    ..Sample::default()
                }
            }

            #[inline(always)]
            fn values(&self, start: usize, radial: &mut [f32], strain: &mut [f32]) -> bool {
                let n = radial.len();
                for (d, &x) in radial.iter_mut().zip(&self.radial_mps2[start..start + n]) {
                    *d = x as f32;
                }
                for (d, &x) in strain.iter_mut().zip(&self.strain_ue[start..start + n]) {
                    *d = x as f32;
                }
                false
            }
        }
    };
}
values_of!(f32);
values_of!(f64);

/// Length of the delay line aligning strain and sample bits with the smoothed output.
const DELAY_RING: usize = 256;

/// A radial value beyond this many times [`ChainConfig::clip_level_mps2`] is no reading of
/// the sensor (a corrupt value from a source without a range check, e.g. an array handed to
/// the Python package): the previous value is held in its place and the sample is flagged
/// clipped, so a single absurd value costs the revolution it falls in and no more.
pub const IMPOSSIBLE_CLIP_FACTOR: f32 = 2.0;

/// Samples [`FeatureChain::push_block`] smooths in one go.
pub const BLOCK_SAMPLES: usize = 64;

// A block writes the delay line up to BLOCK_SAMPLES − 1 samples ahead of the sample it hands
// on; that must never reach the slot half a window behind it.
const _: () = assert!((DEFAULT_MAX_WINDOW - 1) / 2 + BLOCK_SAMPLES < DELAY_RING);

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
    period_check: PeriodCheck,
    /// Condition bits of every sample from the previous pass's window start to now: the next
    /// period starts at that pass's entry, so its `V` rests on them.
    period_bits: u8,
}

/// What [`FeatureChain::keep_sample`] writes, borrowed apart from the edge detector.
struct Keeper<'a> {
    delay_strain: &'a [f32; DELAY_RING],
    delay_bits: &'a [u8; DELAY_RING],
    history: &'a mut History,
    period_bits: &'a mut u8,
}

impl Keeper<'_> {
    /// [`FeatureChain::keep_sample`].
    #[inline(always)]
    fn sample(&mut self, c: u64, y: f32, raw_c: f32) {
        let cslot = (c as usize) % DELAY_RING;
        let bits_c = self.delay_bits[cslot];
        *self.period_bits |= bits_c;
        self.history
            .write(c, raw_c, y, self.delay_strain[cslot], bits_c);
    }
}

impl FeatureChain {
    /// Builds the chain (coefficients computed here).
    pub fn new(config: &ChainConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let coeffs = SavGolCoeffs::new(config.smoothing_window, config.smoothing_order)?;
        let smoother = SavGol::new(&coeffs);
        let detector =
            EdgeDetector::new(config.edges, config.sample_rate_hz, config.circumference_m)?;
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
            period_check: PeriodCheck::new(config.circumference_m, config.max_accel_mps2),
            period_bits: 0,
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

    /// How many more samples can be pushed before a push may complete a pass (0: the next
    /// may); `None` when the chain cannot tell (start, reset, gap: no patch seen since).
    ///
    /// A lower bound while a patch is being measured, a prediction from the revolution period
    /// between patches ([`EdgeDetector::samples_to_pass`]). A reader that is not in a hurry
    /// for raw samples can wait this long before feeding the chain without delaying an
    /// estimate; the daemon's `--idle-hold-ms` does (docs/performance.md, "The daemon's
    /// loop"). Never allocates.
    pub fn samples_to_pass(&self) -> Option<u64> {
        let next = self.next_index.saturating_sub(self.delay_samples() as u64);
        self.detector
            .samples_to_pass(next, self.config.max_accel_mps2)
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
        self.period_bits = 0;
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
        self.period_check.reset();
        self.period_bits = 0;
    }

    /// Feeds one sample; returns a pass when one has just been completed (at most one).
    pub fn push(&mut self, sample: Sample) -> Option<Pass> {
        let (n, raw) = self.ingest(sample);
        let y = self.smoother.push(&self.coeffs, raw)?;
        let raw_c = self.smoother.centre().unwrap_or(raw);
        self.smoothed(n, y, raw_c)
    }

    /// Feeds `samples` in order, exactly as many [`push`](Self::push) calls would, and hands
    /// every completed pass to `on_pass` with the position in `samples` of the sample that
    /// completed it. Bit for bit the same passes as [`push`](Self::push) (tested); faster,
    /// because the smoothing of [`BLOCK_SAMPLES`] neighbouring samples runs side by side
    /// ([`dot_sliding`]) instead of one dot product waiting on the next. No allocation: the
    /// staging buffers live on the stack.
    ///
    /// The per-sample part (ingest, history, the detector between passes) runs with AVX2
    /// where the CPU has it ([`isa`](crate::isa)): the same results bit for bit.
    pub fn push_block(&mut self, samples: &[Sample], on_pass: impl FnMut(usize, Pass)) {
        self.push_samples(samples, on_pass);
    }

    /// [`push_block`](Self::push_block) over any block of [`Samples`] (e.g. two arrays of
    /// values, [`Values`], read into the chain's blocks in one go). The same passes, bit for
    /// bit, as `push_block` over the samples the block holds.
    pub fn push_samples<S: Samples + ?Sized>(
        &mut self,
        samples: &S,
        mut on_pass: impl FnMut(usize, Pass),
    ) {
        crate::isa::with_active_isa(
            #[inline(always)]
            || self.push_block_body(samples, &mut on_pass),
        );
    }

    /// The body of [`push_samples`](Self::push_samples), inlined into each instruction set's
    /// copy.
    #[inline(always)]
    fn push_block_body<S: Samples + ?Sized>(
        &mut self,
        samples: &S,
        on_pass: &mut impl FnMut(usize, Pass),
    ) {
        let len = samples.count();
        let w = self.coeffs.window();
        let mut stage = [0.0f32; DEFAULT_MAX_WINDOW - 1 + BLOCK_SAMPLES];
        let mut smooth = [0.0f32; BLOCK_SAMPLES];
        for (b, start) in (0..len).step_by(BLOCK_SAMPLES).enumerate() {
            let chunk_len = (len - start).min(BLOCK_SAMPLES);
            // The window so far (its last W − 1 samples), then this chunk's inputs.
            let before = self.smoother.window();
            let keep = before.len().min(w - 1);
            stage[..keep].copy_from_slice(&before[before.len() - keep..]);
            let first = self.next_index;
            self.ingest_chunk(samples, start, &mut stage[keep..keep + chunk_len]);
            self.smoother.extend(&stage[keep..keep + chunk_len]);
            let outputs = dot_sliding(
                self.coeffs.smoothing(),
                &stage[..keep + chunk_len],
                &mut smooth,
            );
            let m = self.coeffs.delay_samples() as u64;
            let mut j = 0;
            while j < outputs {
                // Output j is the window stage[j .. j + W], completed by chunk sample k; its
                // centre is sample n − (W − 1)/2.
                let k = j + w - 1 - keep;
                let n = first + k as u64;
                // Between passes the detector takes a run of outputs at once (the same
                // operations as one `advance` each), writing their history as it goes.
                let c0 = n - m;
                let (detector, mut keeper) = self.split_keep();
                let run = detector.advance_off_run(&smooth[j..outputs], c0, |i| {
                    keeper.sample(c0 + i as u64, smooth[j + i], stage[j + i + w / 2]);
                });
                if run > 0 {
                    j += run;
                    continue;
                }
                if let Some(pass) = self.smoothed(n, smooth[j], stage[j + w / 2]) {
                    on_pass(b * BLOCK_SAMPLES + k, pass);
                }
                j += 1;
            }
        }
    }

    /// [`ingest`](Self::ingest) of the `raws.len()` (at most [`BLOCK_SAMPLES`]) samples of
    /// `samples` from `start` on, their raw values into `raws`. When none carries a source
    /// flag and every value is one the sensor can make (the usual block), the checks run over
    /// the whole block at once and the values are copied in runs; otherwise sample by sample.
    /// The same results either way.
    #[inline(always)]
    fn ingest_chunk<S: Samples + ?Sized>(&mut self, samples: &S, start: usize, raws: &mut [f32]) {
        let len = raws.len().min(BLOCK_SAMPLES);
        let mut strain = [0.0f32; BLOCK_SAMPLES];
        let flagged = samples.values(start, &mut raws[..len], &mut strain[..len]);
        let (raws, strain) = (&mut raws[..len], &strain[..len]);
        let limit = IMPOSSIBLE_CLIP_FACTOR * self.config.clip_level_mps2;
        // Non-short-circuiting folds, so that they compile to vector compares.
        let plain = !flagged
            & raws
                .iter()
                .fold(true, |ok, r| ok & (r.is_finite() & (r.abs() <= limit)))
            & strain.iter().fold(true, |ok, s| ok & s.is_finite());
        if !plain || len == 0 {
            for (k, raw) in raws.iter_mut().enumerate() {
                (_, *raw) = self.ingest(samples.sample(start + k));
            }
            return;
        }
        // Every sample as `ingest` takes it when its values are finite and in range and it
        // carries no flag: the value itself, CLIPPED only at the clip level.
        let clip = self.config.clip_level_mps2;
        let n = self.next_index;
        let slot = (n as usize) % DELAY_RING;
        let first = len.min(DELAY_RING - slot);
        for (runs, at) in [(0..first, slot), (first..len, 0)] {
            let m = runs.len();
            self.delay_strain[at..at + m].copy_from_slice(&strain[runs.clone()]);
            for (bits, r) in self.delay_bits[at..at + m].iter_mut().zip(&raws[runs]) {
                *bits = if r.abs() >= clip {
                    sample_bits::CLIPPED
                } else {
                    0
                };
            }
        }
        self.last_raw = raws[len - 1];
        self.last_strain = strain[len - 1];
        self.next_index = n + len as u64;
    }

    /// A sample's bookkeeping before smoothing: its index, the raw value the smoother gets
    /// (the last finite one when it is not finite) and its condition bits in the delay line.
    #[inline(always)]
    fn ingest(&mut self, sample: Sample) -> (u64, f32) {
        let n = self.next_index;
        self.next_index += 1;
        let mut bits = 0u8;
        let raw = if sample.radial_mps2.is_finite()
            && sample.radial_mps2.abs() <= IMPOSSIBLE_CLIP_FACTOR * self.config.clip_level_mps2
        {
            self.last_raw = sample.radial_mps2;
            sample.radial_mps2
        } else {
            // Not a reading the sensor can make: its smoothed spike would throw the edge
            // detector's level and noise trackers for many revolutions. Held like a NaN.
            bits |= if sample.radial_mps2.is_finite() {
                sample_bits::CLIPPED
            } else {
                sample_bits::NON_FINITE
            };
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
        if sample.source_fault {
            bits |= sample_bits::SOURCE_FAULT;
        }
        if sample.strain_clipped || raw.abs() >= self.config.clip_level_mps2 {
            bits |= sample_bits::CLIPPED;
        }
        let slot = (n as usize) % DELAY_RING;
        self.delay_strain[slot] = strain;
        self.delay_bits[slot] = bits;
        (n, raw)
    }

    /// Everything after smoothing, for the smoothed value `y` completed by sample `n` (the
    /// window centre is `(W − 1)/2` samples earlier; `raw_c` is its raw value).
    #[inline(always)]
    fn smoothed(&mut self, n: u64, y: f32, raw_c: f32) -> Option<Pass> {
        let c = n - self.coeffs.delay_samples() as u64;
        self.keep_sample(c, y, raw_c);
        let det = self.detector.advance(&self.history, c)?;
        Some(self.assemble(det))
    }

    /// The sample at window centre `c` into the history: raw `raw_c`, smoothed `y`, and its
    /// strain and condition bits from the delay line (also into the period's bits).
    #[inline(always)]
    fn keep_sample(&mut self, c: u64, y: f32, raw_c: f32) {
        self.split_keep().1.sample(c, y, raw_c);
    }

    /// The detector, and apart from it what [`keep_sample`](Self::keep_sample) writes: the
    /// run between passes drives the one and writes the other in the same loop.
    #[inline(always)]
    fn split_keep(&mut self) -> (&mut EdgeDetector, Keeper<'_>) {
        (
            &mut self.detector,
            Keeper {
                delay_strain: &self.delay_strain,
                delay_bits: &self.delay_bits,
                history: &mut self.history,
                period_bits: &mut self.period_bits,
            },
        )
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
        flags |= conditions_of(bits.0);
        // The bits since the previous window start, then from this window start on for the
        // next period.
        let since_previous = self.period_bits;
        self.period_bits = 0;
        let (ws, end) = (
            det.window_start.max(self.history.first()),
            self.history.end(),
        );
        for i in ws..end {
            self.period_bits |= self.history.bits(i);
        }
        if let Some(period_s) = patch.period_s {
            let verdict = self.period_check.judge(patch.entry_s, period_s);
            let mut period_flags = conditions_of(since_previous);
            match verdict {
                PeriodVerdict::Plausible => {}
                PeriodVerdict::Implausible => period_flags |= PassFlags::IMPLAUSIBLE_PERIOD,
                PeriodVerdict::Unverified => period_flags |= PassFlags::UNVERIFIED_PERIOD,
            }
            if !det.period_plausible {
                period_flags |= PassFlags::IMPLAUSIBLE_PERIOD;
            }
            if !period_flags.is_empty() {
                // The next pass must not carry this period forward in its speed either.
                self.prev_speed = None;
                if self.external_speed_mps.is_none() {
                    flags |= period_flags;
                }
            }
        }
        Pass {
            patch,
            features,
            flags,
        }
    }
}
