//! Framing: bytes in any chunking → checked frames. A block is the bytes between two `0x00`
//! delimiters; it is COBS-decoded and must pass [`Frame::parse`] (length, CRC-32C, version,
//! layout, sample count, rate, sample range). What a frame means for its stream (order, gaps,
//! restarts) is the [`StreamTracker`](crate::track::StreamTracker)'s business, so a source
//! that already has checked frames (a recording) skips this stage.

use crate::decode::{DecoderStats, FrameError};
use crate::protocol::{Frame, MAX_ENCODED_LEN, ParseError};
use crate::unstuff::{self, COPY_WIDTH};

/// Counters kept by the [`Framer`] (monotonic until [`Framer::reset_stats`]): `bytes`,
/// `frames` (blocks that became frames) and the framing fields of the decoder's one counter
/// set; the stream fields stay 0.
pub type FramerStats = DecoderStats;

/// The sans-io framer: fixed buffers, no allocation, never a panic on any input.
///
/// ```
/// use tire_io::framer::Framer;
/// use tire_io::{Encoder, EncoderConfig, RawSample};
/// let mut enc = Encoder::new(EncoderConfig::default()).unwrap();
/// let mut wire = Vec::new();
/// for i in 0..27 {
///     if let Some(f) = enc.push(RawSample { accel_counts: [0, 0, i], strain_counts: 0 }) {
///         wire.extend_from_slice(f.as_bytes());
///     }
/// }
/// let mut framer = Framer::new();
/// let (used, outcome) = framer.push(&wire);
/// assert_eq!(used, wire.len());
/// assert_eq!(outcome.unwrap().unwrap().samples().len(), 27);
/// ```
#[derive(Debug, Clone)]
pub struct Framer {
    /// The encoded block so far in `buf[..len]` when it arrived in pieces; the slack after
    /// [`MAX_ENCODED_LEN`] lets COBS decoding move whole runs (`unstuff`).
    buf: [u8; MAX_ENCODED_LEN + COPY_WIDTH],
    len: usize,
    /// The un-stuffed bytes of the block being finished (same slack).
    frame_bytes: WordAligned,
    /// The last frame parsed, handed out by reference: a [`Frame`] is 608 bytes, and
    /// parsing in place saves a copy of it per frame.
    frame: Frame,
    discarding: bool,
    stats: FramerStats,
}

impl Default for Framer {
    fn default() -> Self {
        Self::new()
    }
}

impl Framer {
    /// A framer with empty buffers.
    pub fn new() -> Self {
        Self {
            buf: [0; MAX_ENCODED_LEN + COPY_WIDTH],
            len: 0,
            frame_bytes: WordAligned([0; MAX_ENCODED_LEN + COPY_WIDTH]),
            frame: Frame::placeholder(),
            discarding: false,
            stats: FramerStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> &FramerStats {
        &self.stats
    }

    /// Zeroes the counters.
    pub fn reset_stats(&mut self) {
        self.stats = FramerStats::default();
    }

    /// Forgets a partly received block without counting its bytes as discarded.
    pub fn clear(&mut self) {
        self.len = 0;
        self.discarding = false;
    }

    /// Drops a partly received block and counts its bytes as discarded (the byte source
    /// reconnected, so they belong to the old connection).
    pub fn discard_partial(&mut self) {
        self.stats.discarded_bytes += self.len as u64;
        self.clear();
    }

    /// Bytes of an unfinished block held in the buffer.
    pub fn buffered_len(&self) -> usize {
        self.len
    }

    /// Consumes bytes up to and including the first delimiter that completes a block (or all
    /// of them) and returns how many were consumed and the block's outcome. Empty blocks
    /// (repeated delimiters) are skipped. The frame is valid until the next call.
    pub fn push(&mut self, bytes: &[u8]) -> (usize, Option<Result<&Frame, FrameError>>) {
        // Whole runs of non-delimiter bytes at a time (find the next 0, copy the run in one
        // go) rather than a branchy step per byte.
        let mut at = 0;
        while at < bytes.len() {
            let rest = &bytes[at..];
            let delimiter = memchr::memchr(0, rest);
            if let Some(d) = delimiter
                && !self.discarding
                && self.len == 0
                && (1..=MAX_ENCODED_LEN).contains(&d)
            {
                // The whole block is in `bytes`: decode it from there, without first copying
                // it into `buf` (the common case when reads return many frames at once).
                at += d + 1;
                self.stats.bytes += at as u64;
                return (at, Some(self.finish_block(Source::Input(rest), d)));
            }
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
            let len = self.len;
            self.len = 0;
            return (at, Some(self.finish_block(Source::Buffer, len)));
        }
        self.stats.bytes += bytes.len() as u64;
        (bytes.len(), None)
    }

    fn reject(&mut self, e: FrameError, block_len: usize) -> FrameError {
        self.stats.resyncs += 1;
        self.stats.discarded_bytes += block_len as u64 + 1;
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
        e
    }

    /// Un-stuffs and parses the block `src[..len]` (`src` the input or `buf`).
    fn finish_block(&mut self, src: Source<'_>, len: usize) -> Result<&Frame, FrameError> {
        let src = match src {
            Source::Input(bytes) => bytes,
            Source::Buffer => &self.buf[..],
        };
        let Some(decoded_len) = unstuff::decode_block(src, len, &mut self.frame_bytes.0) else {
            return Err(self.reject(FrameError::Cobs, len));
        };
        if let Err(e) = self.frame.parse_from(&self.frame_bytes.0[..decoded_len]) {
            return Err(self.reject(FrameError::Invalid(e), len));
        }
        self.stats.frames += 1;
        Ok(&self.frame)
    }
}

/// A block's bytes at an 8-byte boundary: the CRC instruction path runs over whole 8-byte
/// words from the first aligned one and takes the bytes before it one at a time, so a frame
/// that starts aligned saves those steps (7 of 36 on a layout-1 frame).
#[derive(Debug, Clone)]
#[repr(align(8))]
struct WordAligned([u8; MAX_ENCODED_LEN + COPY_WIDTH]);

/// Where a finished block's encoded bytes are.
#[derive(Clone, Copy)]
enum Source<'b> {
    /// In the caller's input, from its start (bytes after the block are slack).
    Input(&'b [u8]),
    /// In the framer's own buffer.
    Buffer,
}
