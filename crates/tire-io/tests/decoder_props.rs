//! Property tests of the decoder: random chunking and random corruption never let a corrupt
//! frame through and never lose an intact one; arbitrary bytes never panic.

use proptest::prelude::*;
use std::collections::HashMap;
use tire_io::protocol::MAX_ENCODED_LEN;
use tire_io::{Continuity, Decoder, Encoder, EncoderConfig, Frame, RawSample, WheelPosition};

/// One damage applied to the wire image of a frame.
#[derive(Debug, Clone)]
enum Damage {
    /// XOR a byte (any byte, delimiter included) with a non-zero mask.
    Flip { at: usize, mask: u8 },
    /// Insert garbage in front of the frame.
    Garbage(Vec<u8>),
    /// Cut the frame short by `n` bytes (delimiter included).
    Truncate(usize),
    /// Send the frame twice.
    Repeat,
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        (any::<usize>(), 1u8..=255).prop_map(|(at, mask)| Damage::Flip { at, mask }),
        prop::collection::vec(any::<u8>(), 1..40).prop_map(Damage::Garbage),
        (1usize..200).prop_map(Damage::Truncate),
        Just(Damage::Repeat),
    ]
}

#[derive(Debug, Clone)]
struct Plan {
    /// Per frame: samples in it (1..=27) and wheel index (0..3).
    frames: Vec<(u8, u8)>,
    /// Per frame: optional damage.
    damage: Vec<Option<Damage>>,
    seed_samples: u16,
    chunk_sizes: Vec<usize>,
}

fn plan() -> impl Strategy<Value = Plan> {
    (1usize..60).prop_flat_map(|n| {
        (
            prop::collection::vec((1u8..=27, 0u8..3), n),
            prop::collection::vec(prop::option::weighted(0.3, damage()), n),
            any::<u16>(),
            prop::collection::vec(1usize..300, 1..50),
        )
            .prop_map(|(frames, damage, seed_samples, chunk_sizes)| Plan {
                frames,
                damage,
                seed_samples,
                chunk_sizes,
            })
    })
}

fn sample(seed: u16, i: u32) -> RawSample {
    let x = (u32::from(seed))
        .wrapping_mul(2_654_435_761)
        .wrapping_add(i.wrapping_mul(40_503));
    RawSample {
        accel_counts: [
            ((x % 4096) as i16) - 2048,
            (((x >> 12) % 4096) as i16) - 2048,
            (((x >> 3) % 4001) as i16) - 2000,
        ],
        strain_counts: (x >> 7) as i16,
    }
}

fn run_plan(p: &Plan) -> Result<(), TestCaseError> {
    let mut encoders: Vec<Encoder> = (0..3u8)
        .map(|w| {
            Encoder::new(EncoderConfig {
                node_id: 100 + u16::from(w),
                wheel: WheelPosition(w),
                ..EncoderConfig::default()
            })
            .unwrap()
        })
        .collect();
    // Build the clean frames, then the damaged wire image, tracking which frames stay intact:
    // untouched bytes, no garbage in front, and the previous block's delimiter still there.
    let mut originals: Vec<Frame> = Vec::new();
    let mut wire = Vec::new();
    let mut intact = Vec::new();
    let mut prev_delimiter_ok = true;
    let mut counter = 0u32;
    for (k, &(count, wheel)) in p.frames.iter().enumerate() {
        let enc = &mut encoders[usize::from(wheel)];
        let mut out = None;
        for _ in 0..count {
            counter += 1;
            out = enc.push(sample(p.seed_samples, counter)).or(out);
        }
        let wf = match out {
            Some(f) => f,
            None => enc.flush().unwrap(),
        };
        originals.push(*wf.frame());
        let mut bytes = wf.as_bytes().to_vec();
        let mut ok = prev_delimiter_ok;
        match &p.damage[k] {
            None => {}
            Some(Damage::Flip { at, mask }) => {
                let i = at % bytes.len();
                bytes[i] ^= mask;
                ok = false;
            }
            Some(Damage::Garbage(g)) => {
                wire.extend_from_slice(g);
                ok = false;
            }
            Some(Damage::Truncate(n)) => {
                let keep = bytes.len().saturating_sub(*n);
                bytes.truncate(keep);
                ok = false;
            }
            Some(Damage::Repeat) => {
                wire.extend_from_slice(&bytes);
            }
        }
        prev_delimiter_ok = bytes.last() == Some(&0) || bytes.is_empty() && prev_delimiter_ok;
        wire.extend_from_slice(&bytes);
        intact.push(ok);
    }
    // Feed in the planned chunking (cycled).
    let mut dec = Decoder::default();
    let mut delivered: Vec<tire_io::DecodedFrame> = Vec::new();
    let mut at = 0;
    let mut c = 0;
    while at < wire.len() {
        let n = p.chunk_sizes[c % p.chunk_sizes.len()].min(wire.len() - at);
        c += 1;
        delivered.extend(dec.feed(&wire[at..at + n]).flatten());
        prop_assert!(dec.buffered_len() <= MAX_ENCODED_LEN);
        at += n;
    }
    // No corrupt frame accepted: each delivered frame is one of the originals, delivered once.
    let by_key: HashMap<(u8, u16), usize> = originals
        .iter()
        .enumerate()
        .map(|(i, f)| ((f.header.wheel.0, f.header.sequence), i))
        .collect();
    let mut seen = vec![false; originals.len()];
    for d in &delivered {
        let key = (d.frame.header.wheel.0, d.frame.header.sequence);
        let i = *by_key
            .get(&key)
            .ok_or_else(|| TestCaseError::fail("unknown frame"))?;
        prop_assert_eq!(&d.frame, &originals[i], "corrupt frame accepted");
        prop_assert!(!seen[i], "frame delivered twice");
        seen[i] = true;
    }
    // Every intact frame decoded.
    for (i, ok) in intact.iter().enumerate() {
        if *ok {
            prop_assert!(seen[i], "intact frame {} lost", i);
        }
    }
    // Gap accounting: per wheel, the missing samples reported equal the samples of the
    // frames not delivered between the first and last delivered ones.
    for wheel in 0..3u8 {
        let idx: Vec<usize> = (0..originals.len())
            .filter(|&i| originals[i].header.wheel.0 == wheel)
            .collect();
        let Some(first) = idx.iter().position(|&i| seen[i]) else {
            continue;
        };
        let last = idx.iter().rposition(|&i| seen[i]).unwrap();
        let lost: u64 = idx[first..=last]
            .iter()
            .filter(|&&i| !seen[i])
            .map(|&i| originals[i].samples().len() as u64)
            .sum();
        let reported: u64 = delivered
            .iter()
            .filter(|d| d.frame.header.wheel.0 == wheel)
            .map(|d| match d.continuity {
                Continuity::Gap {
                    missing_samples, ..
                } => u64::from(missing_samples),
                _ => 0,
            })
            .sum();
        prop_assert_eq!(lost, reported, "wheel {}", wheel);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn chunked_corrupted_streams_keep_intact_frames_and_reject_the_rest(p in plan()) {
        run_plan(&p)?;
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..4000),
                                   chunk in 1usize..512) {
        let mut dec = Decoder::default();
        for c in bytes.chunks(chunk) {
            for _ in dec.feed(c) {}
            prop_assert!(dec.buffered_len() <= MAX_ENCODED_LEN);
        }
        prop_assert_eq!(dec.stats().bytes, bytes.len() as u64);
    }
}

/// A million bytes from a fixed-seed generator, with delimiters sprinkled at a realistic
/// rate, and frames hidden among them, in odd chunk sizes.
#[test]
fn a_million_random_bytes_do_not_panic() {
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let mut bytes = Vec::with_capacity(1 << 20);
    while bytes.len() < 1_000_000 {
        let r = next();
        bytes.push(if r % 97 == 0 { 0 } else { (r >> 8) as u8 });
    }
    // Hide 50 frames, in sequence order, at sorted random positions, each right after a
    // delimiter so it is recoverable.
    let mut enc = Encoder::new(EncoderConfig::default()).unwrap();
    let mut hidden = Vec::new();
    for i in 0..27 * 50 {
        if let Some(f) = enc.push(sample(7, i)) {
            hidden.push(f);
        }
    }
    let mut positions: Vec<usize> = (0..hidden.len())
        .map(|_| (next() as usize) % bytes.len())
        .collect();
    positions.sort_unstable();
    let mut mixed = Vec::with_capacity(bytes.len() + 50 * 240);
    let mut from = 0;
    for (f, &at) in hidden.iter().zip(&positions) {
        mixed.extend_from_slice(&bytes[from..at]);
        mixed.push(0);
        mixed.extend_from_slice(f.as_bytes());
        from = at;
    }
    mixed.extend_from_slice(&bytes[from..]);
    let inserted = hidden.len();
    let bytes = mixed;
    let mut dec = Decoder::default();
    let mut at = 0;
    let mut ok = 0;
    while at < bytes.len() {
        let n = ((next() % 700) as usize + 1).min(bytes.len() - at);
        ok += dec.feed(&bytes[at..at + n]).filter(Result::is_ok).count();
        at += n;
    }
    assert_eq!(dec.stats().bytes, bytes.len() as u64);
    // Each hidden frame is intact and preceded by a delimiter, so all are found, and no
    // random block passed the CRC (ok would then exceed `inserted`).
    assert_eq!(ok, inserted);
    assert!(dec.stats().resyncs > 5_000);
}
