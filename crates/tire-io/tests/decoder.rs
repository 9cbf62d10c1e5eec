//! Decoder behaviour, one case each: resync, counters, continuity verdicts.

use tire_io::decode::MAX_STREAMS;
use tire_io::protocol::MAX_ENCODED_LEN;
use tire_io::{
    Continuity, Decoder, Encoder, EncoderConfig, FrameError, FrameFlags, ParseError, RawSample,
    WheelPosition, WireFrame,
};

fn sample(i: u32) -> RawSample {
    RawSample {
        accel_counts: [(i % 7) as i16, -((i % 11) as i16), (i % 2000) as i16],
        strain_counts: (i % 3000) as i16,
    }
}

/// `n` full frames from one encoder.
fn frames(config: EncoderConfig, n: usize) -> Vec<WireFrame> {
    let mut enc = Encoder::new(config).unwrap();
    let mut out = Vec::new();
    let mut i = 0u32;
    while out.len() < n {
        if let Some(f) = enc.push(sample(i)) {
            out.push(f);
        }
        i += 1;
    }
    out
}

fn feed_all(dec: &mut Decoder, bytes: &[u8]) -> Vec<Result<tire_io::DecodedFrame, FrameError>> {
    dec.feed(bytes).collect()
}

#[test]
fn garbage_before_a_frame_costs_one_resync_and_no_frame() {
    let f = frames(EncoderConfig::default(), 2);
    let mut bytes = vec![0x55, 0xAA, 0x13, 0x37, 0x00];
    bytes.extend_from_slice(f[0].as_bytes());
    bytes.extend_from_slice(f[1].as_bytes());
    let mut dec = Decoder::default();
    let out = feed_all(&mut dec, &bytes);
    assert_eq!(out.len(), 3);
    assert!(out[0].is_err());
    assert_eq!(out[1].as_ref().unwrap().continuity, Continuity::First);
    assert_eq!(out[2].as_ref().unwrap().continuity, Continuity::InOrder);
    assert_eq!(dec.stats().resyncs, 1);
    assert_eq!(dec.stats().frames, 2);
}

#[test]
fn a_flipped_bit_is_a_crc_error() {
    let f = frames(EncoderConfig::default(), 1);
    let mut bytes = f[0].as_bytes().to_vec();
    bytes[40] ^= 0x10;
    assert_ne!(bytes[40], 0);
    let mut dec = Decoder::default();
    let out = feed_all(&mut dec, &bytes);
    assert!(matches!(
        out[..],
        [Err(FrameError::Invalid(ParseError::Crc { .. }))]
    ));
    assert_eq!(dec.stats().crc_errors, 1);
}

#[test]
fn an_endless_block_is_bounded_and_resynchronised() {
    let f = frames(EncoderConfig::default(), 1);
    let mut bytes = vec![0x42; 10_000];
    bytes.push(0);
    bytes.extend_from_slice(f[0].as_bytes());
    let mut dec = Decoder::default();
    let out = feed_all(&mut dec, &bytes);
    assert!(matches!(out[0], Err(FrameError::TooLong)));
    assert!(out[1].is_ok());
    assert_eq!(out.len(), 2);
    assert_eq!(dec.stats().length_errors, 1);
    assert!(dec.buffered_len() <= MAX_ENCODED_LEN);
}

#[test]
fn a_lost_frame_is_a_gap_with_its_samples_counted() {
    let f = frames(EncoderConfig::default(), 4);
    let mut dec = Decoder::default();
    let mut bytes = Vec::new();
    for i in [0, 1, 3] {
        bytes.extend_from_slice(f[i].as_bytes());
    }
    let out = feed_all(&mut dec, &bytes);
    assert_eq!(
        out[2].as_ref().unwrap().continuity,
        Continuity::Gap {
            missing_samples: 27,
            missing_frames: 1
        }
    );
    assert_eq!(dec.stats().missing_samples, 27);
    assert_eq!(dec.stats().gaps, 1);
}

#[test]
fn duplicates_and_late_frames_are_dropped_and_counted() {
    let f = frames(EncoderConfig::default(), 5);
    let mut dec = Decoder::default();
    let mut bytes = Vec::new();
    for i in [0, 1, 1, 3, 2, 4, 2] {
        bytes.extend_from_slice(f[i].as_bytes());
    }
    let out = feed_all(&mut dec, &bytes);
    assert!(matches!(
        out[2],
        Err(FrameError::Duplicate { sequence: 1, .. })
    ));
    assert!(
        matches!(out[3], Ok(ref d) if matches!(d.continuity, Continuity::Gap { missing_samples: 27, .. }))
    );
    assert!(matches!(out[4], Err(FrameError::Late { sequence: 2, .. })));
    assert_eq!(out[5].as_ref().unwrap().continuity, Continuity::InOrder);
    // The late frame 2 arriving a second time is now a duplicate.
    assert!(matches!(
        out[6],
        Err(FrameError::Duplicate { sequence: 2, .. })
    ));
    let s = dec.stats();
    assert_eq!((s.duplicates, s.reordered, s.frames), (2, 1, 4));
}

#[test]
fn a_node_overrun_is_a_gap_without_lost_frames() {
    let mut enc = Encoder::new(EncoderConfig::default()).unwrap();
    let mut wire = Vec::new();
    for i in 0..27 {
        if let Some(f) = enc.push(sample(i)) {
            wire.extend_from_slice(f.as_bytes());
        }
    }
    assert!(enc.skip(100).is_none());
    let mut last = None;
    for i in 0..27 {
        if let Some(f) = enc.push(sample(i)) {
            wire.extend_from_slice(f.as_bytes());
            last = Some(f);
        }
    }
    assert!(
        last.unwrap()
            .frame()
            .header
            .flags
            .contains(FrameFlags::SOURCE_OVERRUN)
    );
    let mut dec = Decoder::default();
    let out = feed_all(&mut dec, &wire);
    assert_eq!(
        out[1].as_ref().unwrap().continuity,
        Continuity::Gap {
            missing_samples: 100,
            missing_frames: 0
        }
    );
}

#[test]
fn a_restarted_node_starts_a_fresh_stream() {
    let before = frames(EncoderConfig::default(), 100);
    let after = frames(EncoderConfig::default(), 2); // new encoder: STREAM_START, seq 0
    let mut dec = Decoder::default();
    let mut bytes = Vec::new();
    for f in before.iter().chain(after.iter()) {
        bytes.extend_from_slice(f.as_bytes());
    }
    let out = feed_all(&mut dec, &bytes);
    assert_eq!(out[100].as_ref().unwrap().continuity, Continuity::Restart);
    assert_eq!(out[101].as_ref().unwrap().continuity, Continuity::InOrder);
    assert_eq!(dec.stats().restarts, 1);
    assert_eq!(dec.stats().gaps, 0);
}

/// Known limit, pinned: a restart within 64 frames (216 ms at 27 samples per frame) of the
/// previous stream start looks exactly like the old first frame arriving late, and is
/// dropped as such; the node's frames are accepted again once its counters pass the old
/// ones. Time is never fed backwards.
#[test]
fn a_restart_inside_the_replay_window_is_taken_for_late_frames() {
    let before = frames(EncoderConfig::default(), 3);
    let after = frames(EncoderConfig::default(), 5);
    let mut dec = Decoder::default();
    let mut bytes = Vec::new();
    for f in before.iter().chain(after.iter()) {
        bytes.extend_from_slice(f.as_bytes());
    }
    let out = feed_all(&mut dec, &bytes);
    assert!(out[3..6].iter().all(Result::is_err));
    assert_eq!(out[6].as_ref().unwrap().continuity, Continuity::InOrder);
    assert_eq!(dec.stats().restarts, 0);
}

/// The node's first frame arriving after later ones is late, not a restart.
#[test]
fn a_late_first_frame_is_not_a_restart() {
    let f = frames(EncoderConfig::default(), 4);
    let mut dec = Decoder::default();
    let mut bytes = Vec::new();
    for i in [1, 0, 2, 3] {
        bytes.extend_from_slice(f[i].as_bytes());
    }
    let out = feed_all(&mut dec, &bytes);
    assert_eq!(out[0].as_ref().unwrap().continuity, Continuity::First);
    assert!(matches!(out[1], Err(FrameError::Late { sequence: 0, .. })));
    assert_eq!(out[2].as_ref().unwrap().continuity, Continuity::InOrder);
    assert_eq!(dec.stats().restarts, 0);
}

#[test]
fn counters_wrap_without_a_gap() {
    // Sequence wraps every 65 536 frames; drive an encoder past it.
    let f = frames(EncoderConfig::default(), 65_540);
    let mut dec = Decoder::default();
    for (i, w) in f.iter().enumerate() {
        let out = feed_all(&mut dec, w.as_bytes());
        let want = if i == 0 {
            Continuity::First
        } else {
            Continuity::InOrder
        };
        assert_eq!(out[0].as_ref().unwrap().continuity, want, "frame {i}");
    }
    assert_eq!(f[65_536].frame().header.sequence, 0);
    assert_eq!(
        dec.stats().gaps + dec.stats().duplicates + dec.stats().reordered,
        0
    );
}

#[test]
fn four_wheels_interleaved_are_four_streams() {
    let per_wheel: Vec<Vec<WireFrame>> = WheelPosition::CAR
        .iter()
        .map(|&wheel| {
            frames(
                EncoderConfig {
                    wheel,
                    ..EncoderConfig::default()
                },
                10,
            )
        })
        .collect();
    let mut bytes = Vec::new();
    for k in 0..10 {
        for w in &per_wheel {
            bytes.extend_from_slice(w[k].as_bytes());
        }
    }
    let mut dec = Decoder::default();
    let out = feed_all(&mut dec, &bytes);
    assert_eq!(out.len(), 40);
    assert!(out.iter().all(Result::is_ok));
    assert_eq!(dec.stats().gaps, 0);
    const { assert!(MAX_STREAMS >= 4) };
}

#[test]
fn empty_blocks_are_ignored() {
    let f = frames(EncoderConfig::default(), 1);
    let mut bytes = vec![0, 0, 0];
    bytes.extend_from_slice(f[0].as_bytes());
    bytes.extend_from_slice(&[0, 0]);
    let mut dec = Decoder::default();
    let out = feed_all(&mut dec, &bytes);
    assert_eq!(out.len(), 1);
    assert_eq!(dec.stats().resyncs, 0);
}

#[test]
fn the_sample_counter_wraps_without_a_gap_and_gaps_across_the_wrap_are_exact() {
    let header = |sequence: u16, first_sample: u32| tire_io::FrameHeader {
        version: 1,
        data_id: 1,
        node_id: 9,
        wheel: WheelPosition::FRONT_LEFT,
        flags: FrameFlags::empty(),
        sequence,
        sample_rate_hz: 8000,
        first_sample,
        sample_count: 0,
    };
    let samples = [sample(1); 27];
    let wire =
        |seq, first| WireFrame::new(tire_io::Frame::new(header(seq, first), &samples).unwrap());
    let start = u32::MAX - 26 - 27; // two frames end exactly at the wrap
    let mut dec = Decoder::default();
    let mut bytes = Vec::new();
    bytes.extend_from_slice(wire(100, start).as_bytes());
    bytes.extend_from_slice(wire(101, start.wrapping_add(27)).as_bytes());
    bytes.extend_from_slice(wire(102, start.wrapping_add(54)).as_bytes()); // first = 0
    bytes.extend_from_slice(wire(105, start.wrapping_add(54 + 81)).as_bytes());
    let out = feed_all(&mut dec, &bytes);
    assert_eq!(out[2].as_ref().unwrap().frame.header.first_sample, 0);
    assert_eq!(out[1].as_ref().unwrap().continuity, Continuity::InOrder);
    assert_eq!(out[2].as_ref().unwrap().continuity, Continuity::InOrder);
    assert_eq!(
        out[3].as_ref().unwrap().continuity,
        Continuity::Gap {
            missing_samples: 54,
            missing_frames: 2
        }
    );
}
