//! Start-up: wheels, recorder, iceoryx2, log and printer threads, sources, real-time
//! scheduling and systemd readiness, each a step that can stop the daemon before its first
//! publish.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::sync::mpsc::{self, SyncSender};
use std::thread::JoinHandle;

use iceoryx2::prelude::*;
use tire_dsp::ChainConfig;
use tire_io::WheelPosition;
use tire_io::record::{RecorderBuilder, RecorderStats};
use tire_nn::Network;

use super::{
    BudgetLead, Daemon, DaemonError, IdleHold, Prepared, RunOptions, RunSummary, Schedule, Sinks,
};
use crate::config::{Config, ConfigFileError, Origin, SourceConfig};
use crate::notify;
use crate::payload::MAX_WHEELS;
use crate::poller::Poller;
use crate::print;
use crate::publish::DaemonPublisher;
use crate::recorder::{RecordMessage, spawn_recorder};
use crate::source::{self};
use crate::sys;
use crate::wheel::WheelProcessor;
use std::path::Path;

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

impl Daemon {
    /// Start-up, in order: wheels, recorder, iceoryx2, log and printer threads, sources,
    /// real-time scheduling, systemd readiness. Anything that fails stops it here, before
    /// the first publish.
    pub(super) fn start(prepared: Prepared, options: &RunOptions) -> Result<Self, DaemonError> {
        let Prepared {
            config,
            networks,
            chain,
        } = prepared;
        let wheels = Self::wheels(&config, networks, &chain)?;
        let (record_tx, recorder) = match &config.record.path {
            Some(path) => {
                let (tx, handle) = start_recorder(path)?;
                (Some(tx), Some(handle))
            }
            None => (None, None),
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

        let poller = Poller::new()
            .map_err(|source| DaemonError::Spawn {
                name: "epoll set",
                source,
            })?
            .with_read_budget(config.input.read_budget());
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
        let notifier = notify_ready(&config, &log);
        let schedule = Schedule::new(
            sys::monotonic_ns(),
            options.duration,
            config.publish.status_period_ms,
            notifier.as_ref(),
            config.input.read_budget(),
        );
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
            // Samples are time only when every source comes at the sample rate.
            budget_lead: BudgetLead::new(config.input.read_budget(), chain.sample_rate_hz)
                .filter(|_| config.wheels.iter().all(|w| w.source.paced_in_real_time())),
            idle_hold: IdleHold::new(
                config.input.idle_hold(),
                chain.sample_rate_hz,
                sys::monotonic_ns(),
            ),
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
}

/// Creates the recording file and the thread that writes it.
fn start_recorder(
    path: &Path,
) -> Result<(SyncSender<RecordMessage>, JoinHandle<Option<RecorderStats>>), DaemonError> {
    let r = RecorderBuilder::new()
        .profile("tire-daemon")
        .create(path)
        .map_err(|source| DaemonError::Record {
            path: path.to_owned(),
            source,
        })?;
    spawn_recorder(r)
}

/// Tells systemd (when it started the daemon) and the log that the daemon publishes now;
/// the notifier, when there is one, also takes the watchdog's keep-alives.
fn notify_ready(config: &Config, log: &SyncSender<String>) -> Option<notify::Notifier> {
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
    notifier
}
