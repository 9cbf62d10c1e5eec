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

use crate::payload::{EstimatePayload, SourceState};

mod report;
#[cfg(test)]
mod tests;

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
    /// Estimates flagged [`STALE`](crate::payload::flags::STALE).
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
    decoder: Decoder,
    estimator: Estimator,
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
    state: SourceState,
    /// Time of the last checked frame: garbage bytes from a babbling device do not keep a
    /// wheel fresh, only frames that pass the CRC do.
    watchdog: Watchdog,
    report: Report,
}

/// What a wheel keeps to report its estimates: its sample clock, pass bookkeeping, lateness
/// and counters. Held apart from the decoder and the estimator, so that the estimator's
/// callback reports each estimate as it comes (no buffer of estimates per frame).
#[derive(Debug, Clone)]
struct Report {
    index: u32,
    sample_rate_hz: f64,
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
    stale_after_ns: u64,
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
            decoder: Decoder::default(),
            estimator: Estimator::new(network, chain)?,
            expected_position: u8::try_from(index)
                .ok()
                .filter(|&p| p != WheelPosition::UNASSIGNED.0)
                .map(WheelPosition),
            skipped_since_accept: false,
            stream: None,
            previous_stream: None,
            reconnect_gaps: 0,
            reconnect_missing_samples: 0,
            state: SourceState::Connecting,
            watchdog: Watchdog::new(stale_after_ns),
            report: Report {
                index,
                sample_rate_hz: f64::from(chain.sample_rate_hz),
                origin_sample: 0,
                next_sample: 0,
                sequence: 0,
                samples_since_pass: 0,
                last_period_s: None,
                gap_pending: false,
                counters: WheelCounters::default(),
                stale_after_ns,
                last_estimate_ns: None,
                last_mu: f32::NAN,
                baseline_offset_ns: None,
                baseline_at_ns: 0,
                lateness_ns: 0,
            },
        })
    }

    /// Sets the wheel position a frame header must carry (`None`: any). By default it is the
    /// wheel index (0 FL, 1 FR, 2 RL, 3 RR); a replay of another recorded wheel sets that
    /// wheel's position. Headers saying [`WheelPosition::UNASSIGNED`] are always accepted.
    pub fn set_expected_position(&mut self, position: Option<WheelPosition>) {
        self.expected_position = position;
    }

    /// How many more samples the wheel's chain can take before one may complete a pass
    /// ([`tire_dsp::FeatureChain::samples_to_pass`]; `None`: it cannot tell).
    pub fn samples_to_pass(&self) -> Option<u64> {
        self.estimator.chain().samples_to_pass()
    }

    /// Wheel index carried in the payload.
    pub fn index(&self) -> u32 {
        self.report.index
    }

    /// Decoder counters (frames, CRC errors, gaps, missing samples...).
    pub fn decoder_stats(&self) -> &DecoderStats {
        self.decoder.stats()
    }

    /// Own counters.
    pub fn counters(&self) -> &WheelCounters {
        &self.report.counters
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
        self.report.baseline_offset_ns = None;
        self.report.gap_pending = true;
        self.report.counters.faults += 1;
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

    /// One decoded frame: judged against the configuration, matched to the followed stream,
    /// its continuity applied to the chain, then its samples pushed.
    fn process_frame(
        &mut self,
        decoded: &DecodedFrame,
        now_ns: u64,
        on_event: &mut impl FnMut(WheelEvent<'_>),
    ) {
        let frame = &decoded.frame;
        let h = frame.header;
        if let Some(reason) = self.check_header(&h) {
            self.reject(&h, reason, on_event);
            return;
        }
        self.watchdog.frame_received(now_ns);
        let Some(continuity) = self.follow_stream(&h, decoded.continuity, on_event) else {
            return;
        };
        self.apply_continuity(continuity, &h, on_event);
        if std::mem::take(&mut self.skipped_since_accept) {
            // Rejected frames of this stream came between: their samples are missing for the
            // chain, exactly like samples lost on the link.
            let ahead = h.first_sample.wrapping_sub(self.report.next_sample as u32);
            if ahead > 0 && ahead < u32::MAX / 2 {
                self.skip_samples(u64::from(ahead));
            }
        }
        on_event(WheelEvent::Frame(frame));
        self.push_samples(frame, now_ns, on_event);
        self.report.update_lateness(now_ns);
    }

    /// Counts and skips a frame whose header contradicts the configuration, before anything
    /// else: such a frame neither keeps the wheel fresh (its samples are unusable) nor chooses
    /// the stream to follow.
    fn reject(
        &mut self,
        h: &FrameHeader,
        reason: Rejection,
        on_event: &mut impl FnMut(WheelEvent<'_>),
    ) {
        self.report.counters.rejected_frames += 1;
        if self.stream == Some((h.node_id, h.wheel.0)) {
            self.skipped_since_accept = true;
        }
        on_event(WheelEvent::Rejected {
            node_id: h.node_id,
            reason,
        });
    }

    /// The frame's continuity for the chain when it belongs to the followed stream (the first
    /// stream seen), `None` for a frame of another stream (counted and skipped).
    fn follow_stream(
        &mut self,
        h: &FrameHeader,
        continuity: Continuity,
        on_event: &mut impl FnMut(WheelEvent<'_>),
    ) -> Option<Continuity> {
        let id = (h.node_id, h.wheel.0);
        match self.stream {
            None => {
                self.stream = Some(id);
                self.skipped_since_accept = false;
                // A stream's first accepted frame starts the chain even when the decoder saw
                // (and this wheel rejected) earlier frames of it.
                if matches!(continuity, Continuity::InOrder | Continuity::Gap { .. }) {
                    return Some(Continuity::First);
                }
                Some(continuity)
            }
            Some(s) if s != id => {
                self.report.counters.foreign_frames += 1;
                on_event(WheelEvent::ForeignStream {
                    node_id: h.node_id,
                    wheel: h.wheel.0,
                });
                None
            }
            Some(_) => Some(continuity),
        }
    }

    /// What the frame's place in its stream means for the chain: a start, a restart, lost
    /// samples, or nothing.
    fn apply_continuity(
        &mut self,
        continuity: Continuity,
        h: &FrameHeader,
        on_event: &mut impl FnMut(WheelEvent<'_>),
    ) {
        match continuity {
            Continuity::First => match self.previous_stream.take() {
                None => self.start_at(h.first_sample),
                Some(prev) => self.resume_after_reconnect(prev, h, on_event),
            },
            Continuity::Restart => {
                self.skipped_since_accept = false;
                self.previous_stream = None;
                self.restart_chain(h.first_sample, on_event);
            }
            Continuity::InOrder => {}
            Continuity::Gap {
                missing_samples, ..
            } => {
                // Time advances by the lost samples; only the revolution they touch is
                // flagged GAP by the chain.
                self.skip_samples(u64::from(missing_samples));
            }
        }
    }

    /// The first frame after a reconnect: the same node whose counter moved on lost the
    /// samples in between (a gap, like any other); anything else starts the chain afresh.
    fn resume_after_reconnect(
        &mut self,
        previous: (u16, u8),
        h: &FrameHeader,
        on_event: &mut impl FnMut(WheelEvent<'_>),
    ) {
        let ahead = h.first_sample.wrapping_sub(self.report.next_sample as u32);
        if previous == (h.node_id, h.wheel.0) && ahead < u32::MAX / 2 {
            if ahead > 0 {
                self.skip_samples(u64::from(ahead));
                self.reconnect_gaps += 1;
                self.reconnect_missing_samples += u64::from(ahead);
            }
        } else {
            self.report.gap_pending = true;
            self.restart_chain(h.first_sample, on_event);
        }
    }

    /// The chain starts afresh at the stream's `first_sample` (a node restart).
    fn restart_chain(&mut self, first_sample: u32, on_event: &mut impl FnMut(WheelEvent<'_>)) {
        self.report.counters.restarts += 1;
        self.estimator.reset();
        self.report.baseline_offset_ns = None;
        self.start_at(first_sample);
        on_event(WheelEvent::Restart);
    }

    /// `missing` samples never reached the chain: its time moves on by them, and the next
    /// estimate carries GAP.
    fn skip_samples(&mut self, missing: u64) {
        self.estimator.gap(missing);
        self.report.next_sample += missing;
        self.report.gap_pending = true;
    }

    /// Pushes the frame's samples through the estimator, handing on each estimate.
    fn push_samples(
        &mut self,
        frame: &Frame,
        now_ns: u64,
        on_event: &mut impl FnMut(WheelEvent<'_>),
    ) {
        let n = frame.samples().len();
        // The frame goes through the chain as one block (`Estimator::push_samples`: a frame
        // is a block of chain samples, the same estimates as sample by sample); each estimate
        // is handed on as it comes, with the counters as they stood at the sample that
        // completed it.
        let node_id = frame.header.node_id;
        let Self {
            estimator, report, ..
        } = self;
        let mut done = 0;
        estimator.push_samples(frame, |k, estimate| {
            report.count_pushed(k + 1 - done);
            done = k + 1;
            report.update_lateness(now_ns);
            let published = report.make_payload(&estimate, now_ns);
            on_event(WheelEvent::Estimate {
                published: &published,
                chain: &estimate,
                node_id,
            });
        });
        report.count_pushed(n - done);
    }

    /// Why a frame must not reach the chain, if it must not.
    fn check_header(&self, h: &FrameHeader) -> Option<Rejection> {
        // The configured rate may be fractional; the wire carries whole hertz.
        if (f64::from(h.sample_rate_hz) - self.report.sample_rate_hz).abs() > 0.5 {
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
        self.report.samples_since_pass = 0;
        self.report.origin_sample = u64::from(first_sample);
        self.report.next_sample = u64::from(first_sample);
    }
}
