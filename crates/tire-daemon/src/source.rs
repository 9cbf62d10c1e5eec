//! Wheel sources, each handing bytes to the processing loop without blocking it:
//!
//! - **serial**: [`tire_io::serial::SerialDevice`] on a tty (BLE dongle, UART bridge, pty),
//!   read by the loop itself when its [`Poller`] reports the device readable; no thread;
//! - **ble** (cargo feature `ble`): nodes through BlueZ, one thread for every BLE wheel
//!   (`crate::ble`); each notification reaches the loop through a queue with its receive time
//!   and goes to the same decoder as serial bytes;
//! - **sim** (cargo feature `sim`): the built-in simulated sensor node. A thread runs
//!   [`tire_sim::Simulator`] through [`tire_io::sim::SimulatedNode`] (frame encoder, paced at
//!   8 kHz, onto a pseudo-terminal); the wheel then reads the pty *slave* as a serial device,
//!   so everything from the tty onward is the production path;
//! - **mcap**: a recording replayed by one thread per file (at recorded pace or as fast as
//!   possible). Its frames were checked when read, so they skip the framing and go straight
//!   to the wheel decoder's stream tracking (gaps, duplicates, restarts), as live frames do.
//!
//! The threaded sources wake the loop through the poller's [`Waker`] after queueing input.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tire_io::Frame;
use tire_io::record::{Pace, Replay};
use tire_io::serial::{DeviceRead, SerialConfig, SerialDevice, SourceEvent};

use crate::config::{ReplayPace, SourceConfig, WheelConfig};
use crate::gatt::{BleMessage, Notification};
use crate::payload::SourceState;
use crate::poller::{Poller, Waker};

/// Frames queued per wheel between a replay thread and the loop (about 0.9 s at 8 kHz).
const REPLAY_QUEUE_FRAMES: usize = 256;

/// Starting a source failed.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// No pseudo-terminal could be created for the simulated node.
    #[cfg(feature = "sim")]
    #[error("wheel {wheel}: cannot create a pseudo-terminal for the simulated node: {source}")]
    Pty {
        /// Wheel name.
        wheel: String,
        /// Cause.
        source: tire_io::serial::SerialError,
    },
    /// The simulator scenario is invalid.
    #[cfg(feature = "sim")]
    #[error("wheel {wheel}: simulator: {source}")]
    Sim {
        /// Wheel name.
        wheel: String,
        /// Cause.
        source: tire_sim::SimError,
    },
    /// The recording could not be opened.
    #[error("wheel {wheel}: {source}")]
    Replay {
        /// Wheel name.
        wheel: String,
        /// Cause.
        source: tire_io::record::ReplayError,
    },
    /// The BLE source could not start (no BlueZ, no such adapter).
    #[cfg(feature = "ble")]
    #[error(transparent)]
    Ble(#[from] crate::ble::BleError),
    /// A BLE address that does not parse (validation normally catches it first).
    #[error("wheel {wheel}: {address:?} is not a Bluetooth address (AA:BB:CC:DD:EE:FF)")]
    BleAddress {
        /// Wheel name.
        wheel: String,
        /// The configured text.
        address: String,
    },
    /// A BLE wheel in a build without the `ble` feature.
    #[error(
        "wheel {wheel}: source kind \"ble\" needs a tire-daemon built with the cargo feature `ble`"
    )]
    BleUnsupported {
        /// Wheel name.
        wheel: String,
    },
    /// A simulated wheel in a build without the `sim` feature.
    #[error(
        "wheel {wheel}: source kind \"sim\" needs a tire-daemon built with the cargo feature `sim`"
    )]
    SimUnsupported {
        /// Wheel name.
        wheel: String,
    },
    /// A thread could not be spawned.
    #[error("cannot spawn thread {name}: {source}")]
    Spawn {
        /// Thread name.
        name: String,
        /// Cause.
        source: std::io::Error,
    },
}

/// What a replay thread sends. Frames travel by value (no allocation per frame on either
/// side of the queue).
#[derive(Debug)]
#[allow(clippy::large_enum_variant)]
pub enum ReplayMessage {
    /// One recorded frame (checked when it was read; the wheel's decoder tracks its stream).
    Frame(Frame),
    /// The recording ended.
    Finished,
    /// The recording could not be read further.
    Failed(String),
}

/// What the loop got from a source in one poll.
#[derive(Debug)]
#[allow(clippy::large_enum_variant)]
pub enum Input<'a> {
    /// Bytes read from a serial device.
    Bytes {
        /// The bytes, in device order (the wheel's read buffer).
        bytes: &'a [u8],
        /// When the poller's wait that reported the device readable returned
        /// ([`crate::monotonic_ns`]): the bytes were in the kernel by then.
        ready_ns: u64,
        /// Read at a sweep of a held device (the idle hold): the bytes may have waited up to
        /// the hold in the kernel before `ready_ns`.
        held: bool,
    },
    /// One recorded frame, for the wheel's stream tracking (it needs no framing).
    Frame(Frame),
    /// One BLE notification with its receive time.
    Notification(Notification),
    /// A state change, with a line for the log.
    State(SourceState, String),
    /// A line for the log; the state is unchanged.
    Log(String),
}

/// Bytes read per `read(2)`: about 58 ms of one wheel at 8 kHz, far more than one wait
/// lets accumulate.
const READ_BYTES: usize = 4096;

/// A serial device the loop reads itself: the device, its read buffer and what the poller
/// last said about it.
#[derive(Debug)]
pub struct SerialInput {
    device: SerialDevice,
    buf: Box<[u8]>,
    /// Its token in the poller (the wheel's slot).
    token: u64,
    /// The poller reported it readable and a read has not yet found it empty.
    readable: bool,
    /// The poller reported a hang-up or error.
    hangup: bool,
    /// When the wait that reported it readable returned.
    ready_ns: u64,
    /// Taken out of the poller's reports by the idle hold: read only at its sweeps.
    held: bool,
    /// The pending read was set up by a sweep of the held device.
    swept: bool,
}

impl SerialInput {
    fn new(config: &SerialConfig, token: u64) -> Self {
        Self {
            device: SerialDevice::new(config),
            buf: vec![0; READ_BYTES].into_boxed_slice(),
            token,
            readable: false,
            hangup: false,
            ready_ns: 0,
            held: false,
            swept: false,
        }
    }

    /// When a closed device is due for its next open attempt (`None` while open).
    pub fn open_due(&self) -> Option<Instant> {
        self.device.open_due()
    }

    fn poll(&mut self, poller: &Poller) -> Option<Input<'_>> {
        if !self.device.is_open() {
            let event = self.device.poll_open(Instant::now())?;
            if let (SourceEvent::Connected { .. }, Some(fd)) = (&event, self.device.fd())
                && let Err(e) = poller.add(fd, self.token)
            {
                let lost = self.device.lose(e);
                return Some(event_state(&lost));
            }
            self.readable = self.device.is_open();
            self.hangup = false;
            // A new registration: watched, whatever the device was before.
            self.held = false;
            self.swept = false;
            self.ready_ns = crate::monotonic_ns();
            return Some(event_state(&event));
        }
        if !self.readable {
            return None;
        }
        let read = self.device.read(&mut self.buf);
        poller.note_read(matches!(read, DeviceRead::Data(_)));
        match read {
            DeviceRead::Data(n) => {
                // A short read emptied the kernel's buffer; a full one may have left more,
                // which the next pass reads without waiting.
                self.readable = n == self.buf.len();
                Some(Input::Bytes {
                    bytes: &self.buf[..n],
                    ready_ns: self.ready_ns,
                    held: self.swept,
                })
            }
            DeviceRead::Empty if self.hangup => {
                let lost = self.device.lose(std::io::Error::new(
                    std::io::ErrorKind::ConnectionAborted,
                    "device hung up",
                ));
                self.readable = false;
                Some(event_state(&lost))
            }
            DeviceRead::Empty => {
                self.readable = false;
                None
            }
            DeviceRead::Lost(event) => {
                self.readable = false;
                Some(event_state(&event))
            }
        }
    }
}

/// The loop's end of one wheel's source.
pub enum WheelInput {
    /// A serial device (also the simulated node's pty slave).
    Serial(SerialInput),
    /// Frames from a replay thread.
    Replay(Receiver<ReplayMessage>),
    /// Notifications and states from the BLE thread.
    Ble(Receiver<BleMessage>),
    /// The recording's thread has ended; nothing more will come.
    Done,
}

impl WheelInput {
    /// Marks a serial input readable after the poller reported `token` at `ready_ns`.
    pub fn mark_ready(&mut self, token: u64, hangup: bool, ready_ns: u64) {
        if let Self::Serial(s) = self
            && s.token == token
            && s.device.is_open()
        {
            if !s.readable {
                s.ready_ns = ready_ns;
                s.swept = false;
            }
            s.readable = true;
            s.hangup |= hangup;
        }
    }

    /// Holds (`held`) a serial wheel out of the poller's reports, or watches it again; a
    /// no-op for other sources, a closed device, or one already so. If the poller refuses,
    /// the device stays as it was (watched: nothing is delayed).
    pub fn hold(&mut self, poller: &Poller, held: bool) {
        if let Self::Serial(s) = self
            && s.held != held
            && let Some(fd) = s.device.fd()
            && poller.watch(fd, s.token, !held).is_ok()
        {
            s.held = held;
        }
    }

    /// A held serial wheel: it is read only when [`WheelInput::sweep`] says so.
    pub fn is_held(&self) -> bool {
        matches!(self, Self::Serial(s) if s.held && s.device.is_open())
    }

    /// The idle hold's sweep at `now_ns`: a held, open device is to be read (its bytes are
    /// marked as having waited in a hold).
    pub fn sweep(&mut self, now_ns: u64) {
        if let Self::Serial(s) = self
            && s.held
            && s.device.is_open()
        {
            if !s.readable {
                s.ready_ns = now_ns;
                s.swept = true;
            }
            s.readable = true;
        }
    }

    /// When a closed serial device is due for its next open attempt.
    pub fn open_due(&self) -> Option<Instant> {
        match self {
            Self::Serial(s) => s.open_due(),
            _ => None,
        }
    }

    /// The next input if one is ready; never blocks. A serial device is read (at most one
    /// `read(2)`) only after the poller reported it readable; a closed one is reopened here
    /// when its backoff has passed.
    pub fn poll(&mut self, poller: &Poller) -> Option<Input<'_>> {
        match self {
            Self::Serial(s) => s.poll(poller),
            Self::Replay(rx) => match rx.try_recv() {
                Ok(ReplayMessage::Frame(f)) => Some(Input::Frame(f)),
                Ok(ReplayMessage::Finished) => {
                    *self = Self::Done;
                    Some(Input::State(
                        SourceState::Finished,
                        "recording finished".to_owned(),
                    ))
                }
                Ok(ReplayMessage::Failed(why)) => {
                    *self = Self::Done;
                    Some(Input::State(SourceState::Failed, why))
                }
                Err(TryRecvError::Empty) => None,
                Err(TryRecvError::Disconnected) => {
                    *self = Self::Done;
                    Some(Input::State(
                        SourceState::Failed,
                        "replay thread ended".to_owned(),
                    ))
                }
            },
            Self::Ble(rx) => match rx.try_recv() {
                Ok(BleMessage::Data(n)) => Some(Input::Notification(n)),
                Ok(BleMessage::State(state, line)) => Some(Input::State(state, line)),
                Ok(BleMessage::Log(line)) => Some(Input::Log(line)),
                Err(TryRecvError::Empty) => None,
                Err(TryRecvError::Disconnected) => {
                    *self = Self::Done;
                    Some(Input::State(
                        SourceState::Failed,
                        "BLE thread ended".to_owned(),
                    ))
                }
            },
            Self::Done => None,
        }
    }
}

fn event_state(e: &SourceEvent) -> Input<'static> {
    match e {
        SourceEvent::Connected { path, reconnects } => Input::State(
            SourceState::Connecting,
            format!("{} opened (reconnects: {reconnects})", path.display()),
        ),
        SourceEvent::Disconnected { path, error } => Input::State(
            SourceState::Disconnected,
            format!("{} lost: {error}", path.display()),
        ),
        SourceEvent::OpenFailed {
            path,
            attempt,
            retry_in,
            error,
        } => Input::State(
            SourceState::Disconnected,
            format!(
                "{} cannot be opened (attempt {attempt}, retry in {retry_in:?}): {error}",
                path.display()
            ),
        ),
        SourceEvent::Stopped => Input::State(SourceState::Finished, "reader stopped".to_owned()),
    }
}

/// Threads behind the wheel inputs (simulated nodes, replays), stopped on drop.
#[derive(Default)]
pub struct SourceThreads {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    /// Pty slave paths of the simulated nodes, by wheel name (for logs and tests).
    pub pty_paths: Vec<(String, PathBuf)>,
}

impl SourceThreads {
    /// Asks every thread to stop and waits for them.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for SourceThreads {
    fn drop(&mut self) {
        self.stop();
    }
}

fn serial_config(path: &Path, baud_rate: u32) -> SerialConfig {
    let mut c = SerialConfig::new(path);
    c.baud_rate = baud_rate;
    // A wheel resumes within 1 s of its device returning (docs/reliability.md). The reopen
    // delay doubles from 50 ms; tire-io's default cap of 2 s could leave a device that was
    // away for a while unopened for up to 2 s after it came back. Capped at 250 ms, the worst
    // case is one 250 ms wait plus the open, well inside the 1 s budget, at the cost of at
    // most four failed open() calls a second on an absent device.
    c.backoff_max = RECONNECT_BACKOFF_MAX;
    c
}

/// Longest delay between two attempts to reopen a lost serial device (see `serial_config`).
const RECONNECT_BACKOFF_MAX: Duration = Duration::from_millis(250);

/// Starts every wheel's source; returns the loop's inputs in wheel order plus the helper
/// threads. Serial devices are opened by the loop's first poll; the threaded sources wake
/// the loop through `waker` after queueing input.
pub fn start(
    wheels: &[WheelConfig],
    sample_rate_hz: f32,
    waker: &Waker,
) -> Result<(Vec<WheelInput>, SourceThreads), SourceError> {
    let mut threads = SourceThreads::default();
    let mut inputs: Vec<Option<WheelInput>> = (0..wheels.len()).map(|_| None).collect();
    // Recordings: one reader thread per (file, pace), routing frames to the wheels that
    // replay it.
    let mut replays: BTreeMap<(PathBuf, bool), Vec<(usize, u8)>> = BTreeMap::new();
    // BLE wheels: one thread for all of them (they may share an adapter).
    #[cfg(feature = "ble")]
    let mut ble_wheels: Vec<(usize, crate::ble::BleWheel)> = Vec::new();

    for (i, w) in wheels.iter().enumerate() {
        match &w.source {
            SourceConfig::Serial { device, baud_rate } => {
                inputs[i] = Some(WheelInput::Serial(SerialInput::new(
                    &serial_config(device, *baud_rate),
                    i as u64,
                )));
            }
            #[cfg(feature = "sim")]
            SourceConfig::Sim {
                scenario,
                speed_kmh,
                seed,
                axle_offset_m,
                repeat,
                realtime,
                layout,
            } => {
                let plan = sim::SimPlan {
                    scenario: *scenario,
                    speed_kmh: *speed_kmh,
                    seed: *seed,
                    axle_offset_m: *axle_offset_m,
                    repeat: *repeat,
                    pacing: if *realtime {
                        tire_io::node::Pacing::RealTime
                    } else {
                        tire_io::node::Pacing::Unpaced
                    },
                    wheel: w.index as u8,
                    sample_rate_hz,
                    // Validated with the configuration.
                    layout: tire_io::Layout::from_data_id(*layout).unwrap_or_default(),
                };
                let slave_path = sim::start(&w.name, plan, &mut threads)?;
                threads.pty_paths.push((w.name.clone(), slave_path.clone()));
                inputs[i] = Some(WheelInput::Serial(SerialInput::new(
                    &serial_config(&slave_path, 921_600),
                    i as u64,
                )));
            }
            #[cfg(not(feature = "sim"))]
            SourceConfig::Sim { .. } => {
                let _ = sample_rate_hz;
                return Err(SourceError::SimUnsupported {
                    wheel: w.name.clone(),
                });
            }
            SourceConfig::Mcap {
                path,
                pace,
                recorded_wheel,
            } => {
                let recorded = recorded_wheel.unwrap_or(w.index) as u8;
                replays
                    .entry((path.clone(), *pace == ReplayPace::Recorded))
                    .or_default()
                    .push((i, recorded));
            }
            SourceConfig::Ble {
                address,
                node_id,
                adapter,
            } => {
                #[cfg(feature = "ble")]
                {
                    let target = match (address, node_id) {
                        (Some(a), _) => crate::ble::Target::Address(a.parse().map_err(|_| {
                            SourceError::BleAddress {
                                wheel: w.name.clone(),
                                address: a.clone(),
                            }
                        })?),
                        (None, Some(id)) => crate::ble::Target::NodeId(*id),
                        // Validation requires one of the two.
                        (None, None) => crate::ble::Target::NodeId(0),
                    };
                    ble_wheels.push((
                        i,
                        crate::ble::BleWheel {
                            name: w.name.clone(),
                            index: w.index,
                            target,
                            adapter: adapter.clone(),
                        },
                    ));
                }
                #[cfg(not(feature = "ble"))]
                {
                    let _ = (address, node_id, adapter);
                    return Err(SourceError::BleUnsupported {
                        wheel: w.name.clone(),
                    });
                }
            }
        }
    }

    #[cfg(feature = "ble")]
    if !ble_wheels.is_empty() {
        let (slots, list): (Vec<usize>, Vec<_>) = ble_wheels.into_iter().unzip();
        let (rxs, handle) = crate::ble::start(list, waker.clone(), Arc::clone(&threads.stop))?;
        for (i, rx) in slots.into_iter().zip(rxs) {
            inputs[i] = Some(WheelInput::Ble(rx));
        }
        threads.threads.push(handle);
    }

    for ((path, recorded_pace), targets) in replays {
        let replay = Replay::open(&path).map_err(|source| SourceError::Replay {
            wheel: wheels[targets[0].0].name.clone(),
            source,
        })?;
        let replay = replay.pace(if recorded_pace {
            Pace::Recorded { speed: 1.0 }
        } else {
            Pace::AsFastAsPossible
        });
        let mut senders: Vec<(u8, SyncSender<ReplayMessage>)> = Vec::new();
        for &(i, recorded) in &targets {
            let (tx, rx) = mpsc::sync_channel(REPLAY_QUEUE_FRAMES);
            senders.push((recorded, tx));
            inputs[i] = Some(WheelInput::Replay(rx));
        }
        let stop = Arc::clone(&threads.stop);
        let name = format!("replay {}", path.display());
        let wake = waker.clone();
        let t = std::thread::Builder::new()
            .name(name.clone())
            .spawn(move || run_replay(replay, &senders, &stop, recorded_pace, &wake))
            .map_err(|source| SourceError::Spawn { name, source })?;
        threads.threads.push(t);
    }

    let inputs = inputs
        .into_iter()
        .map(|i| i.unwrap_or(WheelInput::Done))
        .collect();
    Ok((inputs, threads))
}

fn run_replay<R: std::io::Read>(
    replay: Replay<R>,
    senders: &[(u8, SyncSender<ReplayMessage>)],
    stop: &AtomicBool,
    recorded_pace: bool,
    wake: &Waker,
) {
    let send = |tx: &SyncSender<ReplayMessage>, mut msg: ReplayMessage| {
        // At recorded pace a full queue means the loop is behind: drop (the decoder counts the
        // gap) rather than slow the replay clock. As fast as possible, wait for room.
        loop {
            match tx.try_send(msg) {
                Ok(()) => {
                    wake.wake();
                    return true;
                }
                Err(mpsc::TrySendError::Disconnected(_)) => return false,
                Err(mpsc::TrySendError::Full(m)) => {
                    if recorded_pace || stop.load(Ordering::Relaxed) {
                        return !stop.load(Ordering::Relaxed);
                    }
                    msg = m;
                    std::thread::sleep(Duration::from_micros(200));
                }
            }
        }
    };
    for item in replay.frames() {
        if stop.load(Ordering::Relaxed) {
            return;
        }
        match item {
            Ok((_, frame)) => {
                let wheel = frame.header.wheel.0;
                if let Some((_, tx)) = senders.iter().find(|(w, _)| *w == wheel) {
                    send(tx, ReplayMessage::Frame(frame));
                }
            }
            // One unparsable frame message is a lost frame, as a CRC error is on a serial
            // link: skipped, and the wheel's decoder counts the gap it leaves.
            Err(e) if !e.is_fatal() => {}
            // A damaged file ends every wheel it feeds (the error names the file and the byte);
            // wheels on other sources go on.
            Err(e) => {
                for (_, tx) in senders {
                    let _ = tx.send(ReplayMessage::Failed(e.to_string()));
                }
                wake.wake();
                return;
            }
        }
    }
    for (_, tx) in senders {
        let _ = tx.send(ReplayMessage::Finished);
    }
    wake.wake();
}

#[cfg(feature = "sim")]
pub use sim::simulated_scenario;

#[cfg(feature = "sim")]
mod sim {
    //! The built-in simulated sensor node: tire-sim → frame encoder → pty master.

    use std::path::PathBuf;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::Duration;

    use tire_io::node::Pacing;
    use tire_io::sim::SimulatedNode;
    use tire_io::{EncoderConfig, Layout, WheelPosition};
    use tire_sim::Scenario;

    use super::{SourceError, SourceThreads};
    use crate::config::SimScenario;

    /// Starts the simulated node `plan` of wheel `wheel` on a new pty; returns the slave's
    /// path, which the wheel then reads as a serial device.
    pub(super) fn start(
        wheel: &str,
        plan: SimPlan,
        threads: &mut SourceThreads,
    ) -> Result<PathBuf, SourceError> {
        // A write that cannot complete within a second means nobody reads the slave; the node
        // drops that frame (as a radio would) and goes on.
        let node =
            SimulatedNode::create(Duration::from_secs(1)).map_err(|source| SourceError::Pty {
                wheel: wheel.to_owned(),
                source,
            })?;
        let slave_path = node.path().to_path_buf();
        // Check the scenario now, so a bad one stops start-up instead of a thread.
        plan.scenario_for(0).map_err(|source| SourceError::Sim {
            wheel: wheel.to_owned(),
            source,
        })?;
        let stop = Arc::clone(&threads.stop);
        let name = format!("sim node {wheel}");
        let t = std::thread::Builder::new()
            .name(name.clone())
            .spawn(move || plan.run(node, &stop))
            .map_err(|source| SourceError::Spawn { name, source })?;
        threads.threads.push(t);
        Ok(slave_path)
    }

    /// What the simulated node of one wheel plays.
    #[derive(Debug, Clone, Copy)]
    pub(super) struct SimPlan {
        pub(super) scenario: SimScenario,
        pub(super) speed_kmh: f32,
        pub(super) seed: u64,
        pub(super) axle_offset_m: f32,
        pub(super) repeat: bool,
        pub(super) pacing: Pacing,
        pub(super) wheel: u8,
        pub(super) sample_rate_hz: f32,
        pub(super) layout: Layout,
    }

    impl SimPlan {
        fn scenario_for(&self, run: u64) -> Result<Scenario, tire_sim::SimError> {
            simulated_scenario(
                self.scenario,
                self.speed_kmh,
                self.seed,
                self.axle_offset_m,
                self.sample_rate_hz,
                run,
            )
        }

        /// Thread body: one run after another into the node's pty; a new run starts new
        /// encoders (the receiver sees a node restart).
        fn run(self, mut node: SimulatedNode, stop: &AtomicBool) {
            let mut run = 0u64;
            loop {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                let Ok(scenario) = self.scenario_for(run) else {
                    break;
                };
                let Ok(sim) = tire_sim::Simulator::new(&scenario) else {
                    break;
                };
                let config = EncoderConfig {
                    node_id: 0x5100 + u16::from(self.wheel),
                    wheel: WheelPosition(self.wheel),
                    sample_rate_hz: self.sample_rate_hz as u16,
                    ..EncoderConfig::full_frames(self.layout)
                };
                if node.run(self.pacing, [(config, sim)], Some(stop)).is_err() {
                    break;
                }
                run += 1;
                if !self.repeat {
                    break;
                }
            }
            // Keep the pty open until stopped, so the reader sees silence (stale), not a
            // hang-up, when a finite run ends.
            while !stop.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(20));
            }
            drop(node);
        }
    }

    /// The scenario the built-in simulated node plays for run `run` (0, 1, ... when repeating):
    /// public so that tests can rebuild the ground truth of what the daemon was fed.
    ///
    /// The seed advances per run so laps differ. A wheel `axle_offset_m` behind the front axle
    /// replays the front wheel's run that much later ([`Scenario::behind_front_axle`]).
    pub fn simulated_scenario(
        scenario: SimScenario,
        speed_kmh: f32,
        seed: u64,
        axle_offset_m: f32,
        sample_rate_hz: f32,
        run: u64,
    ) -> Result<Scenario, tire_sim::SimError> {
        let seed = seed.wrapping_add(run.wrapping_mul(1_000_003));
        let v = f64::from(speed_kmh);
        let mut s = match scenario {
            SimScenario::PaperBraking => Scenario::paper_braking(v, seed),
            SimScenario::PaperConstant => Scenario::paper_constant(v, seed),
        };
        s.sample_rate_hz = f64::from(sample_rate_hz);
        let s = s.behind_front_axle(f64::from(axle_offset_m));
        tire_sim::Simulator::new(&s)?;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serial_reopen_back_off_is_capped_so_a_returning_device_resumes_within_1_s() {
        let c = serial_config(Path::new("/dev/null"), 921_600);
        assert_eq!(c.backoff_max, Duration::from_millis(250));
        assert!(c.backoff_initial <= c.backoff_max);
    }
}
