//! The service: start-up (model, chain, iceoryx2, recorder, sources), the processing loop,
//! and shutdown.
//!
//! Threads: the processing loop (the calling thread), which also reads every serial device;
//! one per simulated node and per replayed file, one for all BLE wheels; one for the MCAP
//! recorder, one for logging and (with `print`) one iceoryx2 subscriber that prints the
//! estimates. The loop takes what every source has without blocking, pushes the bytes
//! through [`WheelProcessor`], publishes, and then sleeps in its [`Poller`] (epoll) until a
//! serial device is readable, a source thread wakes it, or the next status, watchdog, stale
//! check or reopen attempt is due (at most [`IDLE_WAKE`] later). By default there is no
//! batching timer: a byte waits in the kernel only as long as the loop takes to wake, or to
//! finish the pass it is in, and the latency the daemon reports starts when the wait that saw
//! it returned (see [`crate::latency`]). A read budget (`[input] read_budget_ms`) holds every
//! wait; an idle hold (`[input] idle_hold_ms`) takes only the serial wheels with no pass near
//! out of the poller's reports and reads them once per hold (`serve::IdleHold`).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::prelude::*;
use tire_dsp::ChainConfig;
use tire_io::record::{RecordError, RecorderStats};
use tire_nn::Network;

use crate::config::{Config, ConfigFileError, Origin};
use crate::latency::LatencyStats;
use crate::notify;
use crate::payload::MAX_WHEELS;
use crate::poller::Poller;
use crate::publish::PublishError;
use crate::source::{SourceError, SourceThreads, WheelInput};
use crate::sys;
use crate::wheel::WheelProcessor;

mod serve;
mod sinks;
mod start;

use serve::{BudgetLead, IdleHold, Schedule};
use sinks::Sinks;

/// Longest the loop sleeps without input: bounds how late a stale wheel, a status period,
/// the watchdog or a termination signal is noticed when no data wake it. A longer read
/// budget takes its place (see `Schedule::new`).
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

/// Runs the daemon until SIGINT/SIGTERM, `options.duration`, or the end of every finite
/// source. Start-up errors are returned before anything is published.
pub fn run(prepared: Prepared, options: &RunOptions) -> Result<RunSummary, DaemonError> {
    let mut daemon = Daemon::start(prepared, options)?;
    let stop_reason = daemon.serve();
    Ok(daemon.shut_down(stop_reason))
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
    idle_hold: Option<IdleHold>,
    /// The read budget's lead between passes (with a budget only).
    budget_lead: Option<BudgetLead>,
    status_sequence: u64,
    was_stale: [bool; MAX_WHEELS],
}

impl Daemon {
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
