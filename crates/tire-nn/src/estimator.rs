//! [`Estimator`]: THE per-wheel chain, samples in, one [`FrictionEstimate`] per revolution out.
//!
//! It is [`tire_dsp::FeatureChain`] (Savitzky–Golay smoothing → contact-patch edges → five
//! features) followed by the [`Network`] (normalisation → 5-7-1 → μ, confidence), plus the
//! rule that decides whether the estimate may be trusted. The daemon, the `tire` tool and the
//! Python package all go through this type, so the chain exists exactly once.
//!
//! `no_std`, fixed arrays only; `push` allocates nothing and cannot panic on any input.

use tire_dsp::{
    ChainConfig, ConfigError, ContactPatch, FeatureChain, FeatureVector, Pass, PassFlags, Sample,
};

use crate::network::{Network, Prediction, ReferenceSource};

/// Confidence below which an estimate is not [`EstimateFlags::VALID`] by default.
///
/// A μ̂ half-way between cement and snow scores 0 and one on a class scores 1 (see
/// [`Network::predict`]); 0.5 rejects estimates in the middle 29 % of the gap
/// (|μ̂ − μₖ| > h/√2), or with a feature more than ≈ 1.2 spreads beyond the free distance. `tire eval` prints the mean
/// confidence on an independent simulated set; for the committed model it rounds to 1.000.
pub const DEFAULT_MIN_CONFIDENCE: f32 = 0.5;

/// Largest class distance (per-feature z-score, see [`Network::predict`]) a pass may have to
/// be VALID when the estimator runs on the model's default calibration: there a feature level
/// off the training classes is as likely the installation as the road, so only passes that
/// sit among the training vectors of a class are trusted.
pub const UNCALIBRATED_MAX_DISTANCE: f32 = 3.0;

bitflags::bitflags! {
    /// Condition flags of a [`FrictionEstimate`]. Publish μ as trustworthy only when
    /// [`VALID`](Self::VALID) is set; every other bit says why it is not (or how V was measured).
    ///
    /// This type owns the flag names: [`Display`](core::fmt::Display) writes the names of the set
    /// bits (`VALID | GAP`), and the daemon's payload, the `tire` tool and the Python package take
    /// their names from [`iter_names`](Self::iter_names). Bit values are stable (the daemon's
    /// payload carries them): bits are only ever added.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
    pub struct EstimateFlags: u16 {
        /// The estimate can be trusted: features trusted by the chain (no gap, saturation,
        /// clipping, sensor fault or non-finite input, speed known from a plausible, verified
        /// period or given), every feature inside the training domain, and confidence ≥ the
        /// estimator's threshold.
        const VALID = 1;
        /// At least one feature lay outside the training bounds and was clamped.
        const OUT_OF_DOMAIN = 1 << 1;
        /// The source marked a sample of the pass window saturated.
        const SATURATED = 1 << 2;
        /// A raw sample of the pass window reached the clip level, or the source marked its
        /// strain clipped.
        const CLIPPED = 1 << 3;
        /// A gap cut the pass window (the chain drops such a pass; the daemon also sets it on
        /// the first estimate after samples were lost). Not set on the first estimate after
        /// the chain started: that one carries [`NO_PERIOD`](Self::NO_PERIOD) and
        /// [`NO_SPEED`](Self::NO_SPEED).
        const GAP = 1 << 4;
        /// No speed: no revolution period yet and no external speed (V and W unknown).
        const NO_SPEED = 1 << 5;
        /// A NaN/∞ input sample in the pass window was replaced.
        const NON_FINITE = 1 << 6;
        /// Confidence below the estimator's threshold.
        const LOW_CONFIDENCE = 1 << 7;
        /// V came from [`Estimator::set_external_speed`] rather than the revolution period.
        const EXTERNAL_SPEED = 1 << 8;
        /// No previous contact-patch entry (first pass or first after a gap).
        const NO_PERIOD = 1 << 9;
        /// The source flagged a sample the estimate rests on (docs/protocol.md §2:
        /// `SENSOR_FAULT` or `SOURCE_OVERRUN`): in the pass window, or — when V comes from
        /// the period — anywhere since the window start of the pass that starts the period.
        const SENSOR_FAULT = 1 << 10;
        /// The revolution period contradicts the wheel's recent history by more than braking
        /// or accelerating at 1.2 g allows (a missed or spurious pass, see
        /// `tire_dsp::PeriodCheck`): V and W are wrong.
        const IMPLAUSIBLE_PERIOD = 1 << 11;
        /// The revolution period could not be checked against an earlier one (the first
        /// period since the chain started or was reset, e.g. after a node restart).
        const UNVERIFIED_PERIOD = 1 << 13;
        /// The estimator runs on the model's default calibration (the nominal simulated tire,
        /// no calibration of this installation was given) and the pass is not one the model
        /// can stand behind on an installation it does not know: a feature outside the
        /// training domain, low confidence, or a class distance beyond
        /// [`UNCALIBRATED_MAX_DISTANCE`].
        const UNCALIBRATED = 1 << 12;
    }
}

impl EstimateFlags {
    /// No flag set.
    pub const NONE: Self = Self::empty();

    /// Shorthand for `contains(VALID)`.
    #[inline]
    pub const fn is_valid(self) -> bool {
        self.contains(Self::VALID)
    }
}

impl core::fmt::Display for EstimateFlags {
    /// The names of the set bits joined by ` | ` (empty when none is set); unknown bits as hex.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        bitflags::parser::to_writer(self, f)
    }
}

/// One friction estimate, produced once per contact-patch pass (tire revolution).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrictionEstimate {
    /// When the estimate became available: index of the sample whose push produced it,
    /// divided by the sample rate, s since the estimator started (gaps included). Latency
    /// after a road change is `time_s` minus the true change time.
    pub time_s: f64,
    /// Estimated μ in [0, 1].
    pub mu: f32,
    /// Confidence in [0, 1] (see [`Network::predict`]).
    pub confidence: f32,
    /// Conditions; [`EstimateFlags::VALID`] only when the estimate can be trusted.
    pub flags: EstimateFlags,
    /// The features the net saw (before clamping).
    pub features: FeatureVector,
    /// Bit `i` set when feature `i` was clamped into the training bounds.
    pub clamped_features: u8,
    /// The contact patch the features came from.
    pub patch: ContactPatch,
}

/// The per-wheel estimator: [`FeatureChain`] + [`Network`] + trust rule.
#[derive(Debug, Clone)]
pub struct Estimator {
    chain: FeatureChain,
    judge: Judge,
}

/// What turns a pass into an estimate: the net and the thresholds (apart from the chain, so
/// that a block of samples can borrow both at once).
#[derive(Debug, Clone)]
struct Judge {
    network: Network,
    min_confidence: f32,
    sample_period_s: f64,
}

impl Estimator {
    /// Builds an estimator for one wheel. Fails only on an invalid chain configuration.
    pub fn new(network: Network, config: &ChainConfig) -> Result<Self, ConfigError> {
        Ok(Self {
            chain: FeatureChain::new(config)?,
            judge: Judge {
                network,
                min_confidence: DEFAULT_MIN_CONFIDENCE,
                sample_period_s: 1.0 / f64::from(config.sample_rate_hz),
            },
        })
    }

    /// Sets the confidence below which an estimate is not VALID (clamped to [0, 1]; NaN
    /// keeps the current value).
    pub fn with_min_confidence(mut self, min_confidence: f32) -> Self {
        if !min_confidence.is_nan() {
            self.judge.min_confidence = min_confidence.clamp(0.0, 1.0);
        }
        self
    }

    /// The confidence threshold for VALID.
    pub fn min_confidence(&self) -> f32 {
        self.judge.min_confidence
    }

    /// The network.
    pub fn network(&self) -> &Network {
        &self.judge.network
    }

    /// The feature chain.
    pub fn chain(&self) -> &FeatureChain {
        &self.chain
    }

    /// Smoothing lag of the chain, samples.
    pub fn delay_samples(&self) -> usize {
        self.chain.delay_samples()
    }

    /// Feeds one sample; returns an estimate when a contact-patch pass has just completed.
    #[inline]
    pub fn push(&mut self, sample: Sample) -> Option<FrictionEstimate> {
        let index = self.chain.sample_index();
        let pass = self.chain.push(sample)?;
        Some(self.judge.judge(index, &pass))
    }

    /// Feeds `samples` in order, exactly as many [`push`](Self::push) calls would, and hands
    /// every estimate to `on_estimate` with the position in `samples` of the sample that
    /// completed its pass. Bit for bit the estimates of [`push`](Self::push) (tested), faster
    /// (the smoothing runs a block at a time: [`FeatureChain::push_block`]). No allocation.
    pub fn push_block(
        &mut self,
        samples: &[Sample],
        on_estimate: impl FnMut(usize, FrictionEstimate),
    ) {
        self.push_samples(samples, on_estimate);
    }

    /// [`push_block`](Self::push_block) over any block of [`Samples`](tire_dsp::Samples)
    /// ([`FeatureChain::push_samples`]; e.g. two arrays of values, [`tire_dsp::Values`], or a
    /// decoded `tire_io::Frame`). The same estimates.
    pub fn push_samples<S: tire_dsp::Samples + ?Sized>(
        &mut self,
        samples: &S,
        mut on_estimate: impl FnMut(usize, FrictionEstimate),
    ) {
        let first = self.chain.sample_index();
        let judge = &self.judge;
        self.chain.push_samples(samples, |k, pass| {
            on_estimate(k, judge.judge(first + k as u64, &pass));
        });
    }

    /// Feeds a block of samples, writing up to `out.len()` estimates; returns how many were
    /// written. All samples are consumed even when `out` fills up (later estimates are then
    /// dropped), so time never slips.
    pub fn block(&mut self, samples: &[Sample], out: &mut [FrictionEstimate]) -> usize {
        let mut n = 0;
        self.push_block(samples, |_, e| {
            if let Some(slot) = out.get_mut(n) {
                *slot = e;
                n += 1;
            }
        });
        n
    }

    /// `missing_samples` samples were lost (e.g. corrupt frames): time advances and only the
    /// revolution the gap touches is invalidated.
    pub fn gap(&mut self, missing_samples: u64) {
        self.chain.gap(missing_samples);
    }

    /// Use an external speed (wheel speed, CAN) for V; `None` returns to the tire's period.
    pub fn set_external_speed(&mut self, speed_mps: Option<f32>) {
        self.chain.set_external_speed(speed_mps);
    }

    /// Back to the freshly constructed state.
    pub fn reset(&mut self) {
        self.chain.reset();
    }
}

impl Judge {
    /// The estimate of `pass`, completed by sample `index`.
    #[inline]
    fn judge(&self, index: u64, pass: &Pass) -> FrictionEstimate {
        let p = self.network.predict(&pass.features);
        self.estimate(index, &pass.patch, &pass.features, pass.flags, &p)
    }

    fn estimate(
        &self,
        index: u64,
        patch: &ContactPatch,
        features: &FeatureVector,
        pass: PassFlags,
        p: &Prediction,
    ) -> FrictionEstimate {
        let mut flags = EstimateFlags::NONE;
        for (from, to) in [
            (PassFlags::SATURATED, EstimateFlags::SATURATED),
            (PassFlags::CLIPPED, EstimateFlags::CLIPPED),
            (PassFlags::GAP, EstimateFlags::GAP),
            (PassFlags::NO_SPEED, EstimateFlags::NO_SPEED),
            (PassFlags::NON_FINITE, EstimateFlags::NON_FINITE),
            (PassFlags::EXTERNAL_SPEED, EstimateFlags::EXTERNAL_SPEED),
            (PassFlags::NO_PERIOD, EstimateFlags::NO_PERIOD),
            (PassFlags::SENSOR_FAULT, EstimateFlags::SENSOR_FAULT),
            (
                PassFlags::IMPLAUSIBLE_PERIOD,
                EstimateFlags::IMPLAUSIBLE_PERIOD,
            ),
            (
                PassFlags::UNVERIFIED_PERIOD,
                EstimateFlags::UNVERIFIED_PERIOD,
            ),
        ] {
            if pass.contains(from) {
                flags |= to;
            }
        }
        if p.out_of_domain {
            flags |= EstimateFlags::OUT_OF_DOMAIN;
        }
        // NaN-safe: a NaN confidence (impossible by construction) also counts as low.
        if p.confidence.partial_cmp(&self.min_confidence) == Some(core::cmp::Ordering::Less)
            || p.confidence.is_nan()
        {
            flags |= EstimateFlags::LOW_CONFIDENCE;
        }
        let on_default = matches!(
            self.network.reference(),
            Some((_, ReferenceSource::ModelDefault))
        );
        // NaN-safe: a NaN distance counts as too far.
        let near_class = p.distance <= UNCALIBRATED_MAX_DISTANCE;
        if on_default
            && (p.out_of_domain || flags.contains(EstimateFlags::LOW_CONFIDENCE) || !near_class)
        {
            flags |= EstimateFlags::UNCALIBRATED;
        }
        if pass.trusted()
            && !p.out_of_domain
            && !flags.intersects(EstimateFlags::LOW_CONFIDENCE | EstimateFlags::UNCALIBRATED)
        {
            flags |= EstimateFlags::VALID;
        }
        FrictionEstimate {
            time_s: index as f64 * self.sample_period_s,
            mu: p.mu,
            confidence: p.confidence,
            flags,
            features: *features,
            clamped_features: p.clamped_features,
            patch: *patch,
        }
    }
}
