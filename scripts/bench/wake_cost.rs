//! What a wake-up costs: the same work timed right after the loop's pause and right after
//! the previous batch, alternating in one process.
//!
//! The daemon's loop sleeps between reads (a read budget B: B ms; without one, the time
//! between frames). The criterion chain bench streams one wheel back to back and never sees
//! what a pause does; the daemon pays it at every wake-up. Two measurements:
//!
//! - **The chain**: four wheels (four estimators, as the daemon holds) each take B ms of
//!   simulated samples at 50 km/h, in daemon frames of 27 samples (layout 1, `push_samples` as
//!   the daemon pushes a frame): right after sleeping B ms (*after a sleep*), at once again
//!   (*back to back*), and right after spinning B ms in user space (*after spinning*: the CPU
//!   busy the whole time, so no idle state and no other task of ours is involved), every
//!   cycle, on this thread's CPU clock.
//! - **One system call**: a datagram `send` on a private socket pair (the call iceoryx2's
//!   notification makes, here to a socket that no process waits on, so no other process is
//!   woken), after the same three, wall-clock.
//!
//! The medians per sample (and their difference as CPU time per wake-up of the four wheels'
//! batches) and the system call's p50 / p99 are written as JSON (`--out`). All data are
//! simulated (tire-sim).

#[path = "../../benches/common/mod.rs"]
mod common;
#[path = "../../benches/cpu_time/mod.rs"]
#[allow(dead_code)] // only its thread clock; the criterion measurement is the benches'
mod cpu_time;
#[path = "latency_common.rs"]
mod latency_common;

use std::os::unix::net::UnixDatagram;
use std::time::{Duration, Instant};

use clap::Parser;
use tire_dsp::ChainConfig;
use tire_io::RawSample;
use tire_nn::Estimator;

use common::median;
use cpu_time::thread_cpu_ns;

/// What a wake-up costs: the chain and one datagram send, right after a sleep, right after a
/// spin as long, and back to back (simulated data; JSON summary).
#[derive(Debug, Parser)]
struct Args {
    /// Sleeps to measure, ms (each also the batch a wheel takes per wake-up).
    #[arg(long, value_delimiter = ',', default_values_t = [2u64, 5, 14])]
    sleep_ms: Vec<u64>,
    /// Cycles per sleep (each times one batch after the sleep, one back to back and one after
    /// spinning as long).
    #[arg(long, default_value_t = 300)]
    cycles: usize,
    /// Pauses before the system call, ms (36: the pace of four wheels' estimates at 50 km/h,
    /// the interval between the daemon's notifications).
    #[arg(long, value_delimiter = ',', default_values_t = [2u64, 5, 14, 36])]
    syscall_ms: Vec<u64>,
    /// Cycles per pause of the system call.
    #[arg(long, default_value_t = 200)]
    syscall_cycles: usize,
    /// JSON file to write.
    #[arg(long)]
    out: Option<std::path::PathBuf>,
}

/// Samples per daemon frame in the load test's layout (layout 1).
const FRAME_SAMPLES: usize = 27;
/// Wheels, as in the daemon load test.
const WHEELS: usize = 4;

/// How the loop waits before the measured work.
#[derive(Clone, Copy)]
enum Pause {
    /// `std::thread::sleep`: the thread blocks, the CPU may go idle.
    Sleep,
    /// A user-space busy loop: the thread keeps its CPU the whole time.
    Spin,
}

impl Pause {
    fn wait(self, ms: u64) {
        let d = Duration::from_millis(ms);
        match self {
            Self::Sleep => std::thread::sleep(d),
            Self::Spin => {
                let t = Instant::now();
                while t.elapsed() < d {
                    std::hint::spin_loop();
                }
            }
        }
    }
}

/// One datagram send on `tx`, wall-clock ns.
fn timed_send(tx: &UnixDatagram) -> std::io::Result<u64> {
    let t = Instant::now();
    tx.send(b"estimate")?;
    Ok(t.elapsed().as_nanos() as u64)
}

/// The system call after each pause and back to back, `cycles` times per pause: p50 / p99, µs.
fn syscall_cost(ms: u64, cycles: usize) -> std::io::Result<serde_json::Value> {
    let (tx, rx) = UnixDatagram::pair()?;
    let mut buf = [0u8; 16];
    let (mut slept, mut spun, mut hot) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..cycles {
        Pause::Sleep.wait(ms);
        slept.push(timed_send(&tx)?);
        hot.push(timed_send(&tx)?);
        Pause::Spin.wait(ms);
        spun.push(timed_send(&tx)?);
        for _ in 0..3 {
            rx.recv(&mut buf)?;
        }
    }
    let q = |v: &mut Vec<u64>| {
        v.sort_unstable();
        let us = |p| latency_common::percentile(v, p) as f64 / 1e3;
        serde_json::json!({ "p50_us": us(0.5), "p99_us": us(0.99) })
    };
    Ok(serde_json::json!({
        "sleep_ms": ms,
        "cycles": cycles,
        "after_sleep": q(&mut slept),
        "after_spin": q(&mut spun),
        "back_to_back": q(&mut hot),
    }))
}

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
    let (mut results, mut syscalls) = (serde_json::Map::new(), serde_json::Map::new());
    for &ms in &args.sleep_ms {
        let mut wheels: Vec<Estimator> = (0..WHEELS).map(|_| estimator.clone()).collect();
        // Apart by a quarter revolution or so, as four unsynchronised wheels are.
        let mut streams = Streams {
            counts: &counts,
            next: core::array::from_fn(|w| w * 293 * FRAME_SAMPLES % counts.len()),
        };
        let per_wheel = (common::SAMPLE_RATE_HZ as u64 * ms / 1000) as usize;
        let (mut slept, mut spun, mut hot, mut estimates) =
            (Vec::new(), Vec::new(), Vec::new(), 0usize);
        // Two seconds of stream first: the chains lock on to the passes.
        for _ in 0..(2000 / ms.max(1)) {
            streams.batch(&mut wheels, per_wheel, &mut estimates);
        }
        estimates = 0;
        for _ in 0..args.cycles {
            Pause::Sleep.wait(ms);
            slept.push(streams.batch(&mut wheels, per_wheel, &mut estimates));
            hot.push(streams.batch(&mut wheels, per_wheel, &mut estimates));
            Pause::Spin.wait(ms);
            spun.push(streams.batch(&mut wheels, per_wheel, &mut estimates));
        }
        let (s, p, h) = (median(slept), median(spun), median(hot));
        let extra_us = (s - h) * (WHEELS * per_wheel) as f64 / 1e3;
        eprintln!(
            "{ms} ms: after a sleep {s:.1} ns/sample, after spinning {p:.1}, back to back {h:.1} \
             ({:.2}x, {:.2}x; {extra_us:.1} µs more per wake-up of {} samples), {estimates} estimates",
            s / h,
            p / h,
            WHEELS * per_wheel
        );
        results.insert(
            ms.to_string(),
            serde_json::json!({
                "sleep_ms": ms,
                "samples_per_wheel": per_wheel,
                "wheels": WHEELS,
                "after_sleep_ns_per_sample": s,
                "after_spin_ns_per_sample": p,
                "back_to_back_ns_per_sample": h,
                "ratio": s / h,
                "spin_ratio": p / h,
                "extra_us_per_wake_up": extra_us,
                "cycles": args.cycles,
                "estimates": estimates,
            }),
        );
    }
    for &ms in &args.syscall_ms {
        let sys = syscall_cost(ms, args.syscall_cycles)?;
        eprintln!("{ms} ms: one send {sys}");
        syscalls.insert(ms.to_string(), sys);
    }
    let json = serde_json::json!({
        "speed_kmh": 50.0,
        "frame_samples": FRAME_SAMPLES,
        "sleeps": results,
        "syscall": syscalls,
    });
    match &args.out {
        Some(p) => std::fs::write(p, serde_json::to_string_pretty(&json)?)?,
        None => println!("{}", serde_json::to_string_pretty(&json)?),
    }
    Ok(())
}
