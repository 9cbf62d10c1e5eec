//! MCAP recording and replay.
//!
//! Topics, per wheel `W` (`FL`, `FR`, `RL`, `RR`, …):
//!
//! | topic | message encoding | schema | payload |
//! |---|---|---|---|
//! | `/tire/W/frames` | `x-tire-frame-v1` | `tire_io.Frame.v1` (encoding `x-tire-frame-v1`, data = layout text) | the un-stuffed frame exactly as covered by its CRC: 16-byte header, samples, CRC-32C (`docs/protocol.md`) |
//! | `/tire/W/features` | `json` | `tire_io.FeatureRecord` (`jsonschema`) | [`FeatureRecord`] |
//! | `/tire/W/estimate` | `json` | `tire_io.EstimateRecord` (`jsonschema`) | [`EstimateRecord`] |
//!
//! The MCAP `sequence` of a frame message is the frame's sequence counter; `publish_time` is
//! the time of the frame's first sample on the node's clock (ns); `log_time` is what the
//! caller passes (arrival time for live data, sample time for simulated data).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use mcap::records::MessageHeader;

mod bounded;
use bounded::{BoundedReader, Item, Want};

use crate::protocol::{Frame, MAX_FRAME_LEN, ParseError, WheelPosition};
use crate::records::{
    ESTIMATE_JSON_SCHEMA, ESTIMATE_SCHEMA_NAME, EstimateRecord, FEATURES_JSON_SCHEMA,
    FEATURES_SCHEMA_NAME, FeatureRecord, NonFinite,
};

/// Message and schema encoding of raw frame channels.
pub const FRAME_ENCODING: &str = "x-tire-frame-v1";
/// Schema name of raw frame channels.
pub const FRAME_SCHEMA_NAME: &str = "tire_io.Frame.v1";
/// Schema data of raw frame channels: a plain-text summary of the layout.
pub const FRAME_SCHEMA_TEXT: &str = "tire-io sensor frame v1 (docs/protocol.md), little-endian, \
un-stuffed (no COBS, no delimiter): u8 version=1, u8 data_id (1 or 2), u16 node_id, u8 wheel, \
u8 flags, u16 sequence, u16 sample_rate_hz, u32 first_sample, u8 sample_count, u8 reserved=0; \
then sample_count samples: data_id 1 (1..=27 samples): i16 accel_x, i16 accel_y, i16 accel_z \
[ADXL372 counts, 0.1 g], i16 strain [0.5 microstrain]; data_id 2 (1..=74 samples): one 24-bit \
little-endian word, bits 0-11 radial accel_z count, bits 12-23 strain [1 microstrain], both \
12-bit two's complement; then u32 CRC-32C (Castagnoli) over all preceding bytes.";

/// Kind of an MCAP channel written by the [`Recorder`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum ChannelKind {
    /// Raw frames.
    Frames,
    /// Feature vectors.
    Features,
    /// Friction estimates.
    Estimate,
}

impl ChannelKind {
    fn suffix(self) -> &'static str {
        match self {
            Self::Frames => "frames",
            Self::Features => "features",
            Self::Estimate => "estimate",
        }
    }
}

/// A JSON record type with a channel of its own: what recording and replay need of it.
trait JsonRecord: serde::Serialize + serde::de::DeserializeOwned {
    /// The channel kind the records go on.
    const KIND: ChannelKind;
    /// Wheel position byte of the record.
    fn wheel(&self) -> u8;
    /// Time of the record on the stream's sample clock, s (the MCAP publish time).
    fn time_s(&self) -> f64;
    /// Every number finite, else the first field that is not.
    fn check(&self) -> Result<(), NonFinite>;
}

/// Both record types carry their wheel and time in fields of those names.
macro_rules! json_record {
    ($record:ty, $kind:expr) => {
        impl JsonRecord for $record {
            const KIND: ChannelKind = $kind;
            fn wheel(&self) -> u8 {
                self.wheel
            }
            fn time_s(&self) -> f64 {
                self.time_s
            }
            fn check(&self) -> Result<(), NonFinite> {
                self.validate()
            }
        }
    };
}

json_record!(FeatureRecord, ChannelKind::Features);
json_record!(EstimateRecord, ChannelKind::Estimate);

/// Topic name of a channel (`/tire/FL/frames`, …).
pub fn topic(wheel: WheelPosition, kind: ChannelKind) -> String {
    format!("/tire/{}/{}", wheel.short_name(), kind.suffix())
}

/// Errors while recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The output file could not be created.
    #[error("cannot create recording {path}: {source}")]
    Create {
        /// Path.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The MCAP writer failed (I/O or format).
    #[error("MCAP write failed: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A record held NaN or infinity; it was not written (counted in
    /// [`RecorderStats::rejected_non_finite`]).
    #[error("record for wheel {wheel} rejected: {source}")]
    NonFinite {
        /// Wheel of the record.
        wheel: WheelPosition,
        /// Which field.
        source: NonFinite,
    },
    /// JSON encoding failed.
    #[error("JSON encoding failed: {0}")]
    Json(#[from] serde_json::Error),
    /// The recorder was already finished.
    #[error("recorder already finished")]
    Finished,
}

/// Chunk compression of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// zstd (default; what Foxglove and the PyPI reader expect).
    Zstd,
    /// LZ4.
    Lz4,
    /// Uncompressed chunks.
    None,
}

/// Consuming builder of a [`Recorder`].
#[derive(Debug, Clone)]
pub struct RecorderBuilder {
    compression: Compression,
    chunk_size_bytes: u64,
    profile: String,
}

impl Default for RecorderBuilder {
    fn default() -> Self {
        Self {
            compression: Compression::Zstd,
            chunk_size_bytes: 1 << 20,
            profile: String::new(),
        }
    }
}

impl RecorderBuilder {
    /// Builder with zstd chunks of 1 MiB.
    pub fn new() -> Self {
        Self::default()
    }
    /// Chunk compression.
    pub fn compression(mut self, compression: Compression) -> Self {
        self.compression = compression;
        self
    }
    /// Target uncompressed chunk size, bytes.
    pub fn chunk_size_bytes(mut self, bytes: u64) -> Self {
        self.chunk_size_bytes = bytes;
        self
    }
    /// MCAP profile string (empty by default: no ROS profile applies).
    pub fn profile(mut self, profile: impl Into<String>) -> Self {
        self.profile = profile.into();
        self
    }

    /// Creates (truncates) `path` and starts a recording.
    pub fn create(self, path: impl AsRef<Path>) -> Result<Recorder<BufWriter<File>>, RecordError> {
        let path = path.as_ref();
        let file = File::create(path).map_err(|source| RecordError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        self.create_on(BufWriter::new(file))
    }

    /// Starts a recording on any seekable writer.
    pub fn create_on<W: Write + Seek>(self, w: W) -> Result<Recorder<W>, RecordError> {
        let compression = match self.compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        };
        let writer = mcap::WriteOptions::new()
            .compression(compression)
            .chunk_size(Some(self.chunk_size_bytes))
            .profile(self.profile)
            .library(concat!("tire-io ", env!("CARGO_PKG_VERSION")))
            .create(w)?;
        Ok(Recorder {
            writer: Some(writer),
            channels: BTreeMap::new(),
            schemas: [None; 3],
            sequences: BTreeMap::new(),
            stats: RecorderStats::default(),
        })
    }
}

/// Counters of a [`Recorder`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RecorderStats {
    /// Frames written.
    pub frames: u64,
    /// Feature records written.
    pub features: u64,
    /// Estimate records written.
    pub estimates: u64,
    /// Records refused because a number was NaN or infinite.
    pub rejected_non_finite: u64,
}

/// An MCAP recording in progress. Close it with [`Recorder::finish`]; dropping it finishes
/// the file too, but swallows any error.
pub struct Recorder<W: Write + Seek> {
    writer: Option<mcap::Writer<W>>,
    channels: BTreeMap<(WheelPosition, ChannelKind), u16>,
    schemas: [Option<u16>; 3],
    sequences: BTreeMap<(WheelPosition, ChannelKind), u32>,
    stats: RecorderStats,
}

impl<W: Write + Seek> std::fmt::Debug for Recorder<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("channels", &self.channels.len())
            .field("stats", &self.stats)
            .finish()
    }
}

impl<W: Write + Seek> Recorder<W> {
    /// Counters so far.
    pub fn stats(&self) -> &RecorderStats {
        &self.stats
    }

    fn channel(&mut self, wheel: WheelPosition, kind: ChannelKind) -> Result<u16, RecordError> {
        if let Some(&id) = self.channels.get(&(wheel, kind)) {
            return Ok(id);
        }
        let writer = self.writer.as_mut().ok_or(RecordError::Finished)?;
        let slot = kind as usize;
        let schema_id = match self.schemas[slot] {
            Some(id) => id,
            None => {
                let id = match kind {
                    ChannelKind::Frames => writer.add_schema(
                        FRAME_SCHEMA_NAME,
                        FRAME_ENCODING,
                        FRAME_SCHEMA_TEXT.as_bytes(),
                    )?,
                    ChannelKind::Features => writer.add_schema(
                        FEATURES_SCHEMA_NAME,
                        "jsonschema",
                        FEATURES_JSON_SCHEMA.as_bytes(),
                    )?,
                    ChannelKind::Estimate => writer.add_schema(
                        ESTIMATE_SCHEMA_NAME,
                        "jsonschema",
                        ESTIMATE_JSON_SCHEMA.as_bytes(),
                    )?,
                };
                self.schemas[slot] = Some(id);
                id
            }
        };
        let encoding = match kind {
            ChannelKind::Frames => FRAME_ENCODING,
            _ => "json",
        };
        let mut metadata = BTreeMap::new();
        metadata.insert("wheel".to_string(), wheel.0.to_string());
        metadata.insert("wheel_name".to_string(), wheel.short_name().to_string());
        let id = writer.add_channel(schema_id, &topic(wheel, kind), encoding, &metadata)?;
        self.channels.insert((wheel, kind), id);
        Ok(id)
    }

    fn write(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<(), RecordError> {
        let writer = self.writer.as_mut().ok_or(RecordError::Finished)?;
        writer.write_to_known_channel(
            &MessageHeader {
                channel_id,
                sequence,
                log_time: log_time_ns,
                publish_time: publish_time_ns,
            },
            data,
        )?;
        Ok(())
    }

    /// Records a frame on its wheel's frame channel at `log_time_ns`.
    pub fn write_frame(&mut self, log_time_ns: u64, frame: &Frame) -> Result<(), RecordError> {
        let id = self.channel(frame.header.wheel, ChannelKind::Frames)?;
        let mut bytes = [0u8; MAX_FRAME_LEN];
        let n = frame.write_bytes(&mut bytes);
        let publish_ns = (frame.header.first_sample_time_s() * 1e9) as u64;
        self.write(
            id,
            u32::from(frame.header.sequence),
            log_time_ns,
            publish_ns,
            &bytes[..n],
        )?;
        self.stats.frames += 1;
        Ok(())
    }

    fn next_sequence(&mut self, wheel: WheelPosition, kind: ChannelKind) -> u32 {
        let s = self.sequences.entry((wheel, kind)).or_insert(0);
        let out = *s;
        *s = s.wrapping_add(1);
        out
    }

    /// Records a feature vector. NaN or infinity is refused and counted.
    pub fn write_features(
        &mut self,
        log_time_ns: u64,
        record: &FeatureRecord,
    ) -> Result<(), RecordError> {
        self.write_json(log_time_ns, record)?;
        self.stats.features += 1;
        Ok(())
    }

    /// Records an estimate. NaN or infinity is refused and counted.
    pub fn write_estimate(
        &mut self,
        log_time_ns: u64,
        record: &EstimateRecord,
    ) -> Result<(), RecordError> {
        self.write_json(log_time_ns, record)?;
        self.stats.estimates += 1;
        Ok(())
    }

    /// The JSON channels' common path: refuse (and count) a record that fails validation,
    /// else serialise it onto its wheel's channel with the next sequence number.
    fn write_json<T: JsonRecord>(
        &mut self,
        log_time_ns: u64,
        record: &T,
    ) -> Result<(), RecordError> {
        let (kind, wheel) = (T::KIND, WheelPosition(record.wheel()));
        if let Err(source) = record.check() {
            self.stats.rejected_non_finite += 1;
            return Err(RecordError::NonFinite { wheel, source });
        }
        let json = serde_json::to_vec(record)?;
        let id = self.channel(wheel, kind)?;
        let seq = self.next_sequence(wheel, kind);
        let publish_ns = (record.time_s() * 1e9) as u64;
        self.write(id, seq, log_time_ns, publish_ns, &json)
    }

    /// Writes an MCAP metadata record (e.g. the scenario of a simulated run).
    pub fn write_metadata(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        let writer = self.writer.as_mut().ok_or(RecordError::Finished)?;
        writer.write_metadata(&mcap::records::Metadata {
            name: name.to_string(),
            metadata,
        })?;
        Ok(())
    }

    /// Writes the last chunk, indexes and summary, and returns the counters.
    pub fn finish(mut self) -> Result<RecorderStats, RecordError> {
        let mut writer = self.writer.take().ok_or(RecordError::Finished)?;
        writer.finish()?;
        // Flush the BufWriter now so a write error surfaces here rather than in Drop.
        writer.into_inner().flush().map_err(mcap::McapError::from)?;
        Ok(self.stats)
    }
}

impl<W: Write + Seek> Drop for Recorder<W> {
    fn drop(&mut self) {
        if let Some(mut writer) = self.writer.take() {
            // Fallback only: errors cannot be reported from Drop; call `finish()` to see them.
            let _ = writer.finish();
        }
    }
}

/// Errors while replaying.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The recording could not be opened.
    #[error("cannot open recording {path}: {source}")]
    Open {
        /// Path.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The recording cannot be read past `offset_bytes`: damaged, truncated, not MCAP, or the
    /// device failed. Every message yielded before this error is intact; nothing follows it.
    #[error(
        "recording {path}: unreadable from byte {offset_bytes} of {len_bytes} \
         ({messages} messages read before): {source}"
    )]
    Damaged {
        /// Path (`<reader>` for [`Replay::from_reader`]).
        path: PathBuf,
        /// Bytes of the file handed to the parser when the damage was found.
        offset_bytes: u64,
        /// Size of the file, bytes.
        len_bytes: u64,
        /// Messages read before the damage (all topics, known or not).
        messages: u64,
        /// What is wrong.
        source: Damage,
    },
    /// A frame message did not parse.
    #[error("bad frame on {topic} (MCAP sequence {sequence}): {source}")]
    BadFrame {
        /// Topic.
        topic: String,
        /// MCAP sequence of the message.
        sequence: u32,
        /// Why.
        source: ParseError,
    },
    /// A JSON record parsed but holds a non-finite number (e.g. `1e39` overflows f32 to
    /// infinity); it is skipped and counted ([`Replay::rejected_non_finite`]).
    #[error("record on {topic} rejected: {source}")]
    NonFinite {
        /// Topic.
        topic: String,
        /// Which field.
        source: NonFinite,
    },
    /// A JSON message did not parse.
    #[error("bad JSON on {topic}: {source}")]
    BadJson {
        /// Topic.
        topic: String,
        /// Why.
        source: serde_json::Error,
    },
}

impl ReplayError {
    /// Whether the error ends the replay ([`ReplayError::Open`], [`ReplayError::Damaged`]);
    /// the others concern one message, and the replay goes on with the next.
    pub fn is_fatal(&self) -> bool {
        matches!(self, Self::Open { .. } | Self::Damaged { .. })
    }
}

/// What is wrong with a damaged recording ([`ReplayError::Damaged`]).
#[derive(Debug, thiserror::Error)]
pub enum Damage {
    /// The MCAP structure is broken (bad magic, a record longer than the file, a CRC
    /// mismatch, the file ends inside a record, a message on an undeclared channel, …).
    #[error("{0}")]
    Mcap(mcap::McapError),
    /// A length field inside a record claims more bytes than the record holds.
    #[error("{what}: length {len} exceeds the {available} bytes left in its record")]
    LengthField {
        /// Which field.
        what: &'static str,
        /// Length the field claims, bytes.
        len: u64,
        /// Bytes left in the record, bytes.
        available: u64,
    },
    /// The MCAP parser gave up on malformed input with a panic (contained).
    #[error("the MCAP parser failed on malformed input: {0}")]
    ParserPanic(String),
    /// Reading the file failed.
    #[error("read failed: {0}")]
    Io(std::io::Error),
}

/// MCAP metadata records by name: `{name: {key: value}}`.
pub type MetadataRecords = BTreeMap<String, BTreeMap<String, String>>;

/// Reads the MCAP metadata records of a recording, with the same bounds as [`Replay`]. Chunks
/// are skipped, not decompressed.
///
/// On damage the error comes with the metadata read before it.
pub fn read_metadata(
    path: impl AsRef<Path>,
) -> Result<MetadataRecords, (ReplayError, MetadataRecords)> {
    let path = path.as_ref();
    let (file, len_bytes) = open_file(path).map_err(|e| (e, BTreeMap::new()))?;
    let mut reader = BoundedReader::new(BufReader::new(file), len_bytes, Want::Metadata);
    let mut out = BTreeMap::new();
    let mut records = 0u64;
    while let Some(item) = reader.next_item() {
        match item {
            Ok(Item::Metadata(m)) => {
                records += 1;
                out.insert(m.name, m.metadata);
            }
            Ok(Item::Message(_)) => {}
            Err(source) => {
                let e = ReplayError::Damaged {
                    path: path.to_path_buf(),
                    offset_bytes: reader.offset_bytes(),
                    len_bytes,
                    messages: records,
                    source,
                };
                return Err((e, out));
            }
        }
    }
    Ok(out)
}

fn open_file(path: &Path) -> Result<(File, u64), ReplayError> {
    let open_error = |source| ReplayError::Open {
        path: path.to_path_buf(),
        source,
    };
    let file = File::open(path).map_err(open_error)?;
    let len_bytes = file.metadata().map_err(open_error)?.len();
    Ok((file, len_bytes))
}

/// One message of a recording, decoded.
#[derive(Debug, Clone, PartialEq)]
#[allow(
    clippy::large_enum_variant,
    reason = "moved once per message; boxing the frame would allocate per frame on replay"
)]
pub enum ReplayItem {
    /// A raw frame.
    Frame(Frame),
    /// A feature vector.
    Features(FeatureRecord),
    /// An estimate.
    Estimate(EstimateRecord),
}

/// A replayed message with its times.
#[derive(Debug, Clone, PartialEq)]
pub struct Replayed {
    /// MCAP log time, ns.
    pub log_time_ns: u64,
    /// MCAP publish time, ns.
    pub publish_time_ns: u64,
    /// Topic.
    pub topic: String,
    /// The message.
    pub item: ReplayItem,
}

/// Replay speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// Yield messages as fast as they are read.
    AsFastAsPossible,
    /// Sleep so that log times are reproduced in wall-clock time, scaled by `speed`
    /// (1.0 = recorded pace, 2.0 = twice as fast).
    Recorded {
        /// Speed factor, > 0.
        speed: f64,
    },
}

/// Streams a recording back, message by message in file order, without loading it whole.
/// Messages on topics this crate does not know are skipped.
///
/// A damaged file ends the replay with one [`ReplayError::Damaged`] after the intact messages
/// before the damage; memory stays bounded by the file's size whatever the file holds (see the
/// reading rules in `docs/protocol.md`, section 5).
pub struct Replay<R: Read> {
    reader: BoundedReader<R>,
    path: PathBuf,
    len_bytes: u64,
    messages: u64,
    pace: Pace,
    start: Option<(Instant, u64)>,
    rejected_non_finite: u64,
}

impl Replay<BufReader<File>> {
    /// Opens a recording file.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, ReplayError> {
        let path = path.as_ref();
        let (file, len_bytes) = open_file(path)?;
        let mut replay = Self::from_reader(BufReader::new(file), len_bytes);
        replay.path = path.to_path_buf();
        Ok(replay)
    }
}

impl<R: Read> Replay<R> {
    /// Replays from any reader that holds `len_bytes` bytes (a record longer than that is
    /// damage, and no read asks for more).
    pub fn from_reader(reader: R, len_bytes: u64) -> Self {
        Self {
            reader: BoundedReader::new(reader, len_bytes, Want::Messages),
            path: PathBuf::from("<reader>"),
            len_bytes,
            messages: 0,
            pace: Pace::AsFastAsPossible,
            start: None,
            rejected_non_finite: 0,
        }
    }

    /// The recording's path (`<reader>` for [`Replay::from_reader`]).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// JSON records skipped so far because a number was not finite.
    pub fn rejected_non_finite(&self) -> u64 {
        self.rejected_non_finite
    }

    /// Sets the pace (default as fast as possible).
    pub fn pace(mut self, pace: Pace) -> Self {
        self.pace = pace;
        self
    }

    /// Only the frames, with their log times.
    pub fn frames(self) -> impl Iterator<Item = Result<(u64, Frame), ReplayError>> {
        self.filter_map(|r| match r {
            Ok(Replayed {
                log_time_ns,
                item: ReplayItem::Frame(f),
                ..
            }) => Some(Ok((log_time_ns, f))),
            Ok(_) => None,
            Err(e) => Some(Err(e)),
        })
    }

    /// The JSON channels' common path: parse a record, then refuse (and count) one that fails
    /// validation.
    fn read_json<T: JsonRecord>(&mut self, topic: &str, data: &[u8]) -> Result<T, ReplayError> {
        let record: T = serde_json::from_slice(data).map_err(|source| ReplayError::BadJson {
            topic: topic.to_owned(),
            source,
        })?;
        record.check().map_err(|source| {
            self.rejected_non_finite += 1;
            ReplayError::NonFinite {
                topic: topic.to_owned(),
                source,
            }
        })?;
        Ok(record)
    }

    fn wait_for(&mut self, log_time_ns: u64) {
        let Pace::Recorded { speed } = self.pace else {
            return;
        };
        let (t0, log0) = *self.start.get_or_insert((Instant::now(), log_time_ns));
        let offset_s = log_time_ns.saturating_sub(log0) as f64 * 1e-9 / speed.max(1e-9);
        let due = t0 + Duration::from_secs_f64(offset_s);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
    }
}

impl<R: Read> Iterator for Replay<R> {
    type Item = Result<Replayed, ReplayError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let message = match self.reader.next_item()? {
                Ok(Item::Message(m)) => m,
                Ok(Item::Metadata(_)) => continue,
                Err(source) => {
                    return Some(Err(ReplayError::Damaged {
                        path: self.path.clone(),
                        offset_bytes: self.reader.offset_bytes(),
                        len_bytes: self.len_bytes,
                        messages: self.messages,
                        source,
                    }));
                }
            };
            self.messages += 1;
            let topic = message.channel.topic.clone();
            let schema = message.channel.schema.as_ref().map(|s| s.name.as_str());
            let item = match schema {
                Some(FRAME_SCHEMA_NAME) => match Frame::parse(&message.data) {
                    Ok(f) => ReplayItem::Frame(f),
                    Err(source) => {
                        return Some(Err(ReplayError::BadFrame {
                            topic,
                            sequence: message.sequence,
                            source,
                        }));
                    }
                },
                Some(FEATURES_SCHEMA_NAME) => match self.read_json(&topic, &message.data) {
                    Ok(r) => ReplayItem::Features(r),
                    Err(e) => return Some(Err(e)),
                },
                Some(ESTIMATE_SCHEMA_NAME) => match self.read_json(&topic, &message.data) {
                    Ok(r) => ReplayItem::Estimate(r),
                    Err(e) => return Some(Err(e)),
                },
                _ => continue,
            };
            self.wait_for(message.log_time);
            return Some(Ok(Replayed {
                log_time_ns: message.log_time,
                publish_time_ns: message.publish_time,
                topic,
                item,
            }));
        }
    }
}
