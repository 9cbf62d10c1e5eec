//! The wire contract of the daemon: the payloads it publishes over iceoryx2 and the service
//! settings every process must use when it opens them.
//!
//! Everything here is `#[repr(C)]` with fixed-size fields only and explicit padding, so a C,
//! C++ or Python (ctypes) reader sees the same bytes. `python/tirefriction/ipc.py` mirrors these
//! types field for field and returns the same `type_name()`; `docs/ipc.md` documents them.
//! A change of layout must change the type name (the `v1`/`v2` suffix), so that iceoryx2 refuses to
//! connect an old reader to a new writer instead of letting it misread the bytes.

use iceoryx2::prelude::ZeroCopySend;

/// Default name of the publish-subscribe service that carries [`EstimatePayload`]s. An event
/// service of the same name signals [`EVENT_ESTIMATE`] after every estimate.
pub const SERVICE_NAME: &str = "tire/friction";

/// Default name of the publish-subscribe service that carries [`DaemonStatus`] (about 10 Hz).
/// An event service of the same name signals [`EVENT_STATUS`].
pub const STATUS_SERVICE_NAME: &str = "tire/friction/status";

/// Number of wheel slots in [`DaemonStatus`]: a passenger car.
pub const MAX_WHEELS: usize = 4;

/// Iceoryx2 quality-of-service settings of the estimate service. Every process that opens the
/// service (daemon, Rust and Python subscribers) uses these exact numbers: iceoryx2 refuses to
/// open a service whose settings are below the caller's, and a subscriber left at the iceoryx2
/// default buffer of 2 silently loses estimates.
pub mod qos {
    /// Subscriber buffer, samples. Four wheels at 50 km/h give 28 estimates/s, so 64 holds
    /// more than two seconds of output for a subscriber that is slow to wake up.
    pub const SUBSCRIBER_BUFFER_SIZE: usize = 64;
    /// Samples a subscriber may ask to receive on connecting (one second at 50 km/h, 4 wheels).
    pub const HISTORY_SIZE: usize = 28;
    /// Samples a subscriber may hold at once.
    pub const SUBSCRIBER_MAX_BORROWED_SAMPLES: usize = 4;
    /// Subscribers of the service.
    pub const MAX_SUBSCRIBERS: usize = 16;
    /// One publisher: a second daemon on the same service fails to start instead of
    /// interleaving two sequence counters.
    pub const MAX_PUBLISHERS: usize = 1;
    /// Processes (nodes) that may open the service.
    pub const MAX_NODES: usize = 20;
    /// Status service subscriber buffer (2 s at 10 Hz).
    pub const STATUS_BUFFER_SIZE: usize = 20;
    /// Status service history: the newest status, so a subscriber sees the state at once.
    pub const STATUS_HISTORY_SIZE: usize = 1;
    /// Listeners of each event service.
    pub const MAX_LISTENERS: usize = 16;
    /// Notifiers of each event service.
    pub const MAX_NOTIFIERS: usize = 2;
    /// Largest event id used ([`super::EVENT_STATUS`]).
    pub const EVENT_ID_MAX_VALUE: usize = 2;
}

/// Event id notified on the estimate event service after each published estimate.
pub const EVENT_ESTIMATE: usize = 1;
/// Event id notified on the status event service after each published status.
pub const EVENT_STATUS: usize = 2;

/// Bits of [`EstimatePayload::flags`]. The low 16 bits are exactly
/// [`tire_nn::EstimateFlags`] (one set of bit values across the estimator, the Python
/// package's `EstimateFlag` and this payload); bits from 16 up are the daemon's own. Stable IPC
/// values: bits are only ever added.
pub mod flags {
    use tire_nn::EstimateFlags as E;

    /// The estimate is usable: features trusted by the chain, inside the training domain,
    /// confidence above the model threshold, and not [`STALE`].
    pub const VALID: u32 = E::VALID.bits() as u32;
    /// A feature lay outside the model's training bounds (clamped); μ is an extrapolation.
    pub const OUT_OF_DOMAIN: u32 = E::OUT_OF_DOMAIN.bits() as u32;
    /// The source marked a sample of the pass window saturated (±200 g).
    pub const SATURATED: u32 = E::SATURATED.bits() as u32;
    /// A raw sample of the pass window reached the clip level.
    pub const CLIPPED: u32 = E::CLIPPED.bits() as u32;
    /// Samples were lost (sequence or sample-counter gap) in this pass's window or since the
    /// previous estimate of this wheel, or the chain had just started. The chain drops the pass
    /// a gap cuts, so the estimate after it carries this flag (a revolution is missing before
    /// it); only the revolution that touches the gap is affected.
    pub const GAP: u32 = E::GAP.bits() as u32;
    /// No speed: no revolution period yet (first pass, first after a gap) and no external
    /// speed, so V and W are unknown.
    pub const NO_SPEED: u32 = E::NO_SPEED.bits() as u32;
    /// A NaN/∞ input sample in the pass window was replaced.
    pub const NON_FINITE: u32 = E::NON_FINITE.bits() as u32;
    /// Confidence below the model threshold (μ between two known surfaces).
    pub const LOW_CONFIDENCE: u32 = E::LOW_CONFIDENCE.bits() as u32;
    /// V came from an external speed rather than the revolution period.
    pub const EXTERNAL_SPEED: u32 = E::EXTERNAL_SPEED.bits() as u32;
    /// No previous contact-patch entry (first pass or first after a gap).
    pub const NO_PERIOD: u32 = E::NO_PERIOD.bits() as u32;
    /// The node flagged a sample this estimate rests on (`SENSOR_FAULT` or `SOURCE_OVERRUN`,
    /// docs/protocol.md §2): in its pass window or, when V comes from the period, since the
    /// pass that starts the period.
    pub const SENSOR_FAULT: u32 = E::SENSOR_FAULT.bits() as u32;
    /// The revolution period contradicts the wheel's recent history by more than 1.2 g
    /// braking or accelerating allows: a missed or spurious contact-patch pass.
    pub const IMPLAUSIBLE_PERIOD: u32 = E::IMPLAUSIBLE_PERIOD.bits() as u32;
    /// The revolution period could not be checked: the first since the chain (re)started.
    pub const UNVERIFIED_PERIOD: u32 = E::UNVERIFIED_PERIOD.bits() as u32;
    /// On the model's default calibration (no calibration of this installation) and not a
    /// pass the model can stand behind on an unknown installation (docs/calibration.md).
    pub const UNCALIBRATED: u32 = E::UNCALIBRATED.bits() as u32;
    /// Daemon: the samples of this pass reached the daemon more than `stale_after_ms` later
    /// than timely samples do (a link stall delivered them in a late burst), so μ describes
    /// road the tire has long left. Never set together with [`VALID`].
    pub const STALE: u32 = 1 << 16;

    /// Names of the flags set in `bits`, in bit order: the names of [`tire_nn::EstimateFlags`]
    /// (the one table of flag names) for the low 16 bits, then the daemon's own (`STALE`).
    pub fn names(bits: u32) -> impl Iterator<Item = &'static str> {
        let low = E::from_bits_truncate((bits & 0xFFFF) as u16);
        low.iter_names()
            .map(|(name, _)| name)
            .chain((bits & STALE != 0).then_some("STALE"))
    }

    /// Every bit this payload defines: the estimator's and the daemon's own.
    pub const ALL: u32 = E::all().bits() as u32 | STALE;
}

/// One friction estimate as published: one contact-patch pass (one revolution) of one wheel,
/// built from the estimator's [`tire_nn::FrictionEstimate`].
///
/// Its iceoryx2 type name is `tire_friction::FrictionEstimate::v1`: the name the layout was
/// published under, which every subscriber (Rust, the Python `ipc` mirror, C) matches, so it
/// stays until the layout itself changes.
///
/// 64 bytes, 8-byte aligned, no implicit padding. Times are nanoseconds: `sensor_time_ns` on
/// the sensor's own clock (its sample counter divided by the sample rate), `monotonic_ns` on
/// the daemon host's `CLOCK_MONOTONIC` when the bytes that completed the pass were received.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("tire_friction::FrictionEstimate::v1")]
pub struct EstimatePayload {
    /// Sensor time of the contact-patch entry of this pass, ns since the sensor's sample 0.
    pub sensor_time_ns: u64,
    /// Host `CLOCK_MONOTONIC` when the bytes that completed this pass were received (the
    /// serial read returned; for a replay, when the loop took the frame), ns: `now −
    /// monotonic_ns` is the estimate's age since its data arrived.
    pub monotonic_ns: u64,
    /// Per-wheel sequence number, starting at 0 and incremented by one for every published
    /// estimate of this wheel (flagged ones included): a jump means the subscriber lost one.
    pub sequence: u64,
    /// Wheel index 0..4 (0 FL, 1 FR, 2 RL, 3 RR by convention; see the daemon config).
    pub wheel: u32,
    /// [`flags`] bits.
    pub flags: u32,
    /// Friction coefficient μ estimated for this pass, in [0, 1].
    pub mu: f32,
    /// Confidence of the estimate in [0, 1] (from the model's domain check).
    pub confidence: f32,
    /// Feature `V`: speed, m/s.
    pub speed_mps: f32,
    /// Feature `eps_peak`: peak strain of the pass, µε.
    pub strain_peak_ue: f32,
    /// Feature `W`: contact-patch length, m.
    pub contact_length_m: f32,
    /// Feature `A_pp`: peak-to-peak smoothed radial acceleration, m/s².
    pub accel_pp_mps2: f32,
    /// Feature `sigma`: high-frequency residual standard deviation, m/s².
    pub sigma_mps2: f32,
    /// Explicit padding to 64 bytes; always 0.
    pub reserved: u32,
}

impl EstimatePayload {
    /// True when [`flags::VALID`] is set.
    #[inline]
    pub fn is_valid(&self) -> bool {
        self.flags & flags::VALID != 0
    }

    /// Sensor time in seconds.
    #[inline]
    pub fn sensor_time_s(&self) -> f64 {
        self.sensor_time_ns as f64 * 1e-9
    }
}

/// State of one wheel's data source, as carried in [`WheelStatus::source_state`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SourceState {
    /// Slot not configured.
    #[default]
    Unused = 0,
    /// Opening the device / waiting for the first bytes.
    Connecting = 1,
    /// Bytes are arriving.
    Streaming = 2,
    /// The device was lost; the source retries with back-off.
    Disconnected = 3,
    /// A finite source (a recording) reached its end.
    Finished = 4,
    /// The source failed for good (see the daemon log).
    Failed = 5,
    /// BLE: looking for the node (BlueZ discovery, or waiting for BlueZ to know it).
    Scanning = 6,
    /// BLE: `Connect` to the node is under way.
    BleConnecting = 7,
    /// BLE: the link is up; services, identity and subscription are being set up.
    BleConnected = 8,
    /// BLE: subscribed to the frame characteristic, no notification yet (the first one
    /// turns the wheel `Streaming`).
    Notifying = 9,
}

impl SourceState {
    /// Decodes the IPC value; unknown values map to `None`.
    pub fn from_u32(value: u32) -> Option<Self> {
        Some(match value {
            0 => Self::Unused,
            1 => Self::Connecting,
            2 => Self::Streaming,
            3 => Self::Disconnected,
            4 => Self::Finished,
            5 => Self::Failed,
            6 => Self::Scanning,
            7 => Self::BleConnecting,
            8 => Self::BleConnected,
            9 => Self::Notifying,
            _ => return None,
        })
    }

    /// Lower-case name for logs and the status printout.
    pub fn name(self) -> &'static str {
        match self {
            Self::Unused => "unused",
            Self::Connecting => "connecting",
            Self::Streaming => "streaming",
            Self::Disconnected => "disconnected",
            Self::Finished => "finished",
            Self::Failed => "failed",
            Self::Scanning => "scanning",
            Self::BleConnecting => "ble-connecting",
            Self::BleConnected => "ble-connected",
            Self::Notifying => "notifying",
        }
    }
}

/// Per-wheel counters and health in [`DaemonStatus`]. 184 bytes, no implicit padding.
///
/// v2 (from v1): `rejected_frames` after `crc_errors`; `implausible` and `reserved` at the end.
/// v3 (from v2): the v2 fields unchanged, then one counter per further reason a block, frame
/// or period is discarded (`cobs_errors` … `implausible_periods`), so that every discard of
/// the decoder and of the wheel shows here.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("tire_friction::WheelStatus::v3")]
pub struct WheelStatus {
    /// Frames decoded.
    pub frames: u64,
    /// Frames rejected by the CRC check (counted and skipped).
    pub crc_errors: u64,
    /// Frames decoded intact (counted in `frames`) but contradicting the configuration — a
    /// header sample rate other than the chain's, or a wheel position other than this
    /// slot's — and so never fed to the chain. Non-zero means a mis-configured or swapped
    /// node: its μ would be wrong (V and W scale with the rate), so none is published.
    pub rejected_frames: u64,
    /// Sequence/sample-counter gaps seen.
    pub gaps: u64,
    /// Samples lost in those gaps.
    pub missing_samples: u64,
    /// Contact-patch passes (= estimates published for this wheel).
    pub passes: u64,
    /// Bytes received from the source.
    pub bytes: u64,
    /// Age of the last published estimate at status time, ns; `u64::MAX` if none yet.
    pub last_estimate_age_ns: u64,
    /// μ of the last published estimate (NaN if none).
    pub last_mu: f32,
    /// [`SourceState`] as `u32`.
    pub source_state: u32,
    /// 1 when no valid (intact and accepted) frame arrived for more than `stale_after_ms`
    /// (or never): the wheel
    /// publishes nothing new and its last μ must not be used.
    pub stale: u32,
    /// 1 when this slot is configured.
    pub configured: u32,
    /// 1 while the samples received produced no contact-patch pass for about 3 revolution
    /// periods (1 s before a period is known; limit bounded to 0.25–3 s): a stuck or constant
    /// sensor, a wheel standing still, or a link that cuts every revolution. Frames may keep
    /// arriving (`stale` = 0), but no μ comes and the last one must not be trusted. Back to
    /// 0 with the next pass.
    pub implausible: u32,
    /// Explicit padding to 88 bytes; always 0.
    pub reserved: u32,
    /// Blocks whose COBS encoding was invalid (a corrupted or truncated frame), skipped.
    pub cobs_errors: u64,
    /// Blocks too long (no delimiter within 237 bytes), too short, or with a sample count
    /// that disagrees with their length, skipped.
    pub length_errors: u64,
    /// CRC-valid frames with an unsupported version or data id, a zero sample rate or an
    /// out-of-range sample, skipped.
    pub format_errors: u64,
    /// Intact frames dropped because they repeat one already delivered (sequence number seen
    /// in the replay window). Not in `frames`.
    pub duplicates: u64,
    /// Intact frames dropped because they arrived after a later one (their samples were
    /// already counted in `missing_samples`). Not in `frames`.
    pub late_frames: u64,
    /// Frames accepted whose samples followed on but whose sequence number did not.
    pub sequence_mismatches: u64,
    /// Times the decoder discarded bytes to re-align on the next delimiter.
    pub resyncs: u64,
    /// Bytes thrown away by those resyncs.
    pub discarded_bytes: u64,
    /// Node restarts seen (counters reset): the chain started afresh each time.
    pub restarts: u64,
    /// Intact frames of a second stream (another node id or wheel byte) on this wheel's
    /// source, skipped; the wheel follows the first stream it saw.
    pub foreign_frames: u64,
    /// Streams the decoder evicted from its table (more than it tracks at once appeared).
    pub evicted_streams: u64,
    /// Revolution periods inconsistent with the wheel's recent history (a missed or
    /// spurious contact-patch pass, see `IMPLAUSIBLE_PERIOD` in docs/ipc.md): each such
    /// estimate was published flagged, never VALID.
    pub implausible_periods: u64,
}

/// The daemon's status, published about every 100 ms. 768 bytes, no implicit padding.
///
/// v2 (from v1): [`WheelStatus`] v2. v3 (from v2): [`WheelStatus`] v3.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("tire_friction::DaemonStatus::v3")]
pub struct DaemonStatus {
    /// Host `CLOCK_MONOTONIC` at publication, ns.
    pub monotonic_ns: u64,
    /// Status sequence number (0, 1, 2, ...).
    pub sequence: u64,
    /// Time since the daemon started processing, ns.
    pub uptime_ns: u64,
    /// Configured wheels (slots `0..wheel_count` of `wheels` may be used; see `configured`).
    pub wheel_count: u32,
    /// Explicit padding; always 0.
    pub reserved: u32,
    /// One entry per wheel slot.
    pub wheels: [WheelStatus; MAX_WHEELS],
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, offset_of, size_of};

    // The Python mirror and docs/ipc.md quote these offsets; a change here must change both
    // and the version suffix of the type names.
    #[test]
    fn estimate_payload_layout_is_the_documented_one() {
        assert_eq!(size_of::<EstimatePayload>(), 64);
        assert_eq!(align_of::<EstimatePayload>(), 8);
        assert_eq!(offset_of!(EstimatePayload, sensor_time_ns), 0);
        assert_eq!(offset_of!(EstimatePayload, monotonic_ns), 8);
        assert_eq!(offset_of!(EstimatePayload, sequence), 16);
        assert_eq!(offset_of!(EstimatePayload, wheel), 24);
        assert_eq!(offset_of!(EstimatePayload, flags), 28);
        assert_eq!(offset_of!(EstimatePayload, mu), 32);
        assert_eq!(offset_of!(EstimatePayload, confidence), 36);
        assert_eq!(offset_of!(EstimatePayload, speed_mps), 40);
        assert_eq!(offset_of!(EstimatePayload, strain_peak_ue), 44);
        assert_eq!(offset_of!(EstimatePayload, contact_length_m), 48);
        assert_eq!(offset_of!(EstimatePayload, accel_pp_mps2), 52);
        assert_eq!(offset_of!(EstimatePayload, sigma_mps2), 56);
        assert_eq!(offset_of!(EstimatePayload, reserved), 60);
    }

    #[test]
    fn status_layout_is_the_documented_one() {
        assert_eq!(size_of::<WheelStatus>(), 184);
        assert_eq!(align_of::<WheelStatus>(), 8);
        assert_eq!(offset_of!(WheelStatus, frames), 0);
        assert_eq!(offset_of!(WheelStatus, crc_errors), 8);
        assert_eq!(offset_of!(WheelStatus, rejected_frames), 16);
        assert_eq!(offset_of!(WheelStatus, gaps), 24);
        assert_eq!(offset_of!(WheelStatus, missing_samples), 32);
        assert_eq!(offset_of!(WheelStatus, passes), 40);
        assert_eq!(offset_of!(WheelStatus, bytes), 48);
        assert_eq!(offset_of!(WheelStatus, last_estimate_age_ns), 56);
        assert_eq!(offset_of!(WheelStatus, last_mu), 64);
        assert_eq!(offset_of!(WheelStatus, source_state), 68);
        assert_eq!(offset_of!(WheelStatus, stale), 72);
        assert_eq!(offset_of!(WheelStatus, configured), 76);
        assert_eq!(offset_of!(WheelStatus, implausible), 80);
        assert_eq!(offset_of!(WheelStatus, reserved), 84);
        assert_eq!(offset_of!(WheelStatus, cobs_errors), 88);
        assert_eq!(offset_of!(WheelStatus, length_errors), 96);
        assert_eq!(offset_of!(WheelStatus, format_errors), 104);
        assert_eq!(offset_of!(WheelStatus, duplicates), 112);
        assert_eq!(offset_of!(WheelStatus, late_frames), 120);
        assert_eq!(offset_of!(WheelStatus, sequence_mismatches), 128);
        assert_eq!(offset_of!(WheelStatus, resyncs), 136);
        assert_eq!(offset_of!(WheelStatus, discarded_bytes), 144);
        assert_eq!(offset_of!(WheelStatus, restarts), 152);
        assert_eq!(offset_of!(WheelStatus, foreign_frames), 160);
        assert_eq!(offset_of!(WheelStatus, evicted_streams), 168);
        assert_eq!(offset_of!(WheelStatus, implausible_periods), 176);
        assert_eq!(size_of::<DaemonStatus>(), 32 + 4 * 184);
        assert_eq!(offset_of!(DaemonStatus, wheels), 32);
    }

    #[test]
    fn type_names_carry_the_layout_version() {
        // SAFETY-free: `type_name` is an `unsafe fn` only because implementors promise a
        // unique name; calling it has no preconditions.
        #[allow(unsafe_code)]
        let names = unsafe {
            [
                EstimatePayload::type_name(),
                WheelStatus::type_name(),
                DaemonStatus::type_name(),
            ]
        };
        assert_eq!(names[0], "tire_friction::FrictionEstimate::v1");
        assert_eq!(names[1], "tire_friction::WheelStatus::v3");
        assert_eq!(names[2], "tire_friction::DaemonStatus::v3");
    }

    #[test]
    fn flag_bits_are_the_estimators_plus_stale_above_them() {
        assert_eq!(flags::VALID, 1);
        assert_eq!(flags::GAP, 1 << 4);
        assert_eq!(
            flags::ALL & 0xFFFF,
            u32::from(tire_nn::EstimateFlags::all().bits()),
            "the low 16 bits are tire_nn::EstimateFlags"
        );
        assert_eq!(flags::ALL >> 16, 1, "STALE is the daemon's only own bit");
        // Every bit has exactly one name, taken from the estimator's flag type.
        for bit in (0..32).map(|i| 1u32 << i) {
            let names: Vec<_> = flags::names(bit).collect();
            assert_eq!(
                names.len(),
                usize::from(flags::ALL & bit != 0),
                "bit {bit:#x}"
            );
        }
        assert_eq!(
            flags::names(flags::VALID | flags::GAP | flags::STALE).collect::<Vec<_>>(),
            ["VALID", "GAP", "STALE"]
        );
    }

    #[test]
    fn source_state_round_trips_through_u32() {
        for s in [
            SourceState::Unused,
            SourceState::Connecting,
            SourceState::Streaming,
            SourceState::Disconnected,
            SourceState::Finished,
            SourceState::Failed,
            SourceState::Scanning,
            SourceState::BleConnecting,
            SourceState::BleConnected,
            SourceState::Notifying,
        ] {
            assert_eq!(SourceState::from_u32(s as u32), Some(s));
        }
        assert_eq!(SourceState::from_u32(99), None);
    }
}
