//! Implausible signals on a live daemon (docs/reliability.md §2): four wheels on pseudo-terminals — one
//! clean, one node that runs at the wrong sample rate (16 kHz, and says so in every header,
//! against the configured 8 kHz), one whose accelerometer saturates (100 km/h: v²/r ≈ 262 g
//! is beyond the ADXL372's ±200 g), one whose sensor sticks at a constant output for 2 s.
//!
//! The first test asserts what held from the start; the second what the daemon gained with
//! status v2 (reliability bugs 2 and 3, docs/reliability.md): the wrong-rate node rejected and
//! counted, the stuck sensor flagged `implausible` in the status.

mod common;
mod faults_support;

use faults_support::{Fault, LiveRun, NodeLog, Observed, flag_names, valid_or_only_late};
use tire_daemon::payload::flags;

const STREAM_S: f64 = 8.0;
const STUCK_FROM_S: f64 = 3.0;
const STUCK_FOR_S: f64 = 2.0;

struct Run {
    obs: Observed,
    logs: Vec<NodeLog>,
    /// Host time (daemon clock) when the nodes were released.
    released_ns: u64,
}

fn run() -> Run {
    let specs = [
        (30.0, Fault::None),
        (30.0, Fault::WrongRate { hz: 16_000 }),
        (100.0, Fault::None),
        (
            30.0,
            Fault::Stuck {
                from_s: STUCK_FROM_S,
                for_s: STUCK_FOR_S,
            },
        ),
    ];
    let (obs, logs, released_ns) = LiveRun::start("faults-signal", specs, 21, STREAM_S).finish();
    for i in 0..4u32 {
        let mine = obs.of(i);
        eprintln!(
            "wheel {i}: {} estimates, {} valid; flags of the first five: {:?}",
            mine.len(),
            mine.iter().filter(|e| e.is_valid()).count(),
            mine.iter().take(5).map(flag_names).collect::<Vec<_>>()
        );
    }
    Run {
        obs,
        logs,
        released_ns,
    }
}

#[test]
fn saturation_and_a_stuck_sensor_never_yield_a_valid_mu_and_other_wheels_carry_on() {
    let Run { obs, logs, .. } = run();
    let s = obs.last_status();

    // Clean wheel: unaffected.
    let clean = obs.of(0);
    assert!(clean.len() >= 25, "clean wheel: {} estimates", clean.len());
    assert!(
        clean[2..].iter().all(valid_or_only_late),
        "clean wheel flagged"
    );
    assert_eq!((s.wheels[0].crc_errors, s.wheels[0].gaps), (0, 0));

    // Saturated accelerometer: every estimate says SATURATED and none is VALID.
    let sat = obs.of(2);
    assert!(
        !sat.is_empty(),
        "saturated wheel produced no estimate at all"
    );
    for e in &sat {
        assert!(
            e.flags & flags::SATURATED != 0 && !e.is_valid(),
            "saturated wheel estimate {}: {}",
            e.sequence,
            flag_names(e)
        );
    }

    // Stuck sensor: no estimate describes the stuck stretch, the first one after it is not
    // VALID (its period spans the stuck time), and estimates resume.
    let stuck = obs.of(3);
    let (a, b) = logs[3].stuck.expect("stuck range logged");
    let (a_s, b_s) = (a as f64 / 8000.0, b as f64 / 8000.0);
    let inside: Vec<_> = stuck
        .iter()
        .filter(|e| e.sensor_time_s() > a_s + 0.05 && e.sensor_time_s() < b_s)
        .map(|e| (e.sequence, e.sensor_time_s()))
        .collect();
    assert!(
        inside.is_empty(),
        "estimates from a constant signal: {inside:?}"
    );
    let after: Vec<_> = stuck.iter().filter(|e| e.sensor_time_s() >= b_s).collect();
    assert!(
        after.len() >= 5,
        "estimates should resume after the sensor recovers"
    );
    assert!(
        !after[0].is_valid(),
        "first estimate after the stuck stretch is VALID: {}",
        flag_names(after[0])
    );
    assert!(
        after[2..].iter().all(|e| valid_or_only_late(e)),
        "stuck wheel did not recover"
    );
    // Data kept flowing, so the link counters stay clean.
    assert_eq!((s.wheels[3].crc_errors, s.wheels[3].gaps), (0, 0));
}

/// What a controller needs (docs/reliability.md, bugs 2 and 3): a node at another sample
/// rate than configured must not yield VALID μ (its speed and timing are off by the rate
/// ratio) and must be counted; a stuck sensor must be flagged in the status while it is stuck
/// (before status v2 only `last_estimate_age_ns` grew).
#[test]
fn a_wrong_rate_node_is_rejected_and_a_stuck_sensor_is_flagged_in_status() {
    let Run {
        obs,
        logs,
        released_ns,
    } = run();
    let wrong = obs.of(1);
    let valid: Vec<_> = wrong
        .iter()
        .filter(|e| e.is_valid())
        .map(|e| (e.sequence, e.mu, e.speed_mps))
        .collect();
    assert!(
        valid.is_empty(),
        "16 kHz node on an 8 kHz daemon: VALID μ published {valid:?}"
    );
    let last = obs.last_status();
    assert!(
        last.wheels[1].rejected_frames > 0,
        "16 kHz frames not counted as rejected: {:?}",
        last.wheels[1]
    );
    assert_eq!(
        last.wheels[1].rejected_frames, last.wheels[1].frames,
        "every 16 kHz frame is rejected"
    );
    // Bytes flowed on the stuck wheel: its link counters and the rejection count stay clean.
    assert_eq!(last.wheels[3].rejected_frames, 0);

    let (a, b) = logs[3].stuck.unwrap();
    let from_ns = released_ns + ((a as f64 / 8000.0 + 1.0) * 1e9) as u64;
    let to_ns = released_ns + ((b as f64 / 8000.0) * 1e9) as u64;
    let during: Vec<_> = obs
        .statuses
        .iter()
        .filter(|s| s.monotonic_ns > from_ns && s.monotonic_ns < to_ns)
        .collect();
    assert!(!during.is_empty());
    assert!(
        during.iter().all(|s| s.wheels[3].implausible != 0),
        "a sensor stuck for over a second is still reported trustworthy: {:?}",
        during
            .iter()
            .map(|s| (s.monotonic_ns, s.wheels[3].implausible))
            .collect::<Vec<_>>()
    );
    // The clean wheel is never flagged, and the stuck one clears once passes resume.
    assert!(obs.statuses.iter().all(|s| s.wheels[0].implausible == 0));
    assert_eq!(
        last.wheels[3].implausible, 0,
        "not cleared after the sensor recovered"
    );
}
