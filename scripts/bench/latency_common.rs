//! Latency statistics shared by `latency_publisher.rs` and `latency_subscriber.rs`.
#![allow(dead_code)] // each program uses a different subset

use serde_json::{Value, json};

/// Nearest-rank percentile of sorted `v` (`p` in 0..=1).
pub fn percentile(sorted: &[u64], p: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let rank = (p * sorted.len() as f64).ceil().max(1.0) as usize;
    sorted[rank.min(sorted.len()) - 1]
}

/// p50/p99/p99.9/max (ns) plus a log2 histogram of `samples` (ns), as JSON.
pub fn summary(samples: &mut [u64]) -> Value {
    samples.sort_unstable();
    // Buckets [2^k, 2^(k+1)) ns; printed as the lower edge in µs.
    let mut buckets = std::collections::BTreeMap::new();
    for &s in samples.iter() {
        let k = 63 - s.max(1).leading_zeros();
        *buckets.entry(k).or_insert(0u64) += 1;
    }
    let hist: Vec<Value> = buckets
        .iter()
        .map(|(k, n)| json!({"from_us": (1u64 << k) as f64 / 1e3, "count": n}))
        .collect();
    json!({
        "n": samples.len(),
        "p50_ns": percentile(samples, 0.50),
        "p99_ns": percentile(samples, 0.99),
        "p999_ns": percentile(samples, 0.999),
        "max_ns": samples.last().copied().unwrap_or(0),
        "histogram_log2": hist,
    })
}

/// Prints a summary to stderr in µs, one line.
pub fn print_summary(label: &str, s: &Value) {
    let us = |k: &str| s[k].as_u64().unwrap_or(0) as f64 / 1e3;
    eprintln!(
        "{label}: n={} p50={:.1} µs p99={:.1} µs p99.9={:.1} µs max={:.1} µs",
        s["n"],
        us("p50_ns"),
        us("p99_ns"),
        us("p999_ns"),
        us("max_ns")
    );
}
