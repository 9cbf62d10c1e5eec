//! The sender side: collects samples into frames and keeps the node's counters.

use crate::protocol::{
    Frame, FrameFlags, FrameHeader, Layout, MAX_SAMPLES_PER_FRAME, MAX_WIRE_FRAME_LEN,
    PROTOCOL_VERSION, RawSample, WheelPosition,
};

/// Identity and shape of one node's stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EncoderConfig {
    /// Node id (header bytes 2–3).
    pub node_id: u16,
    /// Wheel position (header byte 4).
    pub wheel: WheelPosition,
    /// Sample rate, Hz (header bytes 8–9).
    pub sample_rate_hz: u16,
    /// Samples per frame, 1..=[`Layout::max_samples`] of `layout`; the default (27, layout 1)
    /// fills a BLE notification. Fewer samples lower latency at the cost of header overhead.
    pub samples_per_frame: u8,
    /// Sample layout of the frames (header `data_id`).
    pub layout: Layout,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        Self::full_frames(Layout::Full)
    }
}

impl EncoderConfig {
    /// The default stream (node 0, front left, 8 kHz) in `layout`, with as many samples per
    /// frame as one BLE notification holds (27 in layout 1, 74 in layout 2).
    pub const fn full_frames(layout: Layout) -> Self {
        Self {
            node_id: 0,
            wheel: WheelPosition::FRONT_LEFT,
            sample_rate_hz: 8000,
            samples_per_frame: layout.max_samples() as u8,
            layout,
        }
    }
}

/// Why an [`EncoderConfig`] is unusable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncoderConfigError {
    /// `samples_per_frame` is 0 or above the layout's [`Layout::max_samples`].
    SamplesPerFrame {
        /// Value given.
        samples_per_frame: u8,
        /// The layout's maximum.
        max: u8,
    },
    /// `sample_rate_hz` is 0.
    ZeroSampleRate,
}

impl core::fmt::Display for EncoderConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::SamplesPerFrame {
                samples_per_frame,
                max,
            } => write!(
                f,
                "samples_per_frame = {samples_per_frame}, must be 1..={max} for this layout"
            ),
            Self::ZeroSampleRate => f.write_str("sample_rate_hz must be > 0"),
        }
    }
}

impl core::error::Error for EncoderConfigError {}

/// One frame ready for the wire: COBS-encoded, delimiter included.
#[derive(Clone, Copy)]
pub struct WireFrame {
    bytes: [u8; MAX_WIRE_FRAME_LEN],
    len: usize,
    frame: Frame,
}

impl WireFrame {
    /// Encodes `frame` for the wire.
    pub fn new(frame: Frame) -> Self {
        let mut bytes = [0u8; MAX_WIRE_FRAME_LEN];
        let len = frame.encode_wire(&mut bytes);
        Self { bytes, len, frame }
    }
    /// The bytes to send (COBS-encoded frame followed by one `0x00`).
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes[..self.len]
    }
    /// The frame these bytes carry.
    pub fn frame(&self) -> &Frame {
        &self.frame
    }
}

impl core::fmt::Debug for WireFrame {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("WireFrame")
            .field("len", &self.len)
            .field("header", &self.frame.header)
            .finish()
    }
}

/// Sender state: buffers samples until a frame is full, then emits it with the next sequence
/// number and the sample counter of its first sample. No allocation.
#[derive(Debug, Clone)]
pub struct Encoder {
    config: EncoderConfig,
    pending: [RawSample; MAX_SAMPLES_PER_FRAME],
    pending_len: usize,
    sequence: u16,
    next_sample: u32,
    started: bool,
    overrun: bool,
    fault: bool,
}

impl Encoder {
    /// An encoder whose first frame carries [`FrameFlags::STREAM_START`], sequence 0 and
    /// sample counter 0.
    pub fn new(config: EncoderConfig) -> Result<Self, EncoderConfigError> {
        let n = config.samples_per_frame;
        let max = config.layout.max_samples();
        if n == 0 || usize::from(n) > max {
            return Err(EncoderConfigError::SamplesPerFrame {
                samples_per_frame: n,
                max: max as u8,
            });
        }
        if config.sample_rate_hz == 0 {
            return Err(EncoderConfigError::ZeroSampleRate);
        }
        Ok(Self {
            config,
            pending: [RawSample::default(); MAX_SAMPLES_PER_FRAME],
            pending_len: 0,
            sequence: 0,
            next_sample: 0,
            started: false,
            overrun: false,
            fault: false,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &EncoderConfig {
        &self.config
    }

    /// Adds one sample; returns a frame when `samples_per_frame` samples are collected.
    pub fn push(&mut self, sample: RawSample) -> Option<WireFrame> {
        self.pending[self.pending_len] = sample;
        self.pending_len += 1;
        if self.pending_len >= usize::from(self.config.samples_per_frame) {
            self.flush()
        } else {
            None
        }
    }

    /// Emits the samples collected so far as a (short) frame, if there are any.
    pub fn flush(&mut self) -> Option<WireFrame> {
        if self.pending_len == 0 {
            return None;
        }
        let n = self.pending_len;
        let layout = self.config.layout;
        let header = FrameHeader {
            version: PROTOCOL_VERSION,
            data_id: layout.data_id(),
            node_id: self.config.node_id,
            wheel: self.config.wheel,
            flags: FrameFlags::empty(),
            sequence: self.sequence,
            sample_rate_hz: self.config.sample_rate_hz,
            first_sample: self.next_sample,
            sample_count: n as u8,
        };
        let mut frame = Frame::new(header, &self.pending[..n])?;
        // The flags describe the samples as carried (layout 2 carries only the radial axis).
        let carried = frame.samples();
        let mut flags = FrameFlags::empty();
        flags.set(
            FrameFlags::ACCEL_SATURATED,
            carried.iter().any(RawSample::accel_saturated),
        );
        flags.set(
            FrameFlags::STRAIN_CLIPPED,
            carried.iter().any(|s| layout.strain_clipped(s)),
        );
        flags.set(FrameFlags::STREAM_START, !self.started);
        flags.set(FrameFlags::SOURCE_OVERRUN, self.overrun);
        flags.set(FrameFlags::SENSOR_FAULT, self.fault);
        frame.header.flags = flags;
        self.pending_len = 0;
        self.sequence = self.sequence.wrapping_add(1);
        self.next_sample = self.next_sample.wrapping_add(n as u32);
        self.started = true;
        self.overrun = false;
        Some(WireFrame::new(frame))
    }

    /// Records that the node lost `samples` samples before the next one pushed (FIFO overrun):
    /// the pending samples are flushed first, the sample counter jumps, and the next frame
    /// carries [`FrameFlags::SOURCE_OVERRUN`]. Returns the flushed frame, if any.
    pub fn skip(&mut self, samples: u32) -> Option<WireFrame> {
        let flushed = self.flush();
        self.next_sample = self.next_sample.wrapping_add(samples);
        self.overrun = samples > 0;
        flushed
    }

    /// Sets or clears the sensor-fault flag carried by the following frames.
    pub fn set_fault(&mut self, fault: bool) {
        self.fault = fault;
    }

    /// Sequence number the next frame will carry.
    pub fn next_sequence(&self) -> u16 {
        self.sequence
    }

    /// Sample counter of the next sample pushed.
    pub fn next_sample_counter(&self) -> u32 {
        self.next_sample.wrapping_add(self.pending_len as u32)
    }
}
