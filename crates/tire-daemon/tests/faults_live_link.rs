//! Link faults on a live daemon (docs/reliability.md §2): four wheels on pseudo-terminals, one clean and
//! three whose byte streams are damaged on purpose — random byte corruption at 1e-3 per byte,
//! dropped bytes, bursts of garbage. The nodes log exactly which frames cannot arrive, so the
//! daemon's counters are checked for equality, not plausibility.
//!
//! One test per binary: ptys created while another test spawns a daemon would leak into it.

mod common;
mod faults_support;

use faults_support::{Fate, Fault, LiveRun, flag_names, valid_across_gaps, valid_or_only_late};
use tire_daemon::payload::flags;

/// Seconds of streaming per wheel (30 km/h: about 33 revolutions).
const STREAM_S: f64 = 8.0;

#[test]
fn corrupted_dropped_and_garbage_bytes_are_counted_and_no_estimate_crosses_a_gap() {
    let specs = [
        (30.0, Fault::None),
        (30.0, Fault::Corrupt { per_byte: 1e-3 }),
        (30.0, Fault::DropBytes { per_byte: 2e-5 }),
        (
            30.0,
            Fault::GarbageBursts {
                every_frames: 150,
                max_len: 400,
            },
        ),
    ];
    let (obs, logs, _) = LiveRun::start("faults-link", specs, 11, STREAM_S).finish();
    let s = obs.last_status();

    for (i, log) in logs.iter().enumerate() {
        let w = &s.wheels[i];
        let mine = obs.of(i as u32);
        let intact = log.frames.iter().filter(|f| f.fate == Fate::Intact).count() as u64;
        eprintln!(
            "wheel {i} {:?}: frames sent {} intact {intact} lost {} damaged bytes {} | status \
             frames {} crc {} gaps {} missing {} (expected {}) passes {} | estimates {} valid {}",
            specs[i],
            log.frames.len(),
            log.lost_frames(),
            log.damaged_bytes,
            w.frames,
            w.crc_errors,
            w.gaps,
            w.missing_samples,
            log.expected_missing_samples(),
            w.passes,
            mine.len(),
            mine.iter().filter(|e| e.is_valid()).count()
        );
        // Every intact frame decoded, no damaged one accepted.
        assert_eq!(
            w.frames, intact,
            "wheel {i}: decoded frames vs intact frames sent"
        );
        // Every lost sample counted.
        assert_eq!(
            w.missing_samples,
            log.expected_missing_samples(),
            "wheel {i}: missing samples"
        );
        // Nothing valid computed across a gap.
        let crossing = valid_across_gaps(&mine, log);
        assert!(
            crossing.is_empty(),
            "wheel {i}: VALID estimates across a gap: {crossing:?}"
        );
        // Every pass reached the subscriber, in sequence.
        assert_eq!(
            w.passes,
            mine.len() as u64,
            "wheel {i}: passes vs estimates received"
        );
        for (k, e) in mine.iter().enumerate() {
            assert_eq!(e.sequence, k as u64, "wheel {i}: sequence");
        }
        assert_eq!(w.stale, 1, "wheel {i}: silent after the run, so stale");
    }

    // The clean wheel is unaffected by its neighbours: no error, μ of cement, all valid
    // after the first revolutions (the first has no period).
    let clean = obs.of(0);
    let w0 = &s.wheels[0];
    assert_eq!((w0.crc_errors, w0.gaps, w0.missing_samples), (0, 0, 0));
    assert!(clean.len() >= 25, "clean wheel: {} estimates", clean.len());
    let invalid: Vec<_> = clean[2..]
        .iter()
        .filter(|e| !valid_or_only_late(e))
        .map(|e| (e.sequence, flag_names(e)))
        .collect();
    assert!(invalid.is_empty(), "clean wheel flagged: {invalid:?}");
    let mut mu: Vec<f32> = clean[2..].iter().map(|e| e.mu).collect();
    mu.sort_by(f32::total_cmp);
    let median = mu[mu.len() / 2];
    assert!(
        (0.6..=0.9).contains(&median),
        "clean wheel median μ {median}"
    );

    // Corruption at 1e-3 per byte loses about one frame in five (238-byte frames): every
    // revolution is cut, so the chain withholds every estimate — nothing is published rather
    // than something wrong. CRC failures are counted.
    assert!(s.wheels[1].crc_errors > 100);
    assert!(obs.of(1).iter().all(|e| !e.is_valid()));
    assert!(s.wheels[1].gaps > 0 && s.wheels[2].gaps > 0 && s.wheels[3].gaps > 0);
    for i in 2..4 {
        let gap_flagged = obs
            .of(i)
            .iter()
            .filter(|e| e.flags & flags::GAP != 0)
            .count();
        assert!(gap_flagged > 0, "wheel {i}: no estimate carries GAP");
    }
    // Garbage: resynchronised within one frame — each burst costs at most the frame after it.
    assert!(logs[3].garbage_bursts >= 10);
    assert!(
        logs[3].lost_frames() as u64 <= logs[3].garbage_bursts,
        "{} frames lost to {} bursts",
        logs[3].lost_frames(),
        logs[3].garbage_bursts
    );
    // Rarer faults (a dropped byte per 50 kB, a burst per 0.5 s) leave whole revolutions
    // between them: valid estimates keep coming there.
    for i in 2..4 {
        let valid = obs.of(i).iter().filter(|e| e.is_valid()).count();
        assert!(valid >= 5, "wheel {i}: only {valid} valid estimates");
    }
}
