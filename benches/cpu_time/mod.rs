//! A criterion measurement on the calling thread's CPU clock (`CLOCK_THREAD_CPUTIME_ID`).
//!
//! Why: the benchmark machine is shared (2 cores, several builds at once), and wall time
//! then measures how often the scheduler let us run, not what the code costs. Thread CPU
//! time counts only the time this thread was on a core. It does not remove every effect of
//! sharing (caches and memory bandwidth are still shared), so the load average is recorded
//! next to the numbers. Set `BENCH_CLOCK=wall` to measure wall time instead.

use std::time::Duration;

use criterion::Criterion;
use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use rustix::time::{ClockId, clock_gettime};

/// Thread CPU time, formatted like wall time.
#[derive(Debug, Default, Clone, Copy)]
pub struct ThreadCpuTime {
    /// Measure `CLOCK_MONOTONIC` instead (`BENCH_CLOCK=wall`).
    wall: bool,
}

/// Borrowed for its duration formatter only.
static WALL: WallTime = WallTime;

/// This thread's CPU time, ns.
#[allow(dead_code)] // benches/chain.rs reads it directly; stages.rs does not
pub fn thread_cpu_ns() -> u64 {
    let t = clock_gettime(ClockId::ThreadCPUTime);
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}

fn wall_ns() -> u64 {
    let t = clock_gettime(ClockId::Monotonic);
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}

impl ThreadCpuTime {
    /// CPU time unless the environment asks for wall time (`BENCH_CLOCK=wall`).
    pub fn from_env() -> Self {
        Self {
            wall: std::env::var("BENCH_CLOCK").is_ok_and(|v| v == "wall"),
        }
    }

    fn now(&self) -> u64 {
        if self.wall {
            wall_ns()
        } else {
            thread_cpu_ns()
        }
    }
}

impl Measurement for ThreadCpuTime {
    type Intermediate = u64;
    type Value = Duration;

    fn start(&self) -> u64 {
        self.now()
    }
    fn end(&self, start: u64) -> Duration {
        Duration::from_nanos(self.now().saturating_sub(start))
    }
    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }
    fn zero(&self) -> Duration {
        Duration::ZERO
    }
    fn to_f64(&self, v: &Duration) -> f64 {
        v.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        WALL.formatter()
    }
}

/// The criterion configuration of every bench here: short runs (the machine is shared),
/// small samples, thread CPU time. Command-line options (`--measurement-time` ...) override.
pub fn criterion() -> Criterion<ThreadCpuTime> {
    Criterion::default()
        .with_measurement(ThreadCpuTime::from_env())
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(2))
        .sample_size(10)
}
