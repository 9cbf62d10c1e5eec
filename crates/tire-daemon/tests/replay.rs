//! A run recorded by the daemon (live, from the simulated pty node) and replayed by the daemon
//! as fast as possible gives bit-identical estimates: the replay goes through the same decoder
//! and chain. The replaying daemon exits by itself at the end of the recording.

mod common;

use std::time::Duration;

use common::{Daemon, collect, unique_service};
use tire_daemon::publish::EstimateSubscriber;
use tire_io::record::{Replay, ReplayItem};

#[test]
fn replaying_a_recording_reproduces_its_estimates() {
    let dir = tempfile::tempdir().unwrap();
    let record = dir.path().join("live.mcap");
    let model = common::any_model();

    // Live run, recorded.
    let live = dir.path().join("live.toml");
    std::fs::write(
        &live,
        format!(
            "[model]\npath = {model:?}\n[publish]\nservice = {:?}\nstatus_service = {:?}\n[record]\npath = {record:?}\n\
             [[wheel]]\nname = \"FR\"\nindex = 1\nsource = {{ kind = \"sim\", scenario = \"paper-constant\", speed_kmh = 40.0, seed = 4 }}\n",
            unique_service("rec"),
            unique_service("rec-status"),
        ),
    )
    .unwrap();
    let (status, stderr) =
        Daemon::start(&live, &["--duration", "2.5"]).wait(Duration::from_secs(20));
    assert_eq!(status.and_then(|s| s.code()), Some(0), "{stderr}");
    let recorded: Vec<_> = Replay::open(&record)
        .unwrap()
        .filter_map(|r| match r.unwrap().item {
            ReplayItem::Estimate(e) => Some(e),
            _ => None,
        })
        .collect();
    assert!(recorded.len() >= 5, "recorded {} estimates", recorded.len());

    // Replay, as fast as possible.
    let service = unique_service("replay");
    let node = common::test_node();
    let sub = EstimateSubscriber::new(&node, &service).unwrap();
    let replay = dir.path().join("replay.toml");
    std::fs::write(
        &replay,
        format!(
            "[model]\npath = {model:?}\n[publish]\nservice = {service:?}\nstatus_service = \"{service}/status\"\n\
             [[wheel]]\nname = \"FR\"\nindex = 1\nsource = {{ kind = \"mcap\", path = {record:?}, pace = \"fast\" }}\n"
        ),
    )
    .unwrap();
    let daemon = Daemon::start(&replay, &["--duration", "30"]);
    let got = collect(&sub, Duration::from_secs(20), |g| g.len() >= recorded.len());
    let (status, stderr) = daemon.wait(Duration::from_secs(20));
    assert_eq!(status.and_then(|s| s.code()), Some(0), "{stderr}");
    assert!(stderr.contains("all sources finished"), "{stderr}");

    assert_eq!(got.len(), recorded.len());
    for (i, (e, r)) in got.iter().zip(&recorded).enumerate() {
        assert_eq!(e.sequence, i as u64);
        assert_eq!(e.wheel, 1);
        assert_eq!(e.mu.to_bits(), r.mu.to_bits(), "estimate {i}");
        assert_eq!(e.flags, r.flags, "estimate {i}");
        assert_eq!(e.sensor_time_s(), r.time_s, "estimate {i}");
        assert_eq!(
            e.contact_length_m.to_bits(),
            r.features.contact_length_m.to_bits()
        );
    }
}
