//! A recording that turns out to be damaged fails its own wheel — status `Failed`, a log line
//! naming the file and the byte — and the other wheels keep running to the end of theirs, as
//! with a serial source that fails. Data are simulated (tire-sim through the tire-io encoder).

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::{Daemon, unique_service};
use tire_daemon::payload::SourceState;
use tire_daemon::publish::{EstimateSubscriber, StatusSubscriber};
use tire_io::node::Interleaver;
use tire_io::record::RecorderBuilder;
use tire_io::sim::raw_sample;
use tire_io::{EncoderConfig, Layout, WheelPosition};
use tire_sim::{Road, Scenario, Simulator};

const RECORDING_S: f64 = 6.0;

/// Two wheels on the paper's site at 35 km/h, frames only, log time = sample time.
fn record(path: &Path) {
    let mut frames = Interleaver::new();
    for wheel in 0..2u8 {
        let scenario = Scenario::constant(
            35.0 / 3.6,
            Road::paper_site(),
            RECORDING_S,
            7 + u64::from(wheel),
        );
        let samples = Simulator::new(&scenario)
            .unwrap()
            .map(|s| raw_sample(&s, Layout::Full));
        let config = EncoderConfig {
            node_id: 0x6000 + u16::from(wheel),
            wheel: WheelPosition(wheel),
            ..EncoderConfig::default()
        };
        frames = frames.stream(config, samples).unwrap();
    }
    let mut rec = RecorderBuilder::new().create(path).unwrap();
    for f in frames {
        rec.write_frame(f.due.as_nanos() as u64, f.wire.frame())
            .unwrap();
    }
    rec.finish().unwrap();
}

#[test]
fn a_damaged_recording_fails_its_wheel_by_name_and_the_other_wheels_run_on() {
    let dir = tempfile::tempdir().unwrap();
    let clean = dir.path().join("clean.mcap");
    record(&clean);
    let bytes = std::fs::read(&clean).unwrap();
    // What a half-copied file can look like: the magic, then anything.
    let garbage = dir.path().join("garbage.mcap");
    let mut g = bytes[..8].to_vec();
    g.extend(b"x".repeat(4096));
    std::fs::write(&garbage, g).unwrap();
    // Intact for its first 40 %, then overwritten.
    let cut = bytes.len() * 2 / 5;
    let damaged = dir.path().join("damaged.mcap");
    let mut d = bytes[..cut].to_vec();
    d.extend(b"x".repeat(4096));
    std::fs::write(&damaged, d).unwrap();

    let service = unique_service("damaged-recording");
    let config = dir.path().join("daemon.toml");
    let source = |p: &Path, w: u32| {
        format!("{{ kind = \"mcap\", path = {p:?}, pace = \"recorded\", recorded_wheel = {w} }}")
    };
    std::fs::write(
        &config,
        format!(
            "{}\n[[wheel]]\nname = \"FL\"\nindex = 0\nsource = {}\n\
             [[wheel]]\nname = \"FR\"\nindex = 1\nsource = {}\n\
             [[wheel]]\nname = \"RL\"\nindex = 2\nsource = {}\n",
            common::model_and_publish_toml(&common::any_model(), &service),
            source(&clean, 0),
            source(&garbage, 1),
            source(&damaged, 1),
        ),
    )
    .unwrap();

    let node = common::test_node();
    let estimates = EstimateSubscriber::new(&node, &service).unwrap();
    let status = StatusSubscriber::new(&node, &format!("{service}/status")).unwrap();
    let mut daemon = Daemon::start(&config, &["--duration", "30"]);
    let mut got = Vec::new();
    let mut last_status = None;
    // When RL was first seen failed, and the FL estimates published after that moment.
    let mut rl_failed_at = None;
    let mut fl_after_rl_failed = 0;
    let deadline = Instant::now() + Duration::from_secs(30);
    while daemon.running() && Instant::now() < deadline {
        for e in estimates.wait_and_receive(Duration::from_millis(20)) {
            if e.wheel == 0 && rl_failed_at.is_some() {
                fl_after_rl_failed += 1;
            }
            got.push(e);
        }
        if let Some(s) = status.latest() {
            if rl_failed_at.is_none() && s.wheels[2].source_state == SourceState::Failed as u32 {
                rl_failed_at = Some(Instant::now());
            }
            last_status = Some(s);
        }
    }
    let (exit, stderr) = daemon.wait(Duration::from_secs(10));
    // The daemon's last status, with every wheel in its final state.
    if let Some(s) = status.latest() {
        last_status = Some(s);
    }
    assert_eq!(exit.and_then(|s| s.code()), Some(0), "{stderr}");
    assert!(stderr.contains("all sources finished"), "{stderr}");

    // Each damaged file is named in a log line of its wheel, with where it broke.
    for (wheel, path) in [("FR", &garbage), ("RL", &damaged)] {
        let line = stderr
            .lines()
            .find(|l| l.contains(&format!("wheel {wheel}: recording {}", path.display())))
            .unwrap_or_else(|| panic!("no log line for {wheel}:\n{stderr}"));
        assert!(line.contains("unreadable from byte"), "{line}");
        println!("{line}");
    }

    let s = last_status.expect("a status");
    assert_eq!(s.wheels[0].source_state, SourceState::Finished as u32);
    assert_eq!(s.wheels[1].source_state, SourceState::Failed as u32);
    assert_eq!(s.wheels[2].source_state, SourceState::Failed as u32);
    assert_eq!(s.wheels[1].frames, 0);
    // RL played its intact part before the damage.
    assert!(s.wheels[2].frames > 100, "RL frames {}", s.wheels[2].frames);
    assert!(got.iter().all(|e| e.wheel != 1));
    // FL ran on after RL failed, to the end of its recording.
    let rl_failed_at = rl_failed_at.expect("RL seen failed in a status");
    assert!(
        fl_after_rl_failed >= 3,
        "FL estimates after RL failed: {fl_after_rl_failed}"
    );
    let fl_last = got
        .iter()
        .filter(|e| e.wheel == 0)
        .map(|e| e.sensor_time_s())
        .fold(0.0, f64::max);
    assert!(
        fl_last > 0.8 * RECORDING_S,
        "last FL estimate at {fl_last} s"
    );
    println!(
        "FL: {} estimates ({fl_after_rl_failed} after RL failed, last at {fl_last:.2} s); RL: {} frames before the damage; daemon ran {:.1} s after RL failed",
        got.iter().filter(|e| e.wheel == 0).count(),
        s.wheels[2].frames,
        rl_failed_at.elapsed().as_secs_f64()
    );
}
