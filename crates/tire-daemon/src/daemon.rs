//! The service: start-up (model, chain, iceoryx2, recorder, sources), the processing loop,
//! and shutdown.
//!
//! Threads: the processing loop (the calling thread), which also reads every serial device;
//! one per simulated node and per replayed file, one for all BLE wheels; one for the MCAP
//! recorder, one for logging and (with `print`) one iceoryx2 subscriber that prints the
//! estimates. The loop takes what every source has without blocking, pushes the bytes
//! through [`WheelProcessor`], publishes, and then sleeps in its [`Poller`] (epoll) until a
//! serial device is readable, a source thread wakes it, or the next status, watchdog, stale
//! check or reopen attempt is due (at most [`IDLE_WAKE`] later). There is no batching timer:
//! a byte waits in the kernel only as long as the loop takes to wake, or to finish the pass
//! it is in, and the latency the daemon reports starts when the wait that saw it returned
//! (see [`crate::latency`]).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, SyncSender};
use std::thread::JoinHandle;
use std::time::Duration;

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::prelude::*;
use tire_dsp::ChainConfig;
use tire_io::WheelPosition;
use tire_io::record::{RecordError, RecorderBuilder, RecorderStats};
use tire_nn::Network;

use crate::config::{Config, ConfigFileError, Origin, SourceConfig};
use crate::latency::LatencyStats;
use crate::notify;
use crate::payload::{DaemonStatus, MAX_WHEELS, SourceState};
use crate::poller::{Poller, Readiness};
use crate::print;
use crate::publish::{DaemonPublisher, PublishError};
use crate::recorder::{RecordMessage, spawn_recorder};
use crate::source::{self, Input, SourceError, SourceThreads, WheelInput};
use crate::sys;
use crate::wheel::{Rejection, WheelEvent, WheelProcessor};

/// Longest the loop sleeps without input: bounds how late a stale wheel, a status period,
/// the watchdog or a termination signal is noticed when no data wake it.
pub const IDLE_WAKE: Duration = Duration::from_millis(5);
/// Inputs taken from one wheel per loop pass, so a flooding wheel cannot starve the others.
const MAX_INPUTS_PER_WHEEL: usize = 8;

/// Everything that can stop the daemon. [`DaemonError::exit_code`] maps them to exit codes.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// Bad configuration (exit code 2).
    #[error(transparent)]
    Config(#[from] ConfigFileError),
    /// Bad model file (exit code 2).
    #[error("model: {0}")]
    Model(#[from] tire_nn::ModelError),
    /// Bad calibration file (exit code 2).
    #[error("wheel[{wheel}].calibration: {source}")]
    Calibration {
        /// Index of the `[[wheel]]` entry.
        wheel: usize,
        /// What is wrong with the file (names file and field).
        source: tire_nn::CalibrationFileError,
    },
    /// A calibration was given for a model that reads absolute features (exit code 2).
    #[error("wheel[{wheel}].calibration {}: {source}", path.display())]
    CalibrationUnused {
        /// Index of the `[[wheel]]` entry.
        wheel: usize,
        /// The calibration file.
        path: PathBuf,
        /// Why it cannot be applied.
        source: tire_nn::NoReference,
    },
    /// The recording file could not be created (exit code 2: it is a configured path).
    #[error("record.path {path}: {source}")]
    Record {
        /// The configured path.
        path: PathBuf,
        /// Cause.
        source: RecordError,
    },
    /// The iceoryx2 node could not be created.
    #[error("cannot create the iceoryx2 node: {0}")]
    Node(NodeCreationFailure),
    /// An iceoryx2 service or port could not be created.
    #[error(transparent)]
    Publish(#[from] PublishError),
    /// A source could not be started.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// A thread could not be spawned.
    #[error("cannot spawn thread {name}: {source}")]
    Spawn {
        /// Thread name.
        name: &'static str,
        /// Cause.
        source: std::io::Error,
    },
}

impl DaemonError {
    /// 2 for everything a user fixes in a file (config, model, record path) or on the box
    /// (no BlueZ, no such Bluetooth adapter, a BLE or simulated wheel in a build without that
    /// feature), 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            Self::Config(_)
            | Self::Model(_)
            | Self::Calibration { .. }
            | Self::CalibrationUnused { .. }
            | Self::Record { .. } => 2,
            #[cfg(feature = "ble")]
            Self::Source(SourceError::Ble(_)) => 2,
            Self::Source(
                SourceError::BleUnsupported { .. }
                | SourceError::BleAddress { .. }
                | SourceError::SimUnsupported { .. },
            ) => 2,
            _ => 1,
        }
    }
}

/// Run-time options that are not part of the configuration file.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Stop by itself after this long.
    pub duration: Option<Duration>,
    /// Print one line per estimate (and stale/recovered lines) on stdout.
    pub print: bool,
    /// Colour the printout (ANSI); `None` = when stdout is a terminal.
    pub colour: Option<bool>,
    /// Write the latency histograms ([`crate::latency`]) as JSON to this file at shutdown.
    pub latency_report: Option<PathBuf>,
}

/// Counters of a finished run.
#[derive(Debug, Clone, Default)]
pub struct RunSummary {
    /// Why the loop ended.
    pub stop_reason: &'static str,
    /// Estimates published, per wheel slot.
    pub estimates: [u64; MAX_WHEELS],
    /// Frames decoded, per wheel slot.
    pub frames: [u64; MAX_WHEELS],
    /// Publish failures (loan or send).
    pub send_failures: u64,
    /// Records dropped because the recorder queue was full.
    pub records_dropped: u64,
    /// What the recorder wrote, when recording.
    pub recorder: Option<RecorderStats>,
    /// The daemon's own latency per published estimate.
    pub latency: LatencyStats,
}

/// A validated configuration with its model loaded: what `--check-config` checks.
pub struct Prepared {
    /// The configuration.
    pub config: Config,
    /// The network of each `[[wheel]]` entry, in order: the model's with that wheel's
    /// calibration, or its default calibration when the wheel has none.
    pub networks: Vec<Network>,
    /// Chain parameters for every wheel.
    pub chain: ChainConfig,
}

/// Loads the model and checks that the chain accepts the configuration.
pub fn prepare(config: Config, origin: &Origin) -> Result<Prepared, DaemonError> {
    config.validate(origin)?;
    let model = config.model.load()?;
    let chain = ChainConfig::from(config.chain);
    // The chain has the last word on its parameters (e.g. window vs sample rate).
    if let Err(e) = tire_nn::Estimator::new(model.network, &chain) {
        return Err(ConfigFileError::Invalid {
            origin: origin.clone(),
            field: "chain".to_owned(),
            reason: e.to_string(),
        }
        .into());
    }
    let mut networks = Vec::with_capacity(config.wheels.len());
    for (i, w) in config.wheels.iter().enumerate() {
        let calibration = match &w.calibration {
            Some(path) => Some(
                tire_nn::CalibrationRecord::load(path)
                    .map_err(|source| DaemonError::Calibration { wheel: i, source })?
                    .calibration,
            ),
            None => None,
        };
        let network = model.network_for(calibration.as_ref()).map_err(|source| {
            DaemonError::CalibrationUnused {
                wheel: i,
                path: w.calibration.clone().unwrap_or_default(),
                source,
            }
        })?;
        networks.push(network);
    }
    Ok(Prepared {
        config,
        networks,
        chain,
    })
}

/// Log lines go through a queue to their own thread, so the loop never writes to a
/// terminal or journal itself.
fn spawn_logger() -> Result<(SyncSender<String>, JoinHandle<()>), DaemonError> {
    let (tx, rx) = mpsc::sync_channel::<String>(256);
    let handle = std::thread::Builder::new()
        .name("log".to_owned())
        .spawn(move || {
            for line in rx {
                eprintln!("tire-daemon: {line}");
            }
        })
        .map_err(|source| DaemonError::Spawn {
            name: "log",
            source,
        })?;
    Ok((tx, handle))
}

fn apply_realtime(priority: i32, log: &SyncSender<String>) {
    match sys::set_fifo_priority(priority) {
        Ok(()) => {
            let _ = log.try_send(format!(
                "realtime: processing thread runs SCHED_FIFO priority {priority}"
            ));
        }
        Err(e) => {
            let _ = log.try_send(format!(
                "realtime: SCHED_FIFO priority {priority} not permitted ({e}); continuing with \
                 normal scheduling. Grant CAP_SYS_NICE or raise RLIMIT_RTPRIO (systemd: \
                 CPUSchedulingPolicy=fifo / LimitRTPRIO=)"
            ));
        }
    }
    match sys::lock_all_memory() {
        Ok(()) => {
            let _ = log.try_send("realtime: memory locked (mlockall)".to_owned());
        }
        Err(e) => {
            let _ = log.try_send(format!(
                "realtime: mlockall not permitted ({e}); pages may be swapped out. Grant \
                 CAP_IPC_LOCK or raise RLIMIT_MEMLOCK (systemd: LimitMEMLOCK=infinity)"
            ));
        }
    }
}

/// Runs the daemon until SIGINT/SIGTERM, `options.duration`, or the end of every finite
/// source. Start-up errors are returned before anything is published.
pub fn run(prepared: Prepared, options: &RunOptions) -> Result<RunSummary, DaemonError> {
    let mut daemon = Daemon::start(prepared, options)?;
    let stop_reason = daemon.serve();
    Ok(daemon.shut_down(stop_reason))
}

/// Where the loop's results go: the iceoryx2 publisher, the recorder's queue, the log queue
/// and the run's counters. Apart from the wheels so one wheel's events can be handled while
/// the loop holds that wheel.
struct Sinks {
    publisher: DaemonPublisher,
    record_tx: Option<SyncSender<RecordMessage>>,
    log: SyncSender<String>,
    summary: RunSummary,
    /// A wheel's rejected frames are logged once (the count is in the status): a
    /// mis-configured node would otherwise flood the log at its frame rate.
    rejection_logged: [bool; MAX_WHEELS],
    chain_rate_hz: f32,
}

impl Sinks {
    /// Hands one wheel event on. `receive_ns` is the host receive time of the bytes (`None`
    /// for replayed frames, which have none), `taken_ns` when the loop took them.
    fn on_event(
        &mut self,
        wheel: usize,
        event: WheelEvent<'_>,
        received_ns: u64,
        receive_ns: Option<u64>,
        taken_ns: u64,
    ) {
        match event {
            WheelEvent::Frame(frame) => self.record(RecordMessage::Frame {
                log_time_ns: received_ns,
                frame: *frame,
            }),
            WheelEvent::Estimate {
                published,
                chain,
                node_id,
            } => {
                if self.publisher.publish_estimate(published).is_err() {
                    self.summary.send_failures += 1;
                } else if let Some(receive_ns) = receive_ns {
                    self.summary
                        .latency
                        .record(receive_ns, taken_ns, sys::monotonic_ns());
                }
                self.summary.estimates[published.wheel as usize % MAX_WHEELS] += 1;
                self.record(RecordMessage::Estimate {
                    log_time_ns: received_ns,
                    node_id,
                    chain: *chain,
                    published: *published,
                });
            }
            WheelEvent::Rejected { node_id, reason } => {
                let logged = &mut self.rejection_logged[wheel % MAX_WHEELS];
                if !*logged {
                    *logged = true;
                    let _ = self.log.try_send(format!(
                        "wheel {wheel}: frames of node {node_id} rejected ({}); counted in the \
                         status as rejected_frames",
                        rejection_text(reason, self.chain_rate_hz)
                    ));
                }
            }
            WheelEvent::Restart | WheelEvent::ForeignStream { .. } => {}
        }
    }

    /// Queues a record without waiting; a full queue drops it (counted).
    fn record(&mut self, message: RecordMessage) {
        if let Some(tx) = &self.record_tx
            && tx.try_send(message).is_err()
        {
            self.summary.records_dropped += 1;
        }
    }
}

/// The loop's timed duties, as `CLOCK_MONOTONIC` deadlines (ns).
struct Schedule {
    start_ns: u64,
    deadline_ns: Option<u64>,
    status_period_ns: u64,
    next_status_ns: u64,
    /// Half the systemd watchdog period, when systemd asks for keep-alives.
    watchdog_ns: Option<u64>,
    next_watchdog_ns: u64,
    /// Termination requests are read from iceoryx2 at least this often.
    next_signal_check_ns: u64,
}

impl Schedule {
    /// How long the loop may sleep at `now_ns`: until the next timed duty, at most
    /// [`IDLE_WAKE`], and never past a serial device's next reopen attempt (`reopen`).
    fn sleep_for(&self, now_ns: u64, reopen: Option<std::time::Instant>) -> Duration {
        let mut due_ns = now_ns.saturating_add(IDLE_WAKE.as_nanos() as u64);
        due_ns = due_ns.min(self.next_status_ns.max(now_ns));
        if self.watchdog_ns.is_some() {
            due_ns = due_ns.min(self.next_watchdog_ns.max(now_ns));
        }
        if let Some(d) = self.deadline_ns {
            due_ns = due_ns.min(d.max(now_ns));
        }
        let sleep = Duration::from_nanos(due_ns - now_ns);
        match reopen {
            Some(t) => sleep.min(t.saturating_duration_since(std::time::Instant::now())),
            None => sleep,
        }
    }
}

/// A started daemon: its wheels, their sources, the poller the loop sleeps in, the iceoryx2
/// node and the helper threads. [`Daemon::start`] → [`Daemon::serve`] → [`Daemon::shut_down`].
struct Daemon {
    config: Config,
    latency_report: Option<PathBuf>,
    wheels: Vec<WheelProcessor>,
    inputs: Vec<WheelInput>,
    source_threads: SourceThreads,
    poller: Poller,
    node: Node<ipc::Service>,
    sinks: Sinks,
    recorder: Option<JoinHandle<Option<RecorderStats>>>,
    log_thread: JoinHandle<()>,
    printer: Option<JoinHandle<()>>,
    printer_stop: Arc<AtomicBool>,
    notifier: Option<notify::Notifier>,
    instant_clock: sys::InstantClock,
    schedule: Schedule,
    status_sequence: u64,
    was_stale: [bool; MAX_WHEELS],
}

impl Daemon {
    /// Start-up, in order: wheels, recorder, iceoryx2, log and printer threads, sources,
    /// real-time scheduling, systemd readiness. Anything that fails stops it here, before
    /// the first publish.
    fn start(prepared: Prepared, options: &RunOptions) -> Result<Self, DaemonError> {
        let Prepared {
            config,
            networks,
            chain,
        } = prepared;
        let wheels = Self::wheels(&config, networks, &chain)?;
        let recorder = match &config.record.path {
            Some(path) => {
                let r = RecorderBuilder::new()
                    .profile("tire-daemon")
                    .create(path)
                    .map_err(|source| DaemonError::Record {
                        path: path.clone(),
                        source,
                    })?;
                Some(spawn_recorder(r)?)
            }
            None => None,
        };
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(DaemonError::Node)?;
        let publisher = DaemonPublisher::new(
            &node,
            &config.publish.service,
            &config.publish.status_service,
        )?;
        let (log, log_thread) = spawn_logger()?;
        let printer_stop = Arc::new(AtomicBool::new(false));
        let printer = if options.print {
            Some(Self::spawn_printer(&config, options, &printer_stop)?)
        } else {
            None
        };

        let poller = Poller::new().map_err(|source| DaemonError::Spawn {
            name: "epoll set",
            source,
        })?;
        let (inputs, source_threads) =
            source::start(&config.wheels, chain.sample_rate_hz, &poller.waker())?;
        for (name, path) in &source_threads.pty_paths {
            let _ = log.try_send(format!(
                "wheel {name}: simulated sensor node on pty {}",
                path.display()
            ));
        }
        if config.realtime.enabled {
            apply_realtime(config.realtime.priority, &log);
        }
        let notifier = match notify::Notifier::from_env() {
            Ok(n) => n,
            Err(e) => {
                let _ = log.try_send(format!("sd_notify disabled: {e}"));
                None
            }
        };
        if let Some(n) = &notifier {
            let _ = n.ready(&format!(
                "publishing {} for {} wheel(s)",
                config.publish.service,
                config.wheels.len()
            ));
        }
        let _ = log.try_send(format!(
            "publishing {:?} (status {:?}) for {} wheel(s)",
            config.publish.service,
            config.publish.status_service,
            config.wheels.len()
        ));

        let start_ns = sys::monotonic_ns();
        let schedule = Schedule {
            start_ns,
            deadline_ns: options
                .duration
                .map(|d| start_ns.saturating_add(d.as_nanos() as u64)),
            status_period_ns: config.publish.status_period_ms * 1_000_000,
            next_status_ns: start_ns,
            watchdog_ns: notifier
                .as_ref()
                .and_then(|n| n.watchdog_period())
                .map(|p| p.as_nanos() as u64 / 2),
            next_watchdog_ns: start_ns,
            next_signal_check_ns: start_ns,
        };
        let (record_tx, recorder) = match recorder {
            Some((tx, handle)) => (Some(tx), Some(handle)),
            None => (None, None),
        };
        Ok(Self {
            latency_report: options.latency_report.clone(),
            wheels,
            inputs,
            source_threads,
            poller,
            node,
            sinks: Sinks {
                publisher,
                record_tx,
                log,
                summary: RunSummary::default(),
                rejection_logged: [false; MAX_WHEELS],
                chain_rate_hz: chain.sample_rate_hz,
            },
            recorder,
            log_thread,
            printer,
            printer_stop,
            notifier,
            instant_clock: sys::InstantClock::new(),
            schedule,
            status_sequence: 0,
            was_stale: [true; MAX_WHEELS],
            config,
        })
    }

    /// One processor per `[[wheel]]` entry.
    fn wheels(
        config: &Config,
        networks: Vec<Network>,
        chain: &ChainConfig,
    ) -> Result<Vec<WheelProcessor>, DaemonError> {
        let stale_after_ns = config.publish.stale_after_ms * 1_000_000;
        let mut wheels = Vec::with_capacity(config.wheels.len());
        for (w, network) in config.wheels.iter().zip(networks) {
            let mut p =
                WheelProcessor::new(w.index, network, chain, stale_after_ns).map_err(|e| {
                    ConfigFileError::Invalid {
                        origin: Origin::CommandLine,
                        field: "chain".to_owned(),
                        reason: e.to_string(),
                    }
                })?;
            // A replay of another recorded wheel carries that wheel's position in its headers.
            if let SourceConfig::Mcap {
                recorded_wheel: Some(r),
                ..
            } = &w.source
            {
                p.set_expected_position(u8::try_from(*r).ok().map(WheelPosition));
            }
            wheels.push(p);
        }
        Ok(wheels)
    }

    fn spawn_printer(
        config: &Config,
        options: &RunOptions,
        stop: &Arc<AtomicBool>,
    ) -> Result<JoinHandle<()>, DaemonError> {
        let mut names: [String; MAX_WHEELS] = Default::default();
        for w in &config.wheels {
            names[w.index as usize % MAX_WHEELS] = w.name.clone();
        }
        print::spawn(
            config.publish.service.clone(),
            config.publish.status_service.clone(),
            names,
            options
                .colour
                .unwrap_or_else(|| std::io::IsTerminal::is_terminal(&std::io::stdout())),
            Arc::clone(stop),
        )
    }

    /// The processing loop; returns why it ended. Each pass: take what the sources have,
    /// publish status when due, keep systemd's watchdog fed, then sleep in the poller until
    /// a device is readable, a source thread wakes it, or the next duty is due.
    fn serve(&mut self) -> &'static str {
        loop {
            let now_ns = sys::monotonic_ns();
            if self.schedule.deadline_ns.is_some_and(|d| now_ns >= d) {
                return "duration elapsed";
            }
            let more = self.take_inputs();
            let now_ns = sys::monotonic_ns();
            self.publish_status_if_due(now_ns);
            self.feed_watchdog(now_ns);
            if self.inputs.iter().all(|i| matches!(i, WheelInput::Done)) {
                return "all sources finished";
            }
            // A wheel that hit its per-pass limit has more: only look for new readiness.
            let sleep = if more {
                Duration::ZERO
            } else {
                let reopen = self.inputs.iter().filter_map(WheelInput::open_due).min();
                self.schedule.sleep_for(now_ns, reopen)
            };
            let inputs = &mut self.inputs;
            let uninterrupted = self.poller.wait(sleep, |readiness, woke_ns| {
                if let Readiness::Device { token, hangup } = readiness
                    && let Some(input) = inputs.get_mut(token as usize)
                {
                    input.mark_ready(token, hangup, woke_ns);
                }
            });
            // iceoryx2 records SIGINT/SIGTERM; a signal also cuts the wait short. Reading the
            // flag costs a system call, so it is read on a signal and every IDLE_WAKE.
            let now_ns = sys::monotonic_ns();
            if !uninterrupted || now_ns >= self.schedule.next_signal_check_ns {
                self.schedule.next_signal_check_ns = now_ns + IDLE_WAKE.as_nanos() as u64;
                if self.node.wait(Duration::ZERO).is_err() {
                    return "signal";
                }
            }
        }
    }

    /// Takes up to [`MAX_INPUTS_PER_WHEEL`] inputs from every wheel's source and pushes them
    /// through the wheel; returns whether a wheel may have more.
    fn take_inputs(&mut self) -> bool {
        let Self {
            config,
            wheels,
            inputs,
            poller,
            sinks,
            instant_clock,
            ..
        } = self;
        let mut more = false;
        for (wheel, input) in wheels.iter_mut().zip(inputs.iter_mut()) {
            let mut taken = 0;
            while taken < MAX_INPUTS_PER_WHEEL {
                let Some(item) = input.poll(poller) else {
                    break;
                };
                taken += 1;
                let taken_ns = sys::monotonic_ns();
                // The host time of the bytes: when the poller reported the device readable
                // (serial) or the BLE thread received the notification; replayed frames have
                // none and take the loop's time. Estimates, staleness and lateness run on it.
                let receive_ns = match &item {
                    Input::Bytes { ready_ns, .. } => Some(*ready_ns),
                    Input::Notification(n) => Some(instant_clock.ns(n.received_at())),
                    Input::Frame(_) | Input::State(..) | Input::Log(_) => None,
                };
                let received_ns = receive_ns.unwrap_or(taken_ns);
                let index = wheel.index() as usize;
                let bytes: &[u8] = match &item {
                    Input::Bytes { bytes, .. } => bytes,
                    Input::Notification(n) => n.bytes(),
                    Input::Frame(_) | Input::State(..) | Input::Log(_) => &[],
                };
                let recorded = match &item {
                    Input::Frame(frame) => Some(frame),
                    _ => None,
                };
                if !bytes.is_empty() || recorded.is_some() {
                    // A panic inside one wheel's chain (a bug: the chain is written not to
                    // panic on any input) must not stop the other wheels: it is caught, that
                    // wheel's chain starts afresh, and the next estimate carries GAP.
                    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        let mut on_event = |event: WheelEvent<'_>| {
                            sinks.on_event(index, event, received_ns, receive_ns, taken_ns)
                        };
                        match recorded {
                            Some(frame) => {
                                wheel.process_recorded_frame(frame, received_ns, &mut on_event)
                            }
                            None => wheel.process_bytes(bytes, received_ns, &mut on_event),
                        }
                    }));
                    if result.is_err() {
                        wheel.reset_after_fault();
                        let _ = sinks.log.try_send(format!(
                            "wheel {}: the chain panicked on its input and was reset (fault {})",
                            wheel.index(),
                            wheel.counters().faults
                        ));
                    }
                }
                let line = match item {
                    Input::Bytes { .. } | Input::Frame(_) | Input::Notification(_) => continue,
                    Input::State(state, line) => {
                        wheel.set_state(state);
                        line
                    }
                    Input::Log(line) => line,
                };
                let name = config
                    .wheels
                    .iter()
                    .find(|w| w.index == wheel.index())
                    .map_or("?", |w| w.name.as_str());
                let _ = sinks.log.try_send(format!("wheel {name}: {line}"));
            }
            more |= taken == MAX_INPUTS_PER_WHEEL;
        }
        more
    }

    /// The status of every wheel at `now_ns`; `finished` reports a still-streaming source as
    /// finished (the last status, at shutdown).
    fn status(&self, now_ns: u64, finished: bool) -> DaemonStatus {
        let mut status = DaemonStatus {
            monotonic_ns: now_ns,
            sequence: self.status_sequence,
            uptime_ns: now_ns - self.schedule.start_ns,
            wheel_count: self.wheels.len() as u32,
            ..DaemonStatus::default()
        };
        for w in &self.wheels {
            let mut s = w.status(now_ns);
            if finished && s.source_state == SourceState::Streaming as u32 {
                s.source_state = SourceState::Finished as u32;
            }
            status.wheels[w.index() as usize % MAX_WHEELS] = s;
        }
        status
    }

    /// Publishes the status on its period, and at once when a wheel turns stale or recovers,
    /// so a consumer learns of a dead wheel within the stale timeout plus one cycle.
    fn publish_status_if_due(&mut self, now_ns: u64) {
        let mut changed = false;
        for w in &self.wheels {
            let slot = w.index() as usize % MAX_WHEELS;
            let stale = w.is_stale(now_ns);
            changed |= stale != self.was_stale[slot];
            self.was_stale[slot] = stale;
        }
        let period_due = now_ns >= self.schedule.next_status_ns;
        if !changed && !period_due {
            return;
        }
        let status = self.status(now_ns, false);
        if self.sinks.publisher.publish_status(&status).is_err() {
            self.sinks.summary.send_failures += 1;
        }
        self.status_sequence += 1;
        if period_due {
            let s = &mut self.schedule;
            s.next_status_ns += s.status_period_ns;
            if s.next_status_ns < now_ns {
                s.next_status_ns = now_ns + s.status_period_ns;
            }
        }
    }

    fn feed_watchdog(&mut self, now_ns: u64) {
        if let (Some(n), Some(period)) = (&self.notifier, self.schedule.watchdog_ns)
            && now_ns >= self.schedule.next_watchdog_ns
        {
            let _ = n.watchdog();
            self.schedule.next_watchdog_ns = now_ns + period;
        }
    }

    /// Shutdown: stop producing, drain the recorder so the file is complete, publish one last
    /// status with every wheel in its final state, write the latency report.
    fn shut_down(self, stop_reason: &'static str) -> RunSummary {
        if let Some(n) = &self.notifier {
            let _ = n.stopping();
        }
        let mut this = self;
        this.inputs.clear();
        this.source_threads.stop();
        let status = this.status(sys::monotonic_ns(), true);
        let Self {
            wheels,
            sinks,
            recorder,
            log_thread,
            printer,
            printer_stop,
            latency_report,
            ..
        } = this;
        let Sinks {
            publisher,
            record_tx,
            log,
            mut summary,
            ..
        } = sinks;
        for w in &wheels {
            summary.frames[w.index() as usize % MAX_WHEELS] = w.decoder_stats().frames;
        }
        drop(record_tx);
        if let Some(handle) = recorder {
            summary.recorder = handle.join().ok().flatten();
        }
        let _ = publisher.publish_status(&status);
        if let Some(handle) = printer {
            // Give the printer a moment to show the last estimates.
            std::thread::sleep(Duration::from_millis(50));
            printer_stop.store(true, Ordering::Relaxed);
            let _ = handle.join();
        }
        if !summary.latency.receive_to_publish.is_empty() {
            let _ = log.try_send(summary.latency.summary_line());
        }
        if let Some(path) = &latency_report
            && let Err(e) = summary.latency.write(path)
        {
            let _ = log.try_send(format!("cannot write {}: {e}", path.display()));
        }
        drop(log);
        let _ = log_thread.join();
        summary.stop_reason = stop_reason;
        summary
    }
}

/// Log text for a rejected frame.
fn rejection_text(reason: Rejection, chain_rate_hz: f32) -> String {
    match reason {
        Rejection::SampleRate { header_hz } => {
            format!(
                "the node samples at {header_hz} Hz, the chain is configured for {chain_rate_hz} Hz"
            )
        }
        Rejection::WheelPosition { header, expected } => {
            format!("the node says it is wheel {header}, this slot expects wheel {expected}")
        }
    }
}
