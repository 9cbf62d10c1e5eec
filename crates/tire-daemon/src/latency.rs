//! The daemon's own latency, measured inside the process on `CLOCK_MONOTONIC`.
//!
//! Five intervals per published estimate, each in its own histogram (HdrHistogram, three
//! significant digits, memory fixed at start-up, so recording never allocates):
//!
//! - **receive → publish**: from the return of the poller's wait that reported the serial
//!   device holding the pass's *last* bytes readable (the bytes were in the kernel by then)
//!   to the moment `publish_estimate` returned. This is the daemon's whole share of the
//!   latency but for the loop's wake-up itself (the kernel's time from the bytes arriving to
//!   the wait returning, which no timestamp inside the process can see; docs/performance.md
//!   measures it from the writer's side). The Savitzky–Golay lag (25 samples = 3.125 ms at
//!   8 kHz) and the edge detector's look-ahead come before the last sample of the pass is
//!   *needed* and are reported separately (they are sample counts, not host time).
//! - **queue wait**: the wait returned → the loop read the bytes (the time the device waited
//!   behind the other wheels' work in the same pass);
//! - **process + publish**: read → `publish_estimate` returned (decode, chain, net,
//!   write/send/notify; the estimate's sample was loaned before the loop's wait, by
//!   `DaemonPublisher::prepare_estimate`, unless an earlier estimate of the same wake-up
//!   took it, in which case the call loans its own);
//! - **publish call**: that call alone (write, send, and the notification: a datagram to each
//!   listener's process; like any system call its cost grows with the pause before it, see
//!   the *one system call* rows of docs/performance.md);
//! - **receive → publish call**: receive → the call made, the daemon's own part (receive →
//!   publish less the call).
//!
//! BLE notifications start at their receive time on the BLE thread, so their queue wait
//! includes the hand-over between threads. Inputs without a host receive time (MCAP replay)
//! are not recorded.

use std::path::Path;

use hdrhistogram::Histogram;
use serde_json::{Value, json};

/// Longest interval the histograms resolve, ns (10 s); longer ones saturate to it.
const MAX_NS: u64 = 10_000_000_000;

/// One interval's distribution, ns.
#[derive(Debug, Clone)]
pub struct Interval {
    hist: Histogram<u64>,
}

impl Interval {
    fn new() -> Self {
        Self {
            // Bounds and precision are constants that HdrHistogram accepts.
            hist: Histogram::new_with_bounds(1, MAX_NS, 3).expect("valid histogram bounds"),
        }
    }

    /// Records one interval, ns (saturating at 10 s; never allocates).
    #[inline]
    pub fn record(&mut self, ns: u64) {
        self.hist.saturating_record(ns.max(1));
    }

    /// Number of intervals recorded.
    pub fn len(&self) -> u64 {
        self.hist.len()
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.hist.is_empty()
    }

    /// The `q` quantile (0..=1), ns.
    pub fn quantile_ns(&self, q: f64) -> u64 {
        self.hist.value_at_quantile(q)
    }

    fn to_json(&self) -> Value {
        json!({
            "n": self.hist.len(),
            "p50_ns": self.quantile_ns(0.50),
            "p99_ns": self.quantile_ns(0.99),
            "p999_ns": self.quantile_ns(0.999),
            "max_ns": self.hist.max(),
        })
    }
}

/// The daemon's latency histograms.
#[derive(Debug, Clone)]
pub struct LatencyStats {
    /// Last bytes of the pass received → estimate published.
    pub receive_to_publish: Interval,
    /// Received (the wait returned) → read by the processing loop.
    pub queue_wait: Interval,
    /// Read → estimate published.
    pub process_and_publish: Interval,
    /// Of that, the publish call alone (write, send, and the notification that wakes the
    /// subscribers' processes).
    pub publish_call: Interval,
    /// Received → the publish call made: the daemon's own part of receive → published
    /// (everything but the call).
    pub receive_to_publish_call: Interval,
    /// Estimates completed by bytes read at a sweep of a held wheel (the idle hold): their
    /// bytes may have waited up to the hold in the kernel before the times above start.
    pub from_held_reads: u64,
}

impl Default for LatencyStats {
    fn default() -> Self {
        Self {
            receive_to_publish: Interval::new(),
            queue_wait: Interval::new(),
            process_and_publish: Interval::new(),
            publish_call: Interval::new(),
            receive_to_publish_call: Interval::new(),
            from_held_reads: 0,
        }
    }
}

impl LatencyStats {
    /// Records one published estimate: bytes received at `received_ns`, taken by the loop at
    /// `taken_ns`, the publish call made at `publishing_ns` and returned at `published_ns`
    /// (all `CLOCK_MONOTONIC`, ns).
    #[inline]
    pub fn record(
        &mut self,
        received_ns: u64,
        taken_ns: u64,
        publishing_ns: u64,
        published_ns: u64,
    ) {
        self.receive_to_publish
            .record(published_ns.saturating_sub(received_ns));
        self.queue_wait.record(taken_ns.saturating_sub(received_ns));
        self.process_and_publish
            .record(published_ns.saturating_sub(taken_ns));
        self.publish_call
            .record(published_ns.saturating_sub(publishing_ns));
        self.receive_to_publish_call
            .record(publishing_ns.saturating_sub(received_ns));
    }

    /// One line for the log: p50/p99 of each interval in µs.
    pub fn summary_line(&self) -> String {
        let us = |i: &Interval, q: f64| i.quantile_ns(q) as f64 / 1e3;
        format!(
            "latency over {} estimates (µs, p50/p99): receive→publish {:.1}/{:.1}, \
             queue wait {:.1}/{:.1}, process+publish {:.1}/{:.1} (publish call {:.1}/{:.1}); \
             {} from held reads",
            self.receive_to_publish.len(),
            us(&self.receive_to_publish, 0.5),
            us(&self.receive_to_publish, 0.99),
            us(&self.queue_wait, 0.5),
            us(&self.queue_wait, 0.99),
            us(&self.process_and_publish, 0.5),
            us(&self.process_and_publish, 0.99),
            us(&self.publish_call, 0.5),
            us(&self.publish_call, 0.99),
            self.from_held_reads,
        )
    }

    /// The report as JSON (what `--latency-report` writes).
    pub fn to_json(&self) -> Value {
        json!({
            "clock": "CLOCK_MONOTONIC",
            "receive_to_publish": self.receive_to_publish.to_json(),
            "queue_wait": self.queue_wait.to_json(),
            "process_and_publish": self.process_and_publish.to_json(),
            "publish_call": self.publish_call.to_json(),
            "receive_to_publish_call": self.receive_to_publish_call.to_json(),
            "from_held_reads": self.from_held_reads,
        })
    }

    /// Writes [`Self::to_json`] to `path`.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(&self.to_json()).map_err(std::io::Error::other)?;
        std::fs::write(path, text + "\n")
    }
}
