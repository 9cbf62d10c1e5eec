//! The receiver side: a sans-io decoder. Bytes go in, in any chunking; checked frames come out
//! together with what the counters say about the stream (in order, gap, restart). Memory is
//! fixed: one encoded-frame buffer and a table of [`MAX_STREAMS`] streams.

use crate::protocol::{Frame, FrameFlags, MAX_ENCODED_LEN, ParseError, WheelPosition};
use crate::unstuff::{self, COPY_WIDTH};

/// Streams (node id, wheel) the decoder tracks at once; the least recently seen is evicted
/// when a further one appears (a car has four, a trailer adds a few).
pub const MAX_STREAMS: usize = 8;

/// Frames remembered per stream to tell a duplicate from a late frame (a 64-bit window of
/// sequence numbers, as in IPsec anti-replay).
pub const REPLAY_WINDOW_FRAMES: u16 = 64;

/// Decoder settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DecoderConfig {
    /// A frame whose first sample lies further back than this, relative to the next expected
    /// sample, is taken as a node restart (counters reset without
    /// [`FrameFlags::STREAM_START`]), not as a late frame. Default 80 000 samples (10 s at
    /// 8 kHz).
    pub restart_after_samples: u32,
}

impl Default for DecoderConfig {
    fn default() -> Self {
        Self {
            restart_after_samples: 80_000,
        }
    }
}

/// What a checked frame means for its stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Continuity {
    /// First frame seen from this stream.
    First,
    /// Directly follows the previous frame.
    InOrder,
    /// Samples are missing before this frame. Callers feed `missing_samples` to the chain's
    /// gap handling before pushing this frame's samples.
    Gap {
        /// Samples between the end of the previous frame and the start of this one.
        missing_samples: u32,
        /// Frames lost according to the sequence counter (0 when the node itself dropped
        /// samples, see [`FrameFlags::SOURCE_OVERRUN`]).
        missing_frames: u16,
    },
    /// The node restarted (flag [`FrameFlags::STREAM_START`] on a frame that cannot be a late
    /// one — more than [`REPLAY_WINDOW_FRAMES`] behind or ahead of the stream — or counters
    /// that jumped back by more than [`DecoderConfig::restart_after_samples`]); time starts
    /// afresh, the consumer resets its chain.
    Restart,
}

/// A frame that passed every check, with its continuity verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DecodedFrame {
    /// The frame.
    pub frame: Frame,
    /// What it means for the stream.
    pub continuity: Continuity,
}

/// Why bytes between two delimiters did not yield a frame. Every error is also counted in
/// [`DecoderStats`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// More than [`MAX_ENCODED_LEN`] bytes without a delimiter; bytes are discarded up to the
    /// next `0x00`.
    TooLong,
    /// The COBS code bytes do not fit the block (a corrupted or truncated frame).
    Cobs,
    /// The un-stuffed frame failed a check.
    Invalid(ParseError),
    /// A frame already delivered (same stream, sequence number seen in the replay window).
    Duplicate {
        /// Node id.
        node_id: u16,
        /// Wheel.
        wheel: WheelPosition,
        /// Sequence number.
        sequence: u16,
    },
    /// An intact frame that arrived after a later one; its samples were already reported
    /// missing, so it is dropped rather than fed out of order.
    Late {
        /// Node id.
        node_id: u16,
        /// Wheel.
        wheel: WheelPosition,
        /// Sequence number.
        sequence: u16,
    },
}

impl core::fmt::Display for FrameError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::TooLong => write!(
                f,
                "no delimiter within {MAX_ENCODED_LEN} bytes; discarding to the next 0x00"
            ),
            Self::Cobs => f.write_str("invalid COBS encoding"),
            Self::Invalid(e) => write!(f, "invalid frame: {e}"),
            Self::Duplicate {
                node_id,
                wheel,
                sequence,
            } => write!(
                f,
                "duplicate frame {sequence} from node {node_id} ({wheel})"
            ),
            Self::Late {
                node_id,
                wheel,
                sequence,
            } => write!(
                f,
                "late frame {sequence} from node {node_id} ({wheel}) dropped (already counted missing)"
            ),
        }
    }
}

impl core::error::Error for FrameError {}

/// Counters kept by the [`Decoder`] (monotonic until [`Decoder::reset_stats`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "std", derive(serde::Serialize, serde::Deserialize))]
pub struct DecoderStats {
    /// Bytes fed.
    pub bytes: u64,
    /// Frames delivered.
    pub frames: u64,
    /// Frames rejected by the CRC.
    pub crc_errors: u64,
    /// Blocks with invalid COBS.
    pub cobs_errors: u64,
    /// Blocks too long, too short, or with a sample count that disagrees with the length.
    pub length_errors: u64,
    /// Frames with a CRC-valid but unsupported version, data id, zero rate or an
    /// out-of-range sample.
    pub format_errors: u64,
    /// Times the decoder discarded bytes and re-aligned on the next delimiter (every rejected
    /// block, including overlong ones).
    pub resyncs: u64,
    /// Bytes thrown away by those resyncs.
    pub discarded_bytes: u64,
    /// Gaps reported ([`Continuity::Gap`]).
    pub gaps: u64,
    /// Samples reported missing in those gaps.
    pub missing_samples: u64,
    /// Frames reported missing by the sequence counters.
    pub missing_frames: u64,
    /// Duplicate frames dropped.
    pub duplicates: u64,
    /// Late (reordered) frames dropped.
    pub reordered: u64,
    /// Node restarts seen.
    pub restarts: u64,
    /// Frames whose sample counter followed on but whose sequence number did not.
    pub sequence_mismatches: u64,
    /// Streams evicted from the table because more than [`MAX_STREAMS`] appeared.
    pub evicted_streams: u64,
}

#[derive(Debug, Clone, Copy)]
struct StreamState {
    node_id: u16,
    wheel: WheelPosition,
    last_sequence: u16,
    last_first_sample: u32,
    next_sample: u32,
    /// Bit k set: sequence `last_sequence - k` was delivered or already judged.
    seen: u64,
    last_used: u64,
}

impl StreamState {
    fn start(frame: &Frame, tick: u64) -> Self {
        let h = &frame.header;
        Self {
            node_id: h.node_id,
            wheel: h.wheel,
            last_sequence: h.sequence,
            last_first_sample: h.first_sample,
            next_sample: h.first_sample.wrapping_add(u32::from(h.sample_count)),
            seen: 1,
            last_used: tick,
        }
    }
}

/// The sans-io frame decoder.
///
/// ```
/// use tire_io::{Decoder, Encoder, EncoderConfig, RawSample};
/// let mut enc = Encoder::new(EncoderConfig::default()).unwrap();
/// let mut wire = Vec::new();
/// for i in 0..54 {
///     if let Some(f) = enc.push(RawSample { accel_counts: [0, 0, i], strain_counts: 0 }) {
///         wire.extend_from_slice(f.as_bytes());
///     }
/// }
/// let mut dec = Decoder::default();
/// let mut frames = 0;
/// for chunk in wire.chunks(7) {
///     for item in dec.feed(chunk) {
///         assert!(item.is_ok());
///         frames += 1;
///     }
/// }
/// assert_eq!(frames, 2);
/// assert_eq!(dec.stats().frames, 2);
/// ```
#[derive(Debug, Clone)]
pub struct Decoder {
    config: DecoderConfig,
    /// The encoded block so far in `buf[..len]`; the slack after [`MAX_ENCODED_LEN`] lets
    /// COBS decoding move whole runs (`unstuff`).
    buf: [u8; MAX_ENCODED_LEN + COPY_WIDTH],
    len: usize,
    /// The un-stuffed frame of the block being finished (same slack).
    frame_bytes: [u8; MAX_ENCODED_LEN + COPY_WIDTH],
    discarding: bool,
    streams: [Option<StreamState>; MAX_STREAMS],
    tick: u64,
    stats: DecoderStats,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new(DecoderConfig::default())
    }
}

impl Decoder {
    /// A decoder with empty buffers and no known streams.
    pub fn new(config: DecoderConfig) -> Self {
        Self {
            config,
            buf: [0; MAX_ENCODED_LEN + COPY_WIDTH],
            len: 0,
            frame_bytes: [0; MAX_ENCODED_LEN + COPY_WIDTH],
            discarding: false,
            streams: [None; MAX_STREAMS],
            tick: 0,
            stats: DecoderStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> &DecoderStats {
        &self.stats
    }

    /// Zeroes the counters (stream state is kept).
    pub fn reset_stats(&mut self) {
        self.stats = DecoderStats::default();
    }

    /// Forgets partial input and every stream (after a device reopen, say). Counters are kept.
    pub fn reset(&mut self) {
        self.len = 0;
        self.discarding = false;
        self.streams = [None; MAX_STREAMS];
    }

    /// Drops a partly received frame but keeps every stream's counters, so a gap across a
    /// device reconnect is still measured. Call it when the byte source reconnects.
    pub fn discard_partial(&mut self) {
        if self.len > 0 {
            self.stats.discarded_bytes += self.len as u64;
        }
        self.len = 0;
        self.discarding = false;
    }

    /// Bytes of an unfinished frame held in the buffer.
    pub fn buffered_len(&self) -> usize {
        self.len
    }

    /// Iterates over the frames and errors completed by `bytes`. Bytes after the last
    /// delimiter stay buffered for the next call. Dropping the iterator early keeps the
    /// unconsumed rest of `bytes` unread (it is not buffered).
    pub fn feed<'d, 'b>(&'d mut self, bytes: &'b [u8]) -> Feed<'d, 'b> {
        Feed {
            decoder: self,
            rest: bytes,
        }
    }

    /// Low-level step: consumes bytes up to and including the first delimiter that completes
    /// a block (or all of them) and returns how many were consumed and the block's outcome.
    pub fn push(&mut self, bytes: &[u8]) -> (usize, Option<Result<DecodedFrame, FrameError>>) {
        // Whole runs of non-delimiter bytes at a time (find the next 0, copy the run in one
        // go) rather than a branchy step per byte: same outcomes and statistics.
        let mut at = 0;
        while at < bytes.len() {
            let rest = &bytes[at..];
            let delimiter = memchr::memchr(0, rest);
            let run = &rest[..delimiter.unwrap_or(rest.len())];
            if self.discarding {
                self.stats.discarded_bytes += run.len() as u64;
            } else {
                let room = MAX_ENCODED_LEN - self.len;
                if run.len() > room {
                    // The byte after a full buffer makes the block too long.
                    let used = at + room + 1;
                    self.stats.bytes += used as u64;
                    self.stats.length_errors += 1;
                    self.stats.resyncs += 1;
                    self.stats.discarded_bytes += MAX_ENCODED_LEN as u64 + 1;
                    self.discarding = true;
                    self.len = 0;
                    return (used, Some(Err(FrameError::TooLong)));
                }
                self.buf[self.len..self.len + run.len()].copy_from_slice(run);
                self.len += run.len();
            }
            let Some(d) = delimiter else {
                break;
            };
            at += d + 1;
            if self.discarding {
                self.discarding = false;
                self.len = 0;
                continue;
            }
            if self.len == 0 {
                // Empty block: senders may emit extra delimiters to flush a line.
                continue;
            }
            self.stats.bytes += at as u64;
            let outcome = self.finish_block();
            self.len = 0;
            return (at, Some(outcome));
        }
        self.stats.bytes += bytes.len() as u64;
        (bytes.len(), None)
    }

    fn reject(&mut self, e: FrameError) -> Result<DecodedFrame, FrameError> {
        self.stats.resyncs += 1;
        self.stats.discarded_bytes += self.len as u64 + 1;
        match e {
            FrameError::Cobs => self.stats.cobs_errors += 1,
            FrameError::Invalid(ParseError::Crc { .. }) => self.stats.crc_errors += 1,
            FrameError::Invalid(ParseError::TooShort { .. })
            | FrameError::Invalid(ParseError::LengthMismatch { .. }) => {
                self.stats.length_errors += 1
            }
            FrameError::Invalid(_) => self.stats.format_errors += 1,
            _ => {}
        }
        Err(e)
    }

    fn finish_block(&mut self) -> Result<DecodedFrame, FrameError> {
        let Some(decoded_len) = unstuff::decode_block(&self.buf, self.len, &mut self.frame_bytes)
        else {
            return self.reject(FrameError::Cobs);
        };
        let frame = match Frame::parse(&self.frame_bytes[..decoded_len]) {
            Ok(f) => f,
            Err(e) => return self.reject(FrameError::Invalid(e)),
        };
        self.check_continuity(frame)
    }

    fn check_continuity(&mut self, frame: Frame) -> Result<DecodedFrame, FrameError> {
        self.tick += 1;
        let tick = self.tick;
        let h = frame.header;
        let slot = self
            .streams
            .iter()
            .position(|s| matches!(s, Some(s) if s.node_id == h.node_id && s.wheel == h.wheel));
        let Some(index) = slot else {
            let free = self.streams.iter().position(Option::is_none);
            let index = free.unwrap_or_else(|| {
                self.stats.evicted_streams += 1;
                self.streams
                    .iter()
                    .enumerate()
                    .min_by_key(|(_, s)| s.map_or(0, |s| s.last_used))
                    .map_or(0, |(i, _)| i)
            });
            self.streams[index] = Some(StreamState::start(&frame, tick));
            return Ok(self.deliver(frame, Continuity::First));
        };
        let Some(mut state) = self.streams[index] else {
            return Ok(self.deliver(frame, Continuity::First));
        };
        state.last_used = tick;
        let back = state.last_sequence.wrapping_sub(h.sequence);
        let seen = back < REPLAY_WINDOW_FRAMES && state.seen & (1u64 << back) != 0;
        let ahead = h.first_sample.wrapping_sub(state.next_sample) as i32;
        let repeat_of_last = back == 0 && h.first_sample == state.last_first_sample;
        // A STREAM_START frame that sits behind the stream inside the replay window is
        // indistinguishable by its counters from the node's first frame arriving late; it is
        // treated as late (or duplicate), so the chain is never fed time backwards. A real
        // restart is recognised once the old stream is more than the window behind.
        let plausibly_late = ahead < 0 && back < REPLAY_WINDOW_FRAMES;
        let restart = if h.flags.contains(FrameFlags::STREAM_START) {
            !repeat_of_last && !plausibly_late
        } else {
            ahead < 0 && ahead.unsigned_abs() > self.config.restart_after_samples
        };
        let continuity = if restart {
            self.stats.restarts += 1;
            state = StreamState::start(&frame, tick);
            Continuity::Restart
        } else if ahead < 0 {
            let err = if seen {
                self.stats.duplicates += 1;
                FrameError::Duplicate {
                    node_id: h.node_id,
                    wheel: h.wheel,
                    sequence: h.sequence,
                }
            } else {
                if back < REPLAY_WINDOW_FRAMES {
                    state.seen |= 1u64 << back;
                }
                self.stats.reordered += 1;
                FrameError::Late {
                    node_id: h.node_id,
                    wheel: h.wheel,
                    sequence: h.sequence,
                }
            };
            self.streams[index] = Some(state);
            return Err(err);
        } else {
            let step = h.sequence.wrapping_sub(state.last_sequence);
            state.seen = if step >= REPLAY_WINDOW_FRAMES {
                1
            } else {
                (state.seen << step) | 1
            };
            state.last_sequence = h.sequence;
            state.last_first_sample = h.first_sample;
            state.next_sample = h.first_sample.wrapping_add(u32::from(h.sample_count));
            if ahead == 0 {
                if step != 1 {
                    self.stats.sequence_mismatches += 1;
                }
                Continuity::InOrder
            } else {
                let missing_frames = step.wrapping_sub(1);
                self.stats.gaps += 1;
                self.stats.missing_samples += u64::from(ahead.unsigned_abs());
                self.stats.missing_frames += u64::from(missing_frames);
                Continuity::Gap {
                    missing_samples: ahead.unsigned_abs(),
                    missing_frames,
                }
            }
        };
        self.streams[index] = Some(state);
        Ok(self.deliver(frame, continuity))
    }

    fn deliver(&mut self, frame: Frame, continuity: Continuity) -> DecodedFrame {
        self.stats.frames += 1;
        DecodedFrame { frame, continuity }
    }
}

/// Iterator returned by [`Decoder::feed`].
#[derive(Debug)]
pub struct Feed<'d, 'b> {
    decoder: &'d mut Decoder,
    rest: &'b [u8],
}

impl Iterator for Feed<'_, '_> {
    type Item = Result<DecodedFrame, FrameError>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.rest.is_empty() {
            let (used, outcome) = self.decoder.push(self.rest);
            self.rest = &self.rest[used..];
            if outcome.is_some() {
                return outcome;
            }
        }
        None
    }
}

/// Stream health from arrival times (the "timeout" of AUTOSAR E2E): a stream is stale when
/// no in-order frame has arrived for `timeout_ns`. The caller supplies a monotonic clock, so
/// this stays sans-io.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Watchdog {
    timeout_ns: u64,
    last_frame_ns: Option<u64>,
}

/// Default staleness timeout: 100 ms, the one figure docs/protocol.md §3 gives and
/// `tire-daemon` uses (`stale_after_ms`). It spans three BLE connection intervals of 30 ms
/// (frames arrive in bursts per connection event, and one missed event must not read as a
/// dead link) and stays below one revolution at 50 km/h (143 ms).
pub const DEFAULT_STALE_AFTER_NS: u64 = 100_000_000;

/// Verdict of a [`Watchdog`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Freshness {
    /// No frame yet.
    NoData,
    /// The last frame is recent.
    Fresh,
    /// The last frame is older than the timeout; estimates from this stream must be flagged.
    Stale {
        /// Time since the last frame, ns.
        age_ns: u64,
    },
}

impl Watchdog {
    /// A watchdog with the given timeout.
    pub const fn new(timeout_ns: u64) -> Self {
        Self {
            timeout_ns,
            last_frame_ns: None,
        }
    }

    /// Notes that a frame arrived at `now_ns`.
    pub fn frame_received(&mut self, now_ns: u64) {
        self.last_frame_ns = Some(now_ns);
    }

    /// Health at `now_ns`.
    pub fn check(&self, now_ns: u64) -> Freshness {
        match self.last_frame_ns {
            None => Freshness::NoData,
            Some(t) => {
                let age_ns = now_ns.saturating_sub(t);
                if age_ns > self.timeout_ns {
                    Freshness::Stale { age_ns }
                } else {
                    Freshness::Fresh
                }
            }
        }
    }
}

impl Default for Watchdog {
    fn default() -> Self {
        Self::new(DEFAULT_STALE_AFTER_NS)
    }
}
