//! A sensor-node emulator: frames any iterator of [`RawSample`]s and writes the bytes to any
//! [`std::io::Write`], paced at the sample rate in real time or as fast as the writer takes
//! them. It knows nothing of where samples come from (a simulator, a file, a test pattern).
//!
//! Several streams (one per wheel) can share one writer, as they do behind a BLE dongle that
//! forwards every node's notifications onto one serial line: frames go out in the order in
//! which their last sample would have been acquired.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::encode::{Encoder, EncoderConfig, EncoderConfigError, WireFrame};
use crate::protocol::RawSample;

/// How frames are timed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// Each frame leaves when its last sample would have been measured (like a real node).
    RealTime,
    /// As fast as the writer accepts bytes.
    Unpaced,
}

/// Counters of a [`SensorNode`] run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NodeStats {
    /// Frames written completely.
    pub frames_written: u64,
    /// Bytes written.
    pub bytes_written: u64,
    /// Frames dropped because the writer timed out or would block (a node's radio buffer
    /// overflowing; the receiver sees a gap).
    pub frames_dropped: u64,
    /// Samples framed.
    pub samples: u64,
}

/// Errors of a [`SensorNode`].
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// A stream's encoder configuration is invalid.
    #[error("stream {index}: {source}")]
    Config {
        /// Index of the stream.
        index: usize,
        /// Why.
        source: EncoderConfigError,
    },
    /// Writing failed (other than a timeout).
    #[error("write failed after {frames_written} frames: {source}")]
    Write {
        /// Frames written before the failure.
        frames_written: u64,
        /// Cause.
        source: std::io::Error,
    },
}

struct Stream<I> {
    encoder: Encoder,
    samples: I,
    /// Samples pulled from the iterator so far (not wrapping, unlike the wire counter).
    pulled: u64,
    next: Option<(u64, WireFrame)>,
    exhausted: bool,
}

impl<I: Iterator<Item = RawSample>> Stream<I> {
    /// Pulls samples until a frame is complete; returns it with the count of samples pulled
    /// by then (the frame is due when that many samples have been acquired).
    fn refill(&mut self) {
        self.next = None;
        while !self.exhausted {
            match self.samples.next() {
                Some(s) => {
                    self.pulled += 1;
                    if let Some(f) = self.encoder.push(s) {
                        self.next = Some((self.pulled, f));
                        return;
                    }
                }
                None => {
                    self.exhausted = true;
                    if let Some(f) = self.encoder.flush() {
                        self.next = Some((self.pulled, f));
                    }
                }
            }
        }
    }

    fn due(&self) -> Option<Duration> {
        let rate = f64::from(self.encoder.config().sample_rate_hz);
        self.next
            .as_ref()
            .map(|(n, _)| Duration::from_secs_f64(*n as f64 / rate))
    }
}

/// A frame and when it is due.
#[derive(Debug, Clone, Copy)]
pub struct ScheduledFrame {
    /// When the frame's last sample is acquired, since the start of the streams.
    pub due: Duration,
    /// Index of the stream (order of [`Interleaver::stream`] calls).
    pub stream: usize,
    /// The frame, ready for the wire.
    pub wire: WireFrame,
}

/// Frames several sample streams and yields the frames of all of them in the order they
/// would leave the nodes (by the acquisition time of their last sample; ties by stream).
/// Used by [`SensorNode`], and directly where frames rather than bytes are wanted (MCAP).
pub struct Interleaver<I> {
    streams: Vec<Stream<I>>,
    primed: bool,
}

impl<I> Default for Interleaver<I> {
    fn default() -> Self {
        Self {
            streams: Vec::new(),
            primed: false,
        }
    }
}

impl<I: Iterator<Item = RawSample>> Interleaver<I> {
    /// No streams yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a stream (one wheel). Its frames carry `config`'s node id, wheel and rate.
    pub fn stream(mut self, config: EncoderConfig, samples: I) -> Result<Self, NodeError> {
        let encoder = Encoder::new(config).map_err(|source| NodeError::Config {
            index: self.streams.len(),
            source,
        })?;
        self.streams.push(Stream {
            encoder,
            samples,
            pulled: 0,
            next: None,
            exhausted: false,
        });
        self.primed = false;
        Ok(self)
    }
}

impl<I: Iterator<Item = RawSample>> Iterator for Interleaver<I> {
    type Item = ScheduledFrame;

    fn next(&mut self) -> Option<ScheduledFrame> {
        if !self.primed {
            for s in &mut self.streams {
                if s.next.is_none() {
                    s.refill();
                }
            }
            self.primed = true;
        }
        let (index, due) = self
            .streams
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.due().map(|d| (i, d)))
            .min_by_key(|&(_, d)| d)?;
        let stream = &mut self.streams[index];
        let (_, wire) = stream.next.take()?;
        stream.refill();
        Some(ScheduledFrame {
            due,
            stream: index,
            wire,
        })
    }
}

/// Frames one or more sample streams onto one writer. See the module docs.
///
/// ```
/// use tire_io::node::{Pacing, SensorNode};
/// use tire_io::{EncoderConfig, RawSample};
/// let samples = (0..100).map(|i| RawSample { accel_counts: [0, 0, i], strain_counts: 0 });
/// let mut wire = Vec::new();
/// let stats = SensorNode::new(&mut wire, Pacing::Unpaced)
///     .stream(EncoderConfig::default(), samples)
///     .unwrap()
///     .run(None)
///     .unwrap();
/// assert_eq!(stats.samples, 100);
/// assert_eq!(stats.frames_written, 4); // 27 + 27 + 27 + 19
/// ```
pub struct SensorNode<W, I> {
    out: W,
    pacing: Pacing,
    frames: Interleaver<I>,
    stats: NodeStats,
}

impl<W: Write, I: Iterator<Item = RawSample>> SensorNode<W, I> {
    /// A node writing to `out`.
    pub fn new(out: W, pacing: Pacing) -> Self {
        Self {
            out,
            pacing,
            frames: Interleaver::new(),
            stats: NodeStats::default(),
        }
    }

    /// Adds a stream (one wheel). Its frames carry `config`'s node id, wheel and rate.
    pub fn stream(mut self, config: EncoderConfig, samples: I) -> Result<Self, NodeError> {
        self.frames = self.frames.stream(config, samples)?;
        Ok(self)
    }

    /// Counters so far.
    pub fn stats(&self) -> &NodeStats {
        &self.stats
    }

    /// Runs until every stream is exhausted or `stop` becomes true; returns the counters.
    pub fn run(mut self, stop: Option<&AtomicBool>) -> Result<NodeStats, NodeError> {
        let start = Instant::now();
        while !stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            let Some(next) = self.frames.next() else {
                break;
            };
            if self.pacing == Pacing::RealTime {
                let now = start.elapsed();
                if next.due > now {
                    std::thread::sleep(next.due - now);
                }
            }
            let bytes = next.wire.as_bytes();
            self.stats.samples += next.wire.frame().samples().len() as u64;
            match self.out.write_all(bytes) {
                Ok(()) => {
                    self.stats.frames_written += 1;
                    self.stats.bytes_written += bytes.len() as u64;
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock
                    ) =>
                {
                    self.stats.frames_dropped += 1;
                }
                Err(source) => {
                    return Err(NodeError::Write {
                        frames_written: self.stats.frames_written,
                        source,
                    });
                }
            }
        }
        self.out.flush().map_err(|source| NodeError::Write {
            frames_written: self.stats.frames_written,
            source,
        })?;
        Ok(self.stats)
    }
}
