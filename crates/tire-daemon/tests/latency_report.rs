//! The daemon's own latency report (`--latency-report`): timestamps taken inside the daemon,
//! checked against what a subscriber in this process sees. Two wheels on the built-in
//! simulated sensor node (simulated data), read through the serial path, so every estimate
//! has a host receive time.

mod common;

use std::path::PathBuf;
use std::time::Duration;

use common::{Daemon, collect, unique_service};
use tire_daemon::monotonic_ns;
use tire_daemon::publish::{EstimateSubscriber, StatusSubscriber};

/// A config file in `dir` with two simulated wheels (the built-in node, read through the
/// serial path) at `speed_kmh`, seeds `seed` and `seed + 1`, publishing on `service`.
fn two_sim_wheels(dir: &std::path::Path, service: &str, speed_kmh: f64, seed: u64) -> PathBuf {
    let mut toml = common::model_and_publish_toml(&common::any_model(), service);
    for i in 0..2 {
        toml += &format!(
            "\n[[wheel]]\nname = \"W{i}\"\nindex = {i}\nsource = {{ kind = \"sim\", scenario = \"paper-constant\", speed_kmh = {speed_kmh:?}, seed = {} }}\n",
            seed + i
        );
    }
    let config = dir.join("daemon.toml");
    std::fs::write(&config, toml).unwrap();
    config
}

#[test]
fn latency_report_counts_every_estimate_and_stays_below_what_subscribers_see() {
    let service = unique_service("latency");
    let node = common::test_node();
    let sub = EstimateSubscriber::new(&node, &service).unwrap();

    let dir = tempfile::tempdir().unwrap();
    let config = two_sim_wheels(dir.path(), &service, 40.0, 7);
    let report = dir.path().join("latency.json");
    let daemon = Daemon::start(
        &config,
        &[
            "--duration",
            "5",
            "--latency-report",
            report.to_str().unwrap(),
        ],
    );

    // Receive time of every estimate, on the same clock as the payload's monotonic_ns.
    let mut seen: Vec<(u64, u64)> = Vec::new();
    let _ = collect(&sub, Duration::from_secs(8), |all| {
        let now = monotonic_ns();
        while seen.len() < all.len() {
            seen.push((all[seen.len()].monotonic_ns, now));
        }
        // The daemon stops by itself after 5 s; collect until well after that.
        false
    });
    let (status, stderr) = daemon.wait(Duration::from_secs(10));
    assert!(
        status.is_some_and(|s| s.success()),
        "daemon failed: {stderr}"
    );
    assert!(seen.len() >= 10, "only {} estimates", seen.len());

    let text = std::fs::read_to_string(&report).expect("latency report written at shutdown");
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let total = &json["receive_to_publish"];
    // Every estimate published had a receive time (serial path), and was recorded once.
    assert_eq!(total["n"].as_u64(), Some(seen.len() as u64), "{text}");
    for part in [
        "receive_to_publish",
        "queue_wait",
        "process_and_publish",
        "publish_call",
        "receive_to_publish_call",
    ] {
        let p = &json[part];
        let (p50, p99, max) = (
            p["p50_ns"].as_u64().unwrap(),
            p["p99_ns"].as_u64().unwrap(),
            p["max_ns"].as_u64().unwrap(),
        );
        assert!(0 < p50 && p50 <= p99 && p99 <= max, "{part}: {text}");
    }
    // Per estimate, receive → publish is the sum of its two parts, so each part's maximum is
    // at most the total's and the total's at most the sum of the parts' (HdrHistogram keeps
    // three significant digits, hence the 0.2 % slack).
    let q = |part: &str, key: &str| json[part][key].as_u64().unwrap() as f64;
    let slack = 1.002;
    assert!(
        q("queue_wait", "max_ns") <= q("receive_to_publish", "max_ns") * slack,
        "{text}"
    );
    assert!(q("process_and_publish", "max_ns") <= q("receive_to_publish", "max_ns") * slack);
    // The publish call is a part of process and publish, estimate by estimate.
    assert!(q("publish_call", "max_ns") <= q("process_and_publish", "max_ns") * slack);
    assert!(q("publish_call", "p50_ns") <= q("process_and_publish", "p50_ns") * slack);
    // Received → the call made is the total without the call, estimate by estimate.
    assert!(q("receive_to_publish_call", "max_ns") <= q("receive_to_publish", "max_ns") * slack);
    assert!(
        q("receive_to_publish", "max_ns")
            <= (q("receive_to_publish_call", "max_ns") + q("publish_call", "max_ns")) * slack
    );
    assert!(
        q("receive_to_publish", "max_ns")
            <= (q("queue_wait", "max_ns") + q("process_and_publish", "max_ns")) * slack,
        "{text}"
    );
    // Against this process: no estimate is stamped after it was received here, and every
    // estimate's queue wait passed before it was sent, so the latency seen here is longer
    // estimate by estimate — hence at every quantile. (Not so for receive → publish: the
    // daemon stamps after `publish_estimate` returns, which may be after our receipt.)
    assert!(seen.iter().all(|&(m, r)| m <= r));
    let mut here: Vec<u64> = seen.iter().map(|&(m, r)| r - m).collect();
    here.sort_unstable();
    let nearest_rank =
        |p: f64| here[((p * here.len() as f64).ceil() as usize).clamp(1, here.len()) - 1] as f64;
    assert!(
        q("queue_wait", "p50_ns") <= nearest_rank(0.5) * slack,
        "{text}"
    );
    assert!(
        q("queue_wait", "max_ns") <= nearest_rank(1.0) * slack,
        "{text}"
    );
    // The summary line is in the log.
    assert!(stderr.contains("receive→publish"), "{stderr}");
}

/// What [`run_two_wheels`] saw: the estimates, the latency report, the daemon's stderr and
/// the publication times (`monotonic_ns`) of every status received.
type TwoWheelRun = (
    Vec<tire_daemon::payload::EstimatePayload>,
    serde_json::Value,
    String,
    Vec<u64>,
);

/// Two simulated wheels at 50 km/h for 5 s with `extra` arguments.
fn run_two_wheels(extra: &[&str]) -> TwoWheelRun {
    let service = unique_service("two-wheels");
    let node = common::test_node();
    let sub = EstimateSubscriber::new(&node, &service).unwrap();
    let status = StatusSubscriber::new(&node, &format!("{service}/status")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let config = two_sim_wheels(dir.path(), &service, 50.0, 11);
    let report = dir.path().join("latency.json");
    let mut args = vec![
        "--duration",
        "5",
        "--latency-report",
        report.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let daemon = Daemon::start(&config, &args);
    let mut statuses = Vec::new();
    // The estimates' wait returns at least every 100 ms: the status buffer holds 2 s.
    let seen = collect(&sub, Duration::from_secs(8), |_| {
        while let Ok(Some(s)) = status.subscriber.receive() {
            statuses.push(s.monotonic_ns);
        }
        false
    });
    let (exit, stderr) = daemon.wait(Duration::from_secs(10));
    assert!(exit.is_some_and(|s| s.success()), "daemon failed: {stderr}");
    let json = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    (seen, json, stderr, statuses)
}

/// [`run_two_wheels`] with `extra` (`what` it adds, for messages) beside a run without: the
/// same estimates per wheel within a pass or two (the node starts at a slightly different
/// time in each run), each recorded in the latency report. The report, stderr and status
/// times of the run with `extra`.
fn beside_a_plain_run(extra: &[&str], what: &str) -> (serde_json::Value, String, Vec<u64>) {
    let (plain, ..) = run_two_wheels(&[]);
    let (other, json, stderr, statuses) = run_two_wheels(extra);
    for w in 0..2 {
        let count = |v: &[tire_daemon::payload::EstimatePayload]| {
            v.iter().filter(|e| e.wheel == w).count() as i64
        };
        let (a, b) = (count(&plain), count(&other));
        assert!(a >= 5, "wheel {w}: {a} estimates without {what}");
        assert!(
            (a - b).abs() <= 2,
            "wheel {w}: {a} estimates without {what}, {b} with"
        );
    }
    assert_eq!(
        json["receive_to_publish"]["n"].as_u64(),
        Some(other.len() as u64)
    );
    (json, stderr, statuses)
}

#[test]
fn with_an_idle_hold_no_estimate_is_lost_and_none_comes_from_a_held_read() {
    let (json, stderr, _) = beside_a_plain_run(&["--idle-hold-ms", "14"], "a hold");
    assert_eq!(json["from_held_reads"].as_u64(), Some(0), "{json}");
    assert!(stderr.contains("; 0 from held reads"), "{stderr}");
}

#[test]
fn with_a_read_budget_no_estimate_is_lost_and_the_status_keeps_its_period() {
    let (_, _, statuses) = beside_a_plain_run(&["--read-budget-ms", "14"], "a budget");
    // A status waits for a wake-up that comes anyway, at most the longest hold (3 budgets,
    // 42 ms) late, and the next is due a period (100 ms) after the last was due: over the
    // run the period holds. Stale changes at start and end add statuses of their own, so the
    // steady middle is counted.
    let (first, last) = (statuses[0], *statuses.last().unwrap());
    let steady: Vec<u64> = statuses
        .iter()
        .copied()
        .filter(|&t| t >= first + 1_000_000_000 && t <= last - 500_000_000)
        .collect();
    let span_ms = (steady.last().unwrap() - steady[0]) as f64 / 1e6;
    let mean_ms = span_ms / (steady.len() - 1) as f64;
    assert!(
        (90.0..=110.0).contains(&mean_ms),
        "mean status interval {mean_ms:.1} ms over {span_ms:.0} ms"
    );
    // Due every 100 ms, each up to 42 ms late, plus the scheduler's delay on a shared box.
    let longest_ms = steady
        .windows(2)
        .map(|w| (w[1] - w[0]) as f64 / 1e6)
        .fold(0.0, f64::max);
    assert!(
        longest_ms < 100.0 + 42.0 + 50.0,
        "a status came {longest_ms:.1} ms after the last"
    );
}
