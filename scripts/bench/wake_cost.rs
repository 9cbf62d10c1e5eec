//! What a wake-up costs the chain: the same work timed right after the loop's sleep and right
//! after the previous batch, alternating in one process.
//!
//! The daemon's loop sleeps between reads (a read budget B: B ms; without one, the time
//! between frames). While it sleeps, the machine runs other work, and what the chain had in
//! the core's caches, TLBs and branch predictors is gone when it wakes. The criterion chain
//! bench streams one wheel back to back and never sees that; the daemon pays it at every
//! wake-up. Here four wheels (four estimators, as the daemon holds) each take B ms of
//! simulated samples at 50 km/h, in daemon frames of 27 samples (layout 1, `push_samples` as
//! the daemon pushes a frame): once right after sleeping B ms (*after a sleep*), then again
//! at once (*back to back*), every cycle, on this thread's CPU clock. The medians per sample
//! and their difference as CPU time per wake-up (the four wheels' batches) are written as
//! JSON (`--out`). All data are simulated (tire-sim).

#[path = "../../benches/common/mod.rs"]
mod common;
#[path = "../../benches/cpu_time/mod.rs"]
#[allow(dead_code)] // only its thread clock; the criterion measurement is the benches'
mod cpu_time;

use std::time::Duration;

use clap::Parser;
use tire_dsp::ChainConfig;
use tire_io::RawSample;
use tire_nn::Estimator;

use common::median;
use cpu_time::thread_cpu_ns;

/// Command line.
#[derive(Debug, Parser)]
struct Args {
    /// Sleeps to measure, ms (each also the batch a wheel takes per wake-up).
    #[arg(long, value_delimiter = ',', default_values_t = [2u64, 5, 14])]
    sleep_ms: Vec<u64>,
    /// Cycles per sleep (each times one batch after the sleep and one back to back).
    #[arg(long, default_value_t = 300)]
    cycles: usize,
    /// JSON file to write.
    #[arg(long)]
    out: Option<std::path::PathBuf>,
}

/// Samples per daemon frame in the load test's layout (layout 1).
const FRAME_SAMPLES: usize = 27;
/// Wheels, as in the daemon load test.
const WHEELS: usize = 4;

/// The wheels' streams: wheel `w` reads `counts` from its own offset, wrapping.
struct Streams<'a> {
    counts: &'a [RawSample],
    next: [usize; WHEELS],
}

impl Streams<'_> {
    /// `per_wheel` samples through every wheel; the CPU time per sample, ns.
    fn batch(&mut self, wheels: &mut [Estimator], per_wheel: usize, estimates: &mut usize) -> f64 {
        let t0 = thread_cpu_ns();
        for (w, est) in wheels.iter_mut().enumerate() {
            let mut left = per_wheel;
            while left > 0 {
                if self.next[w] + FRAME_SAMPLES > self.counts.len() {
                    self.next[w] = 0;
                }
                let n = left.min(FRAME_SAMPLES);
                let frame = &self.counts[self.next[w]..self.next[w] + n];
                common::push_frame(est, frame, |_, _| *estimates += 1);
                self.next[w] += n;
                left -= n;
            }
        }
        (thread_cpu_ns() - t0) as f64 / (WHEELS * per_wheel) as f64
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let estimator = Estimator::new(common::network(), &ChainConfig::default())?;
    let counts = common::simulated_counts(50.0, 30.0, 61);
    let mut results = serde_json::Map::new();
    for &ms in &args.sleep_ms {
        let mut wheels: Vec<Estimator> = (0..WHEELS).map(|_| estimator.clone()).collect();
        // Apart by a quarter revolution or so, as four unsynchronised wheels are.
        let mut streams = Streams {
            counts: &counts,
            next: core::array::from_fn(|w| w * 293 * FRAME_SAMPLES % counts.len()),
        };
        let per_wheel = (common::SAMPLE_RATE_HZ as u64 * ms / 1000) as usize;
        let (mut slept, mut hot, mut estimates) = (Vec::new(), Vec::new(), 0usize);
        // Two seconds of stream first: the chains lock on to the passes.
        for _ in 0..(2000 / ms.max(1)) {
            streams.batch(&mut wheels, per_wheel, &mut estimates);
        }
        estimates = 0;
        for _ in 0..args.cycles {
            std::thread::sleep(Duration::from_millis(ms));
            slept.push(streams.batch(&mut wheels, per_wheel, &mut estimates));
            hot.push(streams.batch(&mut wheels, per_wheel, &mut estimates));
        }
        let (s, h) = (median(slept), median(hot));
        let extra_us = (s - h) * (WHEELS * per_wheel) as f64 / 1e3;
        eprintln!(
            "{ms} ms: after a sleep {s:.1} ns/sample, back to back {h:.1} ns/sample ({:.2}x; \
             {extra_us:.1} µs more per wake-up of {} samples), {estimates} estimates",
            s / h,
            WHEELS * per_wheel
        );
        results.insert(
            ms.to_string(),
            serde_json::json!({
                "sleep_ms": ms,
                "samples_per_wheel": per_wheel,
                "wheels": WHEELS,
                "after_sleep_ns_per_sample": s,
                "back_to_back_ns_per_sample": h,
                "ratio": s / h,
                "extra_us_per_wake_up": extra_us,
                "cycles": args.cycles,
                "estimates": estimates,
            }),
        );
    }
    let json =
        serde_json::json!({ "speed_kmh": 50.0, "frame_samples": FRAME_SAMPLES, "sleeps": results });
    match &args.out {
        Some(p) => std::fs::write(p, serde_json::to_string_pretty(&json)?)?,
        None => println!("{}", serde_json::to_string_pretty(&json)?),
    }
    Ok(())
}
