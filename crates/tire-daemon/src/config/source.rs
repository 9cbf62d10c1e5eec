//! `source = { kind = .., .. }` of a `[[wheel]]`: the four kinds of source and how the table
//! is read.
//!
//! Serde's internally tagged enums buffer the table before they look at `kind`, and the
//! buffered values no longer know their path: a wrong type would be reported at
//! `wheel[1].source` instead of `wheel[1].source.seed`. So the table is read as one struct
//! holding every kind's keys, each value deserialised (and located) where it stands, and
//! `kind` then picks its keys.

use std::path::PathBuf;

use serde::Deserialize;
use serde::de::Error as _;
use serde::de::value::Error;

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

/// A wheel's source: `source = { kind = "serial", device = "/dev/ttyUSB0" }`. Read through
/// one struct of every kind's keys (see the module comment) so that an error names the
/// value's own path.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(try_from = "SourceTable")]
pub enum SourceConfig {
    /// A serial device (BLE central dongle, UART bridge, or a pty).
    Serial {
        /// Device path, e.g. `/dev/ttyUSB0`.
        device: PathBuf,
        /// Baud rate (ignored by ptys and USB CDC devices).
        baud_rate: u32,
    },
    /// An MCAP recording of raw frames written by the daemon or `tire`.
    Mcap {
        /// Recording file.
        path: PathBuf,
        /// Replay pace.
        pace: ReplayPace,
        /// Wheel index in the recording to replay (default: this wheel's `index`).
        recorded_wheel: Option<u32>,
    },
    /// A node over Bluetooth LE through BlueZ (cargo feature `ble`; GATT profile in
    /// `docs/protocol.md`). Exactly one of `address` and `node_id`.
    Ble {
        /// The node's Bluetooth address, `AA:BB:CC:DD:EE:FF`.
        address: Option<String>,
        /// Or: the node id in its identity characteristic, found by scanning for the service.
        node_id: Option<u16>,
        /// BlueZ adapter.
        adapter: String,
    },
    /// The built-in simulated sensor node: simulator + frame encoder writing to a pty master,
    /// the daemon reading the slave through the same serial path as real hardware.
    Sim {
        /// Scenario.
        scenario: SimScenario,
        /// Initial speed, km/h.
        speed_kmh: f32,
        /// Simulator seed.
        seed: u64,
        /// Distance of this wheel behind the front axle, m (wheelbase for a rear wheel): it
        /// starts that much further back and meets the road (and the brakes) that much later.
        axle_offset_m: f32,
        /// Start a new run (next seed) when one ends, until the daemon stops.
        repeat: bool,
        /// Stream at sensor pace (`true`) or as fast as the pty takes bytes.
        realtime: bool,
        /// Frame layout the simulated node sends (`docs/protocol.md`): 1 (x/y/z + strain,
        /// 27 samples per frame) or 2 (radial + strain packed, 74 samples per frame).
        layout: u8,
    },
}

/// The frame layout a simulated node sends unless configured.
impl SourceConfig {
    /// Whether the source delivers samples at their sample rate (a device, a node, a paced
    /// simulation or replay), so that a count of samples is also a time; a replay or a
    /// simulation run as fast as possible is not.
    pub fn paced_in_real_time(&self) -> bool {
        match self {
            Self::Serial { .. } | Self::Ble { .. } => true,
            Self::Mcap { pace, .. } => *pace == ReplayPace::Recorded,
            Self::Sim { realtime, .. } => *realtime,
        }
    }
}

pub(super) fn default_layout() -> u8 {
    tire_io::Layout::Full.data_id()
}

/// `kind` of a source table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum SourceKind {
    Serial,
    Mcap,
    Ble,
    Sim,
}

impl SourceKind {
    /// The keys a table of this kind may hold besides `kind`.
    fn keys(self) -> &'static [&'static str] {
        match self {
            Self::Serial => &["device", "baud_rate"],
            Self::Mcap => &["path", "pace", "recorded_wheel"],
            Self::Ble => &["address", "node_id", "adapter"],
            Self::Sim => &[
                "scenario",
                "speed_kmh",
                "seed",
                "axle_offset_m",
                "repeat",
                "realtime",
                "layout",
            ],
        }
    }
}

/// A source table as written: every key of every kind (see the module comment).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SourceTable {
    kind: SourceKind,
    device: Option<PathBuf>,
    baud_rate: Option<u32>,
    path: Option<PathBuf>,
    pace: Option<ReplayPace>,
    recorded_wheel: Option<u32>,
    address: Option<String>,
    node_id: Option<u16>,
    adapter: Option<String>,
    scenario: Option<SimScenario>,
    speed_kmh: Option<f32>,
    seed: Option<u64>,
    axle_offset_m: Option<f32>,
    repeat: Option<bool>,
    realtime: Option<bool>,
    layout: Option<u8>,
}

impl SourceTable {
    /// The first key given that belongs to another kind, as serde words an unknown field.
    fn check_keys(&self) -> Result<(), Error> {
        let given = [
            ("device", self.device.is_some()),
            ("baud_rate", self.baud_rate.is_some()),
            ("path", self.path.is_some()),
            ("pace", self.pace.is_some()),
            ("recorded_wheel", self.recorded_wheel.is_some()),
            ("address", self.address.is_some()),
            ("node_id", self.node_id.is_some()),
            ("adapter", self.adapter.is_some()),
            ("scenario", self.scenario.is_some()),
            ("speed_kmh", self.speed_kmh.is_some()),
            ("seed", self.seed.is_some()),
            ("axle_offset_m", self.axle_offset_m.is_some()),
            ("repeat", self.repeat.is_some()),
            ("realtime", self.realtime.is_some()),
            ("layout", self.layout.is_some()),
        ];
        let allowed = self.kind.keys();
        match given
            .iter()
            .find(|(key, set)| *set && !allowed.contains(key))
        {
            Some((key, _)) => Err(Error::unknown_field(key, allowed)),
            None => Ok(()),
        }
    }
}

impl TryFrom<SourceTable> for SourceConfig {
    type Error = Error;

    fn try_from(t: SourceTable) -> Result<Self, Error> {
        t.check_keys()?;
        Ok(match t.kind {
            SourceKind::Serial => Self::Serial {
                device: t.device.ok_or_else(|| Error::missing_field("device"))?,
                baud_rate: t.baud_rate.unwrap_or(921_600),
            },
            SourceKind::Mcap => Self::Mcap {
                path: t.path.ok_or_else(|| Error::missing_field("path"))?,
                pace: t.pace.unwrap_or(ReplayPace::Recorded),
                recorded_wheel: t.recorded_wheel,
            },
            SourceKind::Ble => Self::Ble {
                address: t.address,
                node_id: t.node_id,
                adapter: t.adapter.unwrap_or_else(|| "hci0".to_owned()),
            },
            SourceKind::Sim => Self::Sim {
                scenario: t.scenario.unwrap_or(SimScenario::PaperBraking),
                speed_kmh: t.speed_kmh.unwrap_or(35.0),
                seed: t.seed.unwrap_or(0),
                axle_offset_m: t.axle_offset_m.unwrap_or(0.0),
                repeat: t.repeat.unwrap_or(false),
                realtime: t.realtime.unwrap_or(true),
                layout: t.layout.unwrap_or_else(default_layout),
            },
        })
    }
}
