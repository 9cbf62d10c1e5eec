//! Daemon configuration: a TOML file (see `config/tire-daemon.toml` for the documented
//! example), command-line overrides, and validation that names the file and the field.
//! Parse errors name the field by the path serde followed to it
//! (`wheel[1].source.seed`); validation ([`Config::validate`]) names it the same way.
//!
//! Unknown keys are errors (`deny_unknown_fields` everywhere): a misspelt `stale_afer_ms` must
//! stop start-up, not silently fall back to a default on a vehicle.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::payload::{SERVICE_NAME, STATUS_SERVICE_NAME};

mod chain;
mod source;
#[cfg(test)]
mod tests;
mod validate;

pub use chain::{ChainSettings, EdgeSettings};
pub use source::{ReplayPace, SimScenario, SourceConfig};

/// The whole configuration file.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// The trained network.
    pub model: ModelConfig,
    /// Signal-chain parameters shared by every wheel.
    pub chain: ChainSettings,
    /// Iceoryx2 service names and status timing.
    pub publish: PublishConfig,
    /// Optional MCAP recording.
    pub record: RecordConfig,
    /// Real-time scheduling.
    pub realtime: RealtimeConfig,
    /// How the processing loop reads its inputs.
    pub input: InputConfig,
    /// Up to four wheels, each with its own source.
    #[serde(rename = "wheel")]
    pub wheels: Vec<WheelConfig>,
}

/// `[model]`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// Model file written by `tire train` (JSON), relative to the working directory; `None`
    /// uses the built-in model ([`tire_nn::Model::builtin`], the committed trained model).
    pub path: Option<PathBuf>,
}

impl ModelConfig {
    /// Loads the configured model file, or the built-in model when none is configured.
    pub fn load(&self) -> Result<tire_nn::Model, tire_nn::ModelError> {
        match &self.path {
            Some(path) => tire_nn::Model::load(path),
            None => tire_nn::Model::builtin(),
        }
    }

    /// The model's name in messages: its path, or that it is the built-in one.
    pub fn describe(&self) -> String {
        match &self.path {
            Some(path) => path.display().to_string(),
            None => tire_nn::BUILTIN_MODEL_LABEL.to_owned(),
        }
    }
}

/// `[publish]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PublishConfig {
    /// Iceoryx2 service of the estimates (and of their event service).
    pub service: String,
    /// Iceoryx2 service of the status (and of its event service).
    pub status_service: String,
    /// Status period, ms. With a read budget (`[input] read_budget_ms`) a status goes out at
    /// the first wake-up after it is due, up to three budgets late, rather than ending a hold.
    pub status_period_ms: u64,
    /// A wheel with no new sample for this long is stale, ms.
    pub stale_after_ms: u64,
}

impl Default for PublishConfig {
    fn default() -> Self {
        Self {
            service: SERVICE_NAME.to_owned(),
            status_service: STATUS_SERVICE_NAME.to_owned(),
            status_period_ms: 100,
            stale_after_ms: tire_io::DEFAULT_STALE_AFTER_NS / 1_000_000,
        }
    }
}

/// `[record]`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordConfig {
    /// MCAP file to write (raw frames, features and estimates); none when absent.
    pub path: Option<PathBuf>,
}

/// `[realtime]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// Ask for `SCHED_FIFO` and `mlockall` at start-up.
    pub enabled: bool,
    /// `SCHED_FIFO` priority of the processing thread (1..=99).
    pub priority: i32,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            priority: 50,
        }
    }
}

/// Longest read budget accepted, ms: a tenth of a revolution at 50 km/h (144 ms).
pub const MAX_READ_BUDGET_MS: f64 = 14.0;

/// `[input]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InputConfig {
    /// Read budget, ms (0..=[`MAX_READ_BUDGET_MS`]; 0, the default, reads input as it comes).
    /// With a budget the loop wakes at most once per budget while data flow and reads what
    /// arrived meanwhile in one go, and it holds longer (up to two budgets more) while no wheel
    /// can complete a pass (when every source comes at the sample rate): fewer wake-ups and
    /// less CPU. A byte that completes a pass can wait
    /// up to the budget longer in the kernel before it is read, any other byte up to three
    /// budgets (docs/performance.md, "The daemon's loop").
    pub read_budget_ms: f64,
    /// Idle hold, ms (0..=[`MAX_READ_BUDGET_MS`]; 0, the default, holds nothing). A serial
    /// wheel whose chain says no pass can complete within the hold and one frame
    /// (`FeatureChain::samples_to_pass`) is read at most once per hold; a wheel whose pass is
    /// under way or near is read as its bytes come, so estimates are not delayed, only the
    /// raw bytes between passes. Not combined with `read_budget_ms`.
    pub idle_hold_ms: f64,
}

impl InputConfig {
    /// The read budget as a duration (zero for none; validation keeps the value in range,
    /// and an unvalidated NaN reads as none rather than panicking).
    pub fn read_budget(&self) -> std::time::Duration {
        hold_duration(self.read_budget_ms)
    }

    /// The idle hold as a duration (zero for none; like [`InputConfig::read_budget`]).
    pub fn idle_hold(&self) -> std::time::Duration {
        hold_duration(self.idle_hold_ms)
    }
}

/// `ms` kept within 0..=[`MAX_READ_BUDGET_MS`] as a duration (NaN: zero).
fn hold_duration(ms: f64) -> std::time::Duration {
    let ms = ms.clamp(0.0, MAX_READ_BUDGET_MS);
    std::time::Duration::try_from_secs_f64(ms / 1e3).unwrap_or_default()
}

/// `[[wheel]]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelConfig {
    /// Short name printed in logs (`FL`, `FR`, `RL`, `RR`).
    pub name: String,
    /// Wheel index 0..4 carried in every estimate.
    pub index: u32,
    /// Where this wheel's frames come from.
    pub source: SourceConfig,
    /// Calibration file of this wheel's installation (`tire calibrate`, docs/calibration.md);
    /// without one the model's default calibration (the nominal simulated tire) is used and
    /// estimates it cannot stand behind are flagged UNCALIBRATED.
    #[serde(default)]
    pub calibration: Option<PathBuf>,
}

/// Where a configuration error was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// A configuration file.
    File(PathBuf),
    /// A command-line option.
    CommandLine,
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::File(p) => write!(f, "{}", p.display()),
            Self::CommandLine => f.write_str("command line"),
        }
    }
}

/// A daemon configuration (TOML file or command line) that cannot be used; every variant
/// names the file and the field. The chain's own parameter errors are [`tire_dsp::ConfigError`].
#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    /// The file could not be read.
    #[error("cannot read config file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// TOML syntax, an unknown key or a value of the wrong type.
    #[error("config file {path}, line {line}, column {column}, field `{field}`: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line of the offending text.
        line: usize,
        /// 1-based column.
        column: usize,
        /// Dotted field path (`wheel[1].source.device`), or `?` for a syntax error (it is
        /// about a position, before any field was read).
        field: String,
        /// What the parser said.
        message: String,
    },
    /// A value parsed but is not acceptable.
    #[error("{origin}: field `{field}`: {reason}")]
    Invalid {
        /// The file or the command line.
        origin: Origin,
        /// Dotted field path.
        field: String,
        /// Why it is rejected.
        reason: String,
    },
}

impl Config {
    /// Reads and parses a configuration file (unknown keys and wrong types are errors);
    /// call [`Config::validate`] after applying command-line overrides.
    pub fn from_file(path: &Path) -> Result<Self, ConfigFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigFileError::Read {
            path: path.to_owned(),
            source,
        })?;
        Self::from_toml(&text, path)
    }

    /// Parses TOML text (not yet validated); `path` is only used in messages.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, ConfigFileError> {
        let parse_error = |e: &toml::de::Error, field: String| {
            let (line, column) = line_column(text, e.span().map_or(0, |s| s.start));
            ConfigFileError::Parse {
                path: path.to_owned(),
                line,
                column,
                field,
                message: e.message().trim().to_owned(),
            }
        };
        // A syntax error is about a position, before any field was read.
        let document =
            toml::Deserializer::parse(text).map_err(|e| parse_error(&e, "?".to_owned()))?;
        serde_path_to_error::deserialize(document).map_err(|e| {
            let field = e.path().to_string();
            parse_error(e.inner(), field)
        })
    }

    /// The configuration of `tire-daemon --demo`: four simulated wheels along the paper's
    /// site, braking from 35 km/h on the snow; the rear axle meets the snow a wheelbase
    /// (2.79 m, VW Magotan) after the front one. Each wheel repeats its run with a new seed
    /// until the daemon stops.
    pub fn demo() -> Self {
        const WHEELBASE_M: f32 = 2.79;
        let names = ["FL", "FR", "RL", "RR"];
        let wheels = names
            .iter()
            .enumerate()
            .map(|(i, name)| WheelConfig {
                name: (*name).to_owned(),
                index: i as u32,
                source: SourceConfig::Sim {
                    scenario: SimScenario::PaperBraking,
                    speed_kmh: 35.0,
                    seed: 1 + i as u64,
                    axle_offset_m: if i >= 2 { WHEELBASE_M } else { 0.0 },
                    repeat: true,
                    realtime: true,
                    layout: source::default_layout(),
                },
                calibration: None,
            })
            .collect();
        Self {
            wheels,
            ..Self::default()
        }
    }
}

/// 1-based line and column of a byte offset.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rfind('\n').map_or(offset, |nl| offset - nl - 1) + 1;
    (line, column)
}
