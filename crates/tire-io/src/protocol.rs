//! Wire format of the sensor frame, version 1 (normative text: `docs/protocol.md`).
//!
//! A frame is a 16-byte header, `sample_count` samples and a CRC-32C, all little-endian,
//! then COBS-encoded and terminated by one `0x00` byte. The header's `data_id` names the
//! sample [`Layout`]: layout 1 carries x/y/z and strain as four i16 (8 bytes, at most 27
//! samples), layout 2 only the radial axis and strain packed as two 12-bit fields (3 bytes,
//! at most 74 samples). Either way the encoded frame plus its delimiter is at most
//! [`MAX_WIRE_FRAME_LEN`] = 244 bytes, one BLE notification.

use crc::{CRC_32_ISCSI, Crc, Table};

mod layout;

pub use layout::{Layout, PACKED_FIELD_MAX, PACKED_FIELD_MIN, PACKED_STRAIN_UE_PER_COUNT};

/// Protocol version carried in byte 0 of every frame.
pub const PROTOCOL_VERSION: u8 = 1;

/// Data id of layout 1: ADXL372 x/y/z counts (i16) and strain (i16,
/// [`STRAIN_UE_PER_COUNT`] µε per count), 8 bytes per sample.
pub const DATA_ID_ADXL372_STRAIN: u8 = 0x01;
/// Data id of layout 2: radial ADXL372 count and strain (1 µε per count), two 12-bit
/// two's-complement fields packed into 3 bytes per sample.
pub const DATA_ID_RADIAL_STRAIN_PACKED: u8 = 0x02;

/// Header length in bytes.
pub const HEADER_LEN: usize = 16;
/// Bytes per sample of layout 1 (x, y, z, strain: four little-endian i16).
pub const SAMPLE_LEN: usize = 8;
/// Bytes per sample of layout 2 (radial and strain, 12 bits each).
pub const PACKED_SAMPLE_LEN: usize = 3;
/// CRC-32C length in bytes.
pub const CRC_LEN: usize = 4;
/// Most samples a layout-1 frame may carry: 27 × 8 + 16 + 4 = 236 raw bytes, 237 after COBS,
/// 238 with the delimiter, inside a 244-byte BLE payload (28 samples would need 246).
pub const MAX_SAMPLES_LAYOUT1: usize = 27;
/// Most samples a layout-2 frame may carry: 74 × 3 + 16 + 4 = 242 raw bytes, 243 after COBS,
/// 244 with the delimiter: exactly one BLE payload.
pub const MAX_SAMPLES_LAYOUT2: usize = 74;
/// Most samples a frame of any layout may carry (the storage of a [`Frame`]).
pub const MAX_SAMPLES_PER_FRAME: usize = MAX_SAMPLES_LAYOUT2;
/// Smallest valid un-stuffed frame: header, one layout-2 sample, CRC.
pub const MIN_FRAME_LEN: usize = HEADER_LEN + PACKED_SAMPLE_LEN + CRC_LEN;
/// Largest un-stuffed frame of any layout (header + samples + CRC), bytes.
pub const MAX_FRAME_LEN: usize = {
    let one = HEADER_LEN + MAX_SAMPLES_LAYOUT1 * SAMPLE_LEN + CRC_LEN;
    let two = HEADER_LEN + MAX_SAMPLES_LAYOUT2 * PACKED_SAMPLE_LEN + CRC_LEN;
    if one > two { one } else { two }
};
/// Largest COBS-encoded frame without the delimiter (one code byte per 254 data bytes).
pub const MAX_ENCODED_LEN: usize = MAX_FRAME_LEN + MAX_FRAME_LEN.div_ceil(254);
/// Largest frame on the wire: COBS-encoded frame plus the `0x00` delimiter.
pub const MAX_WIRE_FRAME_LEN: usize = MAX_ENCODED_LEN + 1;
/// BLE notification payload limit with data length extension (ATT MTU 247 − 3).
pub const BLE_MAX_PAYLOAD: usize = 244;

const _: () = assert!(MAX_WIRE_FRAME_LEN <= BLE_MAX_PAYLOAD);
// COBS adds exactly one byte only below 254 raw bytes; the budget above relies on it.
const _: () = assert!(MAX_FRAME_LEN < 254);

/// ADXL372 sensitivity: 100 mg per count, in m/s² per count.
pub const ACCEL_MPS2_PER_COUNT: f32 = 0.1 * 9.806_65;
/// Largest magnitude an ADXL372 12-bit count may have on the wire (−2048..=2047 is the
/// converter's range; anything outside is rejected by the decoder).
pub const ACCEL_COUNT_MIN: i16 = -2048;
/// See [`ACCEL_COUNT_MIN`].
pub const ACCEL_COUNT_MAX: i16 = 2047;
/// Magnitude at or above which a count is treated as clipped (±200 g, the sensor's rated
/// range; docs/method.md §2).
pub const ACCEL_CLIP_COUNTS: i16 = 2000;

/// Strain resolution on the wire: 0.5 µε per count, so an i16 covers ±16 383.5 µε (±1.6 %),
/// well above inner-liner strains of a passenger tyre.
pub const STRAIN_UE_PER_COUNT: f32 = 0.5;

/// The CRC used by the protocol: CRC-32C (Castagnoli), reflected, init and xorout
/// `0xFFFF_FFFF`, check value `0xE306_9283` over `"123456789"`.
///
/// This is the portable software path (slice-by-16: sixteen 256-entry tables, 16 KiB, built
/// at compile time), used without feature `std` and as the reference [`frame_crc`] is tested
/// against. A `static`, so the tables exist once in the binary rather than once per use.
pub static FRAME_CRC: Crc<u32, Table<16>> = Crc::<u32, Table<16>>::new(&CRC_32_ISCSI);

/// CRC-32C of `bytes` as the protocol defines it (same value as [`FRAME_CRC`]`.checksum`).
///
/// With feature `std` this is the `crc32c` crate: the CPU's CRC-32C instruction (x86-64
/// SSE4.2, ARMv8 CRC), detected at run time, else its own table code. The instruction does
/// 8 bytes in about a cycle, against about 1 byte per cycle for slice-by-16 — the CRC was
/// a seventh of the decode cost in software (docs/performance.md). Without `std` the
/// detection is unavailable and the software path is used.
#[inline]
pub fn frame_crc(bytes: &[u8]) -> u32 {
    #[cfg(feature = "std")]
    {
        crc32c::crc32c(bytes)
    }
    #[cfg(not(feature = "std"))]
    {
        FRAME_CRC.checksum(bytes)
    }
}

/// Where the wheel carrying the node sits on the vehicle (header byte 4).
///
/// Values 0–3 are the four wheels of a two-axle car; 4–254 are free for further axles
/// (`axle * 2 + side`); 255 means "not yet assigned" (a fresh node before pairing).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "std", derive(serde::Serialize, serde::Deserialize))]
pub struct WheelPosition(pub u8);

impl WheelPosition {
    /// Front left.
    pub const FRONT_LEFT: Self = Self(0);
    /// Front right.
    pub const FRONT_RIGHT: Self = Self(1);
    /// Rear left.
    pub const REAR_LEFT: Self = Self(2);
    /// Rear right.
    pub const REAR_RIGHT: Self = Self(3);
    /// Not assigned.
    pub const UNASSIGNED: Self = Self(255);
    /// The four wheels of a car, in index order.
    pub const CAR: [Self; 4] = [
        Self::FRONT_LEFT,
        Self::FRONT_RIGHT,
        Self::REAR_LEFT,
        Self::REAR_RIGHT,
    ];

    /// Short name used in MCAP topics (`FL`, `FR`, `RL`, `RR`, `W4`…, `UNASSIGNED`).
    pub fn short_name(self) -> WheelName {
        WheelName(self.0)
    }
}

/// Display helper returned by [`WheelPosition::short_name`].
#[derive(Debug, Clone, Copy)]
pub struct WheelName(u8);

impl core::fmt::Display for WheelName {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.0 {
            0 => f.write_str("FL"),
            1 => f.write_str("FR"),
            2 => f.write_str("RL"),
            3 => f.write_str("RR"),
            255 => f.write_str("UNASSIGNED"),
            n => write!(f, "W{n}"),
        }
    }
}

impl core::fmt::Display for WheelPosition {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        self.short_name().fmt(f)
    }
}

/// Header byte 5: status bits set by the node for this frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct FrameFlags(pub u8);

impl FrameFlags {
    /// At least one accelerometer count in this frame is at the clip level (|c| ≥ 2000).
    pub const ACCEL_SATURATED: Self = Self(1 << 0);
    /// At least one strain count is at the i16 limit (the bridge amplifier clipped).
    pub const STRAIN_CLIPPED: Self = Self(1 << 1);
    /// First frame after power-on or reset: counters start afresh, no gap is implied.
    pub const STREAM_START: Self = Self(1 << 2);
    /// The node dropped samples before this frame (its FIFO overran); the jump in the sample
    /// counter says how many.
    pub const SOURCE_OVERRUN: Self = Self(1 << 3);
    /// The node's self-test or supply monitor reports a fault; samples are not trusted.
    pub const SENSOR_FAULT: Self = Self(1 << 4);
    /// Bits defined by version 1; the others are reserved, sent as 0 and ignored.
    pub const DEFINED: Self = Self(0x1F);

    /// No flag set.
    pub const fn empty() -> Self {
        Self(0)
    }
    /// Raw bits.
    pub const fn bits(self) -> u8 {
        self.0
    }
    /// True when every bit of `other` is set in `self`.
    #[inline]
    pub const fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }
    /// `self` with the bits of `other` added.
    #[must_use]
    #[inline]
    pub const fn union(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }
    /// The chain's input for a sample of a frame with these flags: the one place where the
    /// source's word on a sample (docs/protocol.md §2) becomes the chain's. Saturated when
    /// the sample's own counts clip (`saturated`) or the frame says `ACCEL_SATURATED`;
    /// strain clipped likewise with `STRAIN_CLIPPED`; not stood behind
    /// ([`source_fault`](Self::source_fault)) when the frame says `SENSOR_FAULT` or
    /// `SOURCE_OVERRUN`.
    #[inline]
    pub fn chain_sample(
        self,
        radial_mps2: f32,
        strain_ue: f32,
        saturated: bool,
        strain_clipped: bool,
    ) -> tire_dsp::Sample {
        tire_dsp::Sample {
            radial_mps2,
            strain_ue,
            saturated: saturated || self.contains(Self::ACCEL_SATURATED),
            strain_clipped: strain_clipped || self.contains(Self::STRAIN_CLIPPED),
            source_fault: self.source_fault(),
        }
    }
    /// True when the node does not stand behind this frame's samples: `SENSOR_FAULT`, or
    /// `SOURCE_OVERRUN` (samples were dropped right before them).
    #[inline]
    pub const fn source_fault(self) -> bool {
        self.0 & (Self::SENSOR_FAULT.0 | Self::SOURCE_OVERRUN.0) != 0
    }
    /// Sets or clears the bits of `other`.
    pub fn set(&mut self, other: Self, on: bool) {
        if on {
            self.0 |= other.0;
        } else {
            self.0 &= !other.0;
        }
    }
}

impl core::ops::BitOr for FrameFlags {
    type Output = Self;
    fn bitor(self, rhs: Self) -> Self {
        self.union(rhs)
    }
}

/// Rounds half away from zero (core has no `f32::round`); `as` saturates at the i16 limits
/// and maps NaN to 0, which is the node's behaviour.
fn round_to_i16(x: f32) -> i16 {
    if x >= 0.0 {
        (x + 0.5) as i16
    } else {
        (x - 0.5) as i16
    }
}

/// One synchronous sample as it travels on the wire: ADXL372 counts for the three axes and the
/// strain in counts of [`STRAIN_UE_PER_COUNT`].
///
/// Axes follow the project convention: x tangential (rolling direction), y lateral, z radial
/// (positive toward the wheel axis).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
#[cfg_attr(feature = "std", derive(serde::Serialize, serde::Deserialize))]
pub struct RawSample {
    /// x, y, z acceleration in ADXL372 counts (100 mg each), −2048..=2047.
    pub accel_counts: [i16; 3],
    /// Strain in counts of 0.5 µε.
    pub strain_counts: i16,
}

impl RawSample {
    /// Quantises SI values the way the node does: acceleration in m/s² to the nearest count,
    /// clamped to ±[`ACCEL_CLIP_COUNTS`]; strain in µε to the nearest 0.5 µε, clamped to i16.
    /// NaN maps to 0 (a node never sends NaN; the simulator should not produce it either).
    pub fn from_si(accel_mps2: [f32; 3], strain_ue: f32) -> Self {
        let clip = f32::from(ACCEL_CLIP_COUNTS);
        let quantise = |a: f32| round_to_i16((a / ACCEL_MPS2_PER_COUNT).clamp(-clip, clip));
        Self {
            accel_counts: [
                quantise(accel_mps2[0]),
                quantise(accel_mps2[1]),
                quantise(accel_mps2[2]),
            ],
            strain_counts: Self::strain_counts_from_ue(strain_ue),
        }
    }

    /// Strain in µε quantised to the wire's 0.5 µε counts (nearest, saturating at i16).
    pub fn strain_counts_from_ue(strain_ue: f32) -> i16 {
        round_to_i16(strain_ue / STRAIN_UE_PER_COUNT)
    }

    /// Acceleration in m/s² (x tangential, y lateral, z radial).
    #[inline]
    pub fn accel_mps2(&self) -> [f32; 3] {
        self.accel_counts
            .map(|c| f32::from(c) * ACCEL_MPS2_PER_COUNT)
    }

    /// Radial acceleration (z) in m/s², positive toward the wheel axis.
    #[inline]
    pub fn radial_mps2(&self) -> f32 {
        f32::from(self.accel_counts[2]) * ACCEL_MPS2_PER_COUNT
    }

    /// Strain in µε.
    #[inline]
    pub fn strain_ue(&self) -> f32 {
        f32::from(self.strain_counts) * STRAIN_UE_PER_COUNT
    }

    /// True when any axis is at the ±200 g clip level.
    #[inline]
    pub fn accel_saturated(&self) -> bool {
        // Every axis tested (no early exit), so a block's checks vectorise (ChainBlock).
        self.accel_counts.iter().fold(false, |s, &c| {
            s | (c.unsigned_abs() >= ACCEL_CLIP_COUNTS.unsigned_abs())
        })
    }

    /// True when the strain count sits at an i16 limit.
    #[inline]
    pub fn strain_clipped(&self) -> bool {
        (self.strain_counts == i16::MIN) | (self.strain_counts == i16::MAX)
    }

    /// What the feature chain sees of this sample when it came in a frame with `flags`
    /// ([`FrameFlags::chain_sample`] with this sample's own clip checks).
    #[inline]
    pub fn chain_sample(&self, flags: FrameFlags) -> tire_dsp::Sample {
        flags.chain_sample(
            self.radial_mps2(),
            self.strain_ue(),
            self.accel_saturated(),
            self.strain_clipped(),
        )
    }

    fn accel_in_range(&self) -> bool {
        self.accel_counts
            .iter()
            .all(|c| (ACCEL_COUNT_MIN..=ACCEL_COUNT_MAX).contains(c))
    }

    /// Non-zero when a layout-1 sample, as its 8 wire bytes read little-endian, has an
    /// accelerometer count outside −2048..=2047 (not [`accel_in_range`](Self::accel_in_range)).
    /// A 16-bit count is in range exactly when its bits 11 to 15 are equal, i.e. bits 12 to 15
    /// of `word ^ (word << 1)` are 0 in each of the three accelerometer lanes; no branch, so the
    /// check of a whole frame vectorises.
    fn accel_out_of_range_bits(word: u64) -> u64 {
        const _: () = assert!(ACCEL_COUNT_MIN == -2048 && ACCEL_COUNT_MAX == 2047);
        const ACCEL_LANES_HIGH_BITS: u64 = 0x0000_F000_F000_F000;
        (word ^ (word << 1)) & ACCEL_LANES_HIGH_BITS
    }

    fn write_to(&self, out: &mut [u8]) {
        out[0..2].copy_from_slice(&self.accel_counts[0].to_le_bytes());
        out[2..4].copy_from_slice(&self.accel_counts[1].to_le_bytes());
        out[4..6].copy_from_slice(&self.accel_counts[2].to_le_bytes());
        out[6..8].copy_from_slice(&self.strain_counts.to_le_bytes());
    }

    fn read_from(b: &[u8]) -> Self {
        let i = |k: usize| i16::from_le_bytes([b[k], b[k + 1]]);
        Self {
            accel_counts: [i(0), i(2), i(4)],
            strain_counts: i(6),
        }
    }
}

/// The 16-byte frame header (offsets in `docs/protocol.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FrameHeader {
    /// Byte 0: protocol version, [`PROTOCOL_VERSION`].
    pub version: u8,
    /// Byte 1: payload layout ([`Layout::data_id`]): [`DATA_ID_ADXL372_STRAIN`] or
    /// [`DATA_ID_RADIAL_STRAIN_PACKED`].
    pub data_id: u8,
    /// Bytes 2–3: node id (the sensor's provisioning serial); with `wheel` it names a stream.
    pub node_id: u16,
    /// Byte 4: wheel position.
    pub wheel: WheelPosition,
    /// Byte 5: status flags.
    pub flags: FrameFlags,
    /// Bytes 6–7: frame sequence counter, +1 per frame, wraps at 2¹⁶.
    pub sequence: u16,
    /// Bytes 8–9: sample rate, Hz (per channel; all channels synchronous).
    pub sample_rate_hz: u16,
    /// Bytes 10–13: sample counter of the first sample in this frame, wraps at 2³².
    pub first_sample: u32,
    /// Byte 14: number of samples, 1..=[`Layout::max_samples`] of the frame's layout.
    pub sample_count: u8,
}

impl FrameHeader {
    fn write_to(&self, out: &mut [u8]) {
        out[0] = self.version;
        out[1] = self.data_id;
        out[2..4].copy_from_slice(&self.node_id.to_le_bytes());
        out[4] = self.wheel.0;
        out[5] = self.flags.0;
        out[6..8].copy_from_slice(&self.sequence.to_le_bytes());
        out[8..10].copy_from_slice(&self.sample_rate_hz.to_le_bytes());
        out[10..14].copy_from_slice(&self.first_sample.to_le_bytes());
        out[14] = self.sample_count;
        out[15] = 0; // reserved
    }

    fn read_from(b: &[u8]) -> Self {
        Self {
            version: b[0],
            data_id: b[1],
            node_id: u16::from_le_bytes([b[2], b[3]]),
            wheel: WheelPosition(b[4]),
            flags: FrameFlags(b[5]),
            sequence: u16::from_le_bytes([b[6], b[7]]),
            sample_rate_hz: u16::from_le_bytes([b[8], b[9]]),
            first_sample: u32::from_le_bytes([b[10], b[11], b[12], b[13]]),
            sample_count: b[14],
        }
    }

    /// Time of the first sample since the node's counter origin, s (ignores wrap-around).
    pub fn first_sample_time_s(&self) -> f64 {
        f64::from(self.first_sample) / f64::from(self.sample_rate_hz.max(1))
    }
}

/// A decoded (or to-be-encoded) frame: header and its samples, in fixed storage.
/// Equality compares the header and the carried samples only.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    /// The header.
    pub header: FrameHeader,
    samples: [RawSample; MAX_SAMPLES_PER_FRAME],
}

/// Wire samples that arrived with frame flags `flags`, as a block of chain input: each sample
/// as [`RawSample::chain_sample`] makes it. A decoded [`Frame`] is one
/// ([`Frame::chain_block`]), so the daemon pushes a frame with `Estimator::push_samples` and no
/// staging array.
#[derive(Debug, Clone, Copy)]
pub struct ChainBlock<'a> {
    /// The samples, in order.
    pub samples: &'a [RawSample],
    /// The flags of the frame they came in.
    pub flags: FrameFlags,
}

impl tire_dsp::Samples for ChainBlock<'_> {
    #[inline(always)]
    fn count(&self) -> usize {
        self.samples.len()
    }

    #[inline(always)]
    fn sample(&self, i: usize) -> tire_dsp::Sample {
        self.samples[i].chain_sample(self.flags)
    }

    /// The samples' values in one pass, and whether any of them carries a flag: the frame's
    /// own (what [`FrameFlags::chain_sample`] adds to every sample) or a sample's clip.
    /// Non-short-circuiting, so the loop stays one vector loop.
    #[inline(always)]
    fn values(&self, start: usize, radial: &mut [f32], strain: &mut [f32]) -> bool {
        let frame = self.flags.chain_sample(0.0, 0.0, false, false);
        let mut flagged = frame.saturated | frame.strain_clipped | frame.source_fault;
        let samples = &self.samples[start..start + radial.len()];
        for ((r, st), x) in radial.iter_mut().zip(strain.iter_mut()).zip(samples) {
            *r = x.radial_mps2();
            *st = x.strain_ue();
            flagged |= x.accel_saturated() | x.strain_clipped();
        }
        flagged
    }
}

/// A frame is a block of chain input: its [`ChainBlock`].
impl tire_dsp::Samples for Frame {
    #[inline(always)]
    fn count(&self) -> usize {
        self.samples().len()
    }

    #[inline(always)]
    fn sample(&self, i: usize) -> tire_dsp::Sample {
        tire_dsp::Samples::sample(&self.chain_block(), i)
    }

    #[inline(always)]
    fn values(&self, start: usize, radial: &mut [f32], strain: &mut [f32]) -> bool {
        tire_dsp::Samples::values(&self.chain_block(), start, radial, strain)
    }
}

/// Why a byte slice is not a valid un-stuffed frame (see [`Frame::parse`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParseError {
    /// Shorter than the smallest valid frame ([`MIN_FRAME_LEN`]: header, one layout-2 sample,
    /// CRC = 23 bytes).
    TooShort {
        /// Length seen.
        len: usize,
    },
    /// The CRC-32C does not match.
    Crc {
        /// CRC carried in the frame.
        saved: u32,
        /// CRC computed over header and samples.
        calculated: u32,
    },
    /// Version byte other than [`PROTOCOL_VERSION`].
    UnsupportedVersion {
        /// Version seen.
        version: u8,
    },
    /// Data id that names no [`Layout`].
    UnknownDataId {
        /// Data id seen.
        data_id: u8,
    },
    /// `sample_count` is 0, above its layout's maximum, or disagrees with the frame length.
    LengthMismatch {
        /// Sample count in the header.
        sample_count: u8,
        /// Frame length seen.
        len: usize,
    },
    /// The sample rate field is 0.
    ZeroSampleRate,
    /// An accelerometer count outside the 12-bit range.
    SampleOutOfRange {
        /// Index of the offending sample within the frame.
        index: u8,
    },
}

impl core::fmt::Display for ParseError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::TooShort { len } => {
                write!(f, "frame of {len} bytes is shorter than {MIN_FRAME_LEN}")
            }
            Self::Crc { saved, calculated } => write!(
                f,
                "CRC-32C mismatch: frame carries {saved:#010x}, computed {calculated:#010x}"
            ),
            Self::UnsupportedVersion { version } => {
                write!(f, "unsupported protocol version {version} (expected 1)")
            }
            Self::UnknownDataId { data_id } => write!(f, "unknown data id {data_id:#04x}"),
            Self::LengthMismatch { sample_count, len } => write!(
                f,
                "header says {sample_count} samples but the frame has {len} bytes"
            ),
            Self::ZeroSampleRate => f.write_str("sample rate field is 0"),
            Self::SampleOutOfRange { index } => {
                write!(
                    f,
                    "sample {index}: accelerometer count outside −2048..=2047"
                )
            }
        }
    }
}

impl core::error::Error for ParseError {}

impl PartialEq for Frame {
    fn eq(&self, other: &Self) -> bool {
        self.header == other.header && self.samples() == other.samples()
    }
}

impl Eq for Frame {}

impl Frame {
    /// A frame with the given header fields and samples, in the layout `header.data_id`
    /// names; each sample is reduced to what that layout carries ([`Layout::quantise`]).
    /// `header.sample_count` is overwritten with `samples.len()`. Returns `None` when the
    /// data id names no layout, or `samples` is empty or longer than the layout's
    /// [`Layout::max_samples`].
    pub fn new(mut header: FrameHeader, samples: &[RawSample]) -> Option<Self> {
        let layout = Layout::from_data_id(header.data_id)?;
        if samples.is_empty() || samples.len() > layout.max_samples() {
            return None;
        }
        let mut store = [RawSample::default(); MAX_SAMPLES_PER_FRAME];
        for (slot, s) in store.iter_mut().zip(samples) {
            *slot = layout.quantise(*s);
        }
        header.sample_count = samples.len() as u8;
        Some(Self {
            header,
            samples: store,
        })
    }

    /// The layout of this frame's samples.
    #[inline]
    pub fn layout(&self) -> Layout {
        // Every constructor checked the data id.
        Layout::from_data_id(self.header.data_id).unwrap_or_default()
    }

    /// The samples carried by this frame (x and y are 0 in layout 2, which does not carry
    /// them; see [`Layout`]).
    #[inline]
    pub fn samples(&self) -> &[RawSample] {
        &self.samples[..usize::from(self.header.sample_count).min(MAX_SAMPLES_PER_FRAME)]
    }

    /// This frame's samples with its flags, as a block of chain input.
    #[inline(always)]
    pub fn chain_block(&self) -> ChainBlock<'_> {
        ChainBlock {
            samples: self.samples(),
            flags: self.header.flags,
        }
    }

    /// The samples as the feature chain takes them, with this frame's flags applied
    /// ([`RawSample::chain_sample`]).
    #[inline]
    pub fn chain_samples(&self) -> impl Iterator<Item = tire_dsp::Sample> + '_ {
        let flags = self.header.flags;
        self.samples().iter().map(move |s| s.chain_sample(flags))
    }

    /// Un-stuffed frame length in bytes (header + samples + CRC).
    pub fn len_bytes(&self) -> usize {
        self.layout().frame_len(self.samples().len())
    }

    /// Writes the un-stuffed frame (header, samples, CRC-32C) into `out` and returns its
    /// length. This is the byte string stored in MCAP and covered by the CRC.
    pub fn write_bytes(&self, out: &mut [u8; MAX_FRAME_LEN]) -> usize {
        let layout = self.layout();
        let step = layout.sample_len();
        self.header.write_to(&mut out[..HEADER_LEN]);
        let mut at = HEADER_LEN;
        for s in self.samples() {
            layout.write_sample(s, &mut out[at..at + step]);
            at += step;
        }
        let crc = frame_crc(&out[..at]);
        out[at..at + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
        at + CRC_LEN
    }

    /// Parses and checks an un-stuffed frame: length, CRC, version, data id, sample count,
    /// sample rate and accelerometer range, in that order (so corruption shows as a CRC error).
    pub fn parse(bytes: &[u8]) -> Result<Self, ParseError> {
        let mut frame = Self::placeholder();
        frame.parse_from(bytes)?;
        Ok(frame)
    }

    /// A frame of one zero sample in layout 1, to be overwritten by [`Frame::parse_from`].
    pub(crate) const fn placeholder() -> Self {
        Self {
            header: FrameHeader {
                version: PROTOCOL_VERSION,
                data_id: DATA_ID_ADXL372_STRAIN,
                node_id: 0,
                wheel: WheelPosition::UNASSIGNED,
                flags: FrameFlags::empty(),
                sequence: 0,
                sample_rate_hz: 1,
                first_sample: 0,
                sample_count: 1,
            },
            samples: [RawSample {
                accel_counts: [0; 3],
                strain_counts: 0,
            }; MAX_SAMPLES_PER_FRAME],
        }
    }

    /// [`Frame::parse`] into `self`, reusing its storage (a receiver keeps one frame rather
    /// than building and moving a new one per frame). On error `self` still holds a frame of
    /// its old header, but its samples may have been overwritten.
    pub(crate) fn parse_from(&mut self, bytes: &[u8]) -> Result<(), ParseError> {
        let len = bytes.len();
        if len < MIN_FRAME_LEN {
            return Err(ParseError::TooShort { len });
        }
        let (body, crc) = bytes.split_at(len - CRC_LEN);
        let saved = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
        let calculated = frame_crc(body);
        if saved != calculated {
            return Err(ParseError::Crc { saved, calculated });
        }
        let header = FrameHeader::read_from(&body[..HEADER_LEN]);
        if header.version != PROTOCOL_VERSION {
            return Err(ParseError::UnsupportedVersion {
                version: header.version,
            });
        }
        let Some(layout) = Layout::from_data_id(header.data_id) else {
            return Err(ParseError::UnknownDataId {
                data_id: header.data_id,
            });
        };
        let n = usize::from(header.sample_count);
        let step = layout.sample_len();
        if n == 0 || n > layout.max_samples() || body.len() != HEADER_LEN + n * step {
            return Err(ParseError::LengthMismatch {
                sample_count: header.sample_count,
                len,
            });
        }
        if header.sample_rate_hz == 0 {
            return Err(ParseError::ZeroSampleRate);
        }
        let wire = &body[HEADER_LEN..];
        let samples = &mut self.samples[..n];
        match layout {
            Layout::Full => {
                // Every sample is read first and the range checked after, over all of them at
                // once: a loop without an exit per sample is one the compiler vectorises.
                let mut out_of_range = 0;
                for (slot, chunk) in samples.iter_mut().zip(wire.chunks_exact(SAMPLE_LEN)) {
                    let word = u64::from_le_bytes(chunk.try_into().unwrap_or_default());
                    out_of_range |= RawSample::accel_out_of_range_bits(word);
                    *slot = RawSample::read_from(&word.to_le_bytes());
                }
                if out_of_range != 0 {
                    let index = samples.iter().position(|s| !s.accel_in_range());
                    return Err(ParseError::SampleOutOfRange {
                        index: index.unwrap_or_default() as u8,
                    });
                }
            }
            // 12-bit fields cannot leave the range.
            Layout::Compact => layout::read_packed(wire, samples),
        }
        self.header = header;
        Ok(())
    }

    /// COBS-encodes the frame and appends the `0x00` delimiter; returns the wire length.
    pub fn encode_wire(&self, out: &mut [u8; MAX_WIRE_FRAME_LEN]) -> usize {
        let mut raw = [0u8; MAX_FRAME_LEN];
        let n = self.write_bytes(&mut raw);
        // The output buffer is sized for the worst case of MAX_FRAME_LEN, so this cannot fail.
        let used = cobs::try_encode(&raw[..n], &mut out[..MAX_ENCODED_LEN]).unwrap_or(0);
        out[used] = 0;
        used + 1
    }
}
