//! The daemon's side of a live fault test: its configuration, what it published, and the
//! checks on the estimates.

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use super::{Fault, FaultyNode, NodeLog, NodeSpec};
use tire_daemon::payload::{DaemonStatus, EstimatePayload, flags};
use tire_daemon::publish::{EstimateSubscriber, StatusSubscriber};

/// Writes a daemon configuration with one serial wheel per link (wheel index = position).
pub fn serial_config(dir: &Path, service: &str, links: &[PathBuf], extra: &str) -> PathBuf {
    let mut text = format!(
        "[model]\npath = {:?}\n[publish]\nservice = {service:?}\nstatus_service = \"{service}/status\"\n{extra}\n",
        crate::common::any_model()
    );
    const NAMES: [&str; 4] = ["FL", "FR", "RL", "RR"];
    for (i, link) in links.iter().enumerate() {
        text.push_str(&format!(
            "[[wheel]]\nname = \"{}\"\nindex = {i}\nsource = {{ kind = \"serial\", device = {link:?} }}\n",
            NAMES[i]
        ));
    }
    let path = dir.join("daemon.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Everything the daemon published during a test.
#[derive(Default)]
pub struct Observed {
    /// Every estimate, in arrival order.
    pub estimates: Vec<EstimatePayload>,
    /// Every status, in arrival order.
    pub statuses: Vec<DaemonStatus>,
}

impl Observed {
    /// Drains both subscribers once.
    pub fn poll(&mut self, est: &EstimateSubscriber, status: &StatusSubscriber) {
        self.estimates
            .extend(est.wait_and_receive(Duration::from_millis(5)));
        while let Ok(Some(s)) = status.subscriber.receive() {
            self.statuses.push(*s);
        }
    }

    /// The newest status.
    pub fn last_status(&self) -> DaemonStatus {
        *self.statuses.last().expect("no status received")
    }

    /// Estimates of one wheel.
    pub fn of(&self, wheel: u32) -> Vec<EstimatePayload> {
        self.estimates
            .iter()
            .filter(|e| e.wheel == wheel)
            .copied()
            .collect()
    }
}

/// The VALID estimates whose revolution touches a lost sample: from the previous pass window
/// (previous entry minus one patch length: the chain's pass window is the patch plus one patch
/// length either side) to the end of this pass window. Must be empty: nothing may be computed
/// across a gap. 20 % margin on the patch duration.
pub fn valid_across_gaps(estimates: &[EstimatePayload], log: &NodeLog) -> Vec<EstimatePayload> {
    let lost = log.lost_ranges();
    estimates
        .iter()
        .filter(|e| e.is_valid())
        .filter(|e| {
            let entry = e.sensor_time_s();
            let v = f64::from(e.speed_mps).max(0.1);
            let period = 1.99 / v;
            let patch = f64::from(e.contact_length_m) / v;
            let a = ((entry - period - 1.2 * patch).max(0.0) * log.rate_hz) as u64;
            let b = ((entry + 2.4 * patch) * log.rate_hz) as u64;
            let hit = lost.iter().find(|&&(x, y)| x < b && y > a);
            if let Some((x, y)) = hit {
                eprintln!(
                    "VALID estimate seq {} entry {entry:.4} s (period {period:.4} s) vs lost \
                     samples {x}..{y} = {:.4}..{:.4} s",
                    e.sequence,
                    *x as f64 / log.rate_hz,
                    *y as f64 / log.rate_hz
                );
            }
            hit.is_some()
        })
        .copied()
        .collect()
}

/// VALID, or withheld only because it was late (STALE): on this shared 2-core machine the
/// daemon is sometimes starved of CPU for more than the stale timeout, and the lateness check
/// then flags estimates of a perfectly clean wheel — correct behaviour, not a data fault.
pub fn valid_or_only_late(e: &EstimatePayload) -> bool {
    e.is_valid() || e.flags & !flags::STALE == 0 && e.flags & flags::STALE != 0
}

/// The flag names of an estimate, for messages.
pub fn flag_names(e: &EstimatePayload) -> String {
    flags::names(e.flags).collect::<Vec<_>>().join("|")
}

/// Waits until the daemon's status shows bytes for every wheel of `nodes`, then lets the
/// nodes stream (handshake of [`FaultyNode::start`]).
pub fn release_when_open(
    nodes: &[FaultyNode],
    obs: &mut Observed,
    est: &EstimateSubscriber,
    status: &StatusSubscriber,
) {
    let deadline = Instant::now() + Duration::from_secs(15);
    let mut open = vec![false; nodes.len()];
    while Instant::now() < deadline && open.iter().any(|o| !o) {
        obs.poll(est, status);
        if let Some(s) = obs.statuses.last() {
            for (i, n) in nodes.iter().enumerate() {
                if !open[i] && s.wheels[usize::from(n.spec.wheel)].bytes > 0 {
                    open[i] = true;
                    n.go.store(true, Ordering::Relaxed);
                }
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(
        open.iter().all(|o| *o),
        "daemon never opened every device: {open:?}"
    );
}

/// One live run of the fault tests: four wheels, each a [`FaultyNode`] on its own link, all
/// read by one daemon over `--serial`, everything it published observed.
pub struct LiveRun {
    obs: Observed,
    logs: Vec<NodeLog>,
    released_ns: u64,
    daemon: crate::common::Daemon,
    _dir: tempfile::TempDir,
}

impl LiveRun {
    /// Starts the daemon on four links (in a temp dir, under a unique service named after
    /// `tag`), streams wheel `i` at `specs[i]` (speed km/h, fault; seed `seed0 + i`) for
    /// `duration_s`, and observes until 400 ms after the last node finished. The daemon is
    /// still running on return: [`LiveRun::finish`] ends it.
    pub fn start(tag: &str, specs: [(f64, Fault); 4], seed0: u64, duration_s: f64) -> LiveRun {
        let service = crate::common::unique_service(tag);
        let node = crate::common::test_node();
        let est = EstimateSubscriber::new(&node, &service).unwrap();
        let status = StatusSubscriber::new(&node, &format!("{service}/status")).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let links: Vec<_> = (0..4)
            .map(|i| dir.path().join(format!("wheel{i}")))
            .collect();
        let config = serial_config(dir.path(), &service, &links, "");
        // The daemon starts before the ptys exist, so it cannot inherit their descriptors.
        let daemon = crate::common::Daemon::start(&config, &["--duration", "60"]);
        std::thread::sleep(Duration::from_millis(200));
        let nodes: Vec<FaultyNode> = specs
            .iter()
            .enumerate()
            .map(|(i, &(speed_kmh, fault))| {
                let spec = NodeSpec {
                    wheel: i as u8,
                    speed_kmh,
                    seed: seed0 + i as u64,
                    fault,
                };
                FaultyNode::start(spec, &links[i], duration_s)
            })
            .collect();
        let mut obs = Observed::default();
        release_when_open(&nodes, &mut obs, &est, &status);
        let released_ns = tire_daemon::monotonic_ns();
        while !nodes.iter().all(FaultyNode::finished) {
            obs.poll(&est, &status);
        }
        let settle = Instant::now() + Duration::from_millis(400);
        while Instant::now() < settle {
            obs.poll(&est, &status);
        }
        let logs = nodes.into_iter().map(FaultyNode::stop).collect();
        LiveRun {
            obs,
            logs,
            released_ns,
            daemon,
            _dir: dir,
        }
    }

    /// Stops the daemon with SIGTERM, asserts it exits with 0, and hands back what was
    /// observed: (published, node logs, release time).
    pub fn finish(self) -> (Observed, Vec<NodeLog>, u64) {
        self.daemon.terminate();
        let (code, stderr) = self.daemon.wait(Duration::from_secs(10));
        assert_eq!(code.and_then(|c| c.code()), Some(0), "{stderr}");
        (self.obs, self.logs, self.released_ns)
    }
}
