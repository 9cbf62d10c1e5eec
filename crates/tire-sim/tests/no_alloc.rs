//! The per-sample path allocates nothing: an hour-long stream needs O(1) memory.

use std::alloc::System;

use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};
use tire_sim::{Scenario, Simulator};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

// Runs without the libtest harness (`harness = false`): the harness's own threads allocate
// now and then (output capture, timers), which a global counter cannot tell from ours.
fn main() {
    streaming_samples_and_popping_passes_allocates_nothing();
    println!("1 passed, 0 failed");
}

fn streaming_samples_and_popping_passes_allocates_nothing() {
    let mut s = Scenario::paper_braking(50.0, 3);
    s.duration_s = 30.0;
    let mut sim = Simulator::new(&s).unwrap();
    // Warm up across a surface change and a few passes.
    for _ in 0..1000 {
        sim.next();
    }
    let region = Region::new(GLOBAL);
    let mut n = 0u64;
    let mut passes = 0;
    while let Some(x) = sim.next() {
        n += x.accel_counts[2].unsigned_abs() as u64 & 1;
        while sim.pop_pass().is_some() {
            passes += 1;
        }
    }
    let change = region.change();
    assert!(passes > 5 && n > 0);
    assert_eq!(change.allocations, 0, "{change:?}");
    assert_eq!(change.reallocations, 0, "{change:?}");
}
