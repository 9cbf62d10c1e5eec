//! The fault campaign: a live daemon on four pseudo-terminals, each fed by a simulated node
//! that injects a random mix of every link fault (corrupt and dropped bytes, garbage, lost
//! frames, outages, duplicates, reordered frames, stalls delivered late) and every source flag
//! of docs/protocol.md §2, at random frames, over several seeds. Every estimate is judged
//! against the node's own log: **no VALID estimate rests on a lost, flagged, late or
//! duplicated sample, nor on an implausible period**. The number of VALID estimates judged is
//! printed and must be large, so the invariant cannot hold vacuously.
//!
//! Short in CI (3 runs of 6 s); `TIRE_FAULT_CAMPAIGN_RUNS=N` runs N seeds (the figures in
//! docs/reliability.md come from `TIRE_FAULT_CAMPAIGN_RUNS=12`). Simulated data (tire-sim).
//!
//! One test per binary: ptys created while another test spawns a daemon would leak into it.

mod common;
mod faults_support;

use faults_support::{Fault, Injected, LiveRun, NodeLog, flag_names};
use tire_daemon::payload::EstimatePayload;

/// Seconds of streaming per run.
const STREAM_S: f64 = 6.0;
/// A VALID estimate published later than this after its pass window ended (on the node's
/// schedule) rests on samples that arrived late: the stale timeout (100 ms) plus room for
/// the completion delay of a pass and the test's own clocks.
const LATE_LIMIT_S: f64 = 0.15;

/// Why a VALID estimate `e` should not have been VALID; `prev` is the wheel's estimate before
/// it (a VALID estimate times V from the period that starts at that pass's entry).
fn violation(
    e: &EstimatePayload,
    prev: Option<&EstimatePayload>,
    log: &NodeLog,
    released_ns: u64,
    v_ref: f64,
) -> Option<String> {
    let fs = log.rate_hz;
    let duration =
        |e: &EstimatePayload| f64::from(e.contact_length_m) / f64::from(e.speed_mps).max(0.1);
    let entry = e.sensor_time_s();
    let v = f64::from(e.speed_mps).max(0.1);
    let patch = duration(e);
    let Some(prev) = prev else {
        return Some("VALID without a previous pass to time its period from".into());
    };
    // What the estimate rests on: from the previous pass's window start (its period starts
    // at that entry) to the end of its own window; a window is the patch plus one patch
    // length either side (`W / V` is the patch duration, and the chain's window ends 2
    // samples after `exit + duration`). 3 samples of margin at either end.
    let (a_s, b_s) = (
        prev.sensor_time_s() - duration(prev) - 3.0 / fs,
        entry + 2.0 * patch + 3.0 / fs,
    );
    let (a, b) = ((a_s.max(0.0) * fs) as u64, (b_s * fs) as u64);
    let touches = |ranges: &[(u64, u64)]| ranges.iter().find(|&&(x, y)| x < b && y > a).copied();
    if let Some((x, y)) = touches(&log.lost_ranges()) {
        return Some(format!("rests on lost samples {x}..{y}"));
    }
    if let Some((x, y)) = touches(&log.flagged) {
        return Some(format!(
            "rests on flagged samples {x}..{y} (window {a}..{b}, patch {:.2} ms)",
            patch * 1e3
        ));
    }
    // A missed or spurious pass shows as V off by ×2 / ×½ from the node's constant speed.
    if (v / v_ref - 1.0).abs() > 0.15 {
        return Some(format!(
            "V {v:.2} m/s against {v_ref:.2}: implausible period"
        ));
    }
    let published_s = e.monotonic_ns.saturating_sub(released_ns) as f64 * 1e-9;
    if published_s - b_s > LATE_LIMIT_S {
        return Some(format!(
            "published {:.3} s after its window ended: late samples",
            published_s - b_s
        ));
    }
    None
}

/// A small deterministic generator for the campaign's choices.
fn mix(seed: u64, k: u64) -> f64 {
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ k.wrapping_mul(0xD1B5_4A32_D192_ED03);
    x ^= x >> 31;
    x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x ^= x >> 29;
    (x >> 11) as f64 / (1u64 << 53) as f64
}

#[derive(Default)]
struct Totals {
    runs: u64,
    estimates: u64,
    valid: u64,
    violations: u64,
    injected: Injected,
}

#[test]
fn no_valid_estimate_rests_on_a_lost_flagged_late_or_implausible_sample() {
    let runs: u64 = std::env::var("TIRE_FAULT_CAMPAIGN_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let mut t = Totals::default();
    for run in 0..runs {
        let seed = 1000 + run * 17;
        // Random speeds inside the model's training range and above 30 km/h (where a missed
        // pass is physically implausible), and fault rates from ×0.3 to ×1 the base rates,
        // per wheel.
        let specs: [(f64, Fault); 4] = core::array::from_fn(|w| {
            let speed = 32.0 + 16.0 * mix(seed, w as u64);
            let rate = 0.3 + 0.7 * mix(seed, 10 + w as u64);
            (speed, Fault::Campaign { rate })
        });
        let (obs, logs, released_ns) =
            LiveRun::start("faults-campaign", specs, seed, STREAM_S).finish();
        let status = obs.last_status();
        for (w, log) in logs.iter().enumerate() {
            let mine = obs.of(w as u32);
            let v_ref = specs[w].0 / 3.6;
            let mut valid = 0;
            for (k, e) in mine.iter().enumerate().filter(|(_, e)| e.is_valid()) {
                valid += 1;
                let prev = k.checked_sub(1).map(|j| &mine[j]);
                if let Some(why) = violation(e, prev, log, released_ns, v_ref) {
                    t.violations += 1;
                    eprintln!(
                        "VIOLATION run {run} wheel {w} seq {} t {:.4} s [{}]: {why}",
                        e.sequence,
                        e.sensor_time_s(),
                        flag_names(e)
                    );
                }
            }
            let s = &status.wheels[w];
            let i = log.injected;
            eprintln!(
                "run {run} wheel {w} {:.0} km/h: {i:?} | estimates {} valid {valid} | status \
                 dup {} late {} crc {} cobs {} len {} gaps {} implausible periods {}",
                specs[w].0,
                mine.len(),
                s.duplicates,
                s.late_frames,
                s.crc_errors,
                s.cobs_errors,
                s.length_errors,
                s.gaps,
                s.implausible_periods
            );
            // Every duplicate and every reordered frame the node sent is counted, and
            // dropped (never fed twice or out of order).
            assert_eq!(s.duplicates, i.duplicated, "run {run} wheel {w}");
            assert_eq!(s.late_frames, i.reordered, "run {run} wheel {w}");
            t.estimates += mine.len() as u64;
            t.valid += valid;
            let a = &mut t.injected;
            a.corrupted += i.corrupted;
            a.dropped += i.dropped;
            a.garbage += i.garbage;
            a.duplicated += i.duplicated;
            a.reordered += i.reordered;
            a.outages += i.outages;
            a.stalls += i.stalls;
            for (sum, n) in a.flagged.iter_mut().zip(i.flagged) {
                *sum += n;
            }
        }
        t.runs += 1;
    }
    let i = t.injected;
    eprintln!(
        "fault campaign: {} runs x 4 wheels x {STREAM_S} s | injected: corrupted {} dropped {} \
         garbage {} duplicated {} reordered {} outages {} stalls {} flagged (fault, overrun, \
         saturated, strain clipped) {:?} | estimates {} VALID judged {} violations {}",
        t.runs,
        i.corrupted,
        i.dropped,
        i.garbage,
        i.duplicated,
        i.reordered,
        i.outages,
        i.stalls,
        i.flagged,
        t.estimates,
        t.valid,
        t.violations
    );
    assert_eq!(t.violations, 0, "see VIOLATION lines above");
    // About 4 passes per wheel-second survive the faults at these rates; require most.
    let required = 40 * t.runs;
    assert!(
        t.valid >= required,
        "only {} VALID estimates judged (need {required}): the invariant would hold vacuously",
        t.valid
    );
}
