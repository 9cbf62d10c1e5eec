//! Inference and the per-sample estimator path allocate nothing (counting global allocator).
//!
//! Runs without the libtest harness (`harness = false`): the allocator is global to the
//! binary, and the harness's own threads (result channel, timers, output capture) allocate
//! now and then while a test runs, which showed up here as sporadic counts.

use std::alloc::System;
use std::path::PathBuf;

use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};
use tire_dsp::{ChainConfig, FeatureVector, Sample};
use tire_nn::{Estimator, FrictionEstimate, Model, Prediction};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

/// A crude rolling-tire radial signal: v²/r off the patch, a dip to ~0 inside it with edge
/// pulses, tread vibration from a fixed-seed LCG, and a strain bump under the patch.
fn signal(n: usize, speed_mps: f32, fs: f32) -> Vec<Sample> {
    let level = speed_mps * speed_mps / 0.30;
    let period = 1.99 / speed_mps;
    let patch = 0.13 / speed_mps;
    let mut lcg: u32 = 12345;
    (0..n)
        .map(|k| {
            let t = k as f32 / fs;
            let phase = (t % period) - 0.5 * period;
            let edge = 0.25 * patch;
            let inside = phase.abs() < 0.5 * patch;
            let pulse = (-((phase.abs() - 0.5 * patch - edge) / edge).powi(2)).exp();
            lcg = lcg.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let noise = ((lcg >> 8) as f32 / (1 << 24) as f32 - 0.5) * 0.05 * level;
            let radial = if inside {
                0.02 * level
            } else {
                level * (1.0 + 0.4 * pulse)
            } + noise;
            let strain = if inside { 500.0 } else { 20.0 };
            Sample {
                radial_mps2: radial,
                strain_ue: strain,
                saturated: false,
                ..Default::default()
            }
        })
        .collect()
}

fn main() {
    inference_and_estimator_push_allocate_nothing();
    println!("no_alloc: inference, batch inference, Estimator::push/block/gap: 0 allocations");
}

fn inference_and_estimator_push_allocate_nothing() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/oracle_model.json");
    let model = Model::load(path).expect("fixture model");
    let net = model.network;
    let inputs: Vec<FeatureVector> = (0..64)
        .map(|k| FeatureVector::from_array([3.0 + k as f32 * 0.2, 400.0, 0.15, 300.0, 5.0]))
        .collect();
    let mut out = vec![Prediction::default(); inputs.len()];
    let samples = signal(8000 * 3, 8.0, 8000.0);
    let mut estimator = Estimator::new(net, &ChainConfig::default()).expect("chain config");
    let mut estimates = [FrictionEstimate::default(); 64];

    let region = Region::new(GLOBAL);
    let mut acc = 0.0f32;
    for f in &inputs {
        acc += net.predict(f).mu;
    }
    net.predict_batch(&inputs, &mut out).expect("lengths");
    let mut produced = 0usize;
    for s in &samples[..samples.len() / 2] {
        if let Some(e) = estimator.push(*s) {
            acc += e.mu;
            produced += 1;
        }
    }
    produced += estimator.block(&samples[samples.len() / 2..], &mut estimates);
    estimator.gap(100);
    let change = region.change();

    assert!(acc.is_finite());
    assert!(
        produced >= 5,
        "the synthetic signal gave only {produced} estimates"
    );
    assert_eq!(change.allocations, 0, "{change:?}");
    assert_eq!(change.reallocations, 0, "{change:?}");
}
