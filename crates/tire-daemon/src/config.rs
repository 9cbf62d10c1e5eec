//! Daemon configuration: a TOML file (see `config/tire-daemon.toml` for the documented
//! example), command-line overrides, and validation that names the file and the field.
//!
//! Unknown keys are errors (`deny_unknown_fields` everywhere): a misspelt `stale_afer_ms` must
//! stop start-up, not silently fall back to a default on a vehicle.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::payload::{MAX_WHEELS, SERVICE_NAME, STATUS_SERVICE_NAME};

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

/// `[chain]`: the serde mirror of [`tire_dsp::ChainConfig`], every field optional with the
/// chain's own default; `tire_dsp` validates it ([`Config::validate`] names the field).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChainSettings {
    /// Sample rate of every channel, Hz.
    pub sample_rate_hz: f32,
    /// Savitzky–Golay window, samples (odd).
    pub smoothing_window: usize,
    /// Savitzky–Golay polynomial order (< window).
    pub smoothing_order: usize,
    /// Rolling circumference used to turn the revolution period into speed, m.
    pub circumference_m: f32,
    /// |raw radial| at or above this marks the sample clipped, m/s².
    pub clip_level_mps2: f32,
    /// Bound of the revolution-period check, m/s².
    pub max_accel_mps2: f32,
    /// `[chain.edges]`: the contact-patch edge detector.
    pub edges: EdgeSettings,
}

/// `[chain.edges]`: the serde mirror of [`tire_dsp::EdgeConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EdgeSettings {
    /// Edge-timing derivative window as a fraction of the patch duration.
    pub window_fraction: f32,
    /// Largest edge-timing derivative window, samples (odd).
    pub max_window: usize,
    /// Pass detection depth as a fraction of the centripetal level.
    pub detect_fraction: f32,
    /// Off-patch level tracker time constant as a fraction of the revolution period.
    pub level_tau_fraction: f32,
    /// Remove the edge-timing window bias with a running mean edge shape.
    pub bias_correction: bool,
    /// Time the edges on the strain channel where it is clear of its noise.
    pub strain_edges: bool,
}

impl Default for ChainSettings {
    fn default() -> Self {
        tire_dsp::ChainConfig::default().into()
    }
}

impl Default for EdgeSettings {
    fn default() -> Self {
        tire_dsp::EdgeConfig::default().into()
    }
}

impl From<tire_dsp::ChainConfig> for ChainSettings {
    fn from(c: tire_dsp::ChainConfig) -> Self {
        Self {
            sample_rate_hz: c.sample_rate_hz,
            smoothing_window: c.smoothing_window,
            smoothing_order: c.smoothing_order,
            circumference_m: c.circumference_m,
            clip_level_mps2: c.clip_level_mps2,
            max_accel_mps2: c.max_accel_mps2,
            edges: c.edges.into(),
        }
    }
}

impl From<ChainSettings> for tire_dsp::ChainConfig {
    fn from(c: ChainSettings) -> Self {
        Self {
            sample_rate_hz: c.sample_rate_hz,
            smoothing_window: c.smoothing_window,
            smoothing_order: c.smoothing_order,
            circumference_m: c.circumference_m,
            clip_level_mps2: c.clip_level_mps2,
            max_accel_mps2: c.max_accel_mps2,
            edges: c.edges.into(),
        }
    }
}

impl From<tire_dsp::EdgeConfig> for EdgeSettings {
    fn from(e: tire_dsp::EdgeConfig) -> Self {
        Self {
            window_fraction: e.window_fraction,
            max_window: e.max_window,
            detect_fraction: e.detect_fraction,
            level_tau_fraction: e.level_tau_fraction,
            bias_correction: e.bias_correction,
            strain_edges: e.strain_edges,
        }
    }
}

impl From<EdgeSettings> for tire_dsp::EdgeConfig {
    fn from(e: EdgeSettings) -> Self {
        Self {
            window_fraction: e.window_fraction,
            max_window: e.max_window,
            detect_fraction: e.detect_fraction,
            level_tau_fraction: e.level_tau_fraction,
            bias_correction: e.bias_correction,
            strain_edges: e.strain_edges,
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
    /// Status period, ms.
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

/// How fast a recording is replayed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReplayPace {
    /// At the pace the frames were recorded (their log times).
    Recorded,
    /// As fast as the chain takes them.
    Fast,
}

/// Built-in simulated sensor node scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SimScenario {
    /// Paper site (cement, 5 m fresh snow, cement), braking from `speed_kmh` on the snow.
    PaperBraking,
    /// Paper site at constant `speed_kmh`.
    PaperConstant,
}

/// A wheel's source.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SourceConfig {
    /// A serial device (BLE central dongle, UART bridge, or a pty).
    Serial {
        /// Device path, e.g. `/dev/ttyUSB0`.
        device: PathBuf,
        /// Baud rate (ignored by ptys and USB CDC devices).
        #[serde(default = "default_baud")]
        baud_rate: u32,
    },
    /// An MCAP recording of raw frames written by the daemon or `tire`.
    Mcap {
        /// Recording file.
        path: PathBuf,
        /// Replay pace.
        #[serde(default = "default_pace")]
        pace: ReplayPace,
        /// Wheel index in the recording to replay (default: this wheel's `index`).
        #[serde(default)]
        recorded_wheel: Option<u32>,
    },
    /// A node over Bluetooth LE through BlueZ (cargo feature `ble`; GATT profile in
    /// `docs/protocol.md`). Exactly one of `address` and `node_id`.
    Ble {
        /// The node's Bluetooth address, `AA:BB:CC:DD:EE:FF`.
        #[serde(default)]
        address: Option<String>,
        /// Or: the node id in its identity characteristic, found by scanning for the service.
        #[serde(default)]
        node_id: Option<u16>,
        /// BlueZ adapter.
        #[serde(default = "default_adapter")]
        adapter: String,
    },
    /// The built-in simulated sensor node: simulator + frame encoder writing to a pty master,
    /// the daemon reading the slave through the same serial path as real hardware.
    Sim {
        /// Scenario.
        #[serde(default = "default_scenario")]
        scenario: SimScenario,
        /// Initial speed, km/h.
        #[serde(default = "default_speed_kmh")]
        speed_kmh: f32,
        /// Simulator seed.
        #[serde(default)]
        seed: u64,
        /// Distance of this wheel behind the front axle, m (wheelbase for a rear wheel): it
        /// starts that much further back and meets the road (and the brakes) that much later.
        #[serde(default)]
        axle_offset_m: f32,
        /// Start a new run (next seed) when one ends, until the daemon stops.
        #[serde(default)]
        repeat: bool,
        /// Stream at sensor pace (`true`) or as fast as the pty takes bytes.
        #[serde(default = "default_true")]
        realtime: bool,
        /// Frame layout the simulated node sends (`docs/protocol.md`): 1 (x/y/z + strain,
        /// 27 samples per frame) or 2 (radial + strain packed, 74 samples per frame).
        #[serde(default = "default_layout")]
        layout: u8,
    },
}

fn default_layout() -> u8 {
    tire_io::Layout::Full.data_id()
}

fn default_baud() -> u32 {
    921_600
}
fn default_adapter() -> String {
    "hci0".to_owned()
}
fn default_pace() -> ReplayPace {
    ReplayPace::Recorded
}
fn default_scenario() -> SimScenario {
    SimScenario::PaperBraking
}
fn default_speed_kmh() -> f32 {
    35.0
}
fn default_true() -> bool {
    true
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
        /// Dotted field path (`wheel[1].source.device`), or `?` when TOML gave no position.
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
        toml::from_str(text).map_err(|e: toml::de::Error| {
            let offset = e.span().map(|s| s.start).unwrap_or(0);
            let (line, column) = line_column(text, offset);
            let field = match e.span() {
                Some(span) => field_path_at(text, span.start, e.message()),
                None => "?".to_owned(),
            };
            ConfigFileError::Parse {
                path: path.to_owned(),
                line,
                column,
                field,
                message: e.message().trim().to_owned(),
            }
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
                    layout: default_layout(),
                },
                calibration: None,
            })
            .collect();
        Self {
            wheels,
            ..Self::default()
        }
    }

    /// Checks every value that parsed but may still be unusable.
    pub fn validate(&self, origin: &Origin) -> Result<(), ConfigFileError> {
        let bad = |field: &str, reason: String| ConfigFileError::Invalid {
            origin: origin.clone(),
            field: field.to_owned(),
            reason,
        };
        let c = &self.chain;
        // The frame header carries the rate as u16 Hz; below 1 kHz a contact patch at 50 km/h
        // (7 ms) spans a handful of samples and cannot be timed.
        if !(c.sample_rate_hz.is_finite() && (1000.0..=65535.0).contains(&c.sample_rate_hz)) {
            return Err(bad(
                "chain.sample_rate_hz",
                format!(
                    "must be within 1000..=65535 Hz (a rate a sensor frame can carry), got {}",
                    c.sample_rate_hz
                ),
            ));
        }
        // Every other field is the chain's to judge, named by its path under `chain.`.
        tire_dsp::ChainConfig::from(*c)
            .validate()
            .map_err(|e| bad(&format!("chain.{}", e.field()), e.to_string()))?;
        let p = &self.publish;
        for (field, name) in [
            ("publish.service", &p.service),
            ("publish.status_service", &p.status_service),
        ] {
            if let Err(e) = iceoryx2::prelude::ServiceName::new(name) {
                return Err(bad(
                    field,
                    format!("not a valid iceoryx2 service name: {e:?}"),
                ));
            }
        }
        if p.service == p.status_service {
            return Err(bad(
                "publish.status_service",
                "must differ from publish.service".to_owned(),
            ));
        }
        if !(10..=10_000).contains(&p.status_period_ms) {
            return Err(bad(
                "publish.status_period_ms",
                format!("must be within 10..=10000 ms, got {}", p.status_period_ms),
            ));
        }
        if !(10..=60_000).contains(&p.stale_after_ms) {
            return Err(bad(
                "publish.stale_after_ms",
                format!("must be within 10..=60000 ms, got {}", p.stale_after_ms),
            ));
        }
        if !(1..=99).contains(&self.realtime.priority) {
            return Err(bad(
                "realtime.priority",
                format!(
                    "SCHED_FIFO priority must be 1..=99, got {}",
                    self.realtime.priority
                ),
            ));
        }
        if self.wheels.is_empty() {
            return Err(bad(
                "wheel",
                "no [[wheel]] configured (use --demo for simulated wheels)".to_owned(),
            ));
        }
        if self.wheels.len() > MAX_WHEELS {
            return Err(bad(
                "wheel",
                format!("at most {MAX_WHEELS} wheels, got {}", self.wheels.len()),
            ));
        }
        for (i, w) in self.wheels.iter().enumerate() {
            if w.index as usize >= MAX_WHEELS {
                return Err(bad(
                    &format!("wheel[{i}].index"),
                    format!("must be 0..{MAX_WHEELS}, got {}", w.index),
                ));
            }
            if let Some(j) = self.wheels[..i].iter().position(|o| o.index == w.index) {
                return Err(bad(
                    &format!("wheel[{i}].index"),
                    format!("index {} already used by wheel[{j}]", w.index),
                ));
            }
            if w.name.is_empty() || w.name.len() > 8 {
                return Err(bad(
                    &format!("wheel[{i}].name"),
                    format!("must be 1..=8 characters, got {:?}", w.name),
                ));
            }
            match &w.source {
                SourceConfig::Serial { baud_rate, .. } if *baud_rate == 0 => {
                    return Err(bad(
                        &format!("wheel[{i}].source.baud_rate"),
                        "must be positive".to_owned(),
                    ));
                }
                SourceConfig::Mcap {
                    recorded_wheel: Some(r),
                    ..
                } if *r as usize >= MAX_WHEELS => {
                    return Err(bad(
                        &format!("wheel[{i}].source.recorded_wheel"),
                        format!("must be 0..{MAX_WHEELS}, got {r}"),
                    ));
                }
                SourceConfig::Ble {
                    address,
                    node_id,
                    adapter,
                } => {
                    let field = |f: &str| format!("wheel[{i}].source.{f}");
                    match (address, node_id) {
                        (Some(_), Some(_)) | (None, None) => {
                            return Err(bad(
                                &field("address"),
                                "give exactly one of `address` and `node_id`".to_owned(),
                            ));
                        }
                        (Some(a), None) if !is_bluetooth_address(a) => {
                            return Err(bad(
                                &field("address"),
                                format!("must look like AA:BB:CC:DD:EE:FF, got {a:?}"),
                            ));
                        }
                        _ => {}
                    }
                    if adapter.is_empty()
                        || adapter.len() > 16
                        || !adapter.bytes().all(|b| b.is_ascii_alphanumeric())
                    {
                        return Err(bad(
                            &field("adapter"),
                            format!(
                                "must be a BlueZ adapter name such as \"hci0\", got {adapter:?}"
                            ),
                        ));
                    }
                    if !cfg!(feature = "ble") {
                        return Err(bad(
                            &field("kind"),
                            "\"ble\" needs a tire-daemon built with the cargo feature `ble`"
                                .to_owned(),
                        ));
                    }
                    let same = |o: &WheelConfig| match &o.source {
                        // One node is one node, whichever adapter reaches it.
                        SourceConfig::Ble {
                            address: a2,
                            node_id: n2,
                            ..
                        } => {
                            (address.is_some()
                                && a2.as_deref().map(str::to_ascii_uppercase)
                                    == address.as_deref().map(str::to_ascii_uppercase))
                                || (node_id.is_some() && n2 == node_id)
                        }
                        _ => false,
                    };
                    if let Some(j) = self.wheels[..i].iter().position(same) {
                        return Err(bad(
                            &field(if address.is_some() {
                                "address"
                            } else {
                                "node_id"
                            }),
                            format!("the same node is already read by wheel[{j}]"),
                        ));
                    }
                }
                SourceConfig::Sim {
                    speed_kmh,
                    axle_offset_m,
                    layout,
                    ..
                } => {
                    if tire_io::Layout::from_data_id(*layout).is_none() {
                        return Err(bad(
                            &format!("wheel[{i}].source.layout"),
                            format!("must be 1 or 2, got {layout}"),
                        ));
                    }
                    if !(speed_kmh.is_finite() && (5.0..=120.0).contains(speed_kmh)) {
                        return Err(bad(
                            &format!("wheel[{i}].source.speed_kmh"),
                            format!("must be within 5..=120 km/h, got {speed_kmh}"),
                        ));
                    }
                    if !(axle_offset_m.is_finite() && (0.0..=10.0).contains(axle_offset_m)) {
                        return Err(bad(
                            &format!("wheel[{i}].source.axle_offset_m"),
                            format!("must be within 0..=10 m, got {axle_offset_m}"),
                        ));
                    }
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// `AA:BB:CC:DD:EE:FF` (either case).
fn is_bluetooth_address(text: &str) -> bool {
    let parts: Vec<&str> = text.split(':').collect();
    parts.len() == 6
        && parts
            .iter()
            .all(|p| p.len() == 2 && p.bytes().all(|b| b.is_ascii_hexdigit()))
}

/// 1-based line and column of a byte offset.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rfind('\n').map_or(offset, |nl| offset - nl - 1) + 1;
    (line, column)
}

/// Reconstructs the dotted path of the field at `offset`: the innermost table header above it
/// (`[[wheel]]` headers counted into `wheel[n]`), an inline-table prefix on the same line, and
/// the key on that line. Serde reports unknown fields with the key's span and type errors with
/// the value's span; both land on the key's line in a hand-written file.
fn field_path_at(text: &str, offset: usize, message: &str) -> String {
    let offset = offset.min(text.len());
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[offset..].find('\n').map_or(text.len(), |i| offset + i);
    let line = &text[line_start..line_end];

    let mut table = String::new();
    let mut counts: Vec<(String, usize)> = Vec::new();
    for l in text[..line_start].lines() {
        let t = l.trim();
        if let Some(name) = t.strip_prefix("[[").and_then(|r| r.split("]]").next()) {
            let name = name.trim().to_owned();
            let n = match counts.iter_mut().find(|(k, _)| *k == name) {
                Some((_, n)) => {
                    *n += 1;
                    *n
                }
                None => {
                    counts.push((name.clone(), 0));
                    0
                }
            };
            table = format!("{name}[{n}]");
        } else if let Some(name) = t.strip_prefix('[').and_then(|r| r.split(']').next()) {
            table = name.trim().to_owned();
        }
    }

    // An unknown-field message names the key itself; prefer it to guessing from the line.
    let unknown = message
        .split("unknown field `")
        .nth(1)
        .and_then(|r| r.split('`').next())
        .map(str::to_owned);
    let in_line = offset - line_start;
    let key = unknown
        .or_else(|| key_of_offending_value(&text[offset..], message))
        .or_else(|| {
            // The key is the identifier right before the last `=` that precedes the offset.
            let head = &line[..in_line.min(line.len())];
            let eq = head.rfind('=')?;
            let k = head[..eq]
                .rsplit(['{', ','])
                .next()?
                .trim()
                .trim_matches('"');
            (!k.is_empty()).then(|| k.to_owned())
        });
    // `source = { kind = "serial", devise = ".." }`: the inline table's own key prefixes.
    let trimmed = line.trim_start();
    let inline = trimmed
        .split_once('=')
        .filter(|(_, rest)| rest.trim_start().starts_with('{'))
        .map(|(k, _)| k.trim().to_owned());
    let header_line = trimmed.starts_with('[');
    let mut parts: Vec<String> = Vec::new();
    if !table.is_empty() && !header_line {
        parts.push(table);
    }
    match (inline, key) {
        (Some(i), Some(k)) if i != k => {
            parts.push(i);
            parts.push(k);
        }
        (_, Some(k)) => parts.push(k),
        (Some(i), None) => parts.push(i),
        (None, None) if header_line => parts.push(trimmed.trim_matches(['[', ']']).to_owned()),
        (None, None) => {}
    }
    // `[]` or `"" = 1` would otherwise name the field as an empty string.
    parts.retain(|p| !p.is_empty());
    if parts.is_empty() {
        "?".to_owned()
    } else {
        parts.join(".")
    }
}

/// Inline tables (`source = { ... }`) are deserialised as a whole, so a type error inside
/// one carries the span of the table, not of the value. The message quotes the value
/// (`invalid type: string "three"`, ``integer `5` ``); find `key = <that value>` in the table.
fn key_of_offending_value(from_span: &str, message: &str) -> Option<String> {
    let rest = message.strip_prefix("invalid type: ")?;
    let literal = if let Some(r) = rest.strip_prefix("string \"") {
        format!("\"{}\"", r.split('"').next()?)
    } else {
        rest.split('`').nth(1)?.to_owned()
    };
    let table = &from_span[..from_span.find('}').map_or(from_span.len(), |i| i + 1)];
    let at = table.find(&literal)?;
    let head = table[..at].trim_end().strip_suffix('=')?;
    let key = head.rsplit(['{', ',']).next()?.trim().trim_matches('"');
    (!key.is_empty()).then(|| key.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Config, ConfigFileError> {
        let c = Config::from_toml(text, Path::new("test.toml"))?;
        c.validate(&Origin::File("test.toml".into()))?;
        Ok(c)
    }

    const GOOD: &str = r#"
[chain]
smoothing_window = 51

[[wheel]]
name = "FL"
index = 0
source = { kind = "serial", device = "/dev/ttyUSB0" }

[[wheel]]
name = "FR"
index = 1
source = { kind = "sim", seed = 3 }
"#;

    #[test]
    fn a_good_file_parses_with_defaults_filled_in() {
        let c = parse(GOOD).unwrap();
        assert_eq!(c.wheels.len(), 2);
        assert_eq!(c.chain, ChainSettings::default());
        assert_eq!(c.publish.service, SERVICE_NAME);
        assert!(matches!(
            c.wheels[0].source,
            SourceConfig::Serial {
                baud_rate: 921_600,
                ..
            }
        ));
    }

    #[test]
    fn an_unknown_top_level_key_names_file_and_field() {
        let e = parse("[publish]\nstale_afer_ms = 200\n").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("test.toml"), "{msg}");
        assert!(msg.contains("publish.stale_afer_ms"), "{msg}");
        assert!(matches!(e, ConfigFileError::Parse { line: 2, .. }), "{e:?}");
    }

    #[test]
    fn an_unknown_key_in_an_inline_source_table_is_named_with_its_path() {
        let text = GOOD.replace("device = ", "devise = ");
        let msg = parse(&text).unwrap_err().to_string();
        assert!(msg.contains("wheel[0].source"), "{msg}");
        assert!(msg.contains("devise"), "{msg}");
    }

    #[test]
    fn a_wrong_type_names_the_field_of_the_second_wheel() {
        let text = GOOD.replace("seed = 3", "seed = \"three\"");
        let msg = parse(&text).unwrap_err().to_string();
        assert!(msg.contains("wheel[1].source.seed"), "{msg}");
    }

    #[test]
    fn an_even_smoothing_window_is_rejected_by_validation() {
        let e = parse(&GOOD.replace("= 51", "= 50")).unwrap_err();
        match e {
            ConfigFileError::Invalid { field, .. } => assert_eq!(field, "chain.smoothing_window"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn an_edge_setting_out_of_range_is_named_by_its_path_under_chain() {
        let text = GOOD.replace(
            "[chain]\n",
            "[chain.edges]\ndetect_fraction = 1.5\n[chain]\n",
        );
        match parse(&text).unwrap_err() {
            ConfigFileError::Invalid { field, reason, .. } => {
                assert_eq!(field, "chain.edges.detect_fraction");
                assert!(reason.contains("1.5"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
        let c = Config::from_toml(
            "[chain.edges]\nstrain_edges = false\n",
            Path::new("test.toml"),
        )
        .unwrap();
        let chain = tire_dsp::ChainConfig::from(c.chain);
        assert!(!chain.edges.strain_edges);
        assert_eq!(
            tire_dsp::ChainConfig {
                edges: tire_dsp::EdgeConfig::default(),
                ..chain
            },
            tire_dsp::ChainConfig::default(),
            "the other settings keep the chain's defaults"
        );
    }

    #[test]
    fn a_sample_rate_no_sensor_can_send_is_rejected() {
        for rate in ["1.0", "1000000.0", "nan"] {
            let text = GOOD.replace("[chain]\n", &format!("[chain]\nsample_rate_hz = {rate}\n"));
            let e = parse(&text).unwrap_err();
            assert!(
                e.to_string().contains("chain.sample_rate_hz"),
                "{rate}: {e}"
            );
        }
        let text = GOOD.replace("[chain]\n", "[chain]\nsample_rate_hz = 4000.0\n");
        parse(&text).unwrap();
    }

    #[test]
    fn duplicate_wheel_indices_are_rejected() {
        let e = parse(&GOOD.replace("index = 1", "index = 0")).unwrap_err();
        assert!(e.to_string().contains("wheel[1].index"), "{e}");
    }

    const BLE: &str = r#"
[[wheel]]
name = "FL"
index = 0
source = { kind = "ble", address = "AA:BB:CC:DD:EE:01" }

[[wheel]]
name = "FR"
index = 1
source = { kind = "ble", node_id = 0x1234, adapter = "hci1" }
"#;

    #[test]
    fn a_ble_source_parses_with_a_hex_node_id_and_the_default_adapter() {
        let c = Config::from_toml(BLE, Path::new("test.toml")).unwrap();
        assert_eq!(
            c.wheels[0].source,
            SourceConfig::Ble {
                address: Some("AA:BB:CC:DD:EE:01".to_owned()),
                node_id: None,
                adapter: "hci0".to_owned(),
            }
        );
        assert_eq!(
            c.wheels[1].source,
            SourceConfig::Ble {
                address: None,
                node_id: Some(0x1234),
                adapter: "hci1".to_owned(),
            }
        );
        let r = parse(BLE);
        if cfg!(feature = "ble") {
            r.unwrap();
        } else {
            let msg = r.unwrap_err().to_string();
            assert!(msg.contains("wheel[0].source.kind"), "{msg}");
            assert!(msg.contains("cargo feature `ble`"), "{msg}");
        }
    }

    #[test]
    fn a_ble_source_needs_exactly_one_well_formed_node_reference() {
        for (from, to, field) in [
            (
                "address = \"AA:BB:CC:DD:EE:01\"",
                "address = \"AA:BB:CC:DD:EE:01\", node_id = 3",
                "wheel[0].source.address",
            ),
            (
                "address = \"AA:BB:CC:DD:EE:01\"",
                "adapter = \"hci0\"",
                "wheel[0].source.address",
            ),
            (
                "AA:BB:CC:DD:EE:01",
                "AA:BB:CC:DD:EE",
                "wheel[0].source.address",
            ),
            (
                "AA:BB:CC:DD:EE:01",
                "AA:BB:CC:DD:EE:0G",
                "wheel[0].source.address",
            ),
            (
                "adapter = \"hci1\"",
                "adapter = \"../x\"",
                // Without the feature, the first (valid) BLE wheel already stops validation.
                if cfg!(feature = "ble") {
                    "wheel[1].source.adapter"
                } else {
                    "wheel[0].source.kind"
                },
            ),
        ] {
            let text = BLE.replace(from, to);
            match parse(&text).unwrap_err() {
                ConfigFileError::Invalid { field: f, .. } => assert_eq!(f, field, "{to}"),
                other => panic!("{to}: {other:?}"),
            }
        }
        // One node cannot feed two wheels.
        let text = BLE.replace("node_id = 0x1234", "address = \"aa:bb:cc:dd:ee:01\"");
        let msg = parse(&text).unwrap_err().to_string();
        if cfg!(feature = "ble") {
            assert!(msg.contains("already read by wheel[0]"), "{msg}");
        }
    }

    #[test]
    fn the_demo_configuration_is_valid() {
        Config::demo().validate(&Origin::CommandLine).unwrap();
    }

    #[test]
    fn the_committed_example_file_is_valid() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/tire-daemon.toml");
        let c = Config::from_file(&path).unwrap();
        c.validate(&Origin::File(path)).unwrap();
    }
}
