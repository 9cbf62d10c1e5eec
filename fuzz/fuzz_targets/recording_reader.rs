//! The recording reader (`tire_io::record::Replay`, which every tool reads MCAP through) on
//! arbitrary bytes: never a panic or abort, one fatal error at most and nothing after it, every
//! yielded frame well-formed. Run with `-malloc_limit_mb` so an allocation sized by a forged
//! length field fails the run (docs/reliability.md, "Fuzzing by hand").
#![no_main]

use std::io::Cursor;

use libfuzzer_sys::fuzz_target;
use tire_io::MAX_SAMPLES_PER_FRAME;
use tire_io::record::{Replay, ReplayItem};

fuzz_target!(|data: &[u8]| {
    let mut replay = Replay::from_reader(Cursor::new(data), data.len() as u64);
    for item in replay.by_ref() {
        match item {
            Ok(m) => {
                if let ReplayItem::Frame(f) = m.item {
                    let n = f.samples().len();
                    assert!((1..=MAX_SAMPLES_PER_FRAME).contains(&n));
                }
            }
            Err(e) if e.is_fatal() => break,
            Err(_) => {}
        }
    }
    assert!(replay.next().is_none(), "a message after a fatal error");
});
