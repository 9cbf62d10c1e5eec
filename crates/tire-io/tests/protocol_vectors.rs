//! The Rust encoder and decoder against the independent Python oracle
//! (`tests/data/make_vectors.py`, written from `docs/protocol.md`).

use tire_io::protocol::{FRAME_CRC, MAX_WIRE_FRAME_LEN};
use tire_io::{
    Continuity, Decoder, Frame, FrameFlags, FrameHeader, RawSample, WheelPosition, WireFrame,
};

#[derive(serde::Deserialize)]
struct Vectors {
    crc32c_check_123456789: u32,
    vectors: Vec<Vector>,
}

#[derive(serde::Deserialize)]
struct Vector {
    name: String,
    node_id: u16,
    wheel: u8,
    flags: u8,
    sequence: u16,
    sample_rate_hz: u16,
    first_sample: u32,
    samples: Vec<[i16; 4]>,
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

fn frame_of(v: &Vector) -> Frame {
    let samples: Vec<RawSample> = v
        .samples
        .iter()
        .map(|s| RawSample {
            accel_counts: [s[0], s[1], s[2]],
            strain_counts: s[3],
        })
        .collect();
    Frame::new(
        FrameHeader {
            version: 1,
            data_id: 1,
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
        })
        .unwrap();
        let mut out = None;
        for s in samples.samples() {
            out = enc.push(*s);
        }
        let flags = out.unwrap().frame().header.flags;
        let derived = FrameFlags(v.flags & !FrameFlags::STREAM_START.bits());
        assert!(
            flags.contains(derived),
            "{}: {flags:?} vs {derived:?}",
            v.name
        );
        assert!(flags.contains(FrameFlags::STREAM_START));
    }
}

/// The byte dumps in docs/protocol.md §4 are the oracle's vectors, so a third party who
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
    for v in vectors().vectors {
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
