//! Fault injection for the live-daemon tests (`faults_*.rs`): a simulated sensor node that
//! writes real-time frames into a pseudo-terminal and damages its own byte stream on purpose,
//! keeping an exact log of which samples can no longer reach the daemon, plus a recorder of
//! everything the daemon publishes. Daemon start/stop and service names come from
//! `tests/common`.
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serialport::{SerialPort, TTYPort};
use tire_daemon::payload::{DaemonStatus, EstimatePayload, flags};
use tire_daemon::publish::{EstimateSubscriber, StatusSubscriber};
use tire_io::sim::raw_sample;
use tire_io::{
    Encoder, EncoderConfig, Frame, FrameFlags, Layout, MAX_WIRE_FRAME_LEN, RawSample, WheelPosition,
};
use tire_sim::{Road, Scenario, Simulator, SurfaceKind};

/// What the node does wrong. Times are seconds of node time since streaming began.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// A clean reference stream.
    None,
    /// Each byte is XORed with a random non-zero mask with this probability.
    Corrupt { per_byte: f64 },
    /// Each byte is left out with this probability.
    DropBytes { per_byte: f64 },
    /// Every `every_frames` frames, a burst of 1..=`max_len` random bytes goes out first.
    GarbageBursts { every_frames: u64, max_len: usize },
    /// The node runs (and says it runs, in every header) at this rate.
    WrongRate { hz: u16 },
    /// Outputs one constant sample (the last good one) from `from_s` for `for_s`.
    Stuck { from_s: f64, for_s: f64 },
    /// Sends nothing from `at_s` for `for_s`; samples measured meanwhile are lost (the sample
    /// counter jumps), as when the radio link drops while the node keeps sampling.
    Pause { at_s: f64, for_s: f64 },
    /// The device disappears (pty closed, link removed) at `at_s` and a new one appears at
    /// the same path `for_s` later; the node's counters run on meanwhile.
    Unplug { at_s: f64, for_s: f64 },
    /// A random mix of every fault above that keeps the link up (corrupt and dropped bytes,
    /// garbage, lost frames, outages), plus duplicated and reordered frames, link stalls
    /// delivered late, and each of the four source flags of docs/protocol.md §2, at random
    /// frames: see [`CAMPAIGN_RATES`]. `rate` scales every probability.
    Campaign { rate: f64 },
}

/// Per-frame probabilities of the [`Fault::Campaign`] events, in this order: one corrupted
/// byte, a lost frame, a garbage burst before it, a duplicate, a swap with the next frame
/// (the first then arrives late), each of SENSOR_FAULT, SOURCE_OVERRUN, ACCEL_SATURATED,
/// STRAIN_CLIPPED, an outage of 10-40 frames, and a stall of 150-300 ms.
pub const CAMPAIGN_RATES: [f64; 11] = [
    0.002, 0.002, 0.001, 0.003, 0.002, 0.0015, 0.0015, 0.0015, 0.0015, 0.0004, 0.0003,
];

/// Counts of the campaign events a node injected.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Injected {
    /// Frames with one corrupted byte.
    pub corrupted: u64,
    /// Frames not sent.
    pub dropped: u64,
    /// Garbage bursts.
    pub garbage: u64,
    /// Frames sent twice in a row.
    pub duplicated: u64,
    /// Frames sent after their successor.
    pub reordered: u64,
    /// Frames carrying a source flag, per flag (SENSOR_FAULT, SOURCE_OVERRUN,
    /// ACCEL_SATURATED, STRAIN_CLIPPED).
    pub flagged: [u64; 4],
    /// Outages (runs of frames not sent).
    pub outages: u64,
    /// Stalls (frames held back, then sent in a burst).
    pub stalls: u64,
}

/// One wheel's simulated node.
#[derive(Debug, Clone, Copy)]
pub struct NodeSpec {
    /// Wheel byte (and daemon wheel index).
    pub wheel: u8,
    /// Constant speed on cement, km/h.
    pub speed_kmh: f64,
    /// Simulator seed.
    pub seed: u64,
    /// The fault.
    pub fault: Fault,
}

/// What happened to one frame on its way out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fate {
    /// Sent untouched after an untouched delimiter: the daemon must receive it.
    Intact,
    /// Its bytes (or the delimiter before it) were damaged, or it was not sent: lost.
    Lost,
}

/// Log of one frame.
#[derive(Debug, Clone, Copy)]
pub struct FrameLog {
    /// Sample counter of its first sample.
    pub first_sample: u64,
    /// Samples in it.
    pub samples: u64,
    /// Fate.
    pub fate: Fate,
}

/// Everything a node did.
#[derive(Debug, Default)]
pub struct NodeLog {
    /// Every frame, in order.
    pub frames: Vec<FrameLog>,
    /// Sample ranges `[a, b)` the node never framed (pauses, unplugged time).
    pub skipped: Vec<(u64, u64)>,
    /// Sample range `[a, b)` of constant output (stuck sensor).
    pub stuck: Option<(u64, u64)>,
    /// Garbage bursts sent.
    pub garbage_bursts: u64,
    /// Bytes changed or dropped on purpose.
    pub damaged_bytes: u64,
    /// Host time the device re-appeared (unplug), ns on `tire_daemon::monotonic_ns`.
    pub replugged_ns: Option<u64>,
    /// Host time the device disappeared (unplug) or the pause began, ns.
    pub outage_start_ns: Option<u64>,
    /// Sample rate the node ran at.
    pub rate_hz: f64,
    /// Sample ranges `[a, b)` of intact frames carrying a source flag (docs/protocol.md §2).
    pub flagged: Vec<(u64, u64)>,
    /// Sample ranges `[a, b)` of intact frames written more than 100 ms (the stale timeout)
    /// after they were due.
    pub late: Vec<(u64, u64)>,
    /// Campaign events injected.
    pub injected: Injected,
}

impl NodeLog {
    /// Samples the decoder must report missing: lost frames and skipped samples between the
    /// first and the last intact frame (losses after the last one are never seen).
    pub fn expected_missing_samples(&self) -> u64 {
        let (Some(first), Some(last)) = (
            self.frames.iter().position(|f| f.fate == Fate::Intact),
            self.frames.iter().rposition(|f| f.fate == Fate::Intact),
        ) else {
            return 0;
        };
        let lo = self.frames[first].first_sample;
        let hi = self.frames[last].first_sample;
        let lost: u64 = self.frames[first..=last]
            .iter()
            .filter(|f| f.fate == Fate::Lost)
            .map(|f| f.samples)
            .sum();
        let skipped: u64 = self
            .skipped
            .iter()
            .filter(|(a, _)| *a > lo && *a < hi)
            .map(|(a, b)| b - a)
            .sum();
        lost + skipped
    }

    /// Sample ranges `[a, b)` the daemon never saw.
    pub fn lost_ranges(&self) -> Vec<(u64, u64)> {
        let mut r: Vec<(u64, u64)> = self
            .frames
            .iter()
            .filter(|f| f.fate == Fate::Lost)
            .map(|f| (f.first_sample, f.first_sample + f.samples))
            .collect();
        r.extend(self.skipped.iter().copied());
        r
    }

    /// Lost frames.
    pub fn lost_frames(&self) -> usize {
        self.frames.iter().filter(|f| f.fate == Fate::Lost).count()
    }
}

/// A running faulty node.
pub struct FaultyNode {
    /// Set when the daemon has opened the device (status shows bytes): real frames start.
    pub go: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    streamed: Arc<AtomicBool>,
    handle: JoinHandle<NodeLog>,
    /// The spec.
    pub spec: NodeSpec,
}

impl FaultyNode {
    /// Creates the pty, points `link` at its slave and starts the node thread. Until `go` is
    /// set it sends single `0x00` bytes (empty blocks, ignored by the decoder) so the test can
    /// see in the status when the daemon has opened the device.
    pub fn start(spec: NodeSpec, link: &Path, duration_s: f64) -> FaultyNode {
        let go = Arc::new(AtomicBool::new(false));
        let stop = Arc::new(AtomicBool::new(false));
        let streamed = Arc::new(AtomicBool::new(false));
        let (g, s, d, l) = (
            Arc::clone(&go),
            Arc::clone(&stop),
            Arc::clone(&streamed),
            link.to_owned(),
        );
        let handle = std::thread::Builder::new()
            .name(format!("faulty node {}", spec.wheel))
            .spawn(move || run_node(spec, &l, duration_s, &g, &s, &d))
            .unwrap();
        FaultyNode {
            go,
            stop,
            streamed,
            handle,
            spec,
        }
    }

    /// True when the node has sent everything (it keeps the device open until stopped).
    pub fn finished(&self) -> bool {
        self.streamed.load(Ordering::Relaxed) || self.handle.is_finished()
    }

    /// Stops the node and returns its log.
    pub fn stop(self) -> NodeLog {
        self.stop.store(true, Ordering::Relaxed);
        self.handle.join().expect("node thread")
    }
}

/// A pty whose slave is reachable through `link` (re-pointed atomically).
fn open_pty(link: &Path) -> (TTYPort, TTYPort) {
    let (mut master, slave) = TTYPort::pair().expect("pty pair");
    master.set_timeout(Duration::from_secs(1)).unwrap();
    let target = slave.name().expect("pty slave name");
    let tmp = link.with_extension("new");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp).unwrap();
    std::fs::rename(&tmp, link).unwrap();
    (master, slave)
}

/// xorshift64*: the fault pattern is reproducible from the seed.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn chance(&mut self, p: f64) -> bool {
        ((self.next() >> 11) as f64 / (1u64 << 53) as f64) < p
    }
}

fn sleep_until(t: Instant) {
    let now = Instant::now();
    if t > now {
        std::thread::sleep(t - now);
    }
}

fn run_node(
    spec: NodeSpec,
    link: &Path,
    duration_s: f64,
    go: &AtomicBool,
    stop: &AtomicBool,
    streamed: &AtomicBool,
) -> NodeLog {
    let rate_hz = match spec.fault {
        Fault::WrongRate { hz } => f64::from(hz),
        _ => 8000.0,
    };
    // The simulator needs at least 8 kHz (its texture band); a slower node keeps every n-th
    // sample, like an ADXL372 set to a lower output data rate.
    let sim_rate_hz = rate_hz.max(8000.0);
    let decimate = (sim_rate_hz / rate_hz).round() as usize;
    let mut scenario = Scenario::constant(
        spec.speed_kmh / 3.6,
        Road::uniform(SurfaceKind::Cement),
        duration_s + 1.0,
        spec.seed,
    );
    scenario.sample_rate_hz = sim_rate_hz;
    let mut sim = Simulator::new(&scenario)
        .unwrap()
        .step_by(decimate)
        .map(|s| raw_sample(&s, Layout::Full));
    let mut encoder = Encoder::new(EncoderConfig {
        node_id: 0x7700 + u16::from(spec.wheel),
        wheel: WheelPosition(spec.wheel),
        sample_rate_hz: rate_hz as u16,
        ..EncoderConfig::default()
    })
    .unwrap();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ (spec.seed << 8) ^ u64::from(spec.wheel));
    let mut log = NodeLog {
        rate_hz,
        ..NodeLog::default()
    };
    let mut pty = Some(open_pty(link));

    // Handshake: one delimiter every 10 ms until the test sees bytes in the status.
    while !go.load(Ordering::Relaxed) && !stop.load(Ordering::Relaxed) {
        if let Some((m, _)) = pty.as_mut() {
            let _ = m.write_all(&[0]);
        }
        std::thread::sleep(Duration::from_millis(10));
    }

    let total = (duration_s * rate_hz) as u64;
    let start = Instant::now();
    let mut pulled = 0u64; // samples taken from the simulator (= node time)
    let mut last = RawSample::default();
    let mut frame_index = 0u64;
    // The delimiter ending the previous frame reached the daemon untouched.
    let mut prev_delimiter_ok = true;
    let mut out = Vec::with_capacity(1024);
    let mut campaign = Campaign::default();
    while pulled < total && !stop.load(Ordering::Relaxed) {
        let t_s = pulled as f64 / rate_hz;
        match spec.fault {
            Fault::Pause { at_s, for_s } | Fault::Unplug { at_s, for_s }
                if t_s >= at_s && log.outage_start_ns.is_none() =>
            {
                log.outage_start_ns = Some(tire_daemon::monotonic_ns());
                // Flush what is pending so the outage starts on a frame boundary.
                if let Some(f) = encoder.flush() {
                    let sent = write_bytes(&mut pty, f.as_bytes());
                    log.frames.push(FrameLog {
                        first_sample: u64::from(f.frame().header.first_sample),
                        samples: f.frame().samples().len() as u64,
                        fate: if sent && prev_delimiter_ok {
                            Fate::Intact
                        } else {
                            Fate::Lost
                        },
                    });
                    prev_delimiter_ok = sent;
                }
                let unplug = matches!(spec.fault, Fault::Unplug { .. });
                if unplug {
                    // Bytes still in the pty buffer when it closes are lost, as on a real
                    // unplug; give the daemon time to read them so the log stays exact.
                    std::thread::sleep(Duration::from_millis(150));
                    pty = None; // closes master and slave: the reader sees a hang-up
                    let _ = std::fs::remove_file(link);
                }
                let n = (for_s * rate_hz) as u64;
                let from = u64::from(encoder.next_sample_counter());
                for _ in 0..n {
                    sim.next();
                }
                pulled += n;
                sleep_until(start + Duration::from_secs_f64(pulled as f64 / rate_hz));
                let _ = encoder.skip(n as u32);
                log.skipped.push((from, from + n));
                if unplug {
                    let (m, s) = open_pty(link);
                    pty = Some((m, s));
                    log.replugged_ns = Some(tire_daemon::monotonic_ns());
                }
                continue;
            }
            _ => {}
        }
        let Some(mut sample) = sim.next() else { break };
        pulled += 1;
        if let Fault::Stuck { from_s, for_s } = spec.fault {
            if t_s >= from_s && t_s < from_s + for_s {
                let at = u64::from(encoder.next_sample_counter());
                let r = log.stuck.get_or_insert((at, at));
                r.1 = at + 1;
                sample = last;
            } else {
                last = sample;
            }
        }
        let Some(wire) = encoder.push(sample) else {
            continue;
        };
        let due = start + Duration::from_secs_f64(pulled as f64 / rate_hz);
        if let Fault::Campaign { rate } = spec.fault {
            campaign.frame(&mut rng, rate, wire.frame(), due, &mut pty, &mut log);
            continue;
        }
        sleep_until(due);
        frame_index += 1;
        let bytes = wire.as_bytes();
        let n = wire.frame().samples().len() as u64;
        out.clear();
        let mut intact = prev_delimiter_ok;
        if let Fault::GarbageBursts {
            every_frames,
            max_len,
        } = spec.fault
            && frame_index.is_multiple_of(every_frames)
        {
            let len = 1 + (rng.next() as usize) % max_len;
            for _ in 0..len {
                out.push(rng.next() as u8);
            }
            log.garbage_bursts += 1;
            log.damaged_bytes += len as u64;
            // The frame survives only if the garbage happened to end in a delimiter.
            if out.last() != Some(&0) {
                intact = false;
            }
        }
        let mut delimiter_ok = true;
        for (i, &b) in bytes.iter().enumerate() {
            let is_delimiter = i + 1 == bytes.len();
            match spec.fault {
                Fault::Corrupt { per_byte } if rng.chance(per_byte) => {
                    let mask = (rng.next() as u8).max(1);
                    out.push(b ^ mask);
                    log.damaged_bytes += 1;
                    intact = false;
                    delimiter_ok &= !is_delimiter;
                }
                Fault::DropBytes { per_byte } if rng.chance(per_byte) => {
                    log.damaged_bytes += 1;
                    intact = false;
                    delimiter_ok &= !is_delimiter;
                }
                _ => out.push(b),
            }
        }
        let sent = write_bytes(&mut pty, &out);
        log.frames.push(FrameLog {
            first_sample: u64::from(wire.frame().header.first_sample),
            samples: n,
            fate: if intact && sent {
                Fate::Intact
            } else {
                Fate::Lost
            },
        });
        prev_delimiter_ok = delimiter_ok && sent;
    }
    campaign.flush(&mut pty, &mut log);
    streamed.store(true, Ordering::Relaxed);
    // Keep the device open until told to stop: the daemon sees silence, not a hang-up.
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(10));
    }
    drop(pty);
    let _ = std::fs::remove_file(link);
    log
}

/// State of a [`Fault::Campaign`] node between frames.
#[derive(Default)]
struct Campaign {
    /// A frame held back to be sent after its successor (reorder).
    held: Option<Frame>,
    /// Frames still to leave out of the current outage.
    outage_left: u32,
    /// Frames held back by a stall, and when the stall ends.
    stalled: Vec<(Frame, Instant)>,
    stall_until: Option<Instant>,
}

const STALE_TIMEOUT: Duration = Duration::from_millis(100);

impl Campaign {
    /// Decides the fate of one frame due at `due` and sends what is to be sent.
    fn frame(
        &mut self,
        rng: &mut Rng,
        rate: f64,
        frame: &Frame,
        due: Instant,
        pty: &mut Option<(TTYPort, TTYPort)>,
        log: &mut NodeLog,
    ) {
        let p = |i: usize| CAMPAIGN_RATES[i] * rate;
        let mut frame = *frame;
        let range = (
            u64::from(frame.header.first_sample),
            u64::from(frame.header.first_sample) + frame.samples().len() as u64,
        );
        if let Some(until) = self.stall_until {
            self.stalled.push((frame, due));
            if due >= until {
                sleep_until(due);
                self.stall_until = None;
                let now = Instant::now();
                for (f, d) in std::mem::take(&mut self.stalled) {
                    let late = now.duration_since(d) > STALE_TIMEOUT;
                    send(pty, &f, log, late);
                }
            }
            return;
        }
        sleep_until(due);
        if self.outage_left > 0 {
            self.outage_left -= 1;
            log.frames.push(lost(range));
            return;
        }
        if rng.chance(p(9)) {
            log.injected.outages += 1;
            self.outage_left = 10 + (rng.next() % 31) as u32;
            log.frames.push(lost(range));
            return;
        }
        if rng.chance(p(10)) {
            log.injected.stalls += 1;
            let ms = 150 + rng.next() % 151;
            self.stall_until = Some(due + Duration::from_millis(ms));
            self.stalled.push((frame, due));
            return;
        }
        const FLAGS: [FrameFlags; 4] = [
            FrameFlags::SENSOR_FAULT,
            FrameFlags::SOURCE_OVERRUN,
            FrameFlags::ACCEL_SATURATED,
            FrameFlags::STRAIN_CLIPPED,
        ];
        for (k, flag) in FLAGS.iter().enumerate() {
            if rng.chance(p(5 + k)) {
                frame.header.flags = frame.header.flags | *flag;
                log.injected.flagged[k] += 1;
            }
        }
        if rng.chance(p(1)) {
            log.injected.dropped += 1;
            log.frames.push(lost(range));
            return;
        }
        if rng.chance(p(2)) {
            log.injected.garbage += 1;
            // Garbage with no delimiter merges with the frame into one bad block.
            let len = 1 + (rng.next() % 40) as usize;
            let junk: Vec<u8> = (0..len).map(|_| (rng.next() as u8).max(1)).collect();
            log.damaged_bytes += len as u64;
            let _ = write_bytes(pty, &junk);
            let _ = write_frame(pty, &frame);
            log.frames.push(lost(range));
            return;
        }
        if rng.chance(p(0)) {
            log.injected.corrupted += 1;
            let mut wire = [0u8; MAX_WIRE_FRAME_LEN];
            let n = frame.encode_wire(&mut wire);
            // A byte before the delimiter, so the next frame still starts clean.
            let at = (rng.next() as usize) % (n - 1);
            wire[at] ^= (rng.next() as u8).max(1);
            if wire[at] == 0 {
                wire[at] = 0x55;
            }
            log.damaged_bytes += 1;
            let _ = write_bytes(pty, &wire[..n]);
            log.frames.push(lost(range));
            return;
        }
        if let Some(first) = self.held.take() {
            // The held frame goes after this one: the decoder reports it missing, then
            // drops it as late.
            send(pty, &frame, log, false);
            let _ = write_frame(pty, &first);
            let r = (
                u64::from(first.header.first_sample),
                u64::from(first.header.first_sample) + first.samples().len() as u64,
            );
            let at = log.frames.len() - 1;
            log.frames.insert(at, lost(r));
            return;
        }
        if rng.chance(p(4)) {
            log.injected.reordered += 1;
            self.held = Some(frame);
            return;
        }
        send(pty, &frame, log, false);
        if rng.chance(p(3)) {
            log.injected.duplicated += 1;
            let _ = write_frame(pty, &frame);
        }
    }

    /// Sends whatever is still held at the end of the stream.
    fn flush(&mut self, pty: &mut Option<(TTYPort, TTYPort)>, log: &mut NodeLog) {
        let now = Instant::now();
        for (f, d) in std::mem::take(&mut self.stalled) {
            send(pty, &f, log, now.duration_since(d) > STALE_TIMEOUT);
        }
        if let Some(f) = self.held.take() {
            send(pty, &f, log, false);
        }
    }
}

fn lost((first_sample, end): (u64, u64)) -> FrameLog {
    FrameLog {
        first_sample,
        samples: end - first_sample,
        fate: Fate::Lost,
    }
}

/// Writes `frame` intact and logs it (flagged and late ranges included).
fn send(pty: &mut Option<(TTYPort, TTYPort)>, frame: &Frame, log: &mut NodeLog, late: bool) {
    let sent = write_frame(pty, frame);
    let a = u64::from(frame.header.first_sample);
    let b = a + frame.samples().len() as u64;
    let flags = frame.header.flags.bits() & !FrameFlags::STREAM_START.bits();
    if sent && flags != 0 {
        log.flagged.push((a, b));
    }
    if sent && late {
        log.late.push((a, b));
    }
    log.frames.push(FrameLog {
        first_sample: a,
        samples: b - a,
        fate: if sent { Fate::Intact } else { Fate::Lost },
    });
}

fn write_frame(pty: &mut Option<(TTYPort, TTYPort)>, frame: &Frame) -> bool {
    let mut wire = [0u8; MAX_WIRE_FRAME_LEN];
    let n = frame.encode_wire(&mut wire);
    write_bytes(pty, &wire[..n])
}

fn write_bytes(pty: &mut Option<(TTYPort, TTYPort)>, bytes: &[u8]) -> bool {
    match pty.as_mut() {
        Some((m, _)) => m.write_all(bytes).is_ok(),
        None => false,
    }
}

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
