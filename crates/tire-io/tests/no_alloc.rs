//! The per-sample path (encoder push, decoder feed) allocates nothing: counted with a global
//! counting allocator.

use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};
use std::alloc::System;
use tire_io::{Decoder, Encoder, EncoderConfig, RawSample};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

// Runs without the libtest harness (`harness = false`): the harness's own threads allocate
// now and then (output capture, timers), which a global counter cannot tell from ours.
fn main() {
    encoding_and_decoding_do_not_allocate();
    println!("1 passed, 0 failed");
}

fn encoding_and_decoding_do_not_allocate() {
    let mut enc = Encoder::new(EncoderConfig::default()).unwrap();
    let mut dec = Decoder::default();
    let mut garbage = [0x5Au8; 300];
    garbage[299] = 0;
    let region = Region::new(GLOBAL);
    let mut frames = 0u64;
    for i in 0..80_000u32 {
        let s = RawSample::from_si([0.0, 1.0, 250.0 + (i % 50) as f32], (i % 400) as f32);
        if let Some(wire) = enc.push(s) {
            let bytes = wire.as_bytes();
            let (a, b) = bytes.split_at(bytes.len() / 3);
            for item in dec.feed(a).chain(std::iter::empty()) {
                assert!(item.is_ok());
            }
            frames += dec.feed(b).filter(Result::is_ok).count() as u64;
            if i % 10_000 == 0 {
                let _ = dec.feed(&garbage).count();
            }
        }
    }
    let change = region.change();
    assert_eq!(frames, 80_000 / 27);
    assert_eq!(change.allocations, 0, "{change:?}");
    assert_eq!(change.reallocations, 0, "{change:?}");
}
