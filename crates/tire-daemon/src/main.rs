//! `tire-daemon`: the command line. Parses options, loads and validates the configuration and
//! model (exit code 2 on a bad file, naming file and field), then runs the service.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, ValueEnum};
use tire_daemon::config::{Config, ConfigFileError, Origin, SourceConfig, WheelConfig};
use tire_daemon::payload::MAX_WHEELS;
use tire_daemon::{DaemonError, RunOptions};

/// Real-time road-friction service: sensor frames in, μ out over iceoryx2 shared memory.
///
/// Without --config it uses the built-in model (the committed models/default.json) and the
/// paper's filter (Savitzky–Golay 51/2);
/// give wheels with --serial (FL, FR, RL, RR in order) or run --demo.
#[derive(Debug, Parser)]
#[command(name = "tire-daemon", version, about, long_about = None)]
struct Cli {
    /// Configuration file (TOML; documented example: config/tire-daemon.toml).
    #[arg(short, long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Model file (overrides [model] path; default: the built-in model).
    #[arg(long, value_name = "PATH")]
    model: Option<PathBuf>,
    /// Four simulated wheels on pseudo-terminals along the paper's site (cement, 5 m snow,
    /// cement; braking from 35 km/h), printing one line per estimate. Replaces the wheels of
    /// --config.
    #[arg(long)]
    demo: bool,
    /// Validate the configuration and the model, then exit (0 = fine, 2 = not).
    #[arg(long)]
    check_config: bool,
    /// Stop by itself after this many seconds.
    #[arg(long, value_name = "SECONDS")]
    duration: Option<f64>,
    /// SCHED_FIFO + mlockall when permitted (overrides [realtime] enabled).
    #[arg(long)]
    realtime: bool,
    /// Read budget, ms (overrides [input] read_budget_ms): wake at most once per budget while
    /// data flow, reading what arrived meanwhile in one go, and less often while no wheel can
    /// complete a pass; fewer wake-ups, and a byte that completes a pass can wait up to the
    /// budget longer before it is read (any other byte up to three budgets). 0 reads input
    /// as it comes.
    #[arg(long, value_name = "MS")]
    read_budget_ms: Option<f64>,
    /// Idle hold, ms (overrides [input] idle_hold_ms): a wheel with no pass near is read at
    /// most once per hold, a wheel whose pass is under way or near as its bytes come, so
    /// estimates are not delayed. 0 holds nothing.
    #[arg(long, value_name = "MS")]
    idle_hold_ms: Option<f64>,
    /// Serial device of the next wheel (repeat for up to four: FL, FR, RL, RR).
    #[arg(long, value_name = "DEVICE")]
    serial: Vec<PathBuf>,
    /// Calibration file of the next wheel (repeatable: the k-th applies to the k-th
    /// --serial, or to the k-th [[wheel]] of --config when no --serial is given).
    #[arg(long, value_name = "FILE")]
    calibration: Vec<PathBuf>,
    /// Estimate service name (overrides [publish] service).
    #[arg(long, value_name = "NAME")]
    service: Option<String>,
    /// Status service name (overrides [publish] status_service).
    #[arg(long, value_name = "NAME")]
    status_service: Option<String>,
    /// Stale timeout, ms (overrides [publish] stale_after_ms).
    #[arg(long, value_name = "MS")]
    stale_after_ms: Option<u64>,
    /// Record raw frames, features and estimates to this MCAP file (overrides [record] path).
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Print one line per estimate (default with --demo).
    #[arg(long)]
    print: bool,
    /// Do not print estimates (even with --demo).
    #[arg(long, conflicts_with = "print")]
    quiet: bool,
    /// At shutdown, write the daemon's own latency histograms (bytes received → estimate
    /// published, its parts, and the publish call alone) as JSON to this file.
    #[arg(long, value_name = "FILE")]
    latency_report: Option<PathBuf>,
    /// Colour of the printout.
    #[arg(long, value_enum, default_value_t = Colour::Auto)]
    colour: Colour,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Colour {
    Auto,
    Always,
    Never,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // iceoryx2 warns on stderr that it runs with its built-in defaults; that is intended.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    match try_main(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tire-daemon: error: {e}");
            let mut source = std::error::Error::source(&e);
            while let Some(s) = source {
                eprintln!("  caused by: {s}");
                source = s.source();
            }
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

/// The configuration after command-line overrides, with the fields they touched.
fn load_config(cli: &Cli) -> Result<(Config, Origin, Vec<&'static str>), DaemonError> {
    let (mut config, origin) = match &cli.config {
        Some(path) => (Config::from_file(path)?, Origin::File(path.clone())),
        None => (Config::default(), Origin::CommandLine),
    };
    let mut overridden = Vec::new();
    if let Some(m) = &cli.model {
        config.model.path = Some(m.clone());
        overridden.push("model");
    }
    if let Some(s) = &cli.service {
        config.publish.service = s.clone();
        overridden.push("publish.service");
    }
    if let Some(s) = &cli.status_service {
        config.publish.status_service = s.clone();
        overridden.push("publish.status_service");
    }
    if let Some(ms) = cli.stale_after_ms {
        config.publish.stale_after_ms = ms;
        overridden.push("publish.stale_after_ms");
    }
    if let Some(r) = &cli.record {
        config.record.path = Some(r.clone());
        overridden.push("record");
    }
    if cli.realtime {
        config.realtime.enabled = true;
    }
    if let Some(ms) = cli.read_budget_ms {
        config.input.read_budget_ms = ms;
        overridden.push("input.read_budget_ms");
    }
    if let Some(ms) = cli.idle_hold_ms {
        config.input.idle_hold_ms = ms;
        overridden.push("input.idle_hold_ms");
    }
    if cli.demo {
        config.wheels = Config::demo().wheels;
        overridden.push("wheel");
    } else if !cli.serial.is_empty() {
        const NAMES: [&str; MAX_WHEELS] = ["FL", "FR", "RL", "RR"];
        config.wheels = cli
            .serial
            .iter()
            .enumerate()
            .map(|(i, device)| WheelConfig {
                name: NAMES.get(i).copied().unwrap_or("W?").to_owned(),
                index: i as u32,
                source: SourceConfig::Serial {
                    device: device.clone(),
                    baud_rate: 921_600,
                },
                calibration: None,
            })
            .collect();
        overridden.push("wheel");
    }
    if cli.calibration.len() > config.wheels.len() {
        return Err(ConfigFileError::Invalid {
            origin: Origin::CommandLine,
            field: "calibration".to_owned(),
            reason: format!(
                "{} --calibration files for {} wheel(s)",
                cli.calibration.len(),
                config.wheels.len()
            ),
        }
        .into());
    }
    for (w, c) in config.wheels.iter_mut().zip(&cli.calibration) {
        w.calibration = Some(c.clone());
    }
    Ok((config, origin, overridden))
}

fn try_main(cli: &Cli) -> Result<(), DaemonError> {
    let (config, origin, overridden) = load_config(cli)?;
    let prepared = tire_daemon::prepare(config, &origin).map_err(|e| match e {
        // An invalid value that came from an option is the command line's fault, not the
        // file's.
        DaemonError::Config(ConfigFileError::Invalid { field, reason, .. })
            if overridden.iter().any(|o| field.starts_with(o)) =>
        {
            DaemonError::Config(ConfigFileError::Invalid {
                origin: Origin::CommandLine,
                field,
                reason,
            })
        }
        other => other,
    })?;
    if cli.check_config {
        println!(
            "{}: configuration valid: {} wheel(s), model {}, service {:?}",
            origin,
            prepared.config.wheels.len(),
            prepared.config.model.describe(),
            prepared.config.publish.service
        );
        return Ok(());
    }
    let duration = match cli.duration {
        Some(d) if !(d.is_finite() && d >= 0.0) => {
            return Err(ConfigFileError::Invalid {
                origin: Origin::CommandLine,
                field: "--duration".to_owned(),
                reason: format!("must be a non-negative number of seconds, got {d}"),
            }
            .into());
        }
        d => d.map(Duration::from_secs_f64),
    };
    let options = RunOptions {
        duration,
        print: (cli.demo || cli.print) && !cli.quiet,
        colour: match cli.colour {
            Colour::Auto => None,
            Colour::Always => Some(true),
            Colour::Never => Some(false),
        },
        latency_report: cli.latency_report.clone(),
    };
    let summary = tire_daemon::run(prepared, &options)?;
    eprintln!(
        "tire-daemon: stopped ({}): estimates per wheel {:?}, frames per wheel {:?}, \
         send failures {}, records dropped {}",
        summary.stop_reason,
        summary.estimates,
        summary.frames,
        summary.send_failures,
        summary.records_dropped
    );
    if let Some(r) = summary.recorder {
        eprintln!(
            "tire-daemon: recording closed: {} frames, {} feature and {} estimate records",
            r.frames, r.features, r.estimates
        );
    }
    Ok(())
}
