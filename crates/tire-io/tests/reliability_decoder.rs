//! Reliability properties of the frame decoder (docs/reliability.md §1), beside
//! `decoder_props.rs` (chunking + mixed damage): here each fault class alone, with the exact
//! outcome it must have — resynchronisation within one frame after any garbage, one bit flip
//! costs at most the frame it hits and the next, reordered frames are never fed out of order,
//! a stream cut anywhere yields exactly the frames whose delimiter arrived. Bounded case
//! counts keep the suite fast; the cargo-fuzz target `decoder` (fuzz/) runs the same decoder
//! for as long as you like.

use proptest::prelude::*;
use tire_io::protocol::MAX_ENCODED_LEN;
use tire_io::{Continuity, Decoder, Encoder, EncoderConfig, RawSample, WireFrame};

fn frames(n: usize, per_frame: u8, seed: u16) -> Vec<WireFrame> {
    let mut enc = Encoder::new(EncoderConfig {
        node_id: seed,
        samples_per_frame: per_frame,
        ..EncoderConfig::default()
    })
    .unwrap();
    let mut out = Vec::new();
    let mut i = 0u32;
    while out.len() < n {
        let x = u32::from(seed).wrapping_mul(2_654_435_761) ^ i.wrapping_mul(40_503);
        let s = RawSample {
            accel_counts: [
                (x % 4001) as i16 - 2000,
                ((x >> 11) % 4001) as i16 - 2000,
                ((x >> 5) % 4001) as i16 - 2000,
            ],
            strain_counts: (x >> 9) as i16,
        };
        if let Some(f) = enc.push(s) {
            out.push(f);
        }
        i += 1;
    }
    out
}

/// Feeds `bytes` in chunks of `chunk`; returns the delivered frames' sequence numbers.
fn decode(dec: &mut Decoder, bytes: &[u8], chunk: usize) -> Vec<u16> {
    let mut seq = Vec::new();
    for c in bytes.chunks(chunk.max(1)) {
        seq.extend(dec.feed(c).flatten().map(|d| d.frame.header.sequence));
        assert!(dec.buffered_len() <= MAX_ENCODED_LEN);
    }
    seq
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Any garbage at all (zeros included, longer than a frame or not) followed by clean
    /// frames: every frame after the first is decoded, the first only if the garbage ended in
    /// a delimiter, and no garbage block is taken for a frame.
    #[test]
    fn resync_within_one_frame_after_any_garbage(
        garbage in prop::collection::vec(any::<u8>(), 0..3000),
        n in 2usize..12,
        per_frame in 1u8..=27,
        chunk in 1usize..600,
    ) {
        let fs = frames(n, per_frame, 7);
        let mut wire = garbage.clone();
        for f in &fs {
            wire.extend_from_slice(f.as_bytes());
        }
        let mut dec = Decoder::default();
        let got = decode(&mut dec, &wire, chunk);
        let first_survives = garbage.is_empty() || garbage.last() == Some(&0);
        let expected: Vec<u16> = (if first_survives { 0 } else { 1 }..n as u16).collect();
        prop_assert_eq!(got, expected);
        prop_assert_eq!(dec.stats().bytes, wire.len() as u64);
    }

    /// One bit flipped anywhere in a stream: never a corrupted frame accepted; the frame hit
    /// is lost, and the next one too only when the flip hit the delimiter between them.
    #[test]
    fn one_bit_flip_costs_at_most_two_frames(
        n in 3usize..10,
        at in any::<prop::sample::Index>(),
        bit in 0u8..8,
    ) {
        let fs = frames(n, 27, 9);
        let mut wire = Vec::new();
        let mut owner = Vec::new();
        for (k, f) in fs.iter().enumerate() {
            wire.extend_from_slice(f.as_bytes());
            owner.extend(std::iter::repeat_n(k, f.as_bytes().len()));
        }
        let i = at.index(wire.len());
        let hit_delimiter = wire[i] == 0;
        wire[i] ^= 1 << bit;
        let mut dec = Decoder::default();
        let got = decode(&mut dec, &wire, 64);
        let k = owner[i] as u16;
        let lost: Vec<u16> = (0..n as u16).filter(|s| !got.contains(s)).collect();
        prop_assert!(lost.contains(&k), "the damaged frame {} was accepted", k);
        if hit_delimiter && (k as usize) + 1 < n {
            prop_assert_eq!(lost, vec![k, k + 1]);
        } else {
            prop_assert_eq!(lost, vec![k]);
        }
    }

    /// Frames in any order: each is delivered at most once, what is delivered is in
    /// increasing sample order (the chain is never fed time backwards), late frames are
    /// counted, and delivered + reported-missing samples cover the span exactly.
    #[test]
    fn reordered_frames_are_never_fed_out_of_order(
        order in Just((0..16usize).collect::<Vec<_>>()).prop_shuffle(),
    ) {
        let fs = frames(16, 10, 3);
        let mut dec = Decoder::default();
        let mut delivered = Vec::new();
        let mut missing = 0u64;
        for &k in &order {
            for d in dec.feed(fs[k].as_bytes()).flatten() {
                if let Continuity::Gap { missing_samples, .. } = d.continuity {
                    missing += u64::from(missing_samples);
                }
                delivered.push(d.frame.header);
            }
        }
        for pair in delivered.windows(2) {
            prop_assert!(pair[1].first_sample > pair[0].first_sample, "fed out of order");
        }
        let s = dec.stats();
        prop_assert_eq!(s.frames as usize + s.reordered as usize, 16);
        let first = u64::from(delivered[0].first_sample);
        let last = delivered.last().unwrap();
        let span = u64::from(last.first_sample) + u64::from(last.sample_count) - first;
        let fed: u64 = delivered.iter().map(|h| u64::from(h.sample_count)).sum();
        prop_assert_eq!(fed + missing, span);
    }

    /// A stream cut at any byte: exactly the frames whose delimiter arrived come out, and the
    /// rest stays buffered (bounded), ready for the continuation.
    #[test]
    fn a_truncated_stream_yields_exactly_the_completed_frames(
        n in 1usize..8,
        cut in any::<prop::sample::Index>(),
    ) {
        let fs = frames(n, 27, 5);
        let mut wire = Vec::new();
        let mut ends = Vec::new();
        for f in &fs {
            wire.extend_from_slice(f.as_bytes());
            ends.push(wire.len());
        }
        let cut = cut.index(wire.len() + 1);
        let mut dec = Decoder::default();
        let got = decode(&mut dec, &wire[..cut], 100);
        let complete = ends.iter().filter(|&&e| e <= cut).count();
        prop_assert_eq!(got.len(), complete);
        // The rest of the stream completes the cut frame: nothing lost, nothing doubled.
        let rest = decode(&mut dec, &wire[cut..], 100);
        prop_assert_eq!(got.len() + rest.len(), n);
    }
}
