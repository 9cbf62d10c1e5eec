//! The whole per-wheel chain per sample over a simulated minute (tire-sim, nuisance on, a
//! 10 m fresh-snow patch every 40 m), at 20 and 50 km/h. All data are simulated.
//!
//! - `chain/estimator/*`: raw ADXL372 counts in → m/s² → `tire_nn::Estimator` (SG smoothing
//!   → contact-patch edges → five features → 5-7-1 net → μ + trust flags) out, 74 samples
//!   (a daemon frame) per `push_samples`, the frame's counts converted in one pass
//!   (`tire_io::ChainBlock`), as the daemon feeds a decoded frame. THE chain.
//! - `chain/estimator_per_sample/*`: the same with one `push` per sample (the path the block
//!   API replaced; same estimates bit for bit, `tests/chain_block.rs`).
//! - `chain/feature_chain/*`: the same without the net (`tire_dsp::FeatureChain`, blocks), to
//!   show what the net adds (once per revolution: nearly nothing).
//! - `chain/feature_chain_radial_only/*`: the feature chain with `strain_edges` off (edges
//!   timed on the radial channel alone), the baseline of what the strain edges cost.
//! - `chain/daemon_wheel/*`: wire bytes in → `tire_daemon::wheel::WheelProcessor` (frame
//!   decoder, gap handling, Estimator, payload) out: the daemon's whole per-sample path
//!   except the iceoryx2 send (measured by `scripts/bench/latency_*`).
//! - `chain/pass_work/*`: the single slowest `push` of the feature chain over one revolution
//!   after 10 s of the run (found by timing every push of that revolution, median of 15
//!   clones each): the work done at once when a pass completes (edge timing, the mean edge
//!   shapes' refinement, or emission with the features), one push per iteration.
//!
//! `Throughput::Elements` = samples, so criterion prints samples/s.

mod common;
mod cpu_time;

use std::hint::black_box;

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use tire_daemon::wheel::{WheelEvent, WheelProcessor};
use tire_dsp::{ChainConfig, EdgeConfig, FeatureChain};
use tire_io::WheelPosition;
use tire_nn::Estimator;

use common::{
    SAMPLE_RATE_HZ, counts_block, encode, for_frame_blocks, network, push_frame, simulated_counts,
    to_sample,
};
use cpu_time::ThreadCpuTime;

const MINUTE_S: f64 = 60.0;

fn chain(c: &mut Criterion<ThreadCpuTime>) {
    let net = network();
    let config = ChainConfig::default();
    let estimator = Estimator::new(net, &config).unwrap();
    let features = FeatureChain::new(&config).unwrap();
    let radial_only = FeatureChain::new(&ChainConfig {
        edges: EdgeConfig {
            strain_edges: false,
            ..config.edges
        },
        ..config
    })
    .unwrap();
    let wheel = WheelProcessor::new(0, net, &config, 50_000_000).unwrap();

    let mut g = c.benchmark_group("chain");
    for kmh in [20.0, 50.0] {
        let counts = simulated_counts(kmh, MINUTE_S, 61);
        let frames = encode(&counts, 1, WheelPosition::FRONT_LEFT);
        g.throughput(Throughput::Elements(counts.len() as u64));
        let id = format!("{kmh}kmh");

        // As the daemon and the Python package run it: a block of samples at a time.
        g.bench_function(BenchmarkId::new("estimator", &id), |b| {
            b.iter_batched_ref(
                || estimator.clone(),
                |est| {
                    let (mut n, mut mu) = (0u32, 0.0f32);
                    for_frame_blocks(black_box(&counts), |frame| {
                        push_frame(est, frame, |_, e| {
                            n += 1;
                            mu += e.mu;
                        });
                    });
                    black_box((n, mu))
                },
                BatchSize::LargeInput,
            )
        });
        // The same, one `push` per sample (the path the block API replaces).
        g.bench_function(BenchmarkId::new("estimator_per_sample", &id), |b| {
            b.iter_batched_ref(
                || estimator.clone(),
                |est| {
                    let (mut n, mut mu) = (0u32, 0.0f32);
                    for r in &counts {
                        if let Some(e) = est.push(to_sample(black_box(r))) {
                            n += 1;
                            mu += e.mu;
                        }
                    }
                    black_box((n, mu))
                },
                BatchSize::LargeInput,
            )
        });

        for (name, chain) in [
            ("feature_chain", &features),
            ("feature_chain_radial_only", &radial_only),
        ] {
            g.bench_function(BenchmarkId::new(name, &id), |b| {
                b.iter_batched_ref(
                    || chain.clone(),
                    |chain| {
                        let mut n = 0u32;
                        for_frame_blocks(black_box(&counts), |frame| {
                            chain.push_samples(&counts_block(frame), |_, _| n += 1);
                        });
                        black_box(n)
                    },
                    BatchSize::LargeInput,
                )
            });
        }

        let (slowest, sample) = slowest_push(&features, &counts);
        g.throughput(Throughput::Elements(1));
        g.bench_function(BenchmarkId::new("pass_work", &id), |b| {
            b.iter_batched_ref(
                || slowest.clone(),
                |chain| black_box(chain.push(black_box(sample))),
                BatchSize::SmallInput,
            )
        });
        g.throughput(Throughput::Elements(counts.len() as u64));

        // A host clock that follows the sensor clock, so no estimate is judged late.
        let frame_ns = (27.0 / SAMPLE_RATE_HZ * 1e9) as u64;
        g.bench_function(BenchmarkId::new("daemon_wheel", &id), |b| {
            b.iter_batched_ref(
                || wheel.clone(),
                |w| {
                    let mut n = 0u32;
                    let mut on_event = |e: WheelEvent<'_>| {
                        if let WheelEvent::Estimate { published, .. } = e {
                            n += 1;
                            black_box(published);
                        }
                    };
                    for (k, f) in frames.iter().enumerate() {
                        w.process_bytes(black_box(f), k as u64 * frame_ns, &mut on_event);
                    }
                    black_box(n)
                },
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

/// The chain state just before its slowest push over one revolution after 10 s, and the sample
/// of that push. Each push of the revolution is timed on 15 fresh clones (thread CPU time),
/// the median taken.
fn slowest_push(
    chain: &FeatureChain,
    counts: &[tire_io::RawSample],
) -> (FeatureChain, tire_dsp::Sample) {
    let start = (10.0 * SAMPLE_RATE_HZ) as usize;
    let mut chain = chain.clone();
    for r in &counts[..start] {
        chain.push(to_sample(r));
    }
    let revolution = (chain.detector().period_estimate_s() * SAMPLE_RATE_HZ) as usize;
    let mut worst = (0u64, chain.clone(), to_sample(&counts[start]));
    for r in &counts[start..start + revolution] {
        let sample = to_sample(r);
        let mut times: Vec<u64> = (0..15)
            .map(|_| {
                let mut c = chain.clone();
                let t0 = cpu_time::thread_cpu_ns();
                black_box(c.push(black_box(sample)));
                cpu_time::thread_cpu_ns() - t0
            })
            .collect();
        times.sort_unstable();
        if times[7] > worst.0 {
            worst = (times[7], chain.clone(), sample);
        }
        chain.push(sample);
    }
    (worst.1, worst.2)
}

criterion_group! {
    name = benches;
    config = cpu_time::criterion();
    targets = chain
}
criterion_main!(benches);
