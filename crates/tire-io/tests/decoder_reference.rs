//! The decoder against a reference written plainly from docs/protocol.md: one byte at a time,
//! COBS a code at a time, the CRC by the software tables, every field read on its own. On valid
//! streams of both layouts and on corrupted, truncated and random ones, in any chunking, both
//! give the same frames, the same errors in the same order and the same counters after every
//! chunk. Stream tracking is the library's own [`StreamTracker`] on both sides: what is
//! checked here is the framing and parsing.

use proptest::prelude::*;
use tire_io::protocol::{FRAME_CRC, MAX_ENCODED_LEN, MIN_FRAME_LEN};
use tire_io::track::StreamTracker;
use tire_io::{
    DecodedFrame, Decoder, DecoderStats, Frame, FrameError, FrameFlags, FrameHeader, Layout,
    ParseError, RawSample, WheelPosition,
};

/// Framing and parsing done the plain way, feeding the library's tracker.
struct Reference {
    block: Vec<u8>,
    discarding: bool,
    framing: DecoderStats,
    tracker: StreamTracker,
    outcomes: Vec<Result<DecodedFrame, FrameError>>,
}

impl Reference {
    fn new() -> Self {
        Self {
            block: Vec::new(),
            discarding: false,
            framing: DecoderStats::default(),
            tracker: StreamTracker::default(),
            outcomes: Vec::new(),
        }
    }

    fn stats(&self) -> DecoderStats {
        DecoderStats::from_parts(&self.framing, self.tracker.stats())
    }

    fn feed(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.framing.bytes += 1;
            if b == 0 {
                let block = std::mem::take(&mut self.block);
                if std::mem::take(&mut self.discarding) || block.is_empty() {
                    continue;
                }
                let outcome = self.finish(&block);
                self.outcomes.push(outcome);
            } else if self.discarding {
                self.framing.discarded_bytes += 1;
            } else if self.block.len() == MAX_ENCODED_LEN {
                self.framing.length_errors += 1;
                self.framing.resyncs += 1;
                self.framing.discarded_bytes += MAX_ENCODED_LEN as u64 + 1;
                self.block.clear();
                self.discarding = true;
                self.outcomes.push(Err(FrameError::TooLong));
            } else {
                self.block.push(b);
            }
        }
    }

    fn finish(&mut self, block: &[u8]) -> Result<DecodedFrame, FrameError> {
        let parsed = match cobs_decode(block) {
            None => Err(FrameError::Cobs),
            Some(raw) => parse(&raw).map_err(FrameError::Invalid),
        };
        let frame = match parsed {
            Ok(frame) => frame,
            Err(e) => {
                self.framing.resyncs += 1;
                self.framing.discarded_bytes += block.len() as u64 + 1;
                match e {
                    FrameError::Cobs => self.framing.cobs_errors += 1,
                    FrameError::Invalid(ParseError::Crc { .. }) => self.framing.crc_errors += 1,
                    FrameError::Invalid(
                        ParseError::TooShort { .. } | ParseError::LengthMismatch { .. },
                    ) => self.framing.length_errors += 1,
                    _ => self.framing.format_errors += 1,
                }
                return Err(e);
            }
        };
        self.framing.frames += 1;
        let continuity = self.tracker.track(&frame.header)?;
        Ok(DecodedFrame { frame, continuity })
    }
}

/// COBS as docs/protocol.md §1 states it: a code byte, then `code - 1` data bytes, then a zero
/// unless the code is 0xFF or the block ends.
fn cobs_decode(block: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::new();
    let mut at = 0;
    while at < block.len() {
        let code = usize::from(block[at]);
        if code == 0 || at + code > block.len() {
            return None;
        }
        out.extend_from_slice(&block[at + 1..at + code]);
        at += code;
        if code != 0xFF && at < block.len() {
            out.push(0);
        }
    }
    Some(out)
}

/// The checks of docs/protocol.md §2 and §7, in the order it gives them.
fn parse(raw: &[u8]) -> Result<Frame, ParseError> {
    let len = raw.len();
    if len < MIN_FRAME_LEN {
        return Err(ParseError::TooShort { len });
    }
    let u16_at = |k: usize| u16::from_le_bytes([raw[k], raw[k + 1]]);
    let saved = u32::from_le_bytes([raw[len - 4], raw[len - 3], raw[len - 2], raw[len - 1]]);
    let calculated = FRAME_CRC.checksum(&raw[..len - 4]);
    if saved != calculated {
        return Err(ParseError::Crc { saved, calculated });
    }
    let header = FrameHeader {
        version: raw[0],
        data_id: raw[1],
        node_id: u16_at(2),
        wheel: WheelPosition(raw[4]),
        flags: FrameFlags(raw[5]),
        sequence: u16_at(6),
        sample_rate_hz: u16_at(8),
        first_sample: u32::from_le_bytes([raw[10], raw[11], raw[12], raw[13]]),
        sample_count: raw[14],
    };
    if header.version != 1 {
        return Err(ParseError::UnsupportedVersion {
            version: header.version,
        });
    }
    let (step, max) = match header.data_id {
        1 => (8, 27),
        2 => (3, 74),
        data_id => return Err(ParseError::UnknownDataId { data_id }),
    };
    let n = usize::from(header.sample_count);
    if n == 0 || n > max || len != 16 + n * step + 4 {
        return Err(ParseError::LengthMismatch {
            sample_count: header.sample_count,
            len,
        });
    }
    if header.sample_rate_hz == 0 {
        return Err(ParseError::ZeroSampleRate);
    }
    let twelve_bits = |v: u16| if v >= 2048 { v as i16 - 4096 } else { v as i16 };
    let mut samples = Vec::new();
    for (k, s) in raw[16..len - 4].chunks(step).enumerate() {
        let sample = if step == 8 {
            let c = |i: usize| i16::from_le_bytes([s[i], s[i + 1]]);
            let accel_counts = [c(0), c(2), c(4)];
            if accel_counts.iter().any(|a| !(-2048..=2047).contains(a)) {
                return Err(ParseError::SampleOutOfRange { index: k as u8 });
            }
            RawSample {
                accel_counts,
                strain_counts: c(6),
            }
        } else {
            let radial = u16::from(s[0]) | u16::from(s[1] & 0x0F) << 8;
            let strain = u16::from(s[1] >> 4) | u16::from(s[2]) << 4;
            RawSample {
                accel_counts: [0, 0, twelve_bits(radial)],
                strain_counts: 2 * twelve_bits(strain),
            }
        };
        samples.push(sample);
    }
    Ok(Frame::new(header, &samples).expect("a parsed frame is a valid frame"))
}

/// Feeds `wire` to the decoder and to the reference in `chunks` (cycled) and checks that both
/// agree after every chunk.
fn agree(wire: &[u8], chunks: &[usize]) -> Result<(), TestCaseError> {
    let mut decoder = Decoder::default();
    let mut reference = Reference::new();
    let mut outcomes = Vec::new();
    let mut at = 0;
    for &size in chunks.iter().cycle() {
        if at >= wire.len() {
            break;
        }
        let chunk = &wire[at..(at + size.max(1)).min(wire.len())];
        at += chunk.len();
        outcomes.extend(decoder.feed(chunk));
        reference.feed(chunk);
        prop_assert_eq!(&outcomes, &reference.outcomes);
        prop_assert_eq!(decoder.stats(), &reference.stats());
        prop_assert_eq!(decoder.buffered_len(), reference.block.len());
    }
    Ok(())
}

/// A frame's raw bytes (header, samples, CRC) in either layout, usually valid; sometimes with
/// a field a receiver must reject, a sample count that disagrees with the length or a wrong
/// CRC, so that every check is reached.
fn raw_frame() -> impl Strategy<Value = Vec<u8>> {
    (
        any::<bool>(),
        1usize..=74,
        prop::collection::vec(any::<u8>(), 16),
        prop::collection::vec(any::<u8>(), 8 * 74),
        0u8..12,
        any::<usize>(),
    )
        .prop_map(|(compact, count, header, samples, defect, pick)| {
            let layout = if compact {
                Layout::Compact
            } else {
                Layout::Full
            };
            let n = count.min(layout.max_samples());
            let mut raw = header;
            raw[0] = 1;
            raw[1] = layout.data_id();
            raw[8] |= 1; // a non-zero rate
            raw[14] = n as u8;
            raw.extend_from_slice(&samples[..n * layout.sample_len()]);
            if layout == Layout::Full {
                // Mostly counts in range (a sign-extended 12-bit value), so that frames pass.
                for s in raw[16..].chunks_mut(8) {
                    for axis in s[..6].chunks_mut(2) {
                        axis[1] =
                            (if axis[1] & 0x08 == 0 { 0x00 } else { 0xFF }) ^ (axis[1] & 0x07);
                    }
                }
            }
            match defect {
                0 => raw[0] = 2,
                1 => raw[1] = 3 + (pick % 250) as u8,
                2 => raw[14] = (pick % 256) as u8,
                3 => raw[8..10].fill(0),
                4 if layout == Layout::Full => {
                    raw[16 + 8 * (pick % n) + 2 * (pick % 3) + 1] ^= 0x10
                }
                5 => raw.truncate(raw.len() - 1 - pick % (raw.len() - 1)),
                _ => {}
            }
            let crc = FRAME_CRC.checksum(&raw);
            let crc = if defect == 6 {
                crc ^ 1 << (pick % 32)
            } else {
                crc
            };
            raw.extend_from_slice(&crc.to_le_bytes());
            raw
        })
}

/// One piece of a test stream: an encoded frame, possibly damaged, or noise.
fn piece() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        6 => raw_frame().prop_map(|raw| encode(&raw)),
        2 => (raw_frame(), any::<usize>(), 1u8..=255).prop_map(|(raw, at, mask)| {
            let mut wire = encode(&raw);
            let i = at % wire.len();
            wire[i] ^= mask;
            wire
        }),
        1 => (raw_frame(), any::<usize>()).prop_map(|(raw, cut)| {
            let mut wire = encode(&raw);
            wire.truncate(cut % wire.len());
            wire
        }),
        1 => prop::collection::vec(any::<u8>(), 0..600),
        1 => prop::collection::vec(1u8..=255, 240..600),
        1 => Just(vec![0, 0]),
    ]
}

/// COBS-encodes `raw` and appends the delimiter.
fn encode(raw: &[u8]) -> Vec<u8> {
    let mut wire = vec![0; cobs::max_encoding_length(raw.len()) + 1];
    let n = cobs::encode(raw, &mut wire);
    wire.truncate(n);
    wire.push(0);
    wire
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn streams_of_frames_and_damage_decode_as_the_reference_does(
        pieces in prop::collection::vec(piece(), 1..40),
        chunks in prop::collection::vec(1usize..700, 1..20),
    ) {
        agree(&pieces.concat(), &chunks)?;
    }

    #[test]
    fn random_bytes_decode_as_the_reference_does(
        bytes in prop::collection::vec(prop_oneof![Just(0u8), any::<u8>()], 0..3000),
        chunks in prop::collection::vec(1usize..700, 1..20),
    ) {
        agree(&bytes, &chunks)?;
    }
}

/// Frames of both layouts from the encoder, with every sample value a layout carries at its
/// edges (the sign bit of each 12-bit field, the i16 limits of layout 1).
#[test]
fn encoder_frames_of_both_layouts_decode_as_the_reference_does() {
    let edges = [-2048i16, -2047, -1, 0, 1, 2047, -32768, 32767];
    let mut wire = Vec::new();
    for layout in Layout::ALL {
        let mut encoder = tire_io::Encoder::new(tire_io::EncoderConfig {
            wheel: WheelPosition::REAR_RIGHT,
            ..tire_io::EncoderConfig::full_frames(layout)
        })
        .unwrap();
        for (i, &a) in edges.iter().cycle().take(2000).enumerate() {
            let accel = a.clamp(-2048, 2047);
            let sample = RawSample {
                accel_counts: [accel, -accel.max(-2047), accel],
                strain_counts: edges[(i / 8) % edges.len()],
            };
            if let Some(frame) = encoder.push(sample) {
                wire.extend_from_slice(frame.as_bytes());
            }
        }
    }
    agree(&wire, &[4096]).unwrap();
    agree(&wire, &[1, 7, 64, 243, 244, 245]).unwrap();
}
