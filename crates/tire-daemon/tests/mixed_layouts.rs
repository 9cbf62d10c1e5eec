//! One daemon, two wheels fed the same simulated drive, FL in frame layout 1 and FR in
//! layout 2 (docs/protocol.md, section 7): both publish, their μ agree within the strain
//! rounding layout 2 implies (1 µε instead of 0.5 µε; the bound of
//! `crates/tire-cli/tests/layout2_equivalence.rs`), the recording keeps each wheel's
//! layout, and replaying that recording through a second daemon gives back the recorded
//! estimates of both wheels bit for bit. (Simulated data.)

mod common;

use std::time::Duration;

use common::{Daemon, collect, unique_service};
use tire_daemon::publish::EstimateSubscriber;
use tire_io::Layout;
use tire_io::record::{Replay, ReplayItem};

fn sim_wheel(name: &str, index: u32, layout: u8) -> String {
    format!(
        "[[wheel]]\nname = {name:?}\nindex = {index}\nsource = {{ kind = \"sim\", scenario = \"paper-constant\", speed_kmh = 40.0, seed = 4, layout = {layout} }}\n"
    )
}

#[test]
fn layouts_mix_per_wheel_live_and_through_record_and_replay() {
    let dir = tempfile::tempdir().unwrap();
    let record = dir.path().join("mixed.mcap");
    let model = common::any_model();
    let service = unique_service("mixed");
    let node = common::test_node();
    let sub = EstimateSubscriber::new(&node, &service).unwrap();
    let live = dir.path().join("live.toml");
    std::fs::write(
        &live,
        format!(
            "[model]\npath = {model:?}\n[publish]\nservice = {service:?}\nstatus_service = \"{service}/status\"\n[record]\npath = {record:?}\n{}{}",
            sim_wheel("FL", 0, 1),
            sim_wheel("FR", 1, 2),
        ),
    )
    .unwrap();
    let daemon = Daemon::start(&live, &["--duration", "3"]);
    let got = collect(&sub, Duration::from_secs(20), |_| false);
    let (status, stderr) = daemon.wait(Duration::from_secs(20));
    assert_eq!(status.and_then(|s| s.code()), Some(0), "{stderr}");

    // Same drive on both wheels: estimates at the same sensor times, μ within the rounding.
    let fl: Vec<_> = got.iter().filter(|e| e.wheel == 0).collect();
    let fr: Vec<_> = got.iter().filter(|e| e.wheel == 1).collect();
    assert!(
        fl.len() >= 5 && fr.len() >= 5,
        "{} / {}",
        fl.len(),
        fr.len()
    );
    assert!(
        fr.iter().any(|e| e.is_valid()),
        "layout-2 wheel publishes VALID estimates"
    );
    // Revolution by revolution (the daemon's sensor time carries each source's own arrival
    // offset, so pair by order; the 3 s cut may end one wheel a revolution earlier).
    let paired = fl.len().min(fr.len());
    assert!(
        fl.len().abs_diff(fr.len()) <= 1,
        "{} / {}",
        fl.len(),
        fr.len()
    );
    for (a, b) in fl.iter().zip(&fr).take(paired) {
        assert!((a.mu - b.mu).abs() <= 0.005, "{} vs {}", a.mu, b.mu);
    }

    // The recording keeps each wheel's layout.
    let mut layouts = [None, None];
    let mut recorded = [0usize; 2];
    for item in Replay::open(&record).unwrap() {
        match item.unwrap().item {
            ReplayItem::Frame(f) => {
                let w = usize::from(f.header.wheel.0);
                assert!(layouts[w].is_none_or(|l| l == f.layout()));
                layouts[w] = Some(f.layout());
            }
            ReplayItem::Estimate(e) => recorded[e.wheel as usize] += 1,
            ReplayItem::Features(_) => {}
        }
    }
    assert_eq!(layouts, [Some(Layout::Full), Some(Layout::Compact)]);

    // Replay both wheels from the one file: the recorded estimates, bit for bit.
    let recorded_estimates: Vec<_> = Replay::open(&record)
        .unwrap()
        .filter_map(|r| match r.unwrap().item {
            ReplayItem::Estimate(e) => Some(e),
            _ => None,
        })
        .collect();
    let service2 = unique_service("mixed-replay");
    let sub2 = EstimateSubscriber::new(&node, &service2).unwrap();
    let replay = dir.path().join("replay.toml");
    let mcap_wheel = |name: &str, index: u32| {
        format!(
            "[[wheel]]\nname = {name:?}\nindex = {index}\nsource = {{ kind = \"mcap\", path = {record:?}, pace = \"fast\" }}\n"
        )
    };
    std::fs::write(
        &replay,
        format!(
            "[model]\npath = {model:?}\n[publish]\nservice = {service2:?}\nstatus_service = \"{service2}/status\"\n{}{}",
            mcap_wheel("FL", 0),
            mcap_wheel("FR", 1),
        ),
    )
    .unwrap();
    let total = recorded_estimates.len();
    let daemon = Daemon::start(&replay, &["--duration", "30"]);
    let again = collect(&sub2, Duration::from_secs(20), |g| g.len() >= total);
    let (status, stderr) = daemon.wait(Duration::from_secs(20));
    assert_eq!(status.and_then(|s| s.code()), Some(0), "{stderr}");
    for wheel in 0..2u32 {
        let ours: Vec<_> = again.iter().filter(|e| e.wheel == wheel).collect();
        let theirs: Vec<_> = recorded_estimates
            .iter()
            .filter(|e| u32::from(e.wheel) == wheel)
            .collect();
        assert_eq!(ours.len(), theirs.len(), "wheel {wheel}");
        assert_eq!(ours.len(), recorded[wheel as usize]);
        for (e, r) in ours.iter().zip(&theirs) {
            assert_eq!(e.mu.to_bits(), r.mu.to_bits(), "wheel {wheel}");
            assert_eq!(e.sensor_time_s(), r.time_s, "wheel {wheel}");
        }
    }
}
