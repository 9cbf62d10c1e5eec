//! Soak (docs/reliability.md §4): four wheels of simulated data recorded to MCAP, replayed by the daemon
//! as fast as it runs (`pace = "fast"`). Checked: resident memory flat after warm-up, one
//! published estimate per simulated contact-patch pass, and no iceoryx2 shared-memory file
//! left behind after exit.
//!
//! The normal suite runs 3 simulated minutes; the hour is `#[ignore]`d, by hand:
//!
//! ```text
//! CARGO_TARGET_DIR=/work/targets/rel cargo test -p tire-daemon --release --test faults_soak \
//!     -- --ignored --nocapture one_hour
//! ```
//!
//! The daemon runs with its working directory in a temp folder holding
//! `config/iceoryx2.toml` (iceoryx2 reads it from there first) with a unique file prefix, so the
//! shared-memory check sees only this daemon's files even while other tests run.

mod common;

use std::cell::Cell;
use std::path::Path;
use std::process::{Command, Stdio};
use std::rc::Rc;
use std::time::{Duration, Instant};

use tire_io::node::Interleaver;
use tire_io::record::RecorderBuilder;
use tire_io::sim::raw_sample;
use tire_io::{EncoderConfig, Layout, RawSample, WheelPosition};
use tire_sim::{Road, Scenario, Simulator, SurfaceKind};

/// The simulator as a sample iterator that counts the true contact-patch passes it produced.
struct Counted {
    sim: Simulator,
    passes: Rc<Cell<u64>>,
    n: u64,
    /// Passes whose window (patch plus one patch length after the exit, plus the smoothing
    /// lag) ends before this time can be estimated; a pass cut by the end of the run cannot.
    end_s: f64,
}

impl Iterator for Counted {
    type Item = RawSample;
    fn next(&mut self) -> Option<RawSample> {
        let s = self.sim.next();
        self.n += 1;
        if s.is_none() || self.n.is_multiple_of(8192) {
            let complete = self
                .sim
                .take_passes()
                .iter()
                .filter(|p| 2.0 * p.exit_s - p.entry_s + 0.01 < self.end_s)
                .count();
            self.passes.set(self.passes.get() + complete as u64);
        }
        s.map(|s| raw_sample(&s, Layout::Full))
    }
}

/// Writes `minutes` of four wheels (three on cement at 30/40/45 km/h, one on fresh snow at
/// 25 km/h) to `path`; returns the true pass count per wheel.
fn record(path: &Path, minutes: f64) -> [u64; 4] {
    let wheels = [
        (30.0, SurfaceKind::Cement),
        (40.0, SurfaceKind::Cement),
        (25.0, SurfaceKind::FreshSnow),
        (45.0, SurfaceKind::Cement),
    ];
    let counters: Vec<Rc<Cell<u64>>> = (0..4).map(|_| Rc::new(Cell::new(0))).collect();
    let mut frames = Interleaver::new();
    for (i, &(kmh, surface)) in wheels.iter().enumerate() {
        let scenario = Scenario::constant(
            kmh / 3.6,
            Road::uniform(surface),
            minutes * 60.0,
            100 + i as u64,
        );
        let it = Counted {
            sim: Simulator::new(&scenario).unwrap(),
            passes: Rc::clone(&counters[i]),
            n: 0,
            end_s: minutes * 60.0,
        };
        let config = EncoderConfig {
            node_id: 0x5000 + i as u16,
            wheel: WheelPosition(i as u8),
            ..EncoderConfig::default()
        };
        frames = frames.stream(config, it).unwrap();
    }
    let mut rec = RecorderBuilder::new().profile("soak").create(path).unwrap();
    for f in frames {
        rec.write_frame(f.due.as_nanos() as u64, f.wire.frame())
            .unwrap();
    }
    rec.finish().unwrap();
    [0, 1, 2, 3].map(|i| counters[i].get())
}

/// `(VmRSS, RssAnon)` of `pid`, KiB. RssAnon is the private anonymous memory (heap, stacks):
/// what a leak grows. VmRSS also counts pages of the executable and of the iceoryx2 shared
/// memory the first time they are touched, which can happen late in a run without any leak.
fn rss_kib(pid: u32) -> Option<(u64, u64)> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |name: &str| -> Option<u64> {
        let line = s.lines().find(|l| l.starts_with(name))?;
        line.split_whitespace().nth(1)?.parse().ok()
    };
    Some((field("VmRSS:")?, field("RssAnon:")?))
}

/// Files under `dir` whose name contains `prefix`.
fn files_with(dir: &Path, prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.contains(prefix) {
            out.push(e.path().display().to_string());
        }
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            out.extend(files_with(&e.path(), prefix));
        }
    }
    out
}

fn soak(minutes: f64) {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("soak.mcap");
    let t = Instant::now();
    let truth = record(&mcap, minutes);
    let record_s = t.elapsed().as_secs_f64();
    let service = common::unique_service("faults-soak");
    let prefix = format!("iox2soak{}x", std::process::id());
    std::fs::create_dir(dir.path().join("config")).unwrap();
    std::fs::write(
        dir.path().join("config/iceoryx2.toml"),
        format!("[global]\nprefix = \"{prefix}\"\n"),
    )
    .unwrap();
    let mut text = common::model_and_publish_toml(&common::any_model(), &service);
    for i in 0..4 {
        text.push_str(&format!(
            "[[wheel]]\nname = \"W{i}\"\nindex = {i}\nsource = {{ kind = \"mcap\", path = {mcap:?}, pace = \"fast\", recorded_wheel = {i} }}\n"
        ));
    }
    let config = dir.path().join("soak.toml");
    std::fs::write(&config, text).unwrap();

    let t = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_tire-daemon"))
        .arg("--config")
        .arg(&config)
        .current_dir(dir.path())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let mut rss = Vec::new();
    let mut shm_seen = false;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if let Some((vm, anon)) = rss_kib(pid) {
            rss.push((t.elapsed().as_secs_f64(), vm, anon));
        }
        shm_seen |= !files_with(Path::new("/dev/shm"), &prefix).is_empty();
        assert!(t.elapsed() < Duration::from_secs(3600), "soak did not end");
        std::thread::sleep(Duration::from_millis(20));
    };
    let run_s = t.elapsed().as_secs_f64();
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    assert_eq!(status.code(), Some(0), "{stderr}");

    // One estimate per true pass, per wheel ("estimates per wheel [..]" in the exit summary).
    let line = stderr
        .lines()
        .find(|l| l.contains("estimates per wheel"))
        .unwrap_or_else(|| panic!("no summary: {stderr}"));
    let list = line.split("estimates per wheel [").nth(1).unwrap();
    let estimates: Vec<u64> = list
        .split(']')
        .next()
        .unwrap()
        .split(',')
        .map(|x| x.trim().parse().unwrap())
        .collect();
    assert!(line.contains("send failures 0"), "{line}");

    // Private memory after warm-up (the first half of the run): no growth above the level at
    // mid-run. The daemon's start-up allocations reach their plateau within a fraction of a
    // second when the box is idle, but on a loaded 2-core CI box they can stretch past 20 % of
    // this short run; a leak shows as growth over the second half all the same. Growth is
    // measured from the mid-run reading, not from the lowest one: the last reading can fall in
    // the shutdown, after the daemon has freed its buffers, and a drop there is not growth.
    // Judged on RssAnon (heap and stacks), not VmRSS, which also grows when executable and
    // shared-memory pages are touched for the first time.
    let warm: Vec<u64> = rss
        .iter()
        .filter(|(t, _, _)| *t > 0.5 * run_s)
        .map(|&(_, _, anon)| anon)
        .collect();
    let (lo, hi) = (
        warm.first().copied().unwrap_or(0),
        warm.iter().copied().max().unwrap_or(0),
    );
    let peak = rss.iter().map(|&(_, vm, _)| vm).max().unwrap_or(0);
    let samples = (minutes * 60.0 * 8000.0 * 4.0) as u64;
    eprintln!(
        "soak {minutes} simulated min x 4 wheels ({samples} samples): recorded in {record_s:.1} s, \
         replayed in {run_s:.1} s ({:.0}x real time); true passes {truth:?}, estimates \
         {estimates:?}; RssAnon at mid-run {lo} KiB, highest after {hi} KiB (VmRSS peak {peak} KiB, {} readings)",
        minutes * 60.0 / run_s,
        rss.len()
    );
    assert!(
        rss.len() >= 10,
        "too few RSS readings ({}) to judge",
        rss.len()
    );
    assert!(
        hi - lo <= 1024,
        "private memory (RssAnon) grew {} KiB after warm-up",
        hi - lo
    );
    for w in 0..4 {
        // Measured: equal on the three cement wheels; the fresh-snow wheel (shallow dips, the
        // chain's hardest case) is one short in 3 minutes. At most one per wheel may go missing;
        // none may be invented.
        assert!(
            estimates[w] <= truth[w] && estimates[w] + 1 >= truth[w],
            "wheel {w}: {} estimates for {} complete true passes",
            estimates[w],
            truth[w]
        );
    }

    // No shared-memory (or other iceoryx2) file of this daemon left behind.
    assert!(
        shm_seen,
        "the daemon's iceoryx2 prefix never showed in /dev/shm"
    );
    // Except one file by design: iceoryx2 0.10 keeps a 4-byte node counter per prefix and
    // version (`<prefix><hash>_node.0_10_0.global_mgmt`, a PersistentDynamicStorage created
    // without ownership in node/global_management_segment.rs) that every later process reuses.
    let left: Vec<_> = files_with(Path::new("/dev/shm"), &prefix)
        .into_iter()
        .chain(files_with(Path::new("/tmp/iceoryx2"), &prefix))
        .filter(|f| !f.ends_with("_node.0_10_0.global_mgmt"))
        .collect();
    assert!(left.is_empty(), "left after exit: {left:?}");
}

#[test]
fn three_simulated_minutes_of_four_wheels_replayed_flat_out() {
    soak(3.0);
}

#[test]
#[ignore = "one simulated hour (minutes of CPU); run by hand, see the module docs"]
fn one_hour_of_four_wheels_replayed_flat_out() {
    soak(60.0);
}
