//! The decoder's outcome and statistics do not depend on how the byte stream is cut:
//! one byte per call, random chunks and the whole stream at once agree, on streams of valid
//! frames mixed with garbage, stray delimiters and overlong blocks.

use proptest::prelude::*;
use tire_io::{Decoder, Encoder, EncoderConfig, RawSample};

fn wire(samples: usize) -> Vec<u8> {
    let mut enc = Encoder::new(EncoderConfig::default()).unwrap();
    let mut out = Vec::new();
    for i in 0..samples {
        let v = (i as i16).wrapping_mul(37);
        if let Some(f) = enc.push(RawSample {
            accel_counts: [v, -v, v / 3],
            strain_counts: v,
        }) {
            out.extend_from_slice(f.as_bytes());
        }
    }
    out
}

/// Every outcome (as its Debug text) and the final statistics.
fn run(bytes: &[u8], cuts: &[usize]) -> (Vec<String>, String) {
    let mut d = Decoder::default();
    let mut out = Vec::new();
    let mut at = 0;
    let mut k = 0;
    while at < bytes.len() {
        let step = cuts.get(k).copied().unwrap_or(bytes.len()).max(1);
        let end = (at + step).min(bytes.len());
        out.extend(d.feed(&bytes[at..end]).map(|r| format!("{r:?}")));
        at = end;
        k += 1;
    }
    (out, format!("{:?}", d.stats()))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn outcomes_and_stats_do_not_depend_on_chunking(
        frames in 1usize..6,
        garbage in prop::collection::vec((0usize..4000, prop::collection::vec(any::<u8>(), 0..40)), 0..6),
        overlong in prop::option::of((0usize..4000, 300usize..2000)),
        cuts in prop::collection::vec(1usize..200, 0..400),
    ) {
        let mut bytes = wire(27 * frames);
        for (pos, g) in &garbage {
            let p = pos % (bytes.len() + 1);
            bytes.splice(p..p, g.iter().copied());
        }
        if let Some((pos, len)) = overlong {
            let p = pos % (bytes.len() + 1);
            bytes.splice(p..p, std::iter::repeat_n(0x55u8, len));
        }
        let whole = run(&bytes, &[]);
        let single = run(&bytes, &[1; 1 << 16]);
        let chunked = run(&bytes, &cuts);
        prop_assert_eq!(&whole, &single);
        prop_assert_eq!(&whole, &chunked);
    }
}
