//! Subscriber half of the cross-process latency benchmark (see `latency_publisher.rs`).
//!
//! Opens the daemon's estimate service with the daemon's own settings
//! (`tire_daemon::publish::EstimateSubscriber`), sleeps on the accompanying iceoryx2 event
//! (no spinning), and records for every estimate `CLOCK_MONOTONIC` at receipt minus the
//! payload's `monotonic_ns` (both processes read the same clock). What that difference means
//! depends on the publisher: the synthetic publisher stamps just before `publish_estimate`
//! (publish → receive); the daemon and the pipeline publisher stamp when the input bytes
//! were handed to the per-wheel processor (input → receive).
//!
//! Terminal 1: `cargo run --release --example latency-subscriber -- --service bench/x`
//! Terminal 2: `cargo run --release --example latency-publisher -- synthetic --service bench/x`

#[path = "latency_common.rs"]
mod latency_common;

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::Parser;
use iceoryx2::prelude::*;
use tire_daemon::monotonic_ns;
use tire_daemon::payload::MAX_WHEELS;
use tire_daemon::publish::EstimateSubscriber;

/// Receives EstimatePayloads and writes a latency summary (JSON).
#[derive(Debug, Parser)]
struct Args {
    /// Estimate service name (unique per run).
    #[arg(long)]
    service: String,
    /// Write the JSON summary here (default: stdout).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Stop after this long without an estimate, once at least one has arrived.
    #[arg(long, default_value_t = 2000)]
    idle_exit_ms: u64,
    /// Stop after this long in any case.
    #[arg(long, default_value_t = 300.0)]
    max_s: f64,
    /// Label stored in the JSON.
    #[arg(long, default_value = "publish_to_receive")]
    label: String,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    set_log_level_from_env_or(LogLevel::Error);
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()?;
    let sub = EstimateSubscriber::new(&node, &args.service)?;
    let started_ns = monotonic_ns();
    // The orchestrating script waits for this line before starting the publisher.
    println!("ready");
    std::io::stdout().flush()?;

    let mut latencies = Vec::with_capacity(1 << 16);
    let mut next_seq: [Option<u64>; MAX_WHEELS] = [None; MAX_WHEELS];
    let (mut lost, mut stale_history, mut wakeups) = (0u64, 0u64, 0u64);
    let deadline = Instant::now() + Duration::from_secs_f64(args.max_s);
    let mut last_rx = None::<Instant>;
    while node.wait(Duration::ZERO).is_ok() && Instant::now() < deadline {
        // Sleep on the event; iceoryx2 wakes us when the publisher notifies.
        if sub
            .listener
            .timed_wait(|_| {}, Duration::from_millis(100))
            .is_ok()
        {
            wakeups += 1;
        }
        while let Ok(Some(sample)) = sub.subscriber.receive() {
            let now = monotonic_ns();
            let e = *sample;
            drop(sample);
            if e.monotonic_ns < started_ns {
                // Service history from before we connected: not a latency.
                stale_history += 1;
                continue;
            }
            latencies.push(now.saturating_sub(e.monotonic_ns));
            let w = e.wheel as usize % MAX_WHEELS;
            if let Some(expected) = next_seq[w] {
                lost += e.sequence.saturating_sub(expected);
            }
            next_seq[w] = Some(e.sequence + 1);
            last_rx = Some(Instant::now());
        }
        if last_rx.is_some_and(|t| t.elapsed() > Duration::from_millis(args.idle_exit_ms)) {
            break;
        }
    }
    let mut s = latency_common::summary(&mut latencies);
    s["label"] = args.label.clone().into();
    s["lost"] = lost.into();
    s["skipped_history"] = stale_history.into();
    s["wakeups"] = wakeups.into();
    latency_common::print_summary(&format!("subscriber {}", args.label), &s);
    let text = serde_json::to_string_pretty(&s)?;
    match &args.out {
        Some(p) => std::fs::write(p, text)?,
        None => println!("{text}"),
    }
    Ok(())
}
