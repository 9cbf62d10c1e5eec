//! Publisher half of the cross-process latency benchmark, on the daemon's own iceoryx2
//! service, payload and publishing code (`tire_daemon::publish::DaemonPublisher`, payload
//! `tire_daemon::EstimatePayload`). Pair it with `latency_subscriber.rs` in another process.
//!
//! Two modes:
//! - `synthetic`: publishes `--count` estimates, one every `--interval-us`, stamping
//!   `monotonic_ns` immediately before `publish_estimate`; the subscriber's difference is
//!   publish → receive across processes. Also records the publish call itself.
//! - `pipeline`: the daemon's per-sample path in real time. Simulated wheels (tire-sim,
//!   nuisance on; all data simulated) are framed like sensor nodes and their frames handed,
//!   at the sensor's pace (8 kHz, 27 samples per frame), to `tire_daemon::wheel::WheelProcessor`
//!   — decoder → Estimator → payload — which the daemon's loop also runs; each estimate is
//!   published with `DaemonPublisher`. Recorded: from handing over the frame that holds the
//!   pass's last sample (the sample that completes it) to `publish_estimate` returning. The
//!   payload's `monotonic_ns` is that hand-over time, so the subscriber sees hand-over →
//!   receive. Split in two: hand-over → the wheel's estimate event (decode, chain, net,
//!   payload) and the `publish_estimate` call (write, send, and the notification that wakes
//!   the subscriber's process; the sample was loaned by `prepare_estimate` before the sleep
//!   that preceded the frame, as the daemon loans it before its wait). Also reported: the algorithmic delay from the patch exit to that last sample
//!   (trailing pass window + edge-timing margin) and the Savitzky–Golay lag, separately.
//!
//! - `pty-wake`: the kernel's share, which no timestamp inside the daemon sees: a writer
//!   thread stamps `monotonic_ns` and writes one frame into a pty master; the reader sleeps
//!   in the daemon's own poller (`tire_daemon::poller::Poller`, epoll) on the slave opened as
//!   the daemon opens it (`tire_io::serial::SerialDevice`) and stamps when the wait returns.
//!   Recorded: write → wait returned, i.e. how long a byte waits in the kernel before the
//!   daemon's loop sees it. Run it under `chrt -f` to see the `--realtime` case.
//!
//! - `read-floor`: the floor under the daemon's CPU without a read budget: the daemon's own
//!   poller and serial reads (`Poller`, `SerialDevice`, edge-triggered, each device read until
//!   a read comes back short) on the `--serial` devices, and nothing else: no decoding, no
//!   chain, no publishing. `scripts/bench/daemon_load.py --floor` runs it on the same four
//!   simulated wheels as the daemon and measures its CPU and wake-ups the same way.
//!
//! Not covered by `pipeline` (the real daemon adds them): reading the device and the loop's
//! wake-up. `scripts/bench/daemon_load.py` measures the real daemon with its own timestamps
//! (`tire-daemon --latency-report`: the wait that saw the bytes returned → published) and
//! runs `pty-wake` for the kernel's part.

#[path = "../../benches/common/mod.rs"]
mod common;
#[path = "latency_common.rs"]
mod latency_common;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use iceoryx2::prelude::*;
use serde_json::json;
use tire_daemon::EstimatePayload;
use tire_daemon::monotonic_ns;
use tire_daemon::payload::flags;
use tire_daemon::publish::DaemonPublisher;
use tire_daemon::wheel::{WheelEvent, WheelProcessor};
use tire_dsp::ChainConfig;
use tire_io::WheelPosition;

#[derive(Debug, Parser)]
struct Args {
    #[command(subcommand)]
    mode: Mode,
}

#[derive(Debug, Subcommand)]
enum Mode {
    /// Fixed-rate synthetic estimates: publish → receive.
    Synthetic {
        /// Estimate service name (unique per run); status goes to NAME/status.
        #[arg(long)]
        service: String,
        /// Estimates to publish.
        #[arg(long, default_value_t = 10_000)]
        count: u64,
        /// Pause between estimates, µs.
        #[arg(long, default_value_t = 1000)]
        interval_us: u64,
        /// Write the JSON summary here (default: stdout).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The daemon's per-wheel path at sensor pace: last sample → published.
    Pipeline {
        /// Estimate service name (unique per run); status goes to NAME/status.
        #[arg(long)]
        service: String,
        /// Simulated wheels.
        #[arg(long, default_value_t = 4)]
        wheels: u8,
        /// Constant speed, km/h.
        #[arg(long, default_value_t = 50.0)]
        speed_kmh: f64,
        /// Simulated (and wall-clock) duration, s.
        #[arg(long, default_value_t = 30.0)]
        duration_s: f64,
        /// Write the JSON summary here (default: stdout).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// A byte's wait in the kernel: pty write → the daemon's poller returns.
    PtyWake {
        /// Frames to write.
        #[arg(long, default_value_t = 20_000)]
        count: u64,
        /// Pause between frames, µs (844 µs: four wheels' frames at 8 kHz, 27 samples each).
        #[arg(long, default_value_t = 844)]
        interval_us: u64,
        /// Write the JSON summary here (default: stdout).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The daemon's poller and serial reads alone on `--serial` devices, for `--duration-s`.
    ReadFloor {
        /// Serial devices to read (pty slaves of `sensor-feeder`).
        #[arg(long, required = true)]
        serial: Vec<PathBuf>,
        /// How long to read, s.
        #[arg(long, default_value_t = 30.0)]
        duration_s: f64,
    },
}

fn write_out(out: &Option<PathBuf>, v: &serde_json::Value) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(v).expect("serialisable");
    match out {
        Some(p) => std::fs::write(p, text),
        None => {
            println!("{text}");
            Ok(())
        }
    }
}

fn publisher(
    node: &Node<ipc::Service>,
    service: &str,
) -> Result<DaemonPublisher, Box<dyn std::error::Error>> {
    let p = DaemonPublisher::new(node, service, &format!("{service}/status"))?;
    // Let the subscriber's connection settle before the first sample.
    std::thread::sleep(Duration::from_millis(200));
    Ok(p)
}

fn synthetic(
    service: &str,
    count: u64,
    interval_us: u64,
    out: &Option<PathBuf>,
) -> Result<(), Box<dyn std::error::Error>> {
    let node = NodeBuilder::new().create::<ipc::Service>()?;
    let publisher = publisher(&node, service)?;
    let mut calls = Vec::with_capacity(count as usize);
    let mut failures = 0u64;
    for i in 0..count {
        let mut e = EstimatePayload {
            // Four wheels, each with its own sequence (as the daemon numbers them).
            sequence: i / 4,
            wheel: (i % 4) as u32,
            flags: flags::VALID,
            mu: 0.75,
            confidence: 1.0,
            ..EstimatePayload::default()
        };
        let t0 = monotonic_ns();
        e.monotonic_ns = t0;
        if publisher.publish_estimate(&e).is_err() {
            failures += 1;
        }
        calls.push(monotonic_ns() - t0);
        publisher.prepare_estimate();
        std::thread::sleep(Duration::from_micros(interval_us));
    }
    let mut s = json!({
        "mode": "synthetic",
        "interval_us": interval_us,
        "send_failures": failures,
        "publish_call": latency_common::summary(&mut calls),
    });
    latency_common::print_summary("publish call", &s["publish_call"]);
    s["count"] = count.into();
    write_out(out, &s)?;
    Ok(())
}

fn pipeline(
    service: &str,
    wheels: u8,
    speed_kmh: f64,
    duration_s: f64,
    out: &Option<PathBuf>,
) -> Result<(), Box<dyn std::error::Error>> {
    let net = common::network();
    let config = ChainConfig::default();
    let fs = f64::from(config.sample_rate_hz);
    let mut procs = Vec::new();
    let mut frames = Vec::new();
    for k in 0..wheels {
        let counts = common::simulated_counts(speed_kmh, duration_s, 100 + u64::from(k));
        frames.push(common::encode(&counts, u16::from(k) + 1, WheelPosition(k)));
        procs.push(
            WheelProcessor::new(u32::from(k), net, &config, 50_000_000)
                .map_err(|e| e.to_string())?,
        );
    }
    let sg_lag_samples = tire_nn::Estimator::new(net, &config)
        .map_err(|e| e.to_string())?
        .delay_samples();
    // Frame j of every wheel is due when its last sample has been acquired.
    let frame_s = 27.0 / fs;
    let mut schedule: Vec<(u64, usize, usize)> = Vec::new();
    for (w, f) in frames.iter().enumerate() {
        for j in 0..f.len() {
            schedule.push((((j + 1) as f64 * frame_s * 1e9) as u64, w, j));
        }
    }
    schedule.sort_unstable();

    let node = NodeBuilder::new().create::<ipc::Service>()?;
    let publisher = publisher(&node, service)?;
    let mut to_publish = Vec::with_capacity(1 << 14);
    let mut exit_to_estimate_us = Vec::with_capacity(1 << 14);
    // The two parts of `to_publish`: the wheel's own work (decode, chain, net, payload) up to
    // the estimate event, and the publish call (write, send, notify; the sample was loaned
    // before the sleep, as the daemon loans it before its wait).
    let mut to_estimate = Vec::with_capacity(1 << 14);
    let mut publish_call = Vec::with_capacity(1 << 14);
    let (mut estimates, mut valid, mut failures) = (0u64, 0u64, 0u64);
    let start = Instant::now();
    for &(due_ns, w, j) in &schedule {
        let due = start + Duration::from_nanos(due_ns);
        let now = Instant::now();
        if due > now {
            // As the daemon does before each wait for input.
            publisher.prepare_estimate();
            std::thread::sleep(due - now);
        }
        let t0 = monotonic_ns();
        procs[w].process_bytes(&frames[w][j], t0, &mut |event| {
            if let WheelEvent::Estimate {
                published, chain, ..
            } = event
            {
                let handed_on = monotonic_ns();
                to_estimate.push(handed_on - t0);
                if publisher.publish_estimate(published).is_err() {
                    failures += 1;
                }
                let done = monotonic_ns();
                publish_call.push(done - handed_on);
                to_publish.push(done - t0);
                estimates += 1;
                valid += u64::from(published.is_valid());
                exit_to_estimate_us
                    .push(((chain.time_s - chain.patch.exit_s) * 1e6).max(0.0) as u64);
            }
        });
    }
    let mut exit_ns: Vec<u64> = exit_to_estimate_us.iter().map(|us| us * 1000).collect();
    let s = json!({
        "mode": "pipeline",
        "wheels": wheels,
        "speed_kmh": speed_kmh,
        "duration_s": duration_s,
        "estimates": estimates,
        "valid": valid,
        "send_failures": failures,
        "last_sample_to_publish": latency_common::summary(&mut to_publish),
        "last_sample_to_estimate": latency_common::summary(&mut to_estimate),
        "publish_call": latency_common::summary(&mut publish_call),
        "exit_to_last_sample": latency_common::summary(&mut exit_ns),
        "sg_lag_samples": sg_lag_samples,
        "sg_lag_ms": sg_lag_samples as f64 / fs * 1e3,
        "sample_rate_hz": fs,
    });
    latency_common::print_summary("last sample → published", &s["last_sample_to_publish"]);
    latency_common::print_summary("  of which to the estimate", &s["last_sample_to_estimate"]);
    latency_common::print_summary("  of which the publish call", &s["publish_call"]);
    latency_common::print_summary(
        "patch exit → last sample of the pass",
        &s["exit_to_last_sample"],
    );
    write_out(out, &s)?;
    Ok(())
}

/// A serial device opened as the daemon opens it (non-blocking, raw).
fn open_device(
    path: &std::path::Path,
) -> Result<tire_io::serial::SerialDevice, Box<dyn std::error::Error>> {
    use tire_io::serial::{SerialConfig, SerialDevice, SourceEvent};
    let mut device = SerialDevice::new(&SerialConfig::new(path));
    if let Some(SourceEvent::OpenFailed { error, .. }) = device.poll_open(Instant::now()) {
        return Err(format!("{}: {error}", path.display()).into());
    }
    Ok(device)
}

/// `read-floor`: every device in one epoll set, read as the daemon reads them (until a read
/// comes back short) whenever the poller reports it; prints the bytes and wake-ups on exit.
fn read_floor(serial: &[PathBuf], duration_s: f64) -> Result<(), Box<dyn std::error::Error>> {
    use tire_daemon::poller::{Poller, Readiness};
    use tire_io::serial::DeviceRead;

    let mut poller = Poller::new()?;
    let mut devices = Vec::new();
    for (token, path) in serial.iter().enumerate() {
        let device = open_device(path)?;
        poller.add(device.fd().ok_or("device not open")?, token as u64)?;
        devices.push(device);
    }
    let mut buf = vec![0u8; 4096];
    let mut ready = vec![false; devices.len()];
    let (mut bytes, mut waits) = (0u64, 0u64);
    let end = Instant::now() + Duration::from_secs_f64(duration_s);
    while let Some(left) = end.checked_duration_since(Instant::now()) {
        poller.wait(left.min(Duration::from_millis(5)), |r, _| match r {
            Readiness::Device { token, .. } => ready[token as usize] = true,
            Readiness::AllDevices => ready.iter_mut().for_each(|r| *r = true),
            Readiness::Woken => {}
        });
        waits += 1;
        for (device, ready) in devices.iter_mut().zip(&mut ready) {
            if std::mem::take(ready) {
                while let DeviceRead::Data(n) = device.read(&mut buf) {
                    bytes += n as u64;
                    if n < buf.len() {
                        break;
                    }
                }
            }
        }
    }
    println!("read-floor: {bytes} bytes in {waits} waits over {duration_s} s");
    Ok(())
}

fn pty_wake(
    count: u64,
    interval_us: u64,
    out: &Option<PathBuf>,
) -> Result<(), Box<dyn std::error::Error>> {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU64, Ordering};
    use tire_daemon::poller::{Poller, Readiness};
    use tire_io::serial::{DeviceRead, Pty};

    let counts = common::simulated_counts(50.0, 1.0, 7);
    let frame = common::encode(&counts, 1, WheelPosition(0)).swap_remove(0);
    let frame_len = frame.len() as u64;
    let pty = Pty::create(Duration::from_secs(1))?;
    let mut device = open_device(pty.path())?;
    let mut poller = Poller::new()?;
    poller.add(device.fd().ok_or("pty slave not open")?, 0)?;
    let written: Arc<Vec<AtomicU64>> = Arc::new((0..count).map(|_| AtomicU64::new(0)).collect());
    let mut master = pty.master.try_clone_native()?;
    let stamps = Arc::clone(&written);
    let writer = std::thread::spawn(move || {
        use std::io::Write;
        let start = Instant::now();
        for j in 0..count as usize {
            let due = start + Duration::from_micros(interval_us * (j as u64 + 1));
            if let Some(d) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
            stamps[j].store(monotonic_ns(), Ordering::Release);
            if master.write_all(&frame).is_err() {
                break;
            }
        }
    });
    let mut buf = vec![0u8; 4096];
    let (mut bytes, mut waits) = (0u64, Vec::with_capacity(count as usize));
    while bytes < count * frame_len {
        let mut woke = None;
        poller.wait(Duration::from_secs(2), |r, t| {
            if let Readiness::Device { .. } = r {
                woke = Some(t);
            }
        });
        let Some(woke_ns) = woke else { break };
        // The first byte of the frame this wake-up delivers was written at its stamp.
        let Some(stamp) = written.get((bytes / frame_len) as usize) else {
            break;
        };
        waits.push(woke_ns.saturating_sub(stamp.load(Ordering::Acquire)));
        while let DeviceRead::Data(n) = device.read(&mut buf) {
            bytes += n as u64;
        }
    }
    writer.join().map_err(|_| "writer thread panicked")?;
    let s = json!({
        "mode": "pty-wake",
        "interval_us": interval_us,
        "frames": count,
        "frame_bytes": frame_len,
        "write_to_wake": latency_common::summary(&mut waits),
    });
    latency_common::print_summary("pty write → poller woke", &s["write_to_wake"]);
    write_out(out, &s)?;
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    set_log_level_from_env_or(LogLevel::Error);
    match Args::parse().mode {
        Mode::Synthetic {
            service,
            count,
            interval_us,
            out,
        } => synthetic(&service, count, interval_us, &out),
        Mode::Pipeline {
            service,
            wheels,
            speed_kmh,
            duration_s,
            out,
        } => pipeline(&service, wheels, speed_kmh, duration_s, &out),
        Mode::PtyWake {
            count,
            interval_us,
            out,
        } => pty_wake(count, interval_us, &out),
        Mode::ReadFloor { serial, duration_s } => read_floor(&serial, duration_s),
    }
}
