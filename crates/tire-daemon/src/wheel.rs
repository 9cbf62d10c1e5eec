//! One wheel's processing: bytes from its source → frame decoder → gap handling →
//! [`tire_nn::Estimator`] → [`EstimatePayload`] payloads.
//!
//! This is the per-sample path. It holds fixed-size state only and allocates nothing after
//! [`WheelProcessor::new`] (the `no_alloc` test drives it under a counting allocator). It
//! never blocks: it is handed bytes that a source thread already read.

use tire_dsp::ChainConfig;
use tire_io::{
    Continuity, DecodedFrame, Decoder, DecoderStats, Frame, FrameHeader, Freshness, Watchdog,
    WheelPosition,
};
use tire_nn::{Estimator, FrictionEstimate, Network};

use crate::payload::{EstimatePayload, SourceState, WheelStatus, flags};

/// Lateness tracking lets the sensor clock run up to this much slower than the host clock
/// (crystal tolerance, ppm) before the drift itself would read as lateness.
const CLOCK_DRIFT_ALLOWANCE_PPM: u64 = 200;

/// A wheel whose received samples yield no contact-patch pass for this many revolution
/// periods is flagged implausible in its status (a stuck or constant sensor, a wheel at
/// standstill, a link that cuts every revolution): a rolling tire shows one pass per period,
/// so three missed in a row are not chance.
const IMPLAUSIBLE_AFTER_PERIODS: f64 = 3.0;
/// The same limit before any revolution period was measured, s.
const IMPLAUSIBLE_AFTER_NO_PERIOD_S: f64 = 1.0;
/// Bounds of that limit, s: not shorter than a few frames at high speed, and not so long at
/// walking pace (or after a pass whose period spanned an outage) that a stuck sensor goes
/// unnoticed for long.
const IMPLAUSIBLE_LIMIT_BOUNDS_S: (f64, f64) = (0.25, 3.0);

/// Why a frame that decoded intact (CRC and ranges fine) was not fed to the chain: its header
/// contradicts this wheel's configuration, so its samples would be misread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// The node samples at another rate than the chain is configured for: every time, the
    /// revolution period and so V and W would be off by the ratio of the two rates.
    SampleRate {
        /// Rate the header states, Hz.
        header_hz: u16,
    },
    /// The node says it sits on another wheel than this slot's (a mis-paired or swapped
    /// sensor): its μ would be published for the wrong wheel.
    WheelPosition {
        /// Position byte of the header.
        header: WheelPosition,
        /// Position this slot expects.
        expected: WheelPosition,
    },
}

/// What happened to a wheel's stream that the caller may want to log or record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WheelEvent<'a> {
    /// A checked frame (for the recorder).
    Frame(&'a Frame),
    /// An estimate was made: `published` is the payload, `chain` what the estimator said.
    Estimate {
        /// The payload to publish.
        published: &'a EstimatePayload,
        /// The estimator's output (features, patch, detailed flags).
        chain: &'a FrictionEstimate,
        /// Node id of the stream.
        node_id: u16,
    },
    /// The node restarted (counters reset); the chain was reset too.
    Restart,
    /// A frame from a second stream (another node id or wheel) on this wheel's source was
    /// skipped.
    ForeignStream {
        /// Node id of the skipped frame.
        node_id: u16,
        /// Wheel byte of the skipped frame.
        wheel: u8,
    },
    /// An intact frame contradicted the configuration and was skipped (counted in
    /// [`WheelCounters::rejected_frames`]).
    Rejected {
        /// Node id of the skipped frame.
        node_id: u16,
        /// What was wrong with it.
        reason: Rejection,
    },
}

/// Per-wheel counters kept besides the decoder's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WheelCounters {
    /// Estimates made (one per contact-patch pass).
    pub passes: u64,
    /// Frames of another stream skipped.
    pub foreign_frames: u64,
    /// Intact frames whose header contradicts the configuration (sample rate, wheel
    /// position), skipped: see [`Rejection`].
    pub rejected_frames: u64,
    /// Node restarts.
    pub restarts: u64,
    /// Estimates flagged [`flags::STALE`].
    pub stale_estimates: u64,
    /// Panics caught inside the chain (each reset it).
    pub faults: u64,
    /// Estimates whose revolution period the chain judged implausible (a missed or spurious
    /// pass).
    pub implausible_periods: u64,
}

/// The per-wheel chain with its decoder, counters and health.
#[derive(Debug, Clone)]
pub struct WheelProcessor {
    index: u32,
    decoder: Decoder,
    estimator: Estimator,
    sample_rate_hz: f64,
    /// Wheel position a frame's header must carry (or [`WheelPosition::UNASSIGNED`]).
    expected_position: Option<WheelPosition>,
    /// Frames of the followed stream were rejected since the last accepted one: their
    /// samples never reached the chain, which must see the hole as a gap.
    skipped_since_accept: bool,
    /// The stream (node id, wheel byte) this wheel follows: the first one seen.
    stream: Option<(u16, u8)>,
    /// The stream followed before the source disconnected (the decoder forgets it).
    previous_stream: Option<(u16, u8)>,
    /// Gaps and lost samples across reconnects, which the decoder cannot see.
    reconnect_gaps: u64,
    reconnect_missing_samples: u64,
    /// Sensor sample counter (unwrapped) of the estimator's sample 0.
    origin_sample: u64,
    /// Sensor sample counter (unwrapped) of the next sample to push.
    next_sample: u64,
    sequence: u64,
    /// Samples received (pushed to the chain) since the last contact-patch pass, or since the
    /// stream started. Lost samples do not count: time the daemon could not see is no
    /// evidence against the signal.
    samples_since_pass: u64,
    /// Revolution period of the newest pass that measured one, s.
    last_period_s: Option<f64>,
    /// Samples were lost since the last estimate (the chain drops the pass they touch).
    gap_pending: bool,
    counters: WheelCounters,
    state: SourceState,
    stale_after_ns: u64,
    /// Time of the last checked frame: garbage bytes from a babbling device do not keep a
    /// wheel fresh, only frames that pass the CRC do.
    watchdog: Watchdog,
    last_estimate_ns: Option<u64>,
    last_mu: f32,
    /// Smallest (host time − sensor time) seen, ns, drifting up by the allowance: the
    /// delivery delay of a timely sample. Current offset minus this = lateness.
    baseline_offset_ns: Option<i64>,
    baseline_at_ns: u64,
    lateness_ns: u64,
}

impl WheelProcessor {
    /// A processor for wheel `index` with its own estimator (start-up: may allocate).
    pub fn new(
        index: u32,
        network: Network,
        chain: &ChainConfig,
        stale_after_ns: u64,
    ) -> Result<Self, tire_dsp::ConfigError> {
        Ok(Self {
            index,
            decoder: Decoder::default(),
            estimator: Estimator::new(network, chain)?,
            sample_rate_hz: f64::from(chain.sample_rate_hz),
            expected_position: u8::try_from(index)
                .ok()
                .filter(|&p| p != WheelPosition::UNASSIGNED.0)
                .map(WheelPosition),
            skipped_since_accept: false,
            stream: None,
            previous_stream: None,
            reconnect_gaps: 0,
            reconnect_missing_samples: 0,
            origin_sample: 0,
            next_sample: 0,
            sequence: 0,
            samples_since_pass: 0,
            last_period_s: None,
            gap_pending: false,
            counters: WheelCounters::default(),
            state: SourceState::Connecting,
            stale_after_ns,
            watchdog: Watchdog::new(stale_after_ns),
            last_estimate_ns: None,
            last_mu: f32::NAN,
            baseline_offset_ns: None,
            baseline_at_ns: 0,
            lateness_ns: 0,
        })
    }

    /// Sets the wheel position a frame header must carry (`None`: any). By default it is the
    /// wheel index (0 FL, 1 FR, 2 RL, 3 RR); a replay of another recorded wheel sets that
    /// wheel's position. Headers saying [`WheelPosition::UNASSIGNED`] are always accepted.
    pub fn set_expected_position(&mut self, position: Option<WheelPosition>) {
        self.expected_position = position;
    }

    /// Wheel index carried in the payload.
    pub fn index(&self) -> u32 {
        self.index
    }

    /// Decoder counters (frames, CRC errors, gaps, missing samples...).
    pub fn decoder_stats(&self) -> &DecoderStats {
        self.decoder.stats()
    }

    /// Own counters.
    pub fn counters(&self) -> &WheelCounters {
        &self.counters
    }

    /// Sets the source state (from the source thread's events).
    pub fn set_state(&mut self, state: SourceState) {
        self.state = state;
        if state == SourceState::Disconnected {
            // Bytes of a half-received frame belong to the old connection. The decoder then
            // sees the next frame as a stream's first; `process_frame` bridges nothing.
            self.decoder.reset();
            if self.stream.is_some() {
                self.previous_stream = self.stream.take();
            }
        }
    }

    /// Starts the chain afresh after a fault inside it (a panic caught by the loop): the
    /// decoder and estimator forget everything, the next estimate carries GAP. Counters stay.
    pub fn reset_after_fault(&mut self) {
        self.decoder.reset();
        self.estimator.reset();
        self.stream = None;
        self.previous_stream = None;
        self.baseline_offset_ns = None;
        self.gap_pending = true;
        self.counters.faults += 1;
    }

    /// Current source state.
    pub fn state(&self) -> SourceState {
        self.state
    }

    /// True when no valid frame has arrived for more than the stale timeout (or none ever).
    pub fn is_stale(&self, now_ns: u64) -> bool {
        !matches!(self.watchdog.check(now_ns), Freshness::Fresh)
    }

    /// Feeds bytes received at `now_ns` (host monotonic clock); `on_event` sees every frame
    /// and estimate. Allocation-free.
    pub fn process_bytes(
        &mut self,
        bytes: &[u8],
        now_ns: u64,
        on_event: &mut impl FnMut(WheelEvent<'_>),
    ) {
        if bytes.is_empty() {
            return;
        }
        self.mark_streaming();
        let mut rest = bytes;
        while !rest.is_empty() {
            let (used, outcome) = self.decoder.push(rest);
            rest = &rest[used..];
            // Errors (CRC, COBS, duplicates, late frames) are counted by the decoder and
            // the bytes skipped; nothing else to do here.
            if let Some(Ok(decoded)) = outcome {
                self.process_frame(&decoded, now_ns, on_event);
            }
        }
    }

    /// Feeds one recorded frame, taken at `now_ns`: it was checked when it was read, so it
    /// skips the framing and only its stream is tracked (duplicates and late frames are
    /// counted and dropped, as live ones are). Allocation-free.
    pub fn process_recorded_frame(
        &mut self,
        frame: &Frame,
        now_ns: u64,
        on_event: &mut impl FnMut(WheelEvent<'_>),
    ) {
        self.mark_streaming();
        if let Ok(continuity) = self.decoder.track(frame) {
            let decoded = DecodedFrame {
                frame: *frame,
                continuity,
            };
            self.process_frame(&decoded, now_ns, on_event);
        }
    }

    /// Data arrived: a source still connecting is streaming now.
    fn mark_streaming(&mut self) {
        if matches!(
            self.state,
            SourceState::Connecting
                | SourceState::Disconnected
                | SourceState::Scanning
                | SourceState::BleConnecting
                | SourceState::BleConnected
                | SourceState::Notifying
        ) {
            self.state = SourceState::Streaming;
        }
    }

    fn process_frame(
        &mut self,
        decoded: &DecodedFrame,
        now_ns: u64,
        on_event: &mut impl FnMut(WheelEvent<'_>),
    ) {
        let frame = &decoded.frame;
        let h = frame.header;
        let id = (h.node_id, h.wheel.0);
        if let Some(reason) = self.check_header(&h) {
            // Counted and skipped before anything else: such a frame neither keeps the wheel
            // fresh (its samples are unusable) nor chooses the stream to follow.
            self.counters.rejected_frames += 1;
            if self.stream == Some(id) {
                self.skipped_since_accept = true;
            }
            on_event(WheelEvent::Rejected {
                node_id: h.node_id,
                reason,
            });
            return;
        }
        self.watchdog.frame_received(now_ns);
        // A stream's first accepted frame starts the chain even when the decoder saw (and this
        // wheel rejected) earlier frames of it.
        let mut continuity = decoded.continuity;
        match self.stream {
            None => {
                self.stream = Some(id);
                if matches!(continuity, Continuity::InOrder | Continuity::Gap { .. }) {
                    continuity = Continuity::First;
                }
                self.skipped_since_accept = false;
            }
            Some(s) if s != id => {
                self.counters.foreign_frames += 1;
                on_event(WheelEvent::ForeignStream {
                    node_id: h.node_id,
                    wheel: h.wheel.0,
                });
                return;
            }
            Some(_) => {}
        }
        match continuity {
            Continuity::First => match self.previous_stream.take() {
                None => self.start_at(h.first_sample),
                // After a reconnect: the same node whose counter moved on lost the samples in
                // between (a gap, like any other); anything else starts the chain afresh.
                Some(prev) => {
                    let ahead = h.first_sample.wrapping_sub(self.next_sample as u32);
                    if prev == id && ahead < u32::MAX / 2 {
                        if ahead > 0 {
                            self.estimator.gap(u64::from(ahead));
                            self.next_sample += u64::from(ahead);
                            self.reconnect_gaps += 1;
                            self.reconnect_missing_samples += u64::from(ahead);
                            self.gap_pending = true;
                        }
                    } else {
                        self.counters.restarts += 1;
                        self.estimator.reset();
                        self.baseline_offset_ns = None;
                        self.start_at(h.first_sample);
                        self.gap_pending = true;
                        on_event(WheelEvent::Restart);
                    }
                }
            },
            Continuity::Restart => {
                self.skipped_since_accept = false;
                self.previous_stream = None;
                self.counters.restarts += 1;
                self.estimator.reset();
                self.baseline_offset_ns = None;
                self.start_at(h.first_sample);
                on_event(WheelEvent::Restart);
            }
            Continuity::InOrder => {}
            Continuity::Gap {
                missing_samples, ..
            } => {
                // Time advances by the lost samples; only the revolution they touch is
                // flagged GAP by the chain.
                self.estimator.gap(u64::from(missing_samples));
                self.next_sample += u64::from(missing_samples);
                self.gap_pending = true;
            }
        }
        if std::mem::take(&mut self.skipped_since_accept) {
            // Rejected frames of this stream came between: their samples are missing for the
            // chain, exactly like samples lost on the link.
            let ahead = h.first_sample.wrapping_sub(self.next_sample as u32);
            if ahead > 0 && ahead < u32::MAX / 2 {
                self.estimator.gap(u64::from(ahead));
                self.next_sample += u64::from(ahead);
                self.gap_pending = true;
            }
        }
        on_event(WheelEvent::Frame(frame));
        for sample in frame.chain_samples() {
            self.next_sample += 1;
            self.samples_since_pass = self.samples_since_pass.saturating_add(1);
            if let Some(estimate) = self.estimator.push(sample) {
                self.update_lateness(now_ns);
                let published = self.make_payload(&estimate, now_ns);
                on_event(WheelEvent::Estimate {
                    published: &published,
                    chain: &estimate,
                    node_id: h.node_id,
                });
            }
        }
        self.update_lateness(now_ns);
    }

    /// Why a frame must not reach the chain, if it must not.
    fn check_header(&self, h: &FrameHeader) -> Option<Rejection> {
        // The configured rate may be fractional; the wire carries whole hertz.
        if (f64::from(h.sample_rate_hz) - self.sample_rate_hz).abs() > 0.5 {
            return Some(Rejection::SampleRate {
                header_hz: h.sample_rate_hz,
            });
        }
        match self.expected_position {
            Some(expected) if h.wheel != expected && h.wheel != WheelPosition::UNASSIGNED => {
                Some(Rejection::WheelPosition {
                    header: h.wheel,
                    expected,
                })
            }
            _ => None,
        }
    }

    fn start_at(&mut self, first_sample: u32) {
        self.samples_since_pass = 0;
        self.origin_sample = u64::from(first_sample);
        self.next_sample = u64::from(first_sample);
    }

    /// Host time minus sensor time of the newest sample, compared with its running minimum.
    fn update_lateness(&mut self, now_ns: u64) {
        let sensor_ns = (self.next_sample as f64 / self.sample_rate_hz * 1e9) as i64;
        let offset = now_ns as i64 - sensor_ns;
        let baseline = match self.baseline_offset_ns {
            None => offset,
            Some(b) => {
                let drift = (now_ns.saturating_sub(self.baseline_at_ns) / 1_000_000
                    * CLOCK_DRIFT_ALLOWANCE_PPM) as i64;
                (b + drift).min(offset)
            }
        };
        self.baseline_offset_ns = Some(baseline);
        self.baseline_at_ns = now_ns;
        self.lateness_ns = (offset - baseline) as u64;
    }

    fn make_payload(&mut self, e: &FrictionEstimate, now_ns: u64) -> EstimatePayload {
        // The estimator's bits are the payload's low 16 bits (see `payload::flags`).
        let mut bits = u32::from(e.flags.bits());
        // The chain drops the pass a gap touches; the first estimate after it carries GAP so a
        // subscriber knows why a revolution is missing (its speed, from the period across the
        // gap, is unknown, so it is not VALID either unless an external speed is used).
        if std::mem::take(&mut self.gap_pending) {
            bits |= flags::GAP;
        }
        if self.lateness_ns > self.stale_after_ns {
            bits |= flags::STALE;
            bits &= !flags::VALID;
            self.counters.stale_estimates += 1;
        }
        let entry_s = self.origin_sample as f64 / self.sample_rate_hz + e.patch.entry_s;
        let f = e.features;
        let out = EstimatePayload {
            sensor_time_ns: (entry_s.max(0.0) * 1e9) as u64,
            monotonic_ns: now_ns,
            sequence: self.sequence,
            wheel: self.index,
            flags: bits,
            mu: e.mu,
            confidence: e.confidence,
            speed_mps: f.speed_mps,
            strain_peak_ue: f.strain_peak_ue,
            contact_length_m: f.contact_length_m,
            accel_pp_mps2: f.accel_pp_mps2,
            sigma_mps2: f.sigma_mps2,
            reserved: 0,
        };
        if e.flags.contains(tire_nn::EstimateFlags::IMPLAUSIBLE_PERIOD) {
            self.counters.implausible_periods += 1;
        }
        self.sequence += 1;
        self.counters.passes += 1;
        self.samples_since_pass = 0;
        if let Some(p) = e.patch.period_s.filter(|p| p.is_finite() && *p > 0.0) {
            self.last_period_s = Some(p);
        }
        self.last_estimate_ns = Some(now_ns);
        self.last_mu = e.mu;
        out
    }

    /// True when the samples received for about [`IMPLAUSIBLE_AFTER_PERIODS`] revolution
    /// periods (1 s before a period is known) yielded no contact-patch pass: the signal does
    /// not look like a rolling tire, so the wheel's last μ must not be trusted. Clears with
    /// the next pass.
    pub fn is_implausible(&self) -> bool {
        let (min_s, max_s) = IMPLAUSIBLE_LIMIT_BOUNDS_S;
        let limit_s = self
            .last_period_s
            .map_or(IMPLAUSIBLE_AFTER_NO_PERIOD_S, |p| {
                IMPLAUSIBLE_AFTER_PERIODS * p
            })
            .clamp(min_s, max_s);
        self.samples_since_pass as f64 > limit_s * self.sample_rate_hz
    }

    /// The status entry of this wheel at `now_ns`.
    pub fn status(&self, now_ns: u64) -> WheelStatus {
        let d = self.decoder.stats();
        WheelStatus {
            frames: d.frames,
            crc_errors: d.crc_errors,
            rejected_frames: self.counters.rejected_frames,
            gaps: d.gaps + self.reconnect_gaps,
            missing_samples: d.missing_samples + self.reconnect_missing_samples,
            passes: self.counters.passes,
            bytes: d.bytes,
            last_estimate_age_ns: self
                .last_estimate_ns
                .map_or(u64::MAX, |t| now_ns.saturating_sub(t)),
            last_mu: self.last_mu,
            source_state: self.state as u32,
            stale: u32::from(self.is_stale(now_ns)),
            configured: 1,
            implausible: u32::from(self.is_implausible()),
            reserved: 0,
            cobs_errors: d.cobs_errors,
            length_errors: d.length_errors,
            format_errors: d.format_errors,
            duplicates: d.duplicates,
            late_frames: d.reordered,
            sequence_mismatches: d.sequence_mismatches,
            resyncs: d.resyncs,
            discarded_bytes: d.discarded_bytes,
            restarts: self.counters.restarts,
            foreign_frames: self.counters.foreign_frames,
            evicted_streams: d.evicted_streams,
            implausible_periods: self.counters.implausible_periods,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tire_io::{Encoder, EncoderConfig, FrameFlags, RawSample};
    use tire_sim::{Road, Scenario, Simulator, SurfaceKind};

    fn processor() -> WheelProcessor {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../tire-nn/tests/data/oracle_model.json");
        let model = tire_nn::Model::load(path).unwrap();
        WheelProcessor::new(2, model.network, &ChainConfig::default(), 100_000_000).unwrap()
    }

    /// A processor for slot 2 with the committed model, whose estimates on clean cement are
    /// VALID (the oracle model's are not).
    fn trained_processor() -> WheelProcessor {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/default.json");
        let model = tire_nn::Model::load(path).unwrap();
        WheelProcessor::new(2, model.network, &ChainConfig::default(), 100_000_000).unwrap()
    }

    /// 4 s of cement at 30 km/h as wire frames of the rear-left node (the test wheel's slot 2),
    /// each with the sensor time of its last sample.
    fn frames() -> Vec<(f64, Vec<u8>)> {
        frames_from(EncoderConfig {
            wheel: WheelPosition::REAR_LEFT,
            ..EncoderConfig::default()
        })
    }

    fn frames_from(config: EncoderConfig) -> Vec<(f64, Vec<u8>)> {
        frames_with(config, |_, raw| raw)
    }

    /// Frames whose samples pass through `alter(time_s, sample)` first.
    fn frames_with(
        config: EncoderConfig,
        alter: impl FnMut(f64, RawSample) -> RawSample,
    ) -> Vec<(f64, Vec<u8>)> {
        frames_at(30.0, config, alter)
    }

    /// 4 s of cement at `kmh`, through `alter`.
    fn frames_at(
        kmh: f64,
        config: EncoderConfig,
        mut alter: impl FnMut(f64, RawSample) -> RawSample,
    ) -> Vec<(f64, Vec<u8>)> {
        let scenario = Scenario::constant(kmh / 3.6, Road::uniform(SurfaceKind::Cement), 4.0, 3);
        let mut encoder = Encoder::new(config).unwrap();
        let mut out = Vec::new();
        for s in Simulator::new(&scenario).unwrap() {
            let raw = alter(
                s.time_s,
                RawSample {
                    accel_counts: s.accel_counts,
                    strain_counts: RawSample::from_si([0.0; 3], s.strain_ue).strain_counts,
                },
            );
            if let Some(f) = encoder.push(raw) {
                out.push((s.time_s, f.as_bytes().to_vec()));
            }
        }
        out
    }

    fn estimates_of(wheel: &mut WheelProcessor, frames: &[(f64, Vec<u8>)]) -> Vec<EstimatePayload> {
        let mut out = Vec::new();
        for (t, bytes) in frames {
            wheel.process_bytes(bytes, (t * 1e9) as u64 + 1_000_000, &mut |e| {
                if let WheelEvent::Estimate { published, .. } = e {
                    out.push(*published);
                }
            });
        }
        out
    }

    #[test]
    fn frames_at_another_sample_rate_are_counted_and_never_reach_the_chain() {
        let mut wheel = processor();
        let frames = frames_from(EncoderConfig {
            wheel: WheelPosition::REAR_LEFT,
            sample_rate_hz: 16_000,
            ..EncoderConfig::default()
        });
        let estimates = estimates_of(&mut wheel, &frames);
        assert!(estimates.is_empty(), "{} estimates", estimates.len());
        let s = wheel.status(4_100_000_000);
        assert_eq!(s.frames, frames.len() as u64, "decoded intact");
        assert_eq!(s.rejected_frames, frames.len() as u64);
        assert_eq!((s.crc_errors, s.gaps, s.passes), (0, 0, 0));
        assert_eq!(s.stale, 1, "rejected frames do not keep the wheel fresh");
    }

    #[test]
    fn frames_naming_another_wheel_are_rejected_unassigned_ones_are_not() {
        let mut wheel = processor();
        let front_left = frames_from(EncoderConfig::default());
        assert!(estimates_of(&mut wheel, &front_left).is_empty());
        assert_eq!(wheel.status(0).rejected_frames, front_left.len() as u64);

        let mut wheel = processor();
        let unassigned = frames_from(EncoderConfig {
            wheel: WheelPosition::UNASSIGNED,
            ..EncoderConfig::default()
        });
        assert!(estimates_of(&mut wheel, &unassigned).len() >= 14);
        assert_eq!(wheel.status(0).rejected_frames, 0);

        // A replay of another recorded wheel expects that wheel's position.
        let mut wheel = processor();
        wheel.set_expected_position(Some(WheelPosition::FRONT_LEFT));
        assert!(estimates_of(&mut wheel, &front_left).len() >= 14);
        assert_eq!(wheel.status(0).rejected_frames, 0);
    }

    #[test]
    fn rejected_frames_inside_a_stream_are_a_gap_for_the_chain() {
        let mut wheel = processor();
        let good = frames();
        let bad = frames_from(EncoderConfig {
            wheel: WheelPosition::REAR_LEFT,
            sample_rate_hz: 16_000,
            ..EncoderConfig::default()
        });
        // The same node switches to 16 kHz for 100 frames (same counters), then back.
        let mixed: Vec<_> = (0..good.len())
            .map(|i| {
                if (400..500).contains(&i) {
                    bad[i].clone()
                } else {
                    good[i].clone()
                }
            })
            .collect();
        let estimates = estimates_of(&mut wheel, &mixed);
        let s = wheel.status(0);
        assert_eq!(s.rejected_frames, 100);
        let first_after = estimates
            .iter()
            .find(|e| e.sensor_time_s() > good[500].0)
            .unwrap();
        assert_ne!(
            first_after.flags & flags::GAP,
            0,
            "{:#x}",
            first_after.flags
        );
        assert!(!first_after.is_valid());
        assert!(
            estimates
                .iter()
                .filter(|e| (good[400].0..good[500].0).contains(&e.sensor_time_s()))
                .all(|e| !e.is_valid()),
            "no valid estimate from the skipped stretch"
        );
    }

    #[test]
    fn a_stuck_sensor_is_implausible_while_stuck_and_clears_when_passes_resume() {
        const STUCK_S: std::ops::Range<f64> = 1.5..3.0;
        let mut held = None;
        let frames = frames_with(
            EncoderConfig {
                wheel: WheelPosition::REAR_LEFT,
                ..EncoderConfig::default()
            },
            |t, raw| {
                if STUCK_S.contains(&t) {
                    *held.get_or_insert(raw)
                } else {
                    raw
                }
            },
        );
        let mut wheel = processor();
        // (sensor time of the frame's end, implausible after it)
        let mut verdicts = Vec::new();
        for (t, bytes) in &frames {
            wheel.process_bytes(bytes, (t * 1e9) as u64 + 1_000_000, &mut |_| {});
            verdicts.push((*t, wheel.status((t * 1e9) as u64 + 1_000_000).implausible));
        }
        let flagged = |range: std::ops::Range<f64>| {
            verdicts
                .iter()
                .filter(|(t, _)| range.contains(t))
                .map(|&(_, v)| v)
                .collect::<Vec<_>>()
        };
        // A rolling tire (30 km/h: one pass per 0.24 s) is never flagged.
        assert!(flagged(0.0..1.5).iter().all(|&v| v == 0));
        assert!(flagged(0.0..4.0).contains(&1), "never flagged");
        // Three periods (0.72 s) plus at most one period since the last pass: flagged from
        // 1.5 + 0.96 s at the latest, to the end of the stuck stretch.
        assert!(
            flagged(2.5..3.0).iter().all(|&v| v == 1),
            "{:?}",
            flagged(2.5..3.0)
        );
        // Not before three periods without a pass: the last pass before the onset completed
        // at most one period (0.24 s) before it, so not before 1.5 − 0.24 + 0.72 = 1.98 s.
        assert!(
            flagged(0.0..1.95).iter().all(|&v| v == 0),
            "flagged too early"
        );
        // Cleared by the passes after it.
        assert!(
            flagged(3.6..4.0).iter().all(|&v| v == 0),
            "{:?}",
            flagged(3.6..4.0)
        );
        assert_eq!(wheel.status(0).reserved, 0);
    }

    #[test]
    fn samples_delivered_late_in_a_burst_give_stale_estimates_only_while_late() {
        let mut wheel = processor();
        let host_origin_ns = 5_000_000_000u64;
        let mut estimates = Vec::new();
        for (t, bytes) in frames() {
            // Timely delivery (2 ms after acquisition), except that everything acquired
            // between 1.5 s and 2.0 s is held back by a link stall and arrives at 2.0 s + 2 ms.
            let arrival_s = if (1.5..2.0).contains(&t) {
                2.002
            } else {
                t + 0.002
            };
            let now_ns = host_origin_ns + (arrival_s * 1e9) as u64;
            wheel.process_bytes(&bytes, now_ns, &mut |e| {
                if let WheelEvent::Estimate { published, .. } = e {
                    estimates.push(*published);
                }
            });
        }
        assert!(estimates.len() >= 14);
        for e in &estimates {
            let t = e.sensor_time_s();
            let stale = e.flags & flags::STALE != 0;
            // A pass is complete some 20-40 ms after its entry; it is stale when that moment
            // sat in the stall for more than the 100 ms timeout. Around the stall's edges the
            // verdict depends on the exact completion time and is not checked.
            if (1.5..1.85).contains(&t) {
                assert!(stale && !e.is_valid(), "t {t}: {:#x}", e.flags);
            } else if !(1.45..2.0).contains(&t) {
                assert!(!stale, "t {t}: {:#x}", e.flags);
            }
        }
        assert!(wheel.counters().stale_estimates >= 1);
        // Sequence numbers stay contiguous through it.
        assert!(
            estimates
                .iter()
                .enumerate()
                .all(|(i, e)| e.sequence == i as u64)
        );
        assert_eq!(estimates[0].wheel, 2);
    }

    #[test]
    fn a_reconnect_that_lost_samples_is_a_gap_not_a_bridge() {
        let mut wheel = processor();
        let frames = frames();
        let mut estimates = Vec::new();
        let mut feed = |wheel: &mut WheelProcessor, i: usize| {
            let (t, bytes) = &frames[i];
            wheel.process_bytes(bytes, (t * 1e9) as u64 + 1_000_000, &mut |e| {
                if let WheelEvent::Estimate { published, .. } = e {
                    estimates.push(*published);
                }
            });
        };
        for i in 0..400 {
            feed(&mut wheel, i);
        }
        // Unplugged for 100 frames (0.34 s), replugged; the node kept counting.
        wheel.set_state(SourceState::Disconnected);
        for i in 500..frames.len() {
            feed(&mut wheel, i);
        }
        let first_after = estimates
            .iter()
            .find(|e| e.sensor_time_s() > frames[500].0)
            .unwrap();
        assert!(!first_after.is_valid(), "{:#x}", first_after.flags);
        assert_ne!(first_after.flags & flags::GAP, 0);
        let s = wheel.status(10_000_000_000);
        assert_eq!((s.gaps, s.missing_samples), (1, 100 * 27));
        // Sensor time stays on the node's clock through the reconnect.
        assert!(
            estimates
                .windows(2)
                .all(|w| w[1].sensor_time_ns > w[0].sensor_time_ns)
        );
    }

    #[test]
    fn the_status_counts_every_reason_a_block_or_frame_is_discarded() {
        let mut wheel = processor();
        let frames = frames();
        let mut wire = Vec::new();
        for (i, (_, bytes)) in frames.iter().enumerate().take(200) {
            match i {
                // Frame 50 again right after itself: a duplicate.
                51 => wire.extend_from_slice(&frames[50].1),
                // Frame 60 held back until after frame 62: a gap, then a late frame.
                60 => continue,
                63 => wire.extend_from_slice(&frames[60].1),
                // A block whose first COBS code byte runs past its end.
                70 => wire.extend_from_slice(&[0x09, 0x01, 0x02, 0x00]),
                // A COBS-valid block far shorter than any frame.
                80 => wire.extend_from_slice(&[0x03, 0x01, 0x02, 0x00]),
                // More than the longest encoded frame without a delimiter.
                90 => wire.extend(std::iter::repeat_n(0x55u8, 300).chain([0])),
                _ => {}
            }
            wire.extend_from_slice(bytes);
        }
        wheel.process_bytes(&wire, 1_000_000_000, &mut |_| {});
        let s = wheel.status(1_000_000_000);
        assert_eq!(s.duplicates, 1, "{s:?}");
        assert_eq!(s.late_frames, 1, "{s:?}");
        assert_eq!(s.cobs_errors, 1, "{s:?}");
        assert_eq!(s.length_errors, 2, "short and overlong: {s:?}");
        assert_eq!(s.crc_errors + s.format_errors, 0, "{s:?}");
        assert_eq!((s.gaps, s.missing_samples), (1, 27));
        assert_eq!(s.frames, 199, "duplicate and late frame are not in frames");
        assert_eq!(s.resyncs, 3, "every rejected block is a resync: {s:?}");
        assert_eq!((s.restarts, s.foreign_frames, s.evicted_streams), (0, 0, 0));
    }

    /// `bytes` re-encoded with `flags` added to the frame header.
    fn with_frame_flags(bytes: &[u8], flags: FrameFlags) -> Vec<u8> {
        let mut decoder = Decoder::default();
        let (_, outcome) = decoder.push(bytes);
        let mut frame = outcome.unwrap().unwrap().frame;
        frame.header.flags = frame.header.flags | flags;
        let mut out = [0u8; tire_io::MAX_WIRE_FRAME_LEN];
        let n = frame.encode_wire(&mut out);
        out[..n].to_vec()
    }

    #[test]
    fn each_source_flag_in_a_pass_flags_that_estimate_and_the_next_never_valid() {
        let clean_frames = frames();
        let clean = estimates_of(&mut trained_processor(), &clean_frames);
        // A VALID estimate in the middle of the run, and its successors.
        let k = clean.len() / 2;
        assert!(
            clean[k - 1..k + 3].iter().all(|e| e.is_valid()),
            "clean run"
        );
        // The frame holding the sample 5 ms after that pass's entry (inside the patch).
        let t_in_patch = clean[k].sensor_time_s() + 0.005;
        let hit = clean_frames
            .iter()
            .position(|(t, _)| *t >= t_in_patch)
            .unwrap();
        for (frame_flag, expected) in [
            (FrameFlags::SENSOR_FAULT, flags::SENSOR_FAULT),
            (FrameFlags::SOURCE_OVERRUN, flags::SENSOR_FAULT),
            (FrameFlags::ACCEL_SATURATED, flags::SATURATED),
            (FrameFlags::STRAIN_CLIPPED, flags::CLIPPED),
        ] {
            let mut faulty = clean_frames.clone();
            faulty[hit].1 = with_frame_flags(&faulty[hit].1, frame_flag);
            let got = estimates_of(&mut trained_processor(), &faulty);
            assert_eq!(got.len(), clean.len(), "{frame_flag:?}");
            let name = format!("{frame_flag:?}");
            for (i, (g, c)) in got.iter().zip(&clean).enumerate() {
                assert_eq!(g.sensor_time_ns, c.sensor_time_ns, "{name}: same passes");
                if i == k || i == k + 1 {
                    // The pass itself, and the next, whose V is timed from its entry.
                    assert!(!g.is_valid(), "{name}: estimate {i} {:#x}", g.flags);
                    assert_ne!(g.flags & expected, 0, "{name}: estimate {i} {:#x}", g.flags);
                } else {
                    assert_eq!(g.flags, c.flags, "{name}: estimate {i} untouched");
                }
            }
        }
    }

    #[test]
    fn a_missed_pass_gives_an_implausible_period_counted_in_the_status() {
        // 40 km/h: above 30 km/h a doubled period is more than 1.2 g allows.
        let config = EncoderConfig {
            wheel: WheelPosition::REAR_LEFT,
            ..EncoderConfig::default()
        };
        let frames = frames_at(40.0, config, |_, raw| raw);
        let mut wheel = trained_processor();
        let clean = estimates_of(&mut trained_processor(), &frames);
        let k = clean.len() / 2;
        assert!(
            clean[k - 1..k + 2].iter().all(|e| e.is_valid()),
            "clean run"
        );
        // Hold the radial channel at its off-patch level through pass k's window: the
        // detector sees no pass there, so the next period spans two revolutions.
        let entry = clean[k].sensor_time_s();
        let mut level = [0i16; 3];
        let flattened = frames_at(40.0, config, |t, mut raw| {
            if t < entry - 0.02 {
                level = raw.accel_counts;
            } else if t < entry + 0.04 {
                raw.accel_counts = level;
            }
            raw
        });
        let got = estimates_of(&mut wheel, &flattened);
        assert_eq!(got.len(), clean.len() - 1, "one pass missed");
        let after = got.iter().position(|e| e.sensor_time_s() > entry).unwrap();
        let e = got[after];
        assert!(!e.is_valid(), "{:#x}", e.flags);
        assert_ne!(e.flags & flags::IMPLAUSIBLE_PERIOD, 0, "{:#x}", e.flags);
        // Re-anchored on the next good pair: the one after is VALID again.
        assert!(got[after + 1].is_valid(), "{:#x}", got[after + 1].flags);
        assert_eq!(wheel.status(0).implausible_periods, 1);
        assert_eq!(processor().status(0).implausible_periods, 0);
    }

    #[test]
    fn garbage_bytes_do_not_keep_a_wheel_fresh() {
        let mut wheel = processor();
        let (_, bytes) = frames().swap_remove(0);
        wheel.process_bytes(&bytes, 1_000_000_000, &mut |_| {});
        // A babbling device: bytes keep coming, none forms a valid frame.
        for k in 1..=30u64 {
            let garbage = [0x55u8, 0xAA, 0x01, 0x7F, 0x00, 0x33, 0x00];
            wheel.process_bytes(&garbage, 1_000_000_000 + k * 10_000_000, &mut |_| {});
        }
        assert!(wheel.is_stale(1_300_000_000));
        assert!(wheel.decoder_stats().resyncs > 0);
    }

    #[test]
    fn a_wheel_is_stale_when_no_frame_arrived_for_the_timeout() {
        let mut wheel = processor();
        assert!(wheel.is_stale(0), "never received anything");
        let (_, bytes) = frames().swap_remove(0);
        wheel.process_bytes(&bytes, 1_000_000_000, &mut |_| {});
        assert!(!wheel.is_stale(1_100_000_000));
        assert!(wheel.is_stale(1_100_000_001));
        let status = wheel.status(1_200_000_000);
        assert_eq!((status.stale, status.frames, status.configured), (1, 1, 1));
        assert_eq!(status.source_state, SourceState::Streaming as u32);
    }
}
