//! `EdgeDetector::advance_off_run` (the run between passes the chain's block path takes at
//! once) against one `advance` per sample: the same passes and the same detector state, bit
//! for bit, on synthetic signals with non-finite, absurd and gap-cut stretches.

mod common;

use common::{Shape, Synth, generate};
use tire_dsp::{EdgeConfig, EdgeDetector, History};

const FS: f32 = 8000.0;
const CIRCUMFERENCE_M: f32 = 1.99;

/// A radial signal (used as raw and smoothed value alike) with damage at fixed places: NaN,
/// ±∞, values that overflow the trackers (1e38), a long stuck-low stretch.
fn damaged(kmh: f64, seed: u64) -> Vec<f32> {
    let mut s = Synth::new(kmh, Shape::Asymmetric);
    s.seed = seed;
    s.duration_s = 8.0;
    let mut x = generate(&s).radial;
    let n = x.len();
    for (k, at) in (1..40).map(|k| (k, k * n / 40)) {
        match k % 6 {
            0 => x[at] = f32::NAN,
            1 => x[at] = f32::INFINITY,
            2 => x[at] = 1.0e38,
            3 => x[at..at + 3].fill(-1.0e38),
            4 => x[at..(at + 4000).min(n)].fill(-50.0),
            _ => {}
        }
    }
    x
}

/// Detector Debug output (every field, floats exactly) and its passes as text.
fn state(d: &EdgeDetector) -> String {
    format!("{d:?}")
}

#[test]
fn runs_between_passes_equal_single_advances_bit_for_bit() {
    let mut passes_seen = 0;
    for (kmh, seed) in [(15.0, 3u64), (35.0, 4), (60.0, 5)] {
        let x = damaged(kmh, seed);
        let new = || EdgeDetector::new(EdgeConfig::default(), FS, CIRCUMFERENCE_M).unwrap();
        // One advance per sample.
        let (mut one, mut hist_one) = (new(), History::<8192>::new());
        let mut want = Vec::new();
        for (i, &y) in x.iter().enumerate() {
            if i % 9000 == 8999 {
                one.invalidate();
            }
            hist_one.record(i as u64, y, y, 0.0);
            if let Some(p) = one.advance(&hist_one, i as u64) {
                want.push(format!("{i} {p:?}"));
            }
        }
        // Runs where the detector takes them, in blocks of varying size like the chain's.
        let (mut run, mut hist_run) = (new(), History::<8192>::new());
        let mut got = Vec::new();
        let (mut i, mut taken_in_runs, mut block) = (0usize, 0usize, 1usize);
        while i < x.len() {
            let end = (i + block).min(x.len());
            block = block % 97 + 13;
            while i < end {
                // The invalidation lands on the same sample as above: a run stops before it.
                if i % 9000 == 8999 {
                    run.invalidate();
                }
                let next_cut = i + 9000 - (i + 1) % 9000;
                let stop = end.min(next_cut).max(i + 1);
                // The history is written from the run's callback, as the chain does; the
                // count of calls must match what the run says it took.
                let mut calls = 0;
                let r = run.advance_off_run(&x[i..stop], i as u64, |k| {
                    assert_eq!(k, calls, "samples handed on in order");
                    calls += 1;
                    hist_run.record((i + k) as u64, x[i + k], x[i + k], 0.0);
                });
                assert_eq!(calls, r, "one call per sample taken");
                if r > 0 {
                    i += r;
                    taken_in_runs += r;
                    continue;
                }
                hist_run.record(i as u64, x[i], x[i], 0.0);
                if let Some(p) = run.advance(&hist_run, i as u64) {
                    got.push(format!("{i} {p:?}"));
                }
                i += 1;
            }
        }
        assert_eq!(got, want, "{kmh} km/h");
        assert_eq!(state(&run), state(&one), "{kmh} km/h");
        // The runs did most of the work, and passes came out.
        assert!(
            taken_in_runs > x.len() / 2,
            "{kmh} km/h: {taken_in_runs} of {}",
            x.len()
        );
        assert!(want.len() > 5, "{kmh} km/h: {} passes", want.len());
        passes_seen += want.len();
    }
    assert!(passes_seen > 30);
}
