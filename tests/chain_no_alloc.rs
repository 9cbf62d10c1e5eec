//! The per-sample path of `tire_dsp::FeatureChain` never allocates: 60 s of simulated signal
//! (cement, 5 m of snow, cement, then more cement at 40 km/h, with gaps and bad samples) run
//! through the chain after construction with a counting global allocator. Data are simulated.

use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};
use std::alloc::System;
use tire_dsp::{ChainConfig, FeatureChain, Sample, Values};
use tire_sim::{Road, Scenario, simulate};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

// Runs without the libtest harness (`harness = false`): the harness's own threads allocate
// now and then (output capture, timers), which a global counter cannot tell from ours.
fn main() {
    sixty_seconds_through_the_chain_allocate_nothing_after_construction();
    println!("1 passed, 0 failed");
}

/// Fails when anything was allocated, reallocated or grown inside `region`.
fn assert_allocated_nothing(region: &Region<'_, System>, what: &str) {
    let change = region.change();
    assert_eq!(
        (
            change.allocations,
            change.reallocations,
            change.bytes_allocated
        ),
        (0, 0, 0),
        "{what} allocated: {change:?}"
    );
}

fn sixty_seconds_through_the_chain_allocate_nothing_after_construction() {
    // Simulate first (the simulator allocates), keep only the inputs.
    let scenario = Scenario::constant(40.0 / 3.6, Road::paper_site(), 60.0, 99);
    let run = simulate(&scenario).expect("valid scenario");
    let samples: Vec<Sample> = run
        .accel_counts
        .iter()
        .zip(&run.strain_ue)
        .zip(&run.saturated)
        .map(|((c, &strain_ue), &saturated)| Sample {
            radial_mps2: c[2] as f32 * 0.980665,
            strain_ue,
            saturated,
            ..Sample::default()
        })
        .collect();
    assert_eq!(samples.len(), 480_000);
    // Boxed so the ~110 KB state is not moved around the test's stack; the box is made
    // before the measured region.
    let mut chain = Box::new(FeatureChain::new(&ChainConfig::default()).unwrap());
    let mut passes = 0usize;
    let mut trusted = 0usize;

    let region = Region::new(GLOBAL);
    for (i, s) in samples.iter().enumerate() {
        // Exercise the unusual paths too: a gap, non-finite samples, an external speed.
        if i == 200_000 {
            chain.gap(1234);
        }
        let s = if i % 50_000 == 7 {
            Sample {
                radial_mps2: f32::NAN,
                ..*s
            }
        } else {
            *s
        };
        if i == 300_000 {
            chain.set_external_speed(Some(40.0 / 3.6));
        }
        if let Some(p) = chain.push(s) {
            passes += 1;
            trusted += usize::from(p.flags.trusted());
        }
    }
    assert_allocated_nothing(&region, "per-sample path");
    // The run really exercised the chain: ~5.6 passes per second at 40 km/h.
    assert!(passes > 300, "only {passes} passes");
    assert!(trusted > 250, "only {trusted} trusted passes");

    // The block path (the daemon's frames, the Python arrays): the same stream, 74 samples
    // (one frame) per call, the same gap and speed changes between blocks.
    let mut chain = Box::new(FeatureChain::new(&ChainConfig::default()).unwrap());
    let mut block_passes = 0usize;
    let region = Region::new(GLOBAL);
    let mut start = 0;
    while start < samples.len() {
        let end = if start < 200_000 {
            (start + 74).min(200_000)
        } else if start < 300_000 {
            (start + 74).min(300_000)
        } else {
            (start + 74).min(samples.len())
        };
        if start == 200_000 {
            chain.gap(1234);
        }
        if start == 300_000 {
            chain.set_external_speed(Some(40.0 / 3.6));
        }
        chain.push_block(&samples[start..end], |_, _| block_passes += 1);
        start = end;
    }
    assert_allocated_nothing(&region, "block path");
    assert!(block_passes > 300, "only {block_passes} passes in blocks");

    // Two arrays of values (the Python package's input), the whole stream in one call.
    let radial: Vec<f64> = samples.iter().map(|s| f64::from(s.radial_mps2)).collect();
    let strain: Vec<f64> = samples.iter().map(|s| f64::from(s.strain_ue)).collect();
    let values = Values {
        radial_mps2: &radial,
        strain_ue: &strain,
    };
    let mut chain = Box::new(FeatureChain::new(&ChainConfig::default()).unwrap());
    let mut value_passes = 0usize;
    let region = Region::new(GLOBAL);
    chain.push_samples(&values, |_, _| value_passes += 1);
    assert_allocated_nothing(&region, "values path");
    assert!(value_passes > 300, "only {value_passes} passes from values");
}
