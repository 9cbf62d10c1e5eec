//! Process faults (docs/reliability.md §4): subscribers killed with SIGKILL mid-stream — while holding
//! borrowed samples, and more of them than the service has subscriber slots — must not affect
//! the daemon or the other subscribers; the daemon killed with SIGKILL leaves an MCAP recording
//! that is readable up to its last completed chunk, and a restart on the same services works.
//!
//! The daemon's wheels are its built-in simulated nodes (their ptys live inside the daemon),
//! so this test process creates no pty that a child could inherit.

mod common;

use std::collections::VecDeque;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{Daemon, unique_service};
use tire_daemon::payload::{EstimatePayload, qos};
use tire_daemon::publish::{EstimateSubscriber, StatusSubscriber};
use tire_io::FrameFlags;
use tire_io::record::Replay;

const CHILD_ENV: &str = "TIRE_FAULTS_SUBSCRIBE_SERVICE";

fn sim_config(dir: &Path, service: &str, wheels: usize, realtime: bool) -> PathBuf {
    let mut text = common::model_and_publish_toml(&common::any_model(), service);
    for i in 0..wheels {
        text.push_str(&format!(
            "[[wheel]]\nname = \"W{i}\"\nindex = {i}\nsource = {{ kind = \"sim\", scenario = \"paper-constant\", \
             speed_kmh = 30.0, seed = {}, repeat = true, realtime = {realtime} }}\n",
            i + 1
        ));
    }
    let path = dir.join(format!("sim-{wheels}-{realtime}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// Child-process role of [`killed_subscribers_leave_the_daemon_and_other_subscribers_unaffected`]:
/// subscribes, says so on stdout, then receives forever while always holding the three newest
/// samples (borrowed shared memory) — so SIGKILL catches it with loans outstanding.
#[test]
#[ignore = "helper run as a child process by the subscriber-kill test"]
fn subscriber_child() {
    let Ok(service) = std::env::var(CHILD_ENV) else {
        return;
    };
    let node = common::test_node();
    let sub = EstimateSubscriber::new(&node, &service).unwrap();
    println!("subscribed");
    let mut held = VecDeque::new();
    loop {
        let _ = sub.listener.timed_wait(|_| {}, Duration::from_millis(50));
        while let Ok(Some(s)) = sub.subscriber.receive() {
            held.push_back(s);
            if held.len() >= qos::SUBSCRIBER_MAX_BORROWED_SAMPLES {
                held.pop_front();
            }
        }
    }
}

/// Starts a subscriber child and waits until it has subscribed.
fn spawn_subscriber(service: &str) -> Result<Child, String> {
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "subscriber_child",
            "--exact",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, service)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let ok = lines.any(|l| l.is_ok_and(|l| l.contains("subscribed")));
    if ok {
        Ok(child)
    } else {
        let _ = child.kill();
        let out = child.wait_with_output().unwrap();
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

fn check_contiguous(all: &[EstimatePayload], wheels: u32) {
    for w in 0..wheels {
        let seq: Vec<u64> = all
            .iter()
            .filter(|e| e.wheel == w)
            .map(|e| e.sequence)
            .collect();
        assert!(seq.len() > 10, "wheel {w}: {} estimates", seq.len());
        for pair in seq.windows(2) {
            assert_eq!(
                pair[1],
                pair[0] + 1,
                "wheel {w}: the healthy subscriber lost estimates"
            );
        }
    }
}

#[test]
fn killed_subscribers_leave_the_daemon_and_other_subscribers_unaffected() {
    let service = unique_service("faults-subkill");
    let dir = tempfile::tempdir().unwrap();
    let config = sim_config(dir.path(), &service, 2, true);
    let node = common::test_node();
    let healthy = EstimateSubscriber::new(&node, &service).unwrap();
    let status = StatusSubscriber::new(&node, &format!("{service}/status")).unwrap();
    let mut daemon = Daemon::start(&config, &["--duration", "60"]);
    let mut all = common::collect(&healthy, Duration::from_secs(10), |a| a.len() >= 6);
    assert!(all.len() >= 6, "no estimates before the kills");

    // More kills than the service has subscriber slots: dead subscribers must not keep
    // theirs, or the 17th subscriber could never connect.
    let kills = qos::MAX_SUBSCRIBERS + 4;
    let t0 = Instant::now();
    for k in 0..kills {
        let mut child = spawn_subscriber(&service)
            .unwrap_or_else(|e| panic!("subscriber {k} could not connect after {k} kills: {e}"));
        all.extend(healthy.wait_and_receive(Duration::from_millis(60)));
        child.kill().unwrap(); // SIGKILL
        let _ = child.wait();
        all.extend(healthy.wait_and_receive(Duration::ZERO));
    }
    eprintln!(
        "{kills} subscribers killed in {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    let before = all.len();
    all.extend(common::collect(&healthy, Duration::from_secs(2), |_| false));
    assert!(daemon.running(), "the daemon died with its subscribers");
    assert!(
        all.len() - before >= 10,
        "estimates stopped after the kills"
    );
    check_contiguous(&all, 2);
    let s = status.latest().expect("status keeps coming");
    assert!(
        s.wheels[..2]
            .iter()
            .all(|w| w.stale == 0 && w.crc_errors == 0)
    );

    daemon.terminate();
    let (code, stderr) = daemon.wait(Duration::from_secs(10));
    assert_eq!(code.and_then(|c| c.code()), Some(0), "{stderr}");
    assert!(stderr.contains("send failures 0"), "{stderr}");
}

#[test]
fn a_sigkilled_daemon_leaves_a_readable_recording_and_restarts_on_the_same_services() {
    let service = unique_service("faults-daemonkill");
    let dir = tempfile::tempdir().unwrap();
    // Unpaced simulated nodes fill the recorder's 1 MiB chunks in a few seconds.
    let config = sim_config(dir.path(), &service, 2, false);
    let record = dir.path().join("killed.mcap");
    let node = common::test_node();
    let status = StatusSubscriber::new(&node, &format!("{service}/status")).unwrap();
    let mut daemon = Daemon::start(&config, &["--record", record.to_str().unwrap()]);
    // Wait for enough frames for at least two complete chunks (236 bytes per frame).
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut frames_at_kill = 0;
    while Instant::now() < deadline && frames_at_kill < 12_000 {
        std::thread::sleep(Duration::from_millis(50));
        if let Some(s) = status.latest() {
            frames_at_kill = s.wheels[0].frames + s.wheels[1].frames;
        }
    }
    assert!(
        frames_at_kill >= 12_000,
        "only {frames_at_kill} frames in 30 s"
    );
    daemon.child.kill().unwrap(); // SIGKILL: no chance to finish the file
    let _ = daemon.child.wait();
    drop(daemon);

    // Readable up to the last completed chunk: a prefix of each wheel's stream, in order,
    // then (at most) one read error where the file was cut.
    let mut frames = 0u64;
    let mut error = None;
    let mut next_sample = [None::<u32>; 2];
    for item in Replay::open(&record).unwrap().frames() {
        match item {
            Ok((_, f)) => {
                frames += 1;
                let w = usize::from(f.header.wheel.0);
                // A repeating simulated node restarts its counters every lap.
                if f.header.flags.contains(FrameFlags::STREAM_START) {
                    next_sample[w] = None;
                }
                if let Some(n) = next_sample[w] {
                    assert!(f.header.first_sample >= n, "wheel {w}: frames out of order");
                }
                next_sample[w] = Some(f.header.first_sample + u32::from(f.header.sample_count));
            }
            Err(e) => {
                error = Some(e.to_string());
                break;
            }
        }
    }
    let size = std::fs::metadata(&record).unwrap().len();
    eprintln!(
        "SIGKILL after {frames_at_kill} decoded frames: file {size} bytes, {frames} frames \
         readable, then: {error:?}"
    );
    // One 1 MiB chunk holds about 4400 frames; at least one full chunk must be readable.
    assert!(
        frames >= 3_000,
        "only {frames} frames readable from the killed recording"
    );
    assert!(frames <= frames_at_kill + 2 * 8192);

    // Restart on the same services: the dead daemon's iceoryx2 resources must not block it.
    let sub = EstimateSubscriber::new(&node, &service).unwrap();
    let mut again = Daemon::start(
        &sim_config(dir.path(), &service, 2, true),
        &["--duration", "20"],
    );
    let got = common::collect(&sub, Duration::from_secs(10), |a| a.len() >= 4);
    if !again.running() {
        let (code, stderr) = again.wait(Duration::from_secs(1));
        panic!("restart failed ({code:?}): {stderr}");
    }
    assert!(
        got.len() >= 4,
        "restarted daemon published {} estimates",
        got.len()
    );
    again.terminate();
    let (code, stderr) = again.wait(Duration::from_secs(10));
    assert_eq!(code.and_then(|c| c.code()), Some(0), "{stderr}");
}
