//! The chain's block path (`Estimator::push_samples`) against one `Estimator::push` per
//! sample, in one process, alternating: the block path's gain measured as a ratio against its
//! baseline run beside it, so the shared machine's drifting speed (it changes by ×2 within minutes) falls on both.
//!
//! The input is the criterion chain bench's: a simulated minute at 20 and 50 km/h (tire-sim,
//! nuisance on, a 10 m snow patch every 40 m), ADXL372 counts converted as the daemon converts
//! them, once from two arrays of values already converted, the whole minute in one
//! `push_samples` call (the Python package's case), and once converting counts inside the
//! timed loop, 74 samples (a daemon frame) per `push_samples` call (the daemon's).
//! Each round clones a fresh estimator for each path and times it on this thread's CPU clock;
//! the two paths' estimates are checked equal every round. Writes JSON (`--out`): per speed
//! and case, the medians in ns per sample and their ratio.
//!
//! Then, the same way, `push_block` on the instruction set the chain's vector kernels pick
//! (`tire_dsp::isa`: AVX2 where the CPU has it) against `push_block` held to the build's
//! baseline (`set_vector_extensions(false)`), from samples in memory: the `isa` entry of each
//! speed. All data are simulated.

#[path = "../../benches/common/mod.rs"]
mod common;
#[path = "../../benches/cpu_time/mod.rs"]
#[allow(dead_code)] // only its thread clock; the criterion measurement is the benches'
mod cpu_time;

use std::hint::black_box;

use clap::Parser;
use tire_dsp::isa::{Isa, set_vector_extensions};
use tire_dsp::{ChainConfig, Sample, Values};
use tire_nn::Estimator;

use common::median;
use cpu_time::thread_cpu_ns;

/// The chain's block path against one push per sample, alternating in one process (simulated
/// data; JSON summary).
#[derive(Debug, Parser)]
struct Args {
    /// Rounds per speed (each times both paths once).
    #[arg(long, default_value_t = 15)]
    rounds: usize,
    /// JSON file to write.
    #[arg(long)]
    out: Option<std::path::PathBuf>,
}

/// What the timed loop starts from.
#[derive(Debug, Clone, Copy)]
enum Mode {
    /// Chain samples already in memory (as the Python package has them: two float arrays,
    /// converted by a cast).
    Samples,
    /// Wire counts converted to chain samples inside the timed loop (as the daemon converts a
    /// frame's samples): in the per-sample path that conversion overlaps the smoothing's
    /// latency, in the block path it does not.
    Counts,
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Mode::Samples => "samples",
            Mode::Counts => "counts",
        }
    }
}

/// `push_block` on the instruction set the vector kernels pick against the baseline,
/// alternating; the estimates checked equal every round.
fn compare_isa(estimator: &Estimator, samples: &[Sample], rounds: usize) -> serde_json::Value {
    let active = set_vector_extensions(true);
    let (mut fast, mut base) = (Vec::new(), Vec::new());
    let mut reference: Option<Vec<u32>> = None;
    for round in 0..rounds {
        for on in [round % 2 == 0, round % 2 == 1] {
            set_vector_extensions(on);
            let mut est = estimator.clone();
            let mut mus = Vec::with_capacity(1024);
            let t0 = thread_cpu_ns();
            for b in samples.chunks(tire_io::MAX_SAMPLES_PER_FRAME) {
                est.push_block(black_box(b), |_, e| mus.push(e.mu.to_bits()));
            }
            let ns = (thread_cpu_ns() - t0) as f64 / samples.len() as f64;
            if on { &mut fast } else { &mut base }.push(ns);
            match &reference {
                None => reference = Some(mus),
                Some(r) => assert_eq!(&mus, r, "the instruction sets gave different estimates"),
            }
        }
    }
    set_vector_extensions(true);
    let (f, b) = (median(fast), median(base));
    let estimates = reference.map_or(0, |r| r.len());
    eprintln!(
        "  push_block on {} {f:.1} ns/sample, on {} {b:.1} ns/sample ({:.2}x), {estimates} \
         estimates",
        active.name(),
        Isa::Baseline.name(),
        b / f
    );
    serde_json::json!({
        "active_isa": active.name(),
        "active_ns_per_sample": f,
        "baseline_ns_per_sample": b,
        "ratio_baseline_over_active": b / f,
        "estimates": estimates,
        "rounds": rounds,
    })
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let estimator = Estimator::new(common::network(), &ChainConfig::default())?;
    let mut speeds = serde_json::Map::new();
    for kmh in [20.0, 50.0] {
        let counts = common::simulated_counts(kmh, 60.0, 61);
        let samples: Vec<Sample> = counts.iter().map(common::to_sample).collect();
        // The same samples as two arrays of values, as the Python package holds them.
        let radial: Vec<f32> = samples.iter().map(|s| s.radial_mps2).collect();
        let strain: Vec<f32> = samples.iter().map(|s| s.strain_ue).collect();
        let values = Values {
            radial_mps2: &radial,
            strain_ue: &strain,
        };
        let per_ns = |t0: u64| (thread_cpu_ns() - t0) as f64 / samples.len() as f64;
        let mut modes = serde_json::Map::new();
        for mode in [Mode::Samples, Mode::Counts] {
            let (mut single, mut block) = (Vec::new(), Vec::new());
            let mut reference: Option<Vec<u32>> = None;
            for round in 0..args.rounds {
                // Alternate which path goes first, so neither always runs on a warmer cache.
                for path in [round % 2, 1 - round % 2] {
                    let mut est = estimator.clone();
                    let mut mus = Vec::with_capacity(1024);
                    let t0 = thread_cpu_ns();
                    if path == 0 {
                        let mut push = |s: Sample| {
                            if let Some(e) = est.push(s) {
                                mus.push(e.mu.to_bits());
                            }
                        };
                        match mode {
                            Mode::Samples => samples.iter().for_each(|s| push(black_box(*s))),
                            Mode::Counts => counts
                                .iter()
                                .for_each(|r| push(common::to_sample(black_box(r)))),
                        }
                        single.push(per_ns(t0));
                    } else {
                        match mode {
                            Mode::Samples => {
                                est.push_samples(black_box(&values), |_, e| {
                                    mus.push(e.mu.to_bits())
                                });
                            }
                            Mode::Counts => {
                                common::for_frame_blocks(black_box(&counts), |f| {
                                    common::push_frame(&mut est, f, |_, e| {
                                        mus.push(e.mu.to_bits())
                                    });
                                });
                            }
                        }
                        block.push(per_ns(t0));
                    }
                    match &reference {
                        None => reference = Some(mus),
                        Some(r) => assert_eq!(&mus, r, "the two paths gave different estimates"),
                    }
                }
            }
            let (s, b) = (median(single), median(block));
            let estimates = reference.map_or(0, |r| r.len());
            eprintln!(
                "{kmh} km/h, {}: push {s:.1} ns/sample, push_block {b:.1} ns/sample ({:.2}x), \
                 {estimates} estimates",
                mode.name(),
                s / b
            );
            modes.insert(
                mode.name().to_owned(),
                serde_json::json!({
                    "push_ns_per_sample": s,
                    "push_block_ns_per_sample": b,
                    "ratio_push_over_block": s / b,
                    "estimates": estimates,
                    "rounds": args.rounds,
                }),
            );
        }
        modes.insert(
            "isa".to_owned(),
            compare_isa(&estimator, &samples, args.rounds),
        );
        speeds.insert(format!("{kmh:.0}kmh"), serde_json::Value::Object(modes));
    }
    let doc = serde_json::json!({
        "data": "simulated (tire-sim), the criterion chain bench's minute",
        "block_samples": tire_io::MAX_SAMPLES_PER_FRAME,
        "speeds": speeds,
    });
    if let Some(path) = args.out {
        std::fs::write(path, serde_json::to_string_pretty(&doc)?)?;
    }
    Ok(())
}
