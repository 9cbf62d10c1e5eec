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
}

/// Reads the layout-2 samples in `wire` (3 bytes each) into `samples`, as many as both hold.
///
/// Four samples (12 bytes) at a time from two overlapping 8-byte loads; each sample's two
/// fields are shifted straight from there into place ([`place`]), with no per-field masking
/// or byte assembly, and stored as one 8-byte word.
pub(super) fn read_packed(wire: &[u8], samples: &mut [RawSample]) {
    const GROUP: usize = 4;
    let n = samples.len().min(wire.len() / PACKED_SAMPLE_LEN);
    let (wire, samples) = (&wire[..n * PACKED_SAMPLE_LEN], &mut samples[..n]);
    let (groups, rest) = wire.as_chunks::<{ GROUP * PACKED_SAMPLE_LEN }>();
    let mut slots = samples.chunks_exact_mut(GROUP);
    for (out, group) in (&mut slots).zip(groups) {
        // Stream bits 0..64 and 32..96: samples 0 and 1 sit at bits 0 and 24 of `low`,
        // samples 2 and 3 at bits 16 and 40 of `high`. Whole-word loads: two per group.
        let (low, _) = group.split_first_chunk::<8>().unwrap_or((&[0; 8], &[]));
        let (_, high) = group.split_last_chunk::<8>().unwrap_or((&[], &[0; 8]));
        let (low, high) = (u64::from_le_bytes(*low), u64::from_le_bytes(*high));
        let images = [
            place(low, 0),
            place(low, 24),
            place(high, 16),
            place(high, 40),
        ];
        for (slot, image) in out.iter_mut().zip(images) {
            *slot = from_image(image);
        }
    }
    let tail = rest.chunks_exact(PACKED_SAMPLE_LEN);
    for (slot, b) in slots.into_remainder().iter_mut().zip(tail) {
        *slot = from_image(place(
            u64::from_le_bytes([b[0], b[1], b[2], 0, 0, 0, 0, 0]),
            0,
        ));
    }
}

/// The layout-1 image (8 bytes, little-endian) of the layout-2 sample at bits `at..at + 24`
/// of `bits` (`at` ≤ 40): x = y = 0, the radial field sign-extended into bytes 4–5, the
/// strain field, doubled to 0.5 µε counts, into bytes 6–7. Each field is shifted to the top
/// of the word and arithmetically back down, which sign-extends it and drops every bit
/// around it; only the strain lane's lowest bit needs clearing.
#[inline]
fn place(bits: u64, at: u32) -> u64 {
    const RADIAL_LANE: u64 = 0x0000_FFFF_0000_0000;
    const STRAIN_LANE: u64 = 0xFFFE_0000_0000_0000;
    let radial = ((bits << (52 - at)) as i64 >> 20) as u64 & RADIAL_LANE;
    let strain = ((bits << (40 - at)) as i64 >> 3) as u64 & STRAIN_LANE;
    radial | strain
}

/// A sample from its layout-1 image, read as layout 1 reads it: the compiler then stores it
/// as one 8-byte word instead of field by field.
#[inline]
fn from_image(image: u64) -> RawSample {
    RawSample::read_from(&image.to_le_bytes())
}

impl core::fmt::Display for Layout {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Full => f.write_str("layout 1 (x/y/z + strain, i16)"),
            Self::Compact => f.write_str("layout 2 (radial + strain, 12-bit packed)"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A layout-2 sample read the plain way: two 12-bit two's-complement fields.
    fn plain(b: &[u8]) -> RawSample {
        let twelve = |v: u16| if v >= 2048 { v as i16 - 4096 } else { v as i16 };
        let radial = u16::from(b[0]) | u16::from(b[1] & 0x0F) << 8;
        let strain = u16::from(b[1] >> 4) | u16::from(b[2]) << 4;
        RawSample {
            accel_counts: [0, 0, twelve(radial)],
            strain_counts: 2 * twelve(strain),
        }
    }

    #[test]
    fn packed_samples_read_as_plain_field_extraction_whatever_the_lengths() {
        let wire: Vec<u8> = (0..300u32)
            .map(|i| (i.wrapping_mul(151) ^ i >> 2) as u8)
            .collect();
        for bytes in [0, 2, 3, 11, 12, 13, 24, 27, 36, 219, 222, 223, 300] {
            for slots in [0, 1, 3, 4, 5, 8, 73, 74] {
                let mut samples = [RawSample::default(); MAX_SAMPLES_LAYOUT2];
                read_packed(&wire[..bytes], &mut samples[..slots]);
                let n = slots.min(bytes / PACKED_SAMPLE_LEN);
                for (i, s) in samples.iter().enumerate() {
                    let expected = if i < n {
                        plain(&wire[3 * i..3 * i + 3])
                    } else {
                        RawSample::default()
                    };
                    assert_eq!(*s, expected, "{bytes} bytes, {slots} slots, sample {i}");
                }
            }
        }
    }
}
