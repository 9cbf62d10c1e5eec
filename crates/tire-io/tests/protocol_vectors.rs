//! The Rust encoder and decoder against the independent Python oracle
//! (`tests/data/make_vectors.py`, written from `docs/protocol.md`), both layouts; and the
//! hex vectors printed in `docs/protocol.md` are the oracle's.

use tire_io::protocol::{FRAME_CRC, MAX_WIRE_FRAME_LEN};
use tire_io::{
    Continuity, Decoder, Frame, FrameFlags, FrameHeader, Layout, RawSample, WheelPosition,
    WireFrame,
};

#[derive(serde::Deserialize)]
struct Vectors {
    crc32c_check_123456789: u32,
    vectors: Vec<Vector>,
}

#[derive(serde::Deserialize)]
struct Vector {
    name: String,
    data_id: u8,
    node_id: u16,
    wheel: u8,
    flags: u8,
    sequence: u16,
    sample_rate_hz: u16,
    first_sample: u32,
    /// Layout 1: [x, y, z, strain counts of 0.5 µε]; layout 2: [radial, strain µε].
    samples: Vec<Vec<i16>>,
    crc32c: u32,
    raw_hex: String,
    wire_hex: String,
}

fn vectors() -> Vectors {
    let text = include_str!("data/vectors.json");
    serde_json::from_str(text).expect("vectors.json parses")
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

fn layout_of(v: &Vector) -> Layout {
    Layout::from_data_id(v.data_id).expect("known data id")
}

fn samples_of(v: &Vector) -> Vec<RawSample> {
    v.samples
        .iter()
        .map(|s| match layout_of(v) {
            Layout::Full => RawSample {
                accel_counts: [s[0], s[1], s[2]],
                strain_counts: s[3],
            },
            // In memory strain is in 0.5 µε counts whatever the layout.
            Layout::Compact => RawSample {
                accel_counts: [0, 0, s[0]],
                strain_counts: 2 * s[1],
            },
        })
        .collect()
}

fn frame_of(v: &Vector) -> Frame {
    let samples = samples_of(v);
    Frame::new(
        FrameHeader {
            version: 1,
            data_id: v.data_id,
            node_id: v.node_id,
            wheel: WheelPosition(v.wheel),
            flags: FrameFlags(v.flags),
            sequence: v.sequence,
            sample_rate_hz: v.sample_rate_hz,
            first_sample: v.first_sample,
            sample_count: 0,
        },
        &samples,
    )
    .unwrap()
}

#[test]
fn crc_parameters_match_the_documented_check_value() {
    assert_eq!(
        FRAME_CRC.checksum(b"123456789"),
        vectors().crc32c_check_123456789
    );
    assert_eq!(FRAME_CRC.checksum(b"123456789"), 0xE306_9283);
}

#[test]
fn encoder_output_equals_the_oracle_bytes() {
    for v in vectors().vectors {
        let frame = frame_of(&v);
        let mut raw = [0u8; tire_io::protocol::MAX_FRAME_LEN];
        let n = frame.write_bytes(&mut raw);
        assert_eq!(raw[..n], hex(&v.raw_hex)[..], "raw bytes of {}", v.name);
        let crc = u32::from_le_bytes(raw[n - 4..n].try_into().unwrap());
        assert_eq!(crc, v.crc32c, "CRC of {}", v.name);
        let wire = WireFrame::new(frame);
        assert_eq!(
            wire.as_bytes(),
            &hex(&v.wire_hex)[..],
            "wire bytes of {}",
            v.name
        );
        assert!(wire.as_bytes().len() <= MAX_WIRE_FRAME_LEN);
    }
}

#[test]
fn decoder_reads_every_oracle_frame() {
    for v in vectors().vectors {
        let mut decoder = Decoder::default();
        let wire = hex(&v.wire_hex);
        let out: Vec<_> = decoder.feed(&wire).collect();
        assert_eq!(out.len(), 1, "{}", v.name);
        let decoded = out[0].as_ref().expect("oracle frame decodes");
        assert_eq!(decoded.frame, frame_of(&v), "{}", v.name);
        assert_eq!(decoded.continuity, Continuity::First);
    }
}

#[test]
fn encoder_sets_the_flags_the_oracle_expects() {
    // The oracle's flag bytes follow the documented rules (saturation at |count| >= 2000,
    // strain at an i16 limit, STREAM_START on the first frame); the encoder derives them.
    for v in vectors().vectors {
        let samples = frame_of(&v);
        let mut enc = tire_io::Encoder::new(tire_io::EncoderConfig {
            node_id: v.node_id,
            wheel: WheelPosition(v.wheel),
            sample_rate_hz: v.sample_rate_hz,
            samples_per_frame: v.samples.len() as u8,
            layout: layout_of(&v),
        })
        .unwrap();
        let mut out = None;
        for s in samples.samples() {
            out = enc.push(*s);
        }
        let wire = out.unwrap();
        // The encoder's own counters differ from the vector's; the samples must not.
        assert_eq!(wire.frame().samples(), samples.samples(), "{}", v.name);
        assert_eq!(wire.frame().layout(), layout_of(&v));
        let flags = wire.frame().header.flags;
        let derived = FrameFlags(v.flags & !FrameFlags::STREAM_START.bits());
        assert!(
            flags.contains(derived),
            "{}: {flags:?} vs {derived:?}",
            v.name
        );
        assert!(flags.contains(FrameFlags::STREAM_START));
    }
}

#[test]
fn every_layout_has_oracle_vectors_and_the_full_frames_fill_a_notification() {
    let all = vectors().vectors;
    for layout in Layout::ALL {
        let longest = all
            .iter()
            .filter(|v| layout_of(v) == layout)
            .map(|v| (v.samples.len(), hex(&v.wire_hex).len()))
            .max()
            .expect("vectors of every layout");
        assert_eq!(longest.0, layout.max_samples(), "{layout}");
        assert!(longest.1 <= 244, "{layout}");
    }
    assert_eq!(
        hex(&all
            .iter()
            .find(|v| v.data_id == 2 && v.samples.len() == 74)
            .unwrap()
            .wire_hex)
        .len(),
        244
    );
}

#[test]
fn the_vectors_printed_in_the_protocol_document_are_the_oracle_s() {
    // docs/protocol.md shows some vectors in full, as rows of space-separated hex bytes;
    // every byte string printed there must be one of the oracle's raw or wire frames.
    // The frame vectors are printed in sections 4 (layout 1) and 7 (layout 2); section 9's
    // identity example is not a frame.
    let page = include_str!("../../../docs/protocol.md");
    let doc = &page[..page.find("## 9.").unwrap_or(page.len())];
    let all = vectors().vectors;
    let known: Vec<Vec<u8>> = all
        .iter()
        .flat_map(|v| [hex(&v.raw_hex), hex(&v.wire_hex)])
        .collect();
    let mut checked = 0;
    for block in doc.split("```").skip(1).step_by(2) {
        // A vector block: lines of "label: bytes" or bare byte rows, with trailing notes.
        let mut current: Vec<u8> = Vec::new();
        let mut flush = |bytes: &mut Vec<u8>| {
            if !bytes.is_empty() {
                assert!(
                    known.contains(bytes),
                    "bytes in docs/protocol.md not in vectors.json: {bytes:02x?}"
                );
                checked += 1;
                bytes.clear();
            }
        };
        for line in block.lines() {
            let (label, rest) = match line.split_once(':') {
                Some((l, r)) if !l.contains("  ") => (Some(l), r),
                _ => (None, line),
            };
            if label.is_some() {
                flush(&mut current);
            }
            for word in rest.split_whitespace() {
                if word.len() == 2 && word.chars().all(|c| c.is_ascii_hexdigit()) {
                    current.push(u8::from_str_radix(word, 16).unwrap());
                } else {
                    break; // the notes after the bytes
                }
            }
        }
        flush(&mut current);
    }
    assert!(
        checked >= 8,
        "only {checked} byte strings found in docs/protocol.md"
    );
}

#[test]
fn a_stream_may_switch_layouts_and_its_counters_run_on() {
    // One node, frames of both layouts interleaved: every frame is InOrder, no sample lost,
    // and the radial counts and strain (at 1 µε, which both layouts carry) come back.
    let samples: Vec<RawSample> = (0..400)
        .map(|i| RawSample {
            accel_counts: [i as i16 % 7, -3, (i as i16 * 37) % 4000 - 2000],
            strain_counts: 2 * ((i as i16 * 13) % 4000 - 2000),
        })
        .collect();
    let mut wire = Vec::new();
    let mut first_sample = 0u32;
    for (k, chunk) in samples.chunks(50).enumerate() {
        let layout = Layout::ALL[k % 2];
        let chunk_frames = chunk.chunks(layout.max_samples().min(50));
        for part in chunk_frames {
            let frame = Frame::new(
                FrameHeader {
                    version: 1,
                    data_id: layout.data_id(),
                    node_id: 9,
                    wheel: WheelPosition::REAR_RIGHT,
                    flags: FrameFlags::empty(),
                    sequence: (wire.len() % 65536) as u16,
                    sample_rate_hz: 8000,
                    first_sample,
                    sample_count: 0,
                },
                part,
            )
            .unwrap();
            first_sample += part.len() as u32;
            wire.push(WireFrame::new(frame));
        }
    }
    let bytes: Vec<u8> = wire.iter().flat_map(|w| w.as_bytes().to_vec()).collect();
    let mut decoder = Decoder::default();
    let mut back = Vec::new();
    let mut layouts = Vec::new();
    for (i, item) in decoder.feed(&bytes).enumerate() {
        let d = item.unwrap();
        let want = if i == 0 {
            Continuity::First
        } else {
            Continuity::InOrder
        };
        assert_eq!(d.continuity, want);
        layouts.push(d.frame.layout());
        back.extend_from_slice(d.frame.samples());
    }
    assert!(layouts.contains(&Layout::Full) && layouts.contains(&Layout::Compact));
    assert_eq!(decoder.stats().sequence_mismatches, 0);
    assert_eq!(back.len(), samples.len());
    for (a, b) in samples.iter().zip(&back) {
        assert_eq!(a.accel_counts[2], b.accel_counts[2]);
        assert_eq!(a.strain_counts, b.strain_counts);
    }
}

/// The byte dumps in docs/protocol.md §4 are the oracle's layout-1 vectors, so a third party who
/// copies them from the page gets bytes the decoder accepts.
#[test]
fn every_vector_is_printed_byte_for_byte_in_the_protocol_page() {
    let page = include_str!("../../../docs/protocol.md");
    let section = &page[page.find("## 4. Test vectors").unwrap()..page.find("## 5.").unwrap()];
    // Per line, the run of two-digit hex tokens it starts with (after a `raw:`/`wire:` label),
    // up to the first annotation.
    let mut dumped = Vec::new();
    for line in section.lines() {
        let line = line
            .trim_start_matches("raw:")
            .trim_start_matches("wire:")
            .trim();
        for token in line.split_whitespace() {
            match u8::from_str_radix(token, 16) {
                Ok(b) if token.len() == 2 => dumped.push(b),
                _ => break,
            }
        }
    }
    let contains = |needle: &[u8]| dumped.windows(needle.len()).any(|w| w == needle);
    for v in vectors().vectors.into_iter().filter(|v| v.data_id == 1) {
        assert!(
            contains(&hex(&v.raw_hex)),
            "raw bytes of {} not printed",
            v.name
        );
        assert!(
            contains(&hex(&v.wire_hex)),
            "wire bytes of {} not printed",
            v.name
        );
    }
}
