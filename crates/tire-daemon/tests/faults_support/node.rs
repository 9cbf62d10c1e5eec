//! The faulty sensor node: a simulator streaming real-time frames into a pty, damaging its
//! own byte stream as its [`Fault`] says and logging the fate of every frame.

use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::{CAMPAIGN_RATES, Fate, Fault, FrameLog, NodeLog, NodeSpec};
use serialport::{SerialPort, TTYPort};
use tire_io::sim::raw_sample;
use tire_io::{
    Encoder, EncoderConfig, Frame, FrameFlags, Layout, MAX_WIRE_FRAME_LEN, RawSample, WheelPosition,
};
use tire_sim::{Road, Scenario, Simulator, SurfaceKind};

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

/// Until `go` (or `stop`), one delimiter every 10 ms: empty blocks the decoder ignores, but
/// the status shows bytes once the daemon has opened the device.
fn handshake(pty: &mut Option<(TTYPort, TTYPort)>, go: &AtomicBool, stop: &AtomicBool) {
    while !go.load(Ordering::Relaxed) && !stop.load(Ordering::Relaxed) {
        if let Some((m, _)) = pty.as_mut() {
            let _ = m.write_all(&[0]);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The log entry of a frame sent whole (`intact`) or not.
fn frame_log(frame: &Frame, intact: bool) -> FrameLog {
    FrameLog {
        first_sample: u64::from(frame.header.first_sample),
        samples: frame.samples().len() as u64,
        fate: if intact { Fate::Intact } else { Fate::Lost },
    }
}

/// What [`damage`] did to a frame's bytes.
struct Damage {
    /// No byte of the frame was touched and any garbage before it ended in a delimiter.
    clean: bool,
    /// The frame's closing delimiter went out untouched.
    delimiter_ok: bool,
}

/// Writes the bytes of frame number `frame_index` into `out` as `fault` damages them: a
/// garbage burst before it, corrupted or dropped bytes in it. Every damaged byte is logged.
fn damage(
    fault: Fault,
    frame_index: u64,
    bytes: &[u8],
    rng: &mut Rng,
    log: &mut NodeLog,
    out: &mut Vec<u8>,
) -> Damage {
    out.clear();
    let mut clean = true;
    if let Fault::GarbageBursts {
        every_frames,
        max_len,
    } = fault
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
            clean = false;
        }
    }
    let mut delimiter_ok = true;
    for (i, &b) in bytes.iter().enumerate() {
        let is_delimiter = i + 1 == bytes.len();
        match fault {
            Fault::Corrupt { per_byte } if rng.chance(per_byte) => {
                let mask = (rng.next() as u8).max(1);
                out.push(b ^ mask);
                log.damaged_bytes += 1;
                clean = false;
                delimiter_ok &= !is_delimiter;
            }
            Fault::DropBytes { per_byte } if rng.chance(per_byte) => {
                log.damaged_bytes += 1;
                clean = false;
                delimiter_ok &= !is_delimiter;
            }
            _ => out.push(b),
        }
    }
    Damage {
        clean,
        delimiter_ok,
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

    handshake(&mut pty, go, stop);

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
                    log.frames
                        .push(frame_log(f.frame(), sent && prev_delimiter_ok));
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
        let damage = damage(
            spec.fault,
            frame_index,
            wire.as_bytes(),
            &mut rng,
            &mut log,
            &mut out,
        );
        let sent = write_bytes(&mut pty, &out);
        log.frames.push(frame_log(
            wire.frame(),
            prev_delimiter_ok && damage.clean && sent,
        ));
        prev_delimiter_ok = damage.delimiter_ok && sent;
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
    log.frames.push(frame_log(frame, sent));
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
