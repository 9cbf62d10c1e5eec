//! The two sample layouts a frame may carry (header byte 1, `data_id`).

use super::{CRC_LEN, HEADER_LEN};
use super::{
    DATA_ID_ADXL372_STRAIN, DATA_ID_RADIAL_STRAIN_PACKED, MAX_SAMPLES_LAYOUT1, MAX_SAMPLES_LAYOUT2,
    PACKED_SAMPLE_LEN, RawSample, SAMPLE_LEN, round_to_i16,
};

/// Strain resolution of layout 2: 1 µε per count, so its 12 bits cover −2048 … +2047 µε
/// (±0.2 %, about twice the simulator's largest liner strain; see `docs/protocol.md`).
pub const PACKED_STRAIN_UE_PER_COUNT: f32 = 1.0;
/// Smallest value of a 12-bit two's-complement field of layout 2.
pub const PACKED_FIELD_MIN: i16 = -2048;
/// Largest value of a 12-bit two's-complement field of layout 2.
pub const PACKED_FIELD_MAX: i16 = 2047;

/// The sample layout a frame carries, named by header byte 1 (`data_id`).
///
/// Both layouts share the header, the CRC and the counters; a receiver accepts either on any
/// stream. In memory both decode to [`RawSample`]s: a layout-2 sample has x and y set to 0
/// (it does not carry them) and its strain in the same 0.5 µε counts as layout 1 (always an
/// even count, since layout 2 resolves 1 µε).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Layout {
    /// Layout 1 (`data_id` 0x01): x, y, z and strain as four i16, 8 bytes per sample, at most
    /// [`MAX_SAMPLES_LAYOUT1`] per frame. For research recordings: it keeps the tangential
    /// and lateral axes.
    #[default]
    Full,
    /// Layout 2 (`data_id` 0x02): radial count and strain (1 µε per count) as two 12-bit
    /// fields, 3 bytes per sample, at most [`MAX_SAMPLES_LAYOUT2`] per frame: what the
    /// friction estimate needs, in 37 % of layout 1's airtime per sample.
    Compact,
}

impl Layout {
    /// Both layouts, in `data_id` order.
    pub const ALL: [Self; 2] = [Self::Full, Self::Compact];

    /// Header byte 1 of a frame in this layout.
    pub const fn data_id(self) -> u8 {
        match self {
            Self::Full => DATA_ID_ADXL372_STRAIN,
            Self::Compact => DATA_ID_RADIAL_STRAIN_PACKED,
        }
    }

    /// The layout a `data_id` names, if any.
    pub const fn from_data_id(data_id: u8) -> Option<Self> {
        match data_id {
            DATA_ID_ADXL372_STRAIN => Some(Self::Full),
            DATA_ID_RADIAL_STRAIN_PACKED => Some(Self::Compact),
            _ => None,
        }
    }

    /// Bytes per sample on the wire.
    pub const fn sample_len(self) -> usize {
        match self {
            Self::Full => SAMPLE_LEN,
            Self::Compact => PACKED_SAMPLE_LEN,
        }
    }

    /// Most samples one frame of this layout may carry (one BLE notification).
    pub const fn max_samples(self) -> usize {
        match self {
            Self::Full => MAX_SAMPLES_LAYOUT1,
            Self::Compact => MAX_SAMPLES_LAYOUT2,
        }
    }

    /// Un-stuffed length of a frame of `samples` samples (header, samples, CRC), bytes.
    pub const fn frame_len(self, samples: usize) -> usize {
        HEADER_LEN + samples * self.sample_len() + CRC_LEN
    }

    /// True when the layout carries the tangential (x) and lateral (y) axes.
    pub const fn carries_xy(self) -> bool {
        matches!(self, Self::Full)
    }

    /// Strain in µε quantised as this layout carries it, in the 0.5 µε counts of
    /// [`RawSample::strain_counts`]: nearest 0.5 µε saturating at the i16 limits (layout 1),
    /// nearest 1 µε saturating at −2048 … 2047 µε (layout 2).
    pub fn strain_counts_from_ue(self, strain_ue: f32) -> i16 {
        match self {
            Self::Full => RawSample::strain_counts_from_ue(strain_ue),
            Self::Compact => {
                let ue = round_to_i16(strain_ue / PACKED_STRAIN_UE_PER_COUNT);
                2 * ue.clamp(PACKED_FIELD_MIN, PACKED_FIELD_MAX)
            }
        }
    }

    /// `sample` reduced to what this layout carries. Layout 1 keeps it as it is. Layout 2
    /// drops x and y, saturates the radial count at −2048 … 2047 and rounds the strain to the
    /// nearest 1 µε (halves away from zero), saturating at −2048 … 2047 µε.
    pub fn quantise(self, sample: RawSample) -> RawSample {
        match self {
            Self::Full => sample,
            Self::Compact => {
                let c = i32::from(sample.strain_counts);
                let ue = if c >= 0 { (c + 1) / 2 } else { (c - 1) / 2 };
                let ue = ue.clamp(i32::from(PACKED_FIELD_MIN), i32::from(PACKED_FIELD_MAX));
                RawSample {
                    accel_counts: [
                        0,
                        0,
                        sample.accel_counts[2].clamp(PACKED_FIELD_MIN, PACKED_FIELD_MAX),
                    ],
                    strain_counts: 2 * ue as i16,
                }
            }
        }
    }

    /// True when the strain of `sample`, as this layout carries it, sits at the layout's
    /// limit (the node saturated it): the i16 limits for layout 1, −2048 or 2047 µε for
    /// layout 2.
    pub fn strain_clipped(self, sample: &RawSample) -> bool {
        match self {
            Self::Full => sample.strain_clipped(),
            Self::Compact => {
                let c = self.quantise(*sample).strain_counts;
                c == 2 * PACKED_FIELD_MIN || c == 2 * PACKED_FIELD_MAX
            }
        }
    }

    pub(super) fn write_sample(self, s: &RawSample, out: &mut [u8]) {
        match self {
            Self::Full => s.write_to(out),
            Self::Compact => {
                // A quantised sample: both fields fit 12 bits, the strain count is even.
                let z = u32::from(s.accel_counts[2] as u16) & 0xFFF;
                let e = u32::from((s.strain_counts / 2) as u16) & 0xFFF;
                let word = z | (e << 12);
                out[..PACKED_SAMPLE_LEN].copy_from_slice(&word.to_le_bytes()[..PACKED_SAMPLE_LEN]);
            }
        }
    }

    pub(super) fn read_sample(self, b: &[u8]) -> RawSample {
        match self {
            Self::Full => RawSample::read_from(b),
            Self::Compact => {
                let word = u32::from_le_bytes([b[0], b[1], b[2], 0]);
                // Sign-extend a 12-bit field: move its sign bit to bit 31, shift back.
                let field = |v: u32| (((v & 0xFFF) << 20) as i32 >> 20) as i16;
                RawSample {
                    accel_counts: [0, 0, field(word)],
                    strain_counts: 2 * field(word >> 12),
                }
            }
        }
    }
}

impl core::fmt::Display for Layout {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Full => f.write_str("layout 1 (x/y/z + strain, i16)"),
            Self::Compact => f.write_str("layout 2 (radial + strain, 12-bit packed)"),
        }
    }
}
