//! Edge timing on synthetic edge shapes tire-sim does not produce (raised cosine, linear
//! ramp, asymmetric pulses), with gravity, sensor noise and quantisation, 10–60 km/h.

mod common;

use common::{Shape, Synth, evaluate, generate, percentile, run_chain};
use tire_dsp::ChainConfig;

fn check(shape: Shape, kmh: f64, retained: f64, med_max: f64, p99_max: f64) -> Vec<String> {
    let mut s = Synth::new(kmh, shape);
    s.retained = retained;
    if retained > 0.0 {
        // Soft medium: longer patch, broader edges.
        s.contact_m = 0.25;
        s.transition_half_m = 0.025;
    }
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

// SPEC target (median ≤ 1 sample, p99 ≤ 3) from 20 km/h up. At 10 km/h the 25.7 m/s² drop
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
    // Dip only 0.3 v²/r and 2.5× broader edges: SPEC target from 30 km/h; 20 km/h is at
    // 1.4 samples median and 10 km/h at 6 samples (known limit, measured).
    check_all(Shape::Asymmetric, 0.7, &[30.0, 40.0, 50.0, 60.0], 1.0, 3.0);
    check_all(Shape::Asymmetric, 0.7, &[20.0], 1.8, 4.0);
    check_all(Shape::Asymmetric, 0.7, &[10.0], 8.0, 13.0);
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
