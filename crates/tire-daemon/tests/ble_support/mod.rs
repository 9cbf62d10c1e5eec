//! A radio-free BlueZ for the BLE tests: a private `dbus-daemon` (its own socket in a temp
//! dir, pointed to by `DBUS_SYSTEM_BUS_ADDRESS` for the daemon under test), the fake BlueZ of
//! `fake_bluez.py` (dbus-fast) on it, and the simulated nodes' frames it streams.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serialport::{SerialPort, TTYPort};
use tire_daemon::gatt::NodeIdentity;
use tire_io::sim::raw_sample;
use tire_io::{Encoder, EncoderConfig, Layout, WheelPosition};
use tire_sim::{Road, Scenario, Simulator, SurfaceKind};

/// A private message bus, killed on drop.
pub struct Bus {
    child: Child,
    /// Its address (`unix:path=...`).
    pub address: String,
}

impl Bus {
    /// Starts `dbus-daemon` with a configuration that lets anyone own any name (the test's
    /// own user is the only one on the socket).
    pub fn start(dir: &Path) -> Bus {
        let socket = dir.join("system_bus_socket");
        let config = dir.join("bus.conf");
        std::fs::write(
            &config,
            format!(
                r#"<!DOCTYPE busconfig PUBLIC "-//freedesktop//DTD D-Bus Bus Configuration 1.0//EN"
 "http://www.freedesktop.org/standards/dbus/1.0/busconfig.dtd">
<busconfig>
  <type>system</type>
  <listen>unix:path={}</listen>
  <auth>EXTERNAL</auth>
  <policy context="default">
    <allow user="*"/>
    <allow own="*"/>
    <allow send_destination="*" eavesdrop="true"/>
    <allow receive_sender="*"/>
  </policy>
</busconfig>
"#,
                socket.display()
            ),
        )
        .unwrap();
        let mut child = Command::new("dbus-daemon")
            .arg(format!("--config-file={}", config.display()))
            .args(["--nofork", "--nopidfile", "--print-address=1"])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start dbus-daemon (Debian package dbus-daemon)");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let address = line.trim().to_owned();
        assert!(address.starts_with("unix:"), "dbus-daemon said {line:?}");
        Bus { child, address }
    }
}

impl Drop for Bus {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One simulated node's frames, as sent: (end sample counter, samples, wire bytes).
#[derive(Debug, Clone)]
pub struct NodeFrames {
    /// Node id in every header.
    pub node_id: u16,
    /// Wheel position in every header.
    pub wheel: u8,
    /// (sample counter after the frame's last sample, samples, wire bytes).
    pub frames: Vec<(u32, u32, Vec<u8>)>,
}

impl NodeFrames {
    /// A node on cement at `speed_kmh` for `duration_s`, frames from tire-sim through the
    /// tire-io encoder (the daemon's simulated node does the same).
    pub fn simulate(wheel: u8, node_id: u16, speed_kmh: f64, seed: u64, duration_s: f64) -> Self {
        let scenario = Scenario::constant(
            speed_kmh / 3.6,
            Road::uniform(SurfaceKind::Cement),
            duration_s,
            seed,
        );
        let sim = Simulator::new(&scenario)
            .unwrap()
            .map(|s| raw_sample(&s, Layout::Full));
        let mut encoder = Encoder::new(EncoderConfig {
            node_id,
            wheel: WheelPosition(wheel),
            sample_rate_hz: 8000,
            ..EncoderConfig::default()
        })
        .unwrap();
        let mut frames = Vec::new();
        for s in sim {
            if let Some(f) = encoder.push(s) {
                let n = f.frame().samples().len() as u32;
                frames.push((f.frame().header.first_sample + n, n, f.as_bytes().to_vec()));
            }
        }
        NodeFrames {
            node_id,
            wheel,
            frames,
        }
    }

    /// Writes the file `fake_bluez.py` streams: per frame u32 end sample, u16 length, bytes.
    pub fn write(&self, path: &Path) {
        let mut out = Vec::new();
        for (end, _, wire) in &self.frames {
            out.extend(end.to_le_bytes());
            out.extend((wire.len() as u16).to_le_bytes());
            out.extend(wire);
        }
        std::fs::write(path, out).unwrap();
    }

    /// The identity value this node serves (firmware 1.2.3).
    pub fn identity_hex(&self) -> String {
        NodeIdentity {
            node_id: self.node_id,
            wheel: self.wheel,
            sample_rate_hz: 8000,
            firmware: (1, 2, 3),
        }
        .to_bytes()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
    }

    /// Samples of the frames whose end counter lies in `[a, b]`.
    pub fn samples_in(&self, a: u32, b: u32) -> u64 {
        self.frames
            .iter()
            .filter(|(end, _, _)| (a..=b).contains(end))
            .map(|(_, n, _)| u64::from(*n))
            .sum()
    }
}

/// The Python that runs the fake: `TIRE_TEST_PYTHON`, else `python3` on PATH (scripts/test-all.sh
/// puts its venv, which has dbus-fast, first on PATH).
pub fn python() -> String {
    std::env::var("TIRE_TEST_PYTHON").unwrap_or_else(|_| "python3".to_owned())
}

/// The running fake BlueZ.
pub struct FakeBluez {
    child: Child,
    result: PathBuf,
}

impl FakeBluez {
    /// Starts `fake_bluez.py` on `bus` with `nodes` (JSON objects of the plan) and waits until
    /// it owns `org.bluez`.
    pub fn start(bus: &Bus, dir: &Path, nodes: serde_json::Value) -> FakeBluez {
        let ready = dir.join("fake.ready");
        let result = dir.join("fake.result.json");
        let plan = dir.join("fake.plan.json");
        let _ = std::fs::remove_file(&ready);
        let _ = std::fs::remove_file(&result);
        std::fs::write(
            &plan,
            serde_json::json!({
                "nodes": nodes,
                "ready": ready,
                "result": result,
            })
            .to_string(),
        )
        .unwrap();
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ble_support/fake_bluez.py");
        let mut child = Command::new(python())
            .arg(&script)
            .arg(&plan)
            .env("DBUS_SYSTEM_BUS_ADDRESS", &bus.address)
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start the fake BlueZ (python3 with dbus-fast)");
        let deadline = Instant::now() + Duration::from_secs(20);
        while !ready.exists() {
            if let Ok(Some(status)) = child.try_wait() {
                panic!(
                    "the fake BlueZ exited ({status}) before owning org.bluez: does `{} -c \
                     'import dbus_fast'` work? (scripts/test-all.sh installs dbus-fast)",
                    python()
                );
            }
            assert!(Instant::now() < deadline, "the fake BlueZ never got ready");
            std::thread::sleep(Duration::from_millis(20));
        }
        FakeBluez { child, result }
    }

    /// The fake's result once every node has streamed all its frames.
    pub fn wait_done(&self, timeout: Duration) -> Option<serde_json::Value> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Ok(text) = std::fs::read_to_string(&self.result)
                && let Ok(v) = serde_json::from_str::<serde_json::Value>(&text)
            {
                return Some(v);
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Stops the fake; returns its final result.
    pub fn stop(mut self) -> serde_json::Value {
        let _ = Command::new("kill")
            .arg("-TERM")
            .arg(self.child.id().to_string())
            .status();
        let _ = self.child.wait();
        let text = std::fs::read_to_string(&self.result).expect("the fake's result");
        serde_json::from_str(&text).unwrap()
    }
}

impl Drop for FakeBluez {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts the daemon on `config` with `bus` as its system bus.
pub fn daemon_on_bus(config: &Path, bus_address: &str) -> crate::common::Daemon {
    let child = Command::new(env!("CARGO_BIN_EXE_tire-daemon"))
        .arg("--config")
        .arg(config)
        .args(["--duration", "60"])
        .env("DBUS_SYSTEM_BUS_ADDRESS", bus_address)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start tire-daemon");
    crate::common::Daemon { child }
}

/// A daemon configuration: `model`, services named after `service`, and the given wheels'
/// `source = {...}` inline tables (wheel index = position).
pub fn config(dir: &Path, service: &str, sources: &[String]) -> PathBuf {
    let mut text = format!(
        "{}\n",
        crate::common::model_and_publish_toml(&crate::common::trained_model(), service)
    );
    const NAMES: [&str; 4] = ["FL", "FR", "RL", "RR"];
    for (i, s) in sources.iter().enumerate() {
        text.push_str(&format!(
            "[[wheel]]\nname = \"{}\"\nindex = {i}\nsource = {s}\n",
            NAMES[i]
        ));
    }
    let path = dir.join("daemon.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Streams nodes' frames into ptys at sensor pace, as a BLE dongle bridged to a UART
/// would; `go` starts every node's clock at once.
pub struct PtyNodes {
    ptys: Vec<(TTYPort, TTYPort)>,
    /// Slave paths, for `kind = "serial"`.
    pub paths: Vec<PathBuf>,
}

impl PtyNodes {
    /// One pty per node.
    pub fn open(n: usize) -> PtyNodes {
        let mut ptys = Vec::new();
        let mut paths = Vec::new();
        for _ in 0..n {
            let (mut m, s) = TTYPort::pair().expect("pty pair");
            m.set_timeout(Duration::from_secs(2)).unwrap();
            paths.push(PathBuf::from(s.name().unwrap()));
            ptys.push((m, s));
        }
        PtyNodes { ptys, paths }
    }

    /// Sends one empty block (`0x00`, ignored by the decoder) on every pty: lets a test see
    /// in the status that the daemon reads them.
    pub fn ping(&mut self) {
        for (m, _) in &mut self.ptys {
            let _ = m.write_all(&[0]);
        }
    }

    /// Streams each node's frames on its pty, frame k at its end sample's time after the
    /// first frame's start; returns when all are sent.
    pub fn stream(&mut self, nodes: &[NodeFrames]) {
        let start = Instant::now();
        let mut next = vec![0usize; nodes.len()];
        let origin: Vec<u32> = nodes
            .iter()
            .map(|n| n.frames[0].0 - n.frames[0].1)
            .collect();
        loop {
            let mut due: Option<Instant> = None;
            let mut all_done = true;
            for (i, n) in nodes.iter().enumerate() {
                while let Some((end, _, wire)) = n.frames.get(next[i]) {
                    let t = start + Duration::from_secs_f64(f64::from(end - origin[i]) / 8000.0);
                    if t <= Instant::now() {
                        self.ptys[i].0.write_all(wire).unwrap();
                        next[i] += 1;
                    } else {
                        due = Some(due.map_or(t, |d: Instant| d.min(t)));
                        break;
                    }
                }
                all_done &= next[i] >= n.frames.len();
            }
            if all_done {
                return;
            }
            if let Some(t) = due {
                let now = Instant::now();
                if t > now {
                    std::thread::sleep(t - now);
                }
            }
        }
    }
}
