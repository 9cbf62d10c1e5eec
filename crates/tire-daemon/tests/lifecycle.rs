//! Lifecycle: sd_notify READY/WATCHDOG/STOPPING over `NOTIFY_SOCKET`, SIGTERM closes the MCAP
//! recording cleanly (it replays to the end with frames, features and estimates), and
//! `--realtime` says whether SCHED_FIFO and mlockall were granted.

mod common;

use std::os::unix::net::UnixDatagram;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{Daemon, unique_service};
use tire_io::record::{Replay, ReplayItem};

fn sim_config(dir: &std::path::Path, service: &str, extra: &str) -> std::path::PathBuf {
    let config = dir.join("daemon.toml");
    std::fs::write(
        &config,
        format!(
            "[model]\npath = {:?}\n[publish]\nservice = {service:?}\nstatus_service = \"{service}/status\"\n{extra}\n\
             [[wheel]]\nname = \"FL\"\nindex = 0\nsource = {{ kind = \"sim\", scenario = \"paper-constant\", speed_kmh = 30.0, seed = 9, repeat = true }}\n",
            common::any_model()
        ),
    )
    .unwrap();
    config
}

fn next_message(socket: &UnixDatagram, deadline: Instant) -> Option<String> {
    let mut buf = [0u8; 512];
    while Instant::now() < deadline {
        if let Ok(n) = socket.recv(&mut buf) {
            return Some(String::from_utf8_lossy(&buf[..n]).into_owned());
        }
    }
    None
}

#[test]
fn sd_notify_ready_watchdog_and_a_clean_recording_on_sigterm() {
    let dir = tempfile::tempdir().unwrap();
    let socket_path = dir.path().join("notify.sock");
    let socket = UnixDatagram::bind(&socket_path).unwrap();
    socket
        .set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let record = dir.path().join("run.mcap");
    let config = sim_config(dir.path(), &unique_service("life"), "");

    let child = Command::new(env!("CARGO_BIN_EXE_tire-daemon"))
        .arg("--config")
        .arg(&config)
        .arg("--record")
        .arg(&record)
        .env("NOTIFY_SOCKET", &socket_path)
        .env("WATCHDOG_USEC", "400000")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let daemon = Daemon { child };

    let ready = next_message(&socket, Instant::now() + Duration::from_secs(10)).expect("READY");
    assert!(ready.starts_with("READY=1"), "{ready}");

    // Watchdog pings every 200 ms (half of WATCHDOG_USEC) while the loop runs.
    let until = Instant::now() + Duration::from_millis(1500);
    let mut pings = 0;
    while let Some(m) = next_message(&socket, until) {
        if m == "WATCHDOG=1" {
            pings += 1;
        }
    }
    assert!(
        (5..=10).contains(&pings),
        "watchdog pings in 1.5 s: {pings}"
    );

    daemon.terminate();
    let stopping = next_message(&socket, Instant::now() + Duration::from_secs(5));
    let mut seen = stopping.into_iter().collect::<Vec<_>>();
    while let Some(m) = next_message(&socket, Instant::now() + Duration::from_millis(200)) {
        seen.push(m);
    }
    assert!(seen.iter().any(|m| m == "STOPPING=1"), "{seen:?}");
    let (status, stderr) = daemon.wait(Duration::from_secs(10));
    assert_eq!(status.and_then(|s| s.code()), Some(0), "{stderr}");
    assert!(stderr.contains("recording closed"), "{stderr}");

    // The file is complete: it replays to its end without error.
    let (mut frames, mut features, mut estimates) = (0, 0, 0);
    for item in Replay::open(&record).unwrap() {
        match item.expect("recording replays without error").item {
            ReplayItem::Frame(_) => frames += 1,
            ReplayItem::Features(_) => features += 1,
            ReplayItem::Estimate(e) => {
                estimates += 1;
                assert_eq!(e.wheel, 0);
            }
        }
    }
    assert!(frames > 300, "frames {frames}");
    assert!(
        estimates >= 4 && features >= 4,
        "{features} features, {estimates} estimates"
    );
}

#[test]
fn realtime_says_whether_it_was_granted() {
    let dir = tempfile::tempdir().unwrap();
    let config = sim_config(dir.path(), &unique_service("rt"), "");
    let out = Command::new(env!("CARGO_BIN_EXE_tire-daemon"))
        .arg("--config")
        .arg(&config)
        .args(["--realtime", "--duration", "0.5"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let fifo = err.contains("runs SCHED_FIFO priority 50") || err.contains("not permitted");
    let mlock = err.contains("memory locked") || err.contains("mlockall not permitted");
    assert!(fifo && mlock, "{err}");
}
