//! Stream tracking: what a checked frame means for its stream (node id, wheel). The counters
//! in the header tell a frame in order from a gap (samples missing), a duplicate, a late
//! (reordered) frame and a node restart. Frames may come from the [`Framer`](crate::framer::Framer)
//! or straight from a recording; either way the tracker sees only their headers.

use crate::decode::{Continuity, DecoderConfig, DecoderStats, FrameError};
use crate::protocol::{FrameFlags, FrameHeader, WheelPosition};

/// Streams (node id, wheel) the tracker follows at once; the least recently seen is evicted
/// when a further one appears (a car has four, a trailer adds a few).
pub const MAX_STREAMS: usize = 8;

/// Frames remembered per stream to tell a duplicate from a late frame (a 64-bit window of
/// sequence numbers, as in IPsec anti-replay).
pub const REPLAY_WINDOW_FRAMES: u16 = 64;

/// Counters kept by the [`StreamTracker`] (monotonic until [`StreamTracker::reset_stats`]):
/// `frames` (every verdict but a duplicate or late frame) and the stream fields of the
/// decoder's one counter set; the framing fields stay 0.
pub type TrackerStats = DecoderStats;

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
    fn start(h: &FrameHeader, tick: u64) -> Self {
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

/// Per-stream continuity of checked frames, in a fixed table of [`MAX_STREAMS`] streams.
///
/// ```
/// use tire_io::track::StreamTracker;
/// use tire_io::{Continuity, Frame, FrameFlags, FrameHeader, RawSample, WheelPosition};
/// let header = |sequence: u16, first_sample: u32| FrameHeader {
///     version: 1,
///     data_id: 1,
///     node_id: 7,
///     wheel: WheelPosition::FRONT_LEFT,
///     flags: FrameFlags::empty(),
///     sequence,
///     sample_rate_hz: 8000,
///     first_sample,
///     sample_count: 27,
/// };
/// let mut tracker = StreamTracker::default();
/// assert_eq!(tracker.track(&header(0, 0)), Ok(Continuity::First));
/// assert_eq!(tracker.track(&header(1, 27)), Ok(Continuity::InOrder));
/// assert_eq!(
///     tracker.track(&header(3, 81)),
///     Ok(Continuity::Gap { missing_samples: 27, missing_frames: 1 })
/// );
/// assert!(tracker.track(&header(3, 81)).is_err()); // a duplicate
/// ```
#[derive(Debug, Clone)]
pub struct StreamTracker {
    config: DecoderConfig,
    streams: [Option<StreamState>; MAX_STREAMS],
    tick: u64,
    stats: TrackerStats,
}

impl Default for StreamTracker {
    fn default() -> Self {
        Self::new(DecoderConfig::default())
    }
}

impl StreamTracker {
    /// A tracker that knows no stream yet.
    pub fn new(config: DecoderConfig) -> Self {
        Self {
            config,
            streams: [None; MAX_STREAMS],
            tick: 0,
            stats: TrackerStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> &TrackerStats {
        &self.stats
    }

    /// Zeroes the counters (stream state is kept).
    pub fn reset_stats(&mut self) {
        self.stats = TrackerStats::default();
    }

    /// Forgets every stream; the next frame of each is its stream's first. Counters are kept.
    pub fn forget_streams(&mut self) {
        self.streams = [None; MAX_STREAMS];
    }

    /// The verdict on a checked frame with header `h`: its continuity, or
    /// [`FrameError::Duplicate`] / [`FrameError::Late`] for a frame that must not reach the
    /// chain.
    pub fn track(&mut self, h: &FrameHeader) -> Result<Continuity, FrameError> {
        self.tick += 1;
        let tick = self.tick;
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
            self.streams[index] = Some(StreamState::start(h, tick));
            return Ok(self.accept(Continuity::First));
        };
        let Some(mut state) = self.streams[index] else {
            return Ok(self.accept(Continuity::First));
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
            state = StreamState::start(h, tick);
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
        Ok(self.accept(continuity))
    }

    fn accept(&mut self, continuity: Continuity) -> Continuity {
        self.stats.frames += 1;
        continuity
    }
}
