//! Acceptance: two wheels on serial devices that are pty slaves fed by this process (the
//! simulator through `tire_io::sim::SimulatedNode`). Killing one master makes
//! that wheel stale in the status service within 200 ms and it publishes nothing new, while
//! the other wheel goes on.

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use common::{Daemon, unique_service};
use tire_daemon::payload::SourceState;
use tire_daemon::publish::{EstimateSubscriber, StatusSubscriber};
use tire_io::node::Pacing;
use tire_io::sim::SimulatedNode;
use tire_io::{EncoderConfig, WheelPosition};
use tire_sim::{Road, Scenario, Simulator, SurfaceKind};

/// A simulated node writing real-time frames into a pty master until stopped; dropping the
/// thread's master is the "kill".
fn node(wheel: u8, seed: u64) -> (String, Arc<AtomicBool>, std::thread::JoinHandle<()>) {
    let mut node = SimulatedNode::create(Duration::from_secs(1)).unwrap();
    let path = node.path().display().to_string();
    let stop = Arc::new(AtomicBool::new(false));
    let stop_thread = Arc::clone(&stop);
    let handle = std::thread::spawn(move || {
        let scenario =
            Scenario::constant(30.0 / 3.6, Road::uniform(SurfaceKind::Cement), 30.0, seed);
        let config = EncoderConfig {
            node_id: 7,
            wheel: WheelPosition(wheel),
            ..EncoderConfig::default()
        };
        let sim = Simulator::new(&scenario).unwrap();
        let _ = node.run(Pacing::RealTime, [(config, sim)], Some(&stop_thread));
        drop(node);
    });
    (path, stop, handle)
}

#[test]
fn killing_a_pty_master_makes_only_that_wheel_stale_within_200_ms() {
    let service = unique_service("stale");
    let status_service = format!("{service}/status");
    let node_ = common::test_node();
    let estimates = EstimateSubscriber::new(&node_, &service).unwrap();
    let status = StatusSubscriber::new(&node_, &status_service).unwrap();

    // The daemon is configured with symlinks that do not exist yet and starts first: the
    // ptys are created afterwards, so the child cannot inherit their file descriptors (a
    // master inherited by the daemon would never close). The serial source retries opening
    // with backoff until the links appear, as it would for a dongle plugged in late.
    let dir = tempfile::tempdir().unwrap();
    let link0 = dir.path().join("wheel0");
    let link1 = dir.path().join("wheel1");
    let config = dir.path().join("daemon.toml");
    std::fs::write(
        &config,
        format!(
            "[model]\npath = {:?}\n[publish]\nservice = {service:?}\nstatus_service = {status_service:?}\n\
             [[wheel]]\nname = \"FL\"\nindex = 0\nsource = {{ kind = \"serial\", device = {link0:?} }}\n\
             [[wheel]]\nname = \"FR\"\nindex = 1\nsource = {{ kind = \"serial\", device = {link1:?} }}\n",
            common::any_model()
        ),
    )
    .unwrap();
    let daemon = Daemon::start(&config, &["--duration", "20"]);
    std::thread::sleep(Duration::from_millis(200));
    let (path0, stop0, writer0) = node(0, 1);
    let (path1, stop1, writer1) = node(1, 2);
    std::os::unix::fs::symlink(&path0, &link0).unwrap();
    std::os::unix::fs::symlink(&path1, &link1).unwrap();

    // Both wheels stream and are fresh.
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut both_fresh = false;
    while Instant::now() < deadline && !both_fresh {
        std::thread::sleep(Duration::from_millis(50));
        if let Some(s) = status.latest() {
            both_fresh = s.wheels[0].stale == 0
                && s.wheels[1].stale == 0
                && s.wheels[0].passes >= 2
                && s.wheels[1].passes >= 2;
        }
    }
    assert!(
        both_fresh,
        "both wheels should stream and produce estimates first"
    );
    let _ = estimates.wait_and_receive(Duration::ZERO);

    // Kill wheel 1's master.
    stop1.store(true, Ordering::Relaxed);
    writer1.join().unwrap();
    let killed_ns = tire_daemon::monotonic_ns();

    // Status must show it stale within 200 ms; wheel 0 must stay fresh.
    let mut stale_at_ns = None;
    let watch_until = Instant::now() + Duration::from_secs(2);
    while Instant::now() < watch_until && stale_at_ns.is_none() {
        while let Ok(Some(s)) = status.subscriber.receive() {
            if s.wheels[1].stale != 0 && stale_at_ns.is_none() {
                stale_at_ns = Some(s.monotonic_ns);
                assert_eq!(s.wheels[0].stale, 0, "wheel 0 must stay fresh");
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let stale_at_ns = stale_at_ns.expect("wheel 1 never turned stale");
    let delay_ms = (stale_at_ns.saturating_sub(killed_ns)) as f64 * 1e-6;
    eprintln!("wheel 1 stale in status {delay_ms:.1} ms after its master was closed");
    assert!(delay_ms < 200.0, "stale after {delay_ms} ms");

    // Over the next second: wheel 0 goes on, wheel 1 publishes nothing new.
    let mut after = Vec::new();
    let until = Instant::now() + Duration::from_secs(1);
    while Instant::now() < until {
        after.extend(estimates.wait_and_receive(Duration::from_millis(100)));
    }
    let late_wheel1: Vec<_> = after
        .iter()
        .filter(|e| e.wheel == 1 && e.monotonic_ns > stale_at_ns)
        .collect();
    assert!(
        late_wheel1.is_empty(),
        "stale wheel published {late_wheel1:?}"
    );
    assert!(
        after.iter().filter(|e| e.wheel == 0).count() >= 3,
        "wheel 0 should go on"
    );
    let s = status.latest().expect("status keeps coming");
    assert_eq!(s.wheels[1].stale, 1);
    assert_ne!(s.wheels[1].source_state, SourceState::Streaming as u32);
    assert_eq!(s.wheels[0].stale, 0);
    assert_eq!(s.wheels[0].source_state, SourceState::Streaming as u32);
    assert_eq!(s.wheels[0].crc_errors, 0);

    stop0.store(true, Ordering::Relaxed);
    writer0.join().unwrap();
    daemon.terminate();
    let (code, stderr) = daemon.wait(Duration::from_secs(10));
    assert_eq!(code.and_then(|c| c.code()), Some(0), "{stderr}");
}
