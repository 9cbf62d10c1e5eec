//! Helpers shared by the daemon's integration tests: unique service names, a daemon child
//! process that is stopped with SIGTERM on drop, the model file, and ground truth.
#![allow(dead_code)]

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use tire_daemon::config::SimScenario;
use tire_daemon::payload::EstimatePayload;
use tire_daemon::publish::EstimateSubscriber;
use tire_sim::{PassTruth, Simulator};

/// Service name no other test (or daemon) uses.
pub fn unique_service(tag: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!("tire-test/{tag}/{}/{nanos}", std::process::id())
}

/// An iceoryx2 node for a test process (signal handling left to the test harness).
pub fn test_node() -> Node<ipc::Service> {
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .expect("create an iceoryx2 node")
}

/// The `[model]` and `[publish]` sections of a daemon configuration: `model` on the estimate
/// service `service` and its status service `<service>/status`.
pub fn model_and_publish_toml(model: &Path, service: &str) -> String {
    format!(
        "[model]\npath = {model:?}\n\n[publish]\nservice = {service:?}\nstatus_service = \"{service}/status\"\n"
    )
}

/// The committed trained model (`tire train` output).
pub fn trained_model() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/default.json");
    assert!(
        p.exists(),
        "{} is missing: these tests need the trained model (tire train)",
        p.display()
    );
    p.canonicalize().unwrap()
}

/// A model file for tests that do not judge μ: the trained one when present, else tire-nn's
/// test fixture.
pub fn any_model() -> PathBuf {
    let trained = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/default.json");
    if trained.exists() {
        return trained.canonicalize().unwrap();
    }
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tire-nn/tests/data/oracle_model.json")
        .canonicalize()
        .unwrap()
}

/// A running `tire-daemon`; SIGTERM + wait on drop.
pub struct Daemon {
    pub child: Child,
}

impl Daemon {
    pub fn start(config: &Path, extra: &[&str]) -> Daemon {
        let child = Command::new(env!("CARGO_BIN_EXE_tire-daemon"))
            .arg("--config")
            .arg(config)
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start tire-daemon");
        Daemon { child }
    }

    /// Sends SIGTERM (through kill(1): the tests stay free of unsafe code).
    pub fn terminate(&self) {
        let _ = Command::new("kill")
            .arg("-TERM")
            .arg(self.child.id().to_string())
            .status();
    }

    /// Waits up to `timeout` for the exit; returns the status and stderr.
    pub fn wait(mut self, timeout: Duration) -> (Option<std::process::ExitStatus>, String) {
        let deadline = Instant::now() + timeout;
        let status = loop {
            if let Ok(Some(s)) = self.child.try_wait() {
                break Some(s);
            }
            if Instant::now() > deadline {
                break None;
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let mut err = String::new();
        if let Some(mut e) = self.child.stderr.take()
            && status.is_some()
        {
            let _ = e.read_to_string(&mut err);
        }
        (status, err)
    }

    pub fn running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if self.running() {
            self.terminate();
            let deadline = Instant::now() + Duration::from_secs(5);
            while self.running() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Receives estimates until `done` says so or `timeout` passes.
pub fn collect(
    sub: &EstimateSubscriber,
    timeout: Duration,
    mut done: impl FnMut(&[EstimatePayload]) -> bool,
) -> Vec<EstimatePayload> {
    let deadline = Instant::now() + timeout;
    let mut all = Vec::new();
    while Instant::now() < deadline {
        all.extend(sub.wait_and_receive(Duration::from_millis(100)));
        if done(&all) {
            break;
        }
    }
    all
}

/// Ground truth of the passes the built-in simulated node plays (run 0).
pub fn truth_passes(scenario: SimScenario, speed_kmh: f32, seed: u64) -> Vec<PassTruth> {
    let s =
        tire_daemon::source::simulated_scenario(scenario, speed_kmh, seed, 0.0, 8000.0, 0).unwrap();
    let mut sim = Simulator::new(&s).unwrap();
    let mut passes = Vec::new();
    while sim.next().is_some() {
        passes.extend(sim.take_passes());
    }
    passes.extend(sim.take_passes());
    passes
}

/// The truth pass whose entry is nearest to the estimate's, if within 15 ms.
pub fn matching_pass<'a>(e: &EstimatePayload, passes: &'a [PassTruth]) -> Option<&'a PassTruth> {
    let t = e.sensor_time_s();
    passes
        .iter()
        .min_by(|a, b| {
            (a.entry_s - t)
                .abs()
                .partial_cmp(&(b.entry_s - t).abs())
                .unwrap()
        })
        .filter(|p| (p.entry_s - t).abs() < 0.015)
}
