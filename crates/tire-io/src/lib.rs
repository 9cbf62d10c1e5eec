//! # tire-io — how bytes from the tyre reach the chain, and how runs are recorded
//!
//! The in-tyre sensor node streams frames (protocol v1, `docs/protocol.md`): a 16-byte header
//! with version, data id, node id, wheel, flags, sequence counter, sample rate and the counter
//! of the first sample; the samples in one of two [`Layout`]s (layout 1: up to 27 samples of
//! ADXL372 x/y/z counts plus strain; layout 2: up to 74 samples of radial count and strain,
//! 12 bits each); and a CRC-32C, COBS-framed with `0x00` delimiters so a receiver re-aligns
//! after garbage. [`airtime`] computes what each layout costs on a BLE radio.
//!
//! * [`Encoder`] (node side) and the sans-io [`Decoder`] (receiver side) are `no_std` and
//!   allocation-free: fixed buffers, bounded memory whatever the input, never a panic.
//!   The decoder is two stages: a [`framer::Framer`] (COBS, CRC, length and layout checks:
//!   bytes → frames) and a [`track::StreamTracker`] (per-stream counters: gaps with the
//!   number of missing samples, duplicates, reordering, restarts), which a recording's
//!   frames enter directly. Both count what they see; [`DecoderStats`] holds both sets.
//! * With feature `std` (default): [`serial::SerialSource`] (a tty read on its own thread
//!   into a bounded queue, reopened with backoff when the device goes away),
//!   [`record::Recorder`] / [`record::Replay`] (MCAP), [`node::SensorNode`] (a paced writer
//!   that frames any iterator of [`RawSample`]s) and the JSON records of features and
//!   estimates ([`records`]).
//! * With feature `sim`: `sim`, simulated sensor nodes (tire-sim samples through the
//!   encoder, onto a pseudo-terminal).
//!
//! Not implemented: a BLE source through BlueZ (an optional `ble` feature with the `bluer`
//! crate was planned); today BLE data must arrive through a dongle or UART bridge as a
//! serial device.
//!
//! ```
//! use tire_io::{Continuity, Decoder, Encoder, EncoderConfig, RawSample, WheelPosition};
//!
//! let mut encoder = Encoder::new(EncoderConfig {
//!     wheel: WheelPosition::REAR_LEFT,
//!     ..EncoderConfig::default()
//! })
//! .unwrap();
//! let mut wire = Vec::new();
//! for i in 0..270 {
//!     let sample = RawSample::from_si([0.0, 0.0, 250.0], 120.0 + i as f32);
//!     if let Some(frame) = encoder.push(sample) {
//!         wire.extend_from_slice(frame.as_bytes());
//!     }
//! }
//! let mut decoder = Decoder::default();
//! let mut samples = 0;
//! for item in decoder.feed(&wire) {
//!     let decoded = item.unwrap();
//!     assert!(matches!(decoded.continuity, Continuity::First | Continuity::InOrder));
//!     samples += decoded.frame.samples().len();
//! }
//! assert_eq!(samples, 270);
//! ```
#![cfg_attr(not(any(test, feature = "std")), no_std)]

pub mod airtime;
pub mod decode;
pub mod encode;
pub mod framer;
pub mod protocol;
pub mod track;
mod unstuff;

#[cfg(feature = "std")]
pub mod node;
#[cfg(feature = "std")]
pub mod record;
#[cfg(feature = "std")]
pub mod records;
#[cfg(feature = "std")]
pub mod serial;
#[cfg(feature = "sim")]
pub mod sim;

pub use decode::{
    Continuity, DEFAULT_STALE_AFTER_NS, DecodedFrame, Decoder, DecoderConfig, DecoderStats,
    FrameError, Freshness, Watchdog,
};
pub use encode::{Encoder, EncoderConfig, EncoderConfigError, WireFrame};
pub use protocol::{
    ChainBlock, Frame, FrameFlags, FrameHeader, Layout, MAX_SAMPLES_PER_FRAME, MAX_WIRE_FRAME_LEN,
    ParseError, RawSample, WheelPosition,
};
