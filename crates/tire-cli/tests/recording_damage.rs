//! Damaged recordings never abort, never panic and never cost more memory than a small multiple
//! of the file: real recordings from `tire sim --out` (simulated data), truncated, with bytes
//! flipped, garbage inserted and length fields forged, read back through `tire_io::record::
//! Replay` (the reader every tool goes through) under a global allocator that tracks the peak
//! of live heap bytes.
//!
//! Runs without the libtest harness (`harness = false`): the harness's threads allocate too, and
//! a global peak cannot tell theirs from the reader's.
#![allow(unsafe_code)] // the counting global allocator below; nothing else

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use tire_io::record::{
    Compression, RecorderBuilder, Replay, ReplayError, ReplayItem, Replayed, read_metadata,
};

/// Live heap bytes and their peak, for the whole process.
struct PeakAlloc;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(bytes: usize) {
    let now = LIVE.fetch_add(bytes, Ordering::Relaxed) + bytes;
    PEAK.fetch_max(now, Ordering::Relaxed);
}

// SAFETY: every call is forwarded unchanged to the system allocator; only counters are added.
unsafe impl GlobalAlloc for PeakAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
            grew(new_size);
        }
        p
    }
}

#[global_allocator]
static GLOBAL: PeakAlloc = PeakAlloc;

/// Peak heap growth allowed while reading a file of `len` bytes: the reader's buffers hold at
/// most a record's worth of file plus one decompressed record, each at most the file; the
/// constant covers the 8 KiB file buffer, the decoder tables, channels and the error.
fn memory_bound(len: usize) -> usize {
    2 * len + 128 * 1024
}

/// What one read of a (damaged) file gave.
struct Outcome {
    items: Vec<Replayed>,
    fatal: Option<String>,
    peak_growth: usize,
}

/// Replays `bytes` from a file, as every tool does: once keeping nothing, measuring the peak
/// heap growth of the reader alone, then again keeping the messages.
fn replay_file(path: &Path, bytes: &[u8]) -> Result<Outcome, TestCaseError> {
    std::fs::write(path, bytes).unwrap();
    let base = LIVE.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    read_all(path, |_| {})?;
    // The metadata reader goes through the same bounded loop.
    let _ = read_metadata(path);
    let peak_growth = PEAK.load(Ordering::Relaxed).saturating_sub(base);
    prop_assert!(
        peak_growth <= memory_bound(bytes.len()),
        "peak heap growth {peak_growth} bytes for a {}-byte file",
        bytes.len()
    );
    let mut items = Vec::new();
    let fatal = read_all(path, |m| items.push(m))?;
    if let Some(msg) = &fatal {
        prop_assert!(msg.contains(&path.display().to_string()), "{msg}");
    }
    Ok(Outcome {
        items,
        fatal,
        peak_growth,
    })
}

/// Every message to `keep`; the fatal error's text, if any.
fn read_all(path: &Path, mut keep: impl FnMut(Replayed)) -> Result<Option<String>, TestCaseError> {
    let mut replay = match Replay::open(path) {
        Err(e) => return Ok(Some(e.to_string())),
        Ok(r) => r,
    };
    let mut fatal = None;
    for item in replay.by_ref() {
        match item {
            Ok(m) => keep(m),
            Err(e) if e.is_fatal() => {
                prop_assert!(matches!(e, ReplayError::Damaged { .. }), "{e:?}");
                fatal = Some(e.to_string());
                break;
            }
            // One bad message: counted by callers, the replay goes on.
            Err(_) => {}
        }
    }
    // Nothing follows the damage.
    prop_assert!(replay.next().is_none());
    Ok(fatal)
}

/// Top-level records after the magic: (offset of the opcode, opcode, body length field).
fn records(bytes: &[u8]) -> Vec<(usize, u8, u64)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap());
        out.push((at, bytes[at], len));
        match usize::try_from(len)
            .ok()
            .and_then(|l| (at + 9).checked_add(l))
        {
            Some(next) if next <= bytes.len() => at = next,
            _ => break,
        }
    }
    out
}

fn sim_recording(dir: &Path, name: &str, args: &[&str]) -> PathBuf {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let path = dir.join(name);
    let status = Command::new(env!("CARGO_BIN_EXE_tire"))
        .arg("sim")
        .args(args)
        .arg("--out")
        .arg(&path)
        .arg("--model")
        .arg(repo.join("models/default.json"))
        .status()
        .unwrap();
    assert!(status.success());
    path
}

/// A damage done to a clean recording.
#[derive(Debug, Clone)]
enum Mutation {
    Truncate(usize),
    Flip(Vec<(usize, u8)>),
    Insert(usize, Vec<u8>),
    /// Overwrite the 8-byte length of the n-th top-level record.
    ForgeRecordLength(usize, u64),
    /// Overwrite 4 bytes inside the n-th top-level record's body (string, map and data
    /// lengths of the uncompressed schema, channel and metadata records).
    ForgeInner(usize, usize, u32),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let huge = prop_oneof![
        Just(u64::MAX),
        Just(1u64 << 63),
        Just(0x7878_7878_7878_7878),
        any::<u64>(),
        0u64..200_000,
    ];
    let huge32 = prop_oneof![Just(u32::MAX), Just(1u32 << 31), any::<u32>(), 0u32..5_000];
    prop_oneof![
        any::<prop::sample::Index>().prop_map(|i| Mutation::Truncate(i.index(usize::MAX))),
        prop::collection::vec((any::<usize>(), 1u8..=255), 1..40).prop_map(Mutation::Flip),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..300))
            .prop_map(|(at, g)| Mutation::Insert(at, g)),
        (any::<usize>(), huge).prop_map(|(n, v)| Mutation::ForgeRecordLength(n, v)),
        (any::<usize>(), any::<usize>(), huge32)
            .prop_map(|(n, at, v)| Mutation::ForgeInner(n, at, v)),
    ]
}

fn apply(clean: &[u8], d: &Mutation) -> Vec<u8> {
    let mut b = clean.to_vec();
    match d {
        Mutation::Truncate(i) => b.truncate(i % (clean.len() + 1)),
        Mutation::Flip(flips) => {
            for &(at, x) in flips {
                let at = at % b.len();
                b[at] ^= x;
            }
        }
        Mutation::Insert(at, garbage) => {
            let at = at % (b.len() + 1);
            b.splice(at..at, garbage.iter().copied());
        }
        Mutation::ForgeRecordLength(n, v) => {
            let recs = records(clean);
            let (at, _, _) = recs[n % recs.len()];
            b[at + 1..at + 9].copy_from_slice(&v.to_le_bytes());
        }
        Mutation::ForgeInner(n, at, v) => {
            let recs = records(clean);
            let (start, _, len) = recs[n % recs.len()];
            if len >= 4 {
                let at = start + 9 + at % (len as usize - 3);
                b[at..at + 4].copy_from_slice(&v.to_le_bytes());
            }
        }
    }
    b
}

fn main() {
    let dir = tempfile::tempdir().unwrap();
    let clean_path = sim_recording(
        dir.path(),
        "run.mcap",
        &["--wheels", "2", "--duration-s", "2"],
    );
    let clean = std::fs::read(&clean_path).unwrap();
    let damaged_path = dir.path().join("damaged.mcap");

    let reference = replay_file(&damaged_path, &clean).unwrap();
    assert!(reference.fatal.is_none(), "{:?}", reference.fatal);
    assert!(reference.items.len() > 500, "{}", reference.items.len());
    println!(
        "clean {} bytes: {} messages, peak heap growth {} bytes",
        clean.len(),
        reference.items.len(),
        reference.peak_growth
    );

    let mut passed = 0;
    passed += the_magic_followed_by_garbage_is_an_error_naming_the_file(&damaged_path, &clean);
    passed += run(
        "a_truncated_recording_yields_an_intact_prefix_then_one_error",
        &damaged_path,
        &clean,
        &reference.items,
        any::<prop::sample::Index>().prop_map(|i| Mutation::Truncate(i.index(usize::MAX))),
    );
    passed += run(
        "any_damage_is_read_in_bounded_memory_without_a_panic",
        &damaged_path,
        &clean,
        &reference.items,
        mutation(),
    );
    // The same messages in uncompressed chunks: the reader's other chunk path, where a forged
    // chunk size reaches the records directly.
    let plain_path = dir.path().join("plain.mcap");
    rewrite_uncompressed(&reference.items, &plain_path);
    let plain = std::fs::read(&plain_path).unwrap();
    passed += run(
        "any_damage_to_uncompressed_chunks_is_read_in_bounded_memory_without_a_panic",
        &damaged_path,
        &plain,
        &[],
        mutation(),
    );
    println!("{passed} passed, 0 failed");
}

/// The reproduction of the abort: `\x89MCAP0\r\n` then bytes that read as a record length of
/// 8.7e18.
fn the_magic_followed_by_garbage_is_an_error_naming_the_file(path: &Path, clean: &[u8]) -> usize {
    for garbage in [b"x".repeat(1000), vec![0xff; 17], vec![0; 3], Vec::new()] {
        let mut bytes = clean[..8].to_vec();
        bytes.extend_from_slice(&garbage);
        let out = replay_file(path, &bytes).unwrap();
        assert!(out.items.is_empty());
        let msg = out.fatal.expect("an error");
        assert!(msg.contains("unreadable from byte"), "{msg}");
        println!("magic + {} bytes: {msg}", garbage.len());
    }
    1
}

fn rewrite_uncompressed(items: &[Replayed], path: &Path) {
    let mut rec = RecorderBuilder::new()
        .compression(Compression::None)
        .chunk_size_bytes(64 * 1024)
        .create(path)
        .unwrap();
    for m in items {
        match &m.item {
            ReplayItem::Frame(f) => rec.write_frame(m.log_time_ns, f).unwrap(),
            ReplayItem::Features(r) => rec.write_features(m.log_time_ns, r).unwrap(),
            ReplayItem::Estimate(r) => rec.write_estimate(m.log_time_ns, r).unwrap(),
        }
    }
    rec.finish().unwrap();
}

fn run(
    name: &str,
    path: &Path,
    clean: &[u8],
    reference: &[Replayed],
    strategy: impl Strategy<Value = Mutation>,
) -> usize {
    let mut runner = TestRunner::new(Config {
        cases: 200,
        failure_persistence: None,
        ..Config::default()
    });
    // (peak growth - 2 x file size, file size) of the case closest to the bound.
    let worst = std::cell::Cell::new((i64::MIN, 0usize));
    let result = runner.run(&strategy, |d| {
        let bytes = apply(clean, &d);
        let out = replay_file(path, &bytes)?;
        let excess = out.peak_growth as i64 - 2 * bytes.len() as i64;
        if excess > worst.get().0 {
            worst.set((excess, bytes.len()));
        }
        if let (Mutation::Truncate(_), false) = (&d, reference.is_empty()) {
            // What was read before the cut is exactly the clean recording's beginning.
            prop_assert!(out.items.len() <= reference.len());
            prop_assert_eq!(&out.items[..], &reference[..out.items.len()]);
            if bytes.len() < clean.len() {
                prop_assert!(out.fatal.is_some());
            }
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{name}: {e}");
    }
    let (excess, len) = worst.get();
    println!(
        "{name}: 200 cases; closest to the bound: peak heap growth 2 x {len} {excess:+} bytes \
         (bound 2 x file + 131072)"
    );
    1
}
