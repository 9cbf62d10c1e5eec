//! The sans-io frame decoder on arbitrary bytes in arbitrary chunking: never a panic, memory
//! bounded by one frame buffer, every byte counted, every delivered frame well-formed.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tire_io::protocol::{MAX_ENCODED_LEN, MAX_SAMPLES_PER_FRAME};
use tire_io::{Continuity, Decoder};

fuzz_target!(|data: &[u8]| {
    // The first byte chooses the chunk size, so chunk boundaries are fuzzed too.
    let Some((&c, bytes)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(c).max(1);
    let mut decoder = Decoder::default();
    let mut last_sample = None;
    for part in bytes.chunks(chunk) {
        for item in decoder.feed(part) {
            let Ok(d) = item else { continue };
            let n = d.frame.samples().len();
            assert!((1..=MAX_SAMPLES_PER_FRAME).contains(&n));
            // Within one stream, time never runs backwards except at a restart.
            let h = d.frame.header;
            if let (Some((id, next)), Continuity::InOrder | Continuity::Gap { .. }) =
                (last_sample, d.continuity)
            {
                if id == (h.node_id, h.wheel) {
                    assert!(h.first_sample.wrapping_sub(next) < u32::MAX / 2);
                }
            }
            last_sample = Some(((h.node_id, h.wheel), h.first_sample.wrapping_add(n as u32)));
        }
        assert!(decoder.buffered_len() <= MAX_ENCODED_LEN);
    }
    assert_eq!(decoder.stats().bytes, bytes.len() as u64);
});
