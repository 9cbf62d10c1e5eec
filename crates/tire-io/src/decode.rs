//! The receiver side: a sans-io decoder. Bytes go in, in any chunking; checked frames come out
//! together with what the counters say about the stream (in order, gap, restart). It is the
//! composition of a [`Framer`] (COBS, CRC, length and layout checks) and a [`StreamTracker`]
//! (per-stream continuity). Memory is fixed: one encoded-frame buffer, one frame and a table
//! of [`MAX_STREAMS`] streams.

use crate::framer::{Framer, FramerStats};
use crate::protocol::{Frame, MAX_ENCODED_LEN, ParseError, WheelPosition};
pub use crate::track::{MAX_STREAMS, REPLAY_WINDOW_FRAMES};
use crate::track::{StreamTracker, TrackerStats};

/// Decoder settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DecoderConfig {
    /// A frame whose first sample lies further back than this, relative to the next expected
    /// sample, is taken as a node restart (counters reset without
    /// [`FrameFlags::STREAM_START`](crate::FrameFlags::STREAM_START)), not as a late frame. Default 80 000 samples (10 s at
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
        /// samples, see [`FrameFlags::SOURCE_OVERRUN`](crate::FrameFlags::SOURCE_OVERRUN)).
        missing_frames: u16,
    },
    /// The node restarted (flag [`FrameFlags::STREAM_START`](crate::FrameFlags::STREAM_START) on a frame that cannot be a late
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

/// Counters of the decoder and of each of its stages (monotonic until `reset_stats`). One
/// set serves all three: a [`Framer`] counts `bytes`, `frames` and the framing fields (up to
/// `discarded_bytes`), a [`StreamTracker`] `frames` and the stream fields (from `gaps` on), and
/// the [`Decoder`] reports the framer's framing fields with the tracker's stream fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "std", derive(serde::Serialize, serde::Deserialize))]
pub struct DecoderStats {
    /// Bytes fed.
    pub bytes: u64,
    /// Frames delivered: by a framer, blocks that became frames; by the tracker and the
    /// decoder, frames the tracker accepted (every verdict but a duplicate or a late frame).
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
    /// Times bytes were discarded to re-align on the next delimiter (every rejected block,
    /// including overlong ones).
    pub resyncs: u64,
    /// Bytes thrown away by those resyncs (and by [`Decoder::discard_partial`]).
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

/// The sans-io frame decoder: a [`Framer`] feeding a [`StreamTracker`].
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
    framer: Framer,
    tracker: StreamTracker,
    /// Both stages' counters, refreshed after every step.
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
            framer: Framer::new(),
            tracker: StreamTracker::new(config),
            stats: DecoderStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> &DecoderStats {
        &self.stats
    }

    /// Zeroes the counters (stream state is kept).
    pub fn reset_stats(&mut self) {
        self.framer.reset_stats();
        self.tracker.reset_stats();
        self.refresh_stats();
    }

    /// Forgets partial input and every stream (after a device reopen, say). Counters are kept.
    pub fn reset(&mut self) {
        self.framer.clear();
        self.tracker.forget_streams();
    }

    /// Drops a partly received frame but keeps every stream's counters, so a gap across a
    /// device reconnect is still measured. Call it when the byte source reconnects.
    pub fn discard_partial(&mut self) {
        self.framer.discard_partial();
        self.refresh_stats();
    }

    /// Bytes of an unfinished frame held in the buffer.
    pub fn buffered_len(&self) -> usize {
        self.framer.buffered_len()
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
    #[inline]
    pub fn push(&mut self, bytes: &[u8]) -> (usize, Option<Result<DecodedFrame, FrameError>>) {
        let (used, outcome) = self.framer.push(bytes);
        let outcome = match outcome {
            None => None,
            Some(Err(e)) => Some(Err(e)),
            Some(Ok(frame)) => Some(match self.tracker.track(&frame.header) {
                Ok(continuity) => Ok(DecodedFrame {
                    frame: *frame,
                    continuity,
                }),
                Err(e) => Err(e),
            }),
        };
        self.refresh_stats();
        (used, outcome)
    }

    /// The verdict on a frame that is already checked (read from a recording, say): the
    /// stream tracking of [`Decoder::push`] without the framing.
    pub fn track(&mut self, frame: &Frame) -> Result<Continuity, FrameError> {
        let verdict = self.tracker.track(&frame.header);
        self.refresh_stats();
        verdict
    }

    fn refresh_stats(&mut self) {
        self.stats = DecoderStats::from_parts(self.framer.stats(), self.tracker.stats());
    }
}

impl DecoderStats {
    /// The counters of a framer and the tracker it feeds, as one set: the framer's framing
    /// fields, the tracker's `frames` and stream fields.
    pub fn from_parts(framer: &FramerStats, tracker: &TrackerStats) -> Self {
        Self {
            bytes: framer.bytes,
            crc_errors: framer.crc_errors,
            cobs_errors: framer.cobs_errors,
            length_errors: framer.length_errors,
            format_errors: framer.format_errors,
            resyncs: framer.resyncs,
            discarded_bytes: framer.discarded_bytes,
            ..*tracker
        }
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

    #[inline]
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
