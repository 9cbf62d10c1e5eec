//! `FeatureChain::samples_to_pass` as the daemon's `--idle-hold-ms` uses it: a wheel whose
//! chain says no pass can complete within the hold (plus one frame) is read only every hold,
//! all other wheels as their frames arrive. These tests replay simulated runs (tire-sim,
//! nuisance on) frame by frame under that policy and check that no pass is completed from a
//! frame that waited for a hold: estimates are never delayed, while the wheel still spends
//! most of each revolution held (the CPU the hold saves).

use tire_dsp::{ChainConfig, FeatureChain, Sample};
use tire_sim::{BrakeStart, Road, Scenario, Simulator, SpeedProfile, SurfaceKind, kmh_to_mps};

const FS: f64 = 8000.0;

/// What replaying a run under the hold policy gave.
#[derive(Debug, Default)]
struct Replay {
    passes: usize,
    /// Passes completed by a frame that had waited in a hold.
    late: usize,
    /// Frames that arrived while their wheel was held.
    held_frames: usize,
    frames: usize,
}

/// Replays `samples` in frames of `frame` samples arriving at sensor pace, with sweeps of the
/// held wheel every `hold_s`, as the daemon's loop reads a serial wheel with an idle hold.
fn replay(samples: &[Sample], frame: usize, hold_s: f64) -> Replay {
    let mut chain = FeatureChain::new(&ChainConfig::default()).unwrap();
    let lead = (hold_s * FS).ceil() as u64 + frame as u64;
    let due = |c: &FeatureChain| c.samples_to_pass().is_none_or(|s| s <= lead);
    let mut out = Replay::default();
    let mut buffered: Vec<&[Sample]> = Vec::new();
    let mut next_sweep = hold_s;
    let mut held = false;
    let run = |chain: &mut FeatureChain, frames: &[&[Sample]], out: &mut Replay, late: bool| {
        for (k, f) in frames.iter().enumerate() {
            chain.push_block(f, |_, _| {
                out.passes += 1;
                // The newest frame of a sweep arrived at the sweep: only the older ones waited.
                if late && k + 1 < frames.len() {
                    out.late += 1;
                }
            });
        }
    };
    for (k, f) in samples.chunks(frame).enumerate() {
        let arrival = ((k + 1) * frame) as f64 / FS;
        out.frames += 1;
        while next_sweep <= arrival {
            if !buffered.is_empty() {
                run(&mut chain, &buffered, &mut out, true);
                buffered.clear();
            }
            next_sweep += hold_s;
            held = !due(&chain);
        }
        if held {
            out.held_frames += 1;
            buffered.push(f);
        } else {
            run(&mut chain, &[f], &mut out, false);
            held = !due(&chain);
        }
    }
    out
}

fn samples(scenario: &Scenario) -> Vec<Sample> {
    Simulator::new(scenario)
        .unwrap()
        .map(|s| Sample {
            radial_mps2: s.accel_mps2[2],
            strain_ue: s.strain_ue,
            saturated: s.saturated,
            ..Default::default()
        })
        .collect()
}

/// Cement with a 5 m snow patch every 25 m: the patch length changes by half at each border.
fn patchy(length_m: f64) -> Road {
    Road::snow_patches(10.0, 5.0, 25.0, length_m).unwrap()
}

fn check(name: &str, scenario: &Scenario, min_held_share: f64) {
    let s = samples(scenario);
    for frame in [27, 74] {
        for hold_ms in [5.0, 10.0, 14.0] {
            let r = replay(&s, frame, hold_ms / 1000.0);
            let share = r.held_frames as f64 / r.frames as f64;
            assert!(r.passes > 10, "{name}: {r:?}");
            assert_eq!(
                r.late, 0,
                "{name}, frames of {frame}, hold {hold_ms} ms: a pass waited ({r:?})"
            );
            assert!(
                share >= min_held_share,
                "{name}, frames of {frame}, hold {hold_ms} ms: held only {share:.2} ({r:?})"
            );
        }
    }
}

#[test]
fn at_steady_speeds_no_pass_waits_for_a_hold_and_most_frames_are_held() {
    for kmh in [5.0, 10.0, 30.0, 50.0, 80.0, 120.0, 160.0] {
        let v = kmh_to_mps(kmh);
        let seconds = (60.0 / v).max(3.0);
        let scenario = Scenario::constant(v, patchy(v * seconds), seconds, 40 + kmh as u64);
        // From 120 km/h a pass (entry to emission) lasts about a quarter of a revolution,
        // and the wheel turns prompt a hold and a frame before it.
        let min_share = if kmh >= 100.0 { 0.25 } else { 0.5 };
        check(&format!("{kmh} km/h"), &scenario, min_share);
    }
}

#[test]
fn braking_to_a_stop_on_snow_and_cement_delays_no_pass() {
    for (surface, kmh) in [(SurfaceKind::Cement, 80.0), (SurfaceKind::FreshSnow, 50.0)] {
        let mut scenario =
            Scenario::constant(kmh_to_mps(kmh), Road::uniform(surface), 8.0, 7 + kmh as u64);
        scenario.speed = SpeedProfile::Braking {
            initial_mps: kmh_to_mps(kmh),
            start: BrakeStart::AtTime { time_s: 2.0 },
            ramp_s: 0.2,
        };
        check(&format!("braking on {surface:?}"), &scenario, 0.4);
    }
}

#[test]
fn without_a_patch_since_a_gap_the_chain_cannot_tell_and_the_wheel_is_read_at_once() {
    let v = kmh_to_mps(50.0);
    let s = samples(&Scenario::constant(v, patchy(v * 3.0), 3.0, 5));
    let mut chain = FeatureChain::new(&ChainConfig::default()).unwrap();
    assert_eq!(chain.samples_to_pass(), None, "fresh chain");
    chain.push_block(&s[..16_000], |_, _| ());
    assert!(chain.samples_to_pass().is_some(), "two seconds at 50 km/h");
    chain.gap(100);
    assert_eq!(chain.samples_to_pass(), None, "after a gap");
}
