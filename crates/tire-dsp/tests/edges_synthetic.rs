//! Edge timing on synthetic edge shapes tire-sim does not produce (raised cosine, linear
//! ramp, asymmetric pulses), with gravity, sensor noise and quantisation, 10–60 km/h.

mod common;

use common::{Shape, Synth, evaluate, generate, percentile, run_chain, run_chain_with_strain};
use tire_dsp::ChainConfig;

/// The scenario of a shape at a speed; `retained > 0` is a soft medium (shallow dip, longer
/// patch, broader edges).
fn synth(shape: Shape, kmh: f64, retained: f64) -> Synth {
    let mut s = Synth::new(kmh, shape);
    s.retained = retained;
    if retained > 0.0 {
        s.contact_m = 0.25;
        s.transition_half_m = 0.025;
    }
    s
}

/// The radial channel alone (no strain gauge: the channel reads 0).
fn check(shape: Shape, kmh: f64, retained: f64, med_max: f64, p99_max: f64) -> Vec<String> {
    let s = synth(shape, kmh, retained);
    let run = generate(&s);
    let passes = run_chain(&run.radial, &ChainConfig::default());
    let st = evaluate(&run.truth, &passes, s.duration_s);
    let med = percentile(&st.errors, 0.5);
    let p99 = percentile(&st.errors, 0.99);
    println!(
        "{shape:?} {kmh} km/h retained {retained}: {} passes, missed {}, spurious {}, |err| median {med:.2} p99 {p99:.2} samples",
        st.matched, st.missed, st.spurious
    );
    let mut bad = Vec::new();
    if st.missed != 0 || st.spurious != 0 || st.matched < 3 {
        bad.push(format!(
            "{shape:?} {kmh} km/h: {} matched, {} missed, {} spurious",
            st.matched, st.missed, st.spurious
        ));
    }
    if med > med_max || p99 > p99_max {
        bad.push(format!("{shape:?} {kmh} km/h: |err| median {med:.2} (max {med_max}), p99 {p99:.2} (max {p99_max}) samples"));
    }
    bad
}

fn check_all(shape: Shape, retained: f64, speeds: &[f64], med_max: f64, p99_max: f64) {
    let bad: Vec<String> = speeds
        .iter()
        .flat_map(|&v| check(shape, v, retained, med_max, p99_max))
        .collect();
    assert!(bad.is_empty(), "{bad:#?}");
}

const SPEEDS: [f64; 5] = [20.0, 30.0, 40.0, 50.0, 60.0];

// edge-timing target (median ≤ 1 sample, p99 ≤ 3) from 20 km/h up. At 10 km/h the 25.7 m/s² drop
// over a 20 mm transition is ~60 samples long and 3 m/s² white noise + 1 m/s² quantisation
// leave about 1.3–1.5 samples median (measured): a known limit, held to its measured level
// with a margin so a regression still fails.

#[test]
fn raised_cosine_edges_are_timed_within_one_sample() {
    check_all(Shape::RaisedCosine, 0.0, &SPEEDS, 1.0, 3.0);
    check_all(Shape::RaisedCosine, 0.0, &[10.0], 1.8, 4.0);
}

#[test]
fn linear_ramp_edges_are_timed_within_one_sample() {
    check_all(Shape::LinearRamp, 0.0, &SPEEDS, 1.0, 3.0);
    check_all(Shape::LinearRamp, 0.0, &[10.0], 1.8, 6.0);
}

#[test]
fn asymmetric_pulsed_edges_are_timed_within_one_sample() {
    check_all(Shape::Asymmetric, 0.0, &SPEEDS, 1.0, 3.0);
    check_all(Shape::Asymmetric, 0.0, &[10.0], 1.8, 5.0);
}

#[test]
fn soft_medium_edges_with_shallow_dip_are_found_and_timed() {
    // Dip only 0.3 v²/r and 2.5× broader edges: edge-timing target from 30 km/h; 20 km/h is at
    // 1.5 samples median and 10 km/h at 6 samples (known limit, measured).
    check_all(Shape::Asymmetric, 0.7, &[30.0, 40.0, 50.0, 60.0], 1.0, 3.0);
    check_all(Shape::Asymmetric, 0.7, &[20.0], 1.8, 4.0);
    check_all(Shape::Asymmetric, 0.7, &[10.0], 8.0, 13.0);
}

/// Edge errors (samples, entry and exit of every matched pass, in pass order) of a 30 s run
/// with the synthetic strain gauge, and the same run without it.
fn with_and_without_gauge(shape: Shape, kmh: f64, retained: f64) -> (Vec<f64>, Vec<f64>) {
    let s = Synth {
        duration_s: 30.0,
        ..synth(shape, kmh, retained)
    };
    let run = generate(&s);
    let config = ChainConfig::default();
    let with = run_chain_with_strain(&run.radial, &run.strain, &config);
    let without = run_chain(&run.radial, &config);
    (
        evaluate(&run.truth, &with, s.duration_s).errors,
        evaluate(&run.truth, &without, s.duration_s).errors,
    )
}

/// Bounds (median, p99 in samples) of the settled strain-anchored edges where the edge-timing target
/// (1, 3) is not met: measured level with a small margin.
fn strain_known_limit(shape: Shape, retained: f64, kmh: f64) -> (f64, f64) {
    match (shape, retained > 0.0, kmh as u32) {
        // Measured 1.81 / 2.13.
        (Shape::Asymmetric, false, 10) => (2.0, 2.5),
        // Measured 2.23 / 8.57 (the radial channel alone: 3.74 / 12.48).
        (Shape::Asymmetric, true, 10) => (2.5, 9.5),
        // Measured 2.01 / 2.75 and 1.28 / 1.79.
        (Shape::Asymmetric, true, 20) => (2.2, 3.0),
        (Shape::Asymmetric, true, 30) => (1.5, 3.0),
        _ => (1.0, 3.0),
    }
}

#[test]
fn a_strain_gauge_on_the_same_transition_is_calibrated_against_the_radial_edges() {
    // The synthetic gauge steps at the gate centres and has no edge pulses, so on the pulsed
    // shapes its edges sit up to ~10 samples (soft medium, 10 km/h) from the radial truth: the
    // offset must come from the radial mean shape, not from the gauge. Once it is measured (10
    // passes) the symmetric shapes meet the edge-timing target at every speed, 10 km/h included
    // (where the radial channel alone does not). Known limit: on the asymmetric pulsed shapes
    // at low speed the offset measured on the mean shape keeps the bias of the edge-matched
    // derivative on that sharp lead pulse (on the noise-free signal −2.7 samples at 10 km/h;
    // the radial channel alone has the same kind of bias there, −1.5), so the settled edges
    // are held to their measured level (see `strain_known_limit`).
    const SKIP: usize = 10;
    let mut bad = Vec::new();
    let cases = [
        (Shape::RaisedCosine, 0.0),
        (Shape::LinearRamp, 0.0),
        (Shape::Asymmetric, 0.0),
        (Shape::Asymmetric, 0.7),
    ];
    for (shape, retained) in cases {
        for kmh in [10.0, 20.0, 30.0, 40.0, 50.0, 60.0] {
            let (with, without) = with_and_without_gauge(shape, kmh, retained);
            let settled = &with[(2 * SKIP).min(with.len())..];
            let (med, p99) = (percentile(settled, 0.5), percentile(settled, 0.99));
            let (med0, p990) = (percentile(&without, 0.5), percentile(&without, 0.99));
            println!(
                "{shape:?} {kmh} km/h retained {retained}: with gauge, after {SKIP} passes: median {med:.2} p99 {p99:.2} (first {SKIP}: max {:.2}); radial alone: median {med0:.2} p99 {p990:.2} samples",
                with[..(2 * SKIP).min(with.len())]
                    .iter()
                    .fold(0.0f64, |a, &b| a.max(b))
            );
            let (med_max, p99_max) = strain_known_limit(shape, retained, kmh);
            if settled.len() < 20 || med > med_max || p99 > p99_max {
                bad.push(format!(
                    "{shape:?} {kmh} km/h retained {retained}: {} settled edges, median {med:.2} p99 {p99:.2}",
                    settled.len()
                ));
            }
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

#[test]
fn a_pass_is_emitted_as_soon_as_its_window_is_held() {
    // The pass window ends one patch length after the exit; every stage before it (edge
    // timing with the in-use derivative window, the bias correction's template span) needs
    // fewer samples, so the pass must come out on the sample that completes its window, not
    // after the largest derivative window (255 samples) as before.
    use tire_dsp::{FeatureChain, Sample};
    for kmh in [20.0, 50.0] {
        let s = Synth::new(kmh, Shape::Asymmetric);
        let run = generate(&s);
        let config = ChainConfig::default();
        let mut chain = FeatureChain::new(&config).unwrap();
        let delay = chain.delay_samples() as i64;
        let fs = f64::from(config.sample_rate_hz);
        let mut emitted = 0;
        for (n, &r) in run.radial.iter().enumerate() {
            let pushed = chain.push(Sample {
                radial_mps2: r,
                strain_ue: 0.0,
                saturated: false,
                ..Default::default()
            });
            if let Some(pass) = pushed {
                let (entry, exit) = (pass.patch.entry_s * fs, pass.patch.exit_s * fs);
                let window_end = exit.ceil() as i64 + (exit - entry).round() as i64 + 1;
                // Index of the newest sample in the chain's (delay-aligned) history.
                let newest = n as i64 - delay;
                let late = newest + 1 - window_end;
                assert!(
                    (0..=1).contains(&late),
                    "{kmh} km/h: pass emitted {late} samples after its window was complete"
                );
                emitted += 1;
            }
        }
        assert!(emitted >= 10, "{kmh} km/h: only {emitted} passes");
    }
}
