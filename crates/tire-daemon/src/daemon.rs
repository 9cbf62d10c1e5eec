//! The service: start-up (model, chain, iceoryx2, recorder, sources), the processing loop,
//! and shutdown.
//!
//! Threads: one per source (serial reader, simulated node, replay; one for all BLE wheels),
//! one for the MCAP recorder, one for logging and (with `print`) one iceoryx2 subscriber that
//! prints the estimates. The processing loop runs on the calling thread: it drains every wheel's
//! queue without blocking, pushes the bytes through [`WheelProcessor`], publishes, and when
//! no wheel has anything it *parks* until a source thread unparks it on queueing input (or
//! until the next status, watchdog or stale check is due, at most [`IDLE_WAKE`] later). It
//! never polls on a timer while data flow, so its CPU use is the work plus one wake-up per
//! chunk read, and an input is picked up as soon as the scheduler runs the loop (see
//! [`crate::latency`] for the measured intervals).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, SyncSender};
use std::thread::JoinHandle;
use std::time::Duration;

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::prelude::*;
use tire_dsp::ChainConfig;
use tire_io::record::{RecordError, Recorder, RecorderBuilder, RecorderStats};
use tire_io::records::{EstimateRecord, FeatureRecord};
use tire_io::{Frame, WheelPosition};
use tire_nn::{FrictionEstimate as ChainEstimate, Network};

use crate::config::{Config, ConfigError, Origin, SourceConfig};
use crate::latency::LatencyStats;
use crate::notify;
use crate::payload::{DaemonStatus, FrictionEstimate, MAX_WHEELS, SourceState, flags};
use crate::print;
use crate::publish::{DaemonPublisher, PublishError};
use crate::source::{self, Input, SourceError, WheelInput};
use crate::sys;
use crate::wheel::{Rejection, WheelEvent, WheelProcessor};

/// Longest the loop sleeps without input: bounds how late a stale wheel, a status period,
/// the watchdog or a termination signal is noticed when no data wake it.
pub const IDLE_WAKE: Duration = Duration::from_millis(5);
/// Inputs taken from one wheel per loop pass, so a flooding wheel cannot starve the others.
const MAX_INPUTS_PER_WHEEL: usize = 8;
/// Messages queued for the recorder thread; beyond that records are dropped and counted.
const RECORD_QUEUE: usize = 8192;

/// Everything that can stop the daemon. [`DaemonError::exit_code`] maps them to exit codes.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// Bad configuration (exit code 2).
    #[error(transparent)]
    Config(#[from] ConfigError),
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
    /// (no BlueZ, no such Bluetooth adapter, a BLE wheel in a build without BLE), 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            Self::Config(_)
            | Self::Model(_)
            | Self::Calibration { .. }
            | Self::CalibrationUnused { .. }
            | Self::Record { .. } => 2,
            #[cfg(feature = "ble")]
            Self::Source(SourceError::Ble(_)) => 2,
            Self::Source(SourceError::BleUnsupported { .. } | SourceError::BleAddress { .. }) => 2,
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
        return Err(ConfigError::Invalid {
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

#[allow(
    clippy::large_enum_variant,
    reason = "sent through a bounded channel; boxing the frame would allocate per frame on the processing thread"
)]
enum RecordMessage {
    Frame {
        log_time_ns: u64,
        frame: Frame,
    },
    Estimate {
        log_time_ns: u64,
        node_id: u16,
        chain: ChainEstimate,
        published: FrictionEstimate,
    },
}

fn spawn_recorder(
    mut recorder: Recorder<std::io::BufWriter<std::fs::File>>,
) -> Result<(SyncSender<RecordMessage>, JoinHandle<Option<RecorderStats>>), DaemonError> {
    let (tx, rx) = mpsc::sync_channel::<RecordMessage>(RECORD_QUEUE);
    let handle = std::thread::Builder::new()
        .name("mcap recorder".to_owned())
        .spawn(move || {
            for msg in rx {
                let result = match msg {
                    RecordMessage::Frame { log_time_ns, frame } => {
                        recorder.write_frame(log_time_ns, &frame)
                    }
                    RecordMessage::Estimate {
                        log_time_ns,
                        node_id,
                        chain,
                        published,
                    } => {
                        let features = FeatureRecord {
                            wheel: published.wheel as u8,
                            node_id,
                            time_s: published.sensor_time_s(),
                            speed_mps: chain.features.speed_mps,
                            strain_peak_ue: chain.features.strain_peak_ue,
                            contact_length_m: chain.features.contact_length_m,
                            accel_pp_mps2: chain.features.accel_pp_mps2,
                            sigma_mps2: chain.features.sigma_mps2,
                            flags: u32::from(chain.flags.bits()),
                        };
                        let estimate = EstimateRecord {
                            wheel: published.wheel as u8,
                            node_id,
                            time_s: published.sensor_time_s(),
                            mu: published.mu,
                            confidence: published.confidence,
                            flags: published.flags,
                            flag_names: flags::names(published.flags).map(str::to_owned).collect(),
                            features,
                        };
                        // Features of a degenerate pass can be non-finite; the recorder
                        // refuses and counts them, which is what we want.
                        let _ = recorder.write_features(log_time_ns, &features);
                        recorder.write_estimate(log_time_ns, &estimate)
                    }
                };
                if let Err(e) = result
                    && !matches!(e, RecordError::NonFinite { .. })
                {
                    eprintln!("tire-daemon: recording: {e}");
                }
            }
            match recorder.finish() {
                Ok(stats) => Some(stats),
                Err(e) => {
                    eprintln!("tire-daemon: closing the recording failed: {e}");
                    None
                }
            }
        })
        .map_err(|source| DaemonError::Spawn {
            name: "mcap recorder",
            source,
        })?;
    Ok((tx, handle))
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
    let Prepared {
        config,
        networks,
        chain,
    } = prepared;
    let stale_after_ns = config.publish.stale_after_ms * 1_000_000;
    let status_period_ns = config.publish.status_period_ms * 1_000_000;

    let mut wheels = Vec::with_capacity(config.wheels.len());
    for (w, network) in config.wheels.iter().zip(networks) {
        let mut p = WheelProcessor::new(w.index, network, &chain, stale_after_ns).map_err(|e| {
            ConfigError::Invalid {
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
        let mut names: [String; MAX_WHEELS] = Default::default();
        for w in &config.wheels {
            names[w.index as usize] = w.name.clone();
        }
        Some(print::spawn(
            config.publish.service.clone(),
            config.publish.status_service.clone(),
            names,
            options
                .colour
                .unwrap_or_else(|| std::io::IsTerminal::is_terminal(&std::io::stdout())),
            Arc::clone(&printer_stop),
        )?)
    } else {
        None
    };

    let (mut inputs, mut source_threads) =
        source::start(&config.wheels, chain.sample_rate_hz, std::thread::current())?;
    let instant_clock = sys::InstantClock::new();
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
    let watchdog_ns = notifier
        .as_ref()
        .and_then(|n| n.watchdog_period())
        .map(|p| p.as_nanos() as u64 / 2);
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

    let mut summary = RunSummary::default();
    let record_tx = recorder.as_ref().map(|(tx, _)| tx.clone());
    let start_ns = sys::monotonic_ns();
    let deadline_ns = options
        .duration
        .map(|d| start_ns.saturating_add(d.as_nanos() as u64));
    let mut next_status_ns = start_ns;
    let mut next_watchdog_ns = start_ns;
    let mut status_sequence = 0u64;
    let mut was_stale = [true; MAX_WHEELS];
    let mut rejection_logged = [false; MAX_WHEELS];
    let chain_rate_hz = chain.sample_rate_hz;
    let stop_reason;

    loop {
        let now_ns = sys::monotonic_ns();
        if deadline_ns.is_some_and(|d| now_ns >= d) {
            stop_reason = "duration elapsed";
            break;
        }
        let mut busy = false;
        for (wheel, input) in wheels.iter_mut().zip(inputs.iter_mut()) {
            for _ in 0..MAX_INPUTS_PER_WHEEL {
                let Some(item) = input.poll() else { break };
                busy = true;
                let taken_ns = sys::monotonic_ns();
                // The host time of the bytes: when the reader's read returned (serial), or
                // when the loop took them (replay, which has no receive time). Estimates,
                // staleness and lateness all run on it.
                let receive_time_ns = match &item {
                    Input::Chunk(chunk) => Some(instant_clock.ns(chunk.received_at())),
                    Input::Notification(n) => Some(instant_clock.ns(n.received_at())),
                    Input::Frame(_) | Input::State(..) | Input::Log(_) => None,
                };
                let received_ns = receive_time_ns.unwrap_or(taken_ns);
                let index = wheel.index() as usize;
                let mut on_event = |event: WheelEvent<'_>| match event {
                    WheelEvent::Frame(frame) => {
                        if let Some(tx) = &record_tx
                            && tx
                                .try_send(RecordMessage::Frame {
                                    log_time_ns: received_ns,
                                    frame: *frame,
                                })
                                .is_err()
                        {
                            summary.records_dropped += 1;
                        }
                    }
                    WheelEvent::Estimate {
                        published,
                        chain,
                        node_id,
                    } => {
                        if publisher.publish_estimate(published).is_err() {
                            summary.send_failures += 1;
                        } else if let Some(received_ns) = receive_time_ns {
                            summary
                                .latency
                                .record(received_ns, taken_ns, sys::monotonic_ns());
                        }
                        summary.estimates[published.wheel as usize % MAX_WHEELS] += 1;
                        if let Some(tx) = &record_tx
                            && tx
                                .try_send(RecordMessage::Estimate {
                                    log_time_ns: received_ns,
                                    node_id,
                                    chain: *chain,
                                    published: *published,
                                })
                                .is_err()
                        {
                            summary.records_dropped += 1;
                        }
                    }
                    WheelEvent::Rejected { node_id, reason } => {
                        // Logged once per wheel (the count is in the status): a mis-configured
                        // node would otherwise flood the log at its frame rate.
                        if !rejection_logged[index % MAX_WHEELS] {
                            rejection_logged[index % MAX_WHEELS] = true;
                            let _ = log.try_send(format!(
                                "wheel {index}: frames of node {node_id} rejected ({}); \
                                 counted in the status as rejected_frames",
                                rejection_text(reason, chain_rate_hz)
                            ));
                        }
                    }
                    WheelEvent::Restart | WheelEvent::ForeignStream { .. } => {}
                };
                // A panic inside one wheel's chain (a bug: the chain is written not to panic
                // on any input) must not stop the other wheels: it is caught, that wheel's
                // chain starts afresh, and the next estimate carries GAP.
                let bytes: &[u8] = match &item {
                    Input::Chunk(chunk) => chunk,
                    Input::Frame(frame) => frame.as_bytes(),
                    Input::Notification(n) => n.bytes(),
                    Input::State(..) | Input::Log(_) => &[],
                };
                if !bytes.is_empty() {
                    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        wheel.process_bytes(bytes, received_ns, &mut on_event)
                    }));
                    if result.is_err() {
                        wheel.reset_after_fault();
                        let _ = log.try_send(format!(
                            "wheel {}: the chain panicked on its input and was reset (fault {})",
                            wheel.index(),
                            wheel.counters().faults
                        ));
                    }
                }
                match item {
                    Input::Chunk(_) | Input::Frame(_) | Input::Notification(_) => {}
                    Input::State(state, line) => {
                        wheel.set_state(state);
                        let name = config
                            .wheels
                            .iter()
                            .find(|w| w.index == wheel.index())
                            .map_or("?", |w| w.name.as_str());
                        let _ = log.try_send(format!("wheel {name}: {line}"));
                    }
                    Input::Log(line) => {
                        let name = config
                            .wheels
                            .iter()
                            .find(|w| w.index == wheel.index())
                            .map_or("?", |w| w.name.as_str());
                        let _ = log.try_send(format!("wheel {name}: {line}"));
                    }
                }
            }
        }

        // Publish status on its period, and at once when a wheel turns stale or recovers,
        // so a consumer learns of a dead wheel within the stale timeout plus one cycle.
        let now_ns = sys::monotonic_ns();
        let mut changed = false;
        for w in &wheels {
            let slot = w.index() as usize % MAX_WHEELS;
            let stale = w.is_stale(now_ns);
            changed |= stale != was_stale[slot];
            was_stale[slot] = stale;
        }
        if changed || now_ns >= next_status_ns {
            let mut status = DaemonStatus {
                monotonic_ns: now_ns,
                sequence: status_sequence,
                uptime_ns: now_ns - start_ns,
                wheel_count: wheels.len() as u32,
                ..DaemonStatus::default()
            };
            for w in &wheels {
                status.wheels[w.index() as usize % MAX_WHEELS] = w.status(now_ns);
            }
            if publisher.publish_status(&status).is_err() {
                summary.send_failures += 1;
            }
            status_sequence += 1;
            if now_ns >= next_status_ns {
                next_status_ns += status_period_ns;
                if next_status_ns < now_ns {
                    next_status_ns = now_ns + status_period_ns;
                }
            }
        }
        if let (Some(n), Some(period)) = (&notifier, watchdog_ns)
            && now_ns >= next_watchdog_ns
        {
            let _ = n.watchdog();
            next_watchdog_ns = now_ns + period;
        }
        if inputs.iter().all(|i| matches!(i, WheelInput::Done)) {
            stop_reason = "all sources finished";
            break;
        }
        // Signals first (iceoryx2 records SIGINT/SIGTERM; a zero wait only reads that).
        if node.wait(Duration::ZERO).is_err() {
            stop_reason = "signal";
            break;
        }
        if !busy {
            // Sleep until a source queues input (it unparks this thread) or the next timed
            // duty. A stray unpark token only costs one empty pass.
            let mut due_ns = now_ns.saturating_add(IDLE_WAKE.as_nanos() as u64);
            due_ns = due_ns.min(next_status_ns.max(now_ns));
            if watchdog_ns.is_some() {
                due_ns = due_ns.min(next_watchdog_ns.max(now_ns));
            }
            if let Some(d) = deadline_ns {
                due_ns = due_ns.min(d.max(now_ns));
            }
            std::thread::park_timeout(Duration::from_nanos(due_ns - now_ns));
        }
    }

    // Shutdown: stop producing, then drain the recorder so the file is complete.
    if let Some(n) = &notifier {
        let _ = n.stopping();
    }
    drop(inputs);
    source_threads.stop();
    for w in &wheels {
        let slot = w.index() as usize % MAX_WHEELS;
        summary.frames[slot] = w.decoder_stats().frames;
    }
    drop(record_tx);
    if let Some((tx, handle)) = recorder {
        drop(tx);
        summary.recorder = handle.join().ok().flatten();
    }
    // One last status with every wheel in its final state.
    let now_ns = sys::monotonic_ns();
    let mut status = DaemonStatus {
        monotonic_ns: now_ns,
        sequence: status_sequence,
        uptime_ns: now_ns - start_ns,
        wheel_count: wheels.len() as u32,
        ..DaemonStatus::default()
    };
    for w in &wheels {
        let mut s = w.status(now_ns);
        if s.source_state == SourceState::Streaming as u32 {
            s.source_state = SourceState::Finished as u32;
        }
        status.wheels[w.index() as usize % MAX_WHEELS] = s;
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
    if let Some(path) = &options.latency_report
        && let Err(e) = summary.latency.write(path)
    {
        let _ = log.try_send(format!("cannot write {}: {e}", path.display()));
    }
    drop(log);
    let _ = log_thread.join();
    summary.stop_reason = stop_reason;
    Ok(summary)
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
