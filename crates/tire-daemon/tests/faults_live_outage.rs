//! Outages on a live daemon (docs/reliability.md §2): four wheels on pseudo-terminals — one clean, one
//! whose frame stream stops for 1 s and resumes (the node kept sampling, so its counters jump),
//! one whose device disappears for 1.5 s and comes back at the same path (a BLE dongle
//! re-enumerating; the node's counters run on), and one node at half the configured rate.
//! In every case: the outage is counted, nothing VALID is computed across it, the wheel
//! resumes estimates within 1 s, and the clean wheel does not notice.

mod common;
mod faults_support;

use faults_support::{
    Fault, LiveRun, NodeLog, Observed, flag_names, valid_across_gaps, valid_or_only_late,
};
use tire_daemon::payload::{SourceState, flags};

const STREAM_S: f64 = 8.0;

/// The two tests below run one after the other: a daemon started while the other test's ptys
/// exist would inherit their descriptors.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn run() -> (Observed, Vec<NodeLog>, [Fault; 4]) {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let specs = [
        Fault::None,
        Fault::Pause {
            at_s: 3.0,
            for_s: 1.0,
        },
        Fault::Unplug {
            at_s: 3.0,
            for_s: 1.5,
        },
        Fault::WrongRate { hz: 4000 },
    ];
    let (obs, logs, _) =
        LiveRun::start("faults-outage", specs.map(|f| (30.0, f)), 31, STREAM_S).finish();
    (obs, logs, specs)
}

#[test]
fn a_pause_and_an_unplugged_device_are_never_bridged_and_recover_within_1_s() {
    let (obs, logs, specs) = run();
    let s = obs.last_status();
    for i in 0..4usize {
        let w = &s.wheels[i];
        let mine = obs.of(i as u32);
        eprintln!(
            "wheel {i} {:?}: status frames {} gaps {} missing {} (expected {}) passes {} | \
             estimates {} valid {}",
            specs[i],
            w.frames,
            w.gaps,
            w.missing_samples,
            logs[i].expected_missing_samples(),
            w.passes,
            mine.len(),
            mine.iter().filter(|e| e.is_valid()).count()
        );
    }

    // Clean wheel: unaffected, fresh in every status while it streamed.
    let clean = obs.of(0);
    assert!(clean.len() >= 25);
    assert!(
        clean[2..].iter().all(valid_or_only_late),
        "clean wheel flagged"
    );
    assert_eq!((s.wheels[0].gaps, s.wheels[0].missing_samples), (0, 0));

    for i in [1usize, 2] {
        let log = &logs[i];
        let mine = obs.of(i as u32);
        let outage_ns = log.outage_start_ns.expect("outage happened");
        let (lost_from, lost_to) = *log.skipped.first().unwrap();
        let back_ns = log
            .replugged_ns
            .unwrap_or(outage_ns + ((lost_to - lost_from) as f64 / 8000.0 * 1e9) as u64);
        // Counted: the status shows the wheel stale during the outage, within 200 ms.
        let stale_at = obs
            .statuses
            .iter()
            .find(|st| st.monotonic_ns > outage_ns && st.wheels[i].stale != 0)
            .map(|st| st.monotonic_ns)
            .expect("never stale during the outage");
        let stale_ms = (stale_at - outage_ns) as f64 * 1e-6;
        assert!(
            stale_ms < 200.0,
            "wheel {i} stale {stale_ms:.0} ms after the outage"
        );
        // Nothing valid across the outage, and the first estimate after it is flagged.
        let crossing = valid_across_gaps(&mine, log);
        assert!(
            crossing.is_empty(),
            "wheel {i}: VALID across the outage: {crossing:?}"
        );
        let after: Vec<_> = mine.iter().filter(|e| e.monotonic_ns > back_ns).collect();
        assert!(after.len() >= 5, "wheel {i}: no recovery");
        assert!(
            !after[0].is_valid() && (i == 2 || after[0].flags & flags::GAP != 0),
            "wheel {i}: first estimate after the outage: {}",
            flag_names(after[0])
        );
        // Resumed within 1 s of the data coming back.
        let resume_ms = (after[0].monotonic_ns - back_ns) as f64 * 1e-6;
        eprintln!(
            "wheel {i}: stale after {stale_ms:.0} ms, first estimate {resume_ms:.0} ms after data returned"
        );
        assert!(
            resume_ms < 1000.0,
            "wheel {i}: resumed after {resume_ms:.0} ms"
        );
        // Every lost sample counted (across the reconnect: see the test below).
        if i == 1 {
            assert_eq!(
                s.wheels[i].missing_samples,
                log.expected_missing_samples(),
                "wheel {i}: missing samples"
            );
        }
    }
    // The unplugged device shows as disconnected while it is gone.
    assert!(
        obs.statuses
            .iter()
            .any(|st| st.wheels[2].source_state == SourceState::Disconnected as u32),
        "unplug never showed as disconnected"
    );

    // A node at half the configured rate: its samples arrive at half the expected pace, so
    // every estimate is late and must not be VALID.
    let slow = obs.of(3);
    let valid: Vec<_> = slow
        .iter()
        .filter(|e| e.is_valid())
        .map(|e| (e.sequence, flag_names(e)))
        .collect();
    assert!(
        valid.is_empty(),
        "4 kHz node on an 8 kHz daemon: VALID μ {valid:?}"
    );
}

/// The node's counters ran on while its device was gone: the daemon must count the samples
/// lost across the reconnect and flag the first estimate after it GAP. Until e165895 (the
/// fix after this test reported it) `WheelProcessor::set_state(Disconnected)`
/// called `Decoder::reset()`, which forgot the stream: the first frame after the reconnect was
/// `First`, not a `Gap`, so no gap was counted, the estimator was neither told of the gap nor
/// reset, and the sensor-time origin was re-based.
#[test]
fn samples_lost_across_a_reconnect_are_counted_and_flagged() {
    let (obs, logs, _) = run();
    let s = obs.last_status();
    assert_eq!(
        s.wheels[2].missing_samples,
        logs[2].expected_missing_samples()
    );
    assert!(s.wheels[2].gaps >= 1);
    let back = logs[2].replugged_ns.unwrap();
    let after: Vec<_> = obs
        .of(2)
        .into_iter()
        .filter(|e| e.monotonic_ns > back)
        .collect();
    assert!(
        after[0].flags & flags::GAP != 0,
        "{}",
        flag_names(&after[0])
    );
}
