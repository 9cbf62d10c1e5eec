//! Fault injection for the live-daemon tests (`faults_*.rs`): a simulated sensor node that
//! writes real-time frames into a pseudo-terminal and damages its own byte stream on purpose,
//! keeping an exact log of which samples can no longer reach the daemon, plus a recorder of
//! everything the daemon publishes. Daemon start/stop and service names come from
//! `tests/common`.
#![allow(dead_code)]

mod live;
mod node;

// Each test binary uses a part of this module.
#[allow(unused_imports)]
pub use live::{
    LiveRun, Observed, flag_names, release_when_open, serial_config, valid_across_gaps,
    valid_or_only_late,
};
pub use node::FaultyNode;

/// What the node does wrong. Times are seconds of node time since streaming began.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// A clean reference stream.
    None,
    /// Each byte is XORed with a random non-zero mask with this probability.
    Corrupt { per_byte: f64 },
    /// Each byte is left out with this probability.
    DropBytes { per_byte: f64 },
    /// Every `every_frames` frames, a burst of 1..=`max_len` random bytes goes out first.
    GarbageBursts { every_frames: u64, max_len: usize },
    /// The node runs (and says it runs, in every header) at this rate.
    WrongRate { hz: u16 },
    /// Outputs one constant sample (the last good one) from `from_s` for `for_s`.
    Stuck { from_s: f64, for_s: f64 },
    /// Sends nothing from `at_s` for `for_s`; samples measured meanwhile are lost (the sample
    /// counter jumps), as when the radio link drops while the node keeps sampling.
    Pause { at_s: f64, for_s: f64 },
    /// The device disappears (pty closed, link removed) at `at_s` and a new one appears at
    /// the same path `for_s` later; the node's counters run on meanwhile.
    Unplug { at_s: f64, for_s: f64 },
    /// A random mix of every fault above that keeps the link up (corrupt and dropped bytes,
    /// garbage, lost frames, outages), plus duplicated and reordered frames, link stalls
    /// delivered late, and each of the four source flags of docs/protocol.md §2, at random
    /// frames: see [`CAMPAIGN_RATES`]. `rate` scales every probability.
    Campaign { rate: f64 },
}

/// Per-frame probabilities of the [`Fault::Campaign`] events, in this order: one corrupted
/// byte, a lost frame, a garbage burst before it, a duplicate, a swap with the next frame
/// (the first then arrives late), each of SENSOR_FAULT, SOURCE_OVERRUN, ACCEL_SATURATED,
/// STRAIN_CLIPPED, an outage of 10-40 frames, and a stall of 150-300 ms.
pub const CAMPAIGN_RATES: [f64; 11] = [
    0.002, 0.002, 0.001, 0.003, 0.002, 0.0015, 0.0015, 0.0015, 0.0015, 0.0004, 0.0003,
];

/// Counts of the campaign events a node injected.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Injected {
    /// Frames with one corrupted byte.
    pub corrupted: u64,
    /// Frames not sent.
    pub dropped: u64,
    /// Garbage bursts.
    pub garbage: u64,
    /// Frames sent twice in a row.
    pub duplicated: u64,
    /// Frames sent after their successor.
    pub reordered: u64,
    /// Frames carrying a source flag, per flag (SENSOR_FAULT, SOURCE_OVERRUN,
    /// ACCEL_SATURATED, STRAIN_CLIPPED).
    pub flagged: [u64; 4],
    /// Outages (runs of frames not sent).
    pub outages: u64,
    /// Stalls (frames held back, then sent in a burst).
    pub stalls: u64,
}

/// One wheel's simulated node.
#[derive(Debug, Clone, Copy)]
pub struct NodeSpec {
    /// Wheel byte (and daemon wheel index).
    pub wheel: u8,
    /// Constant speed on cement, km/h.
    pub speed_kmh: f64,
    /// Simulator seed.
    pub seed: u64,
    /// The fault.
    pub fault: Fault,
}

/// What happened to one frame on its way out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fate {
    /// Sent untouched after an untouched delimiter: the daemon must receive it.
    Intact,
    /// Its bytes (or the delimiter before it) were damaged, or it was not sent: lost.
    Lost,
}

/// Log of one frame.
#[derive(Debug, Clone, Copy)]
pub struct FrameLog {
    /// Sample counter of its first sample.
    pub first_sample: u64,
    /// Samples in it.
    pub samples: u64,
    /// Fate.
    pub fate: Fate,
}

/// Everything a node did.
#[derive(Debug, Default)]
pub struct NodeLog {
    /// Every frame, in order.
    pub frames: Vec<FrameLog>,
    /// Sample ranges `[a, b)` the node never framed (pauses, unplugged time).
    pub skipped: Vec<(u64, u64)>,
    /// Sample range `[a, b)` of constant output (stuck sensor).
    pub stuck: Option<(u64, u64)>,
    /// Garbage bursts sent.
    pub garbage_bursts: u64,
    /// Bytes changed or dropped on purpose.
    pub damaged_bytes: u64,
    /// Host time the device re-appeared (unplug), ns on `tire_daemon::monotonic_ns`.
    pub replugged_ns: Option<u64>,
    /// Host time the device disappeared (unplug) or the pause began, ns.
    pub outage_start_ns: Option<u64>,
    /// Sample rate the node ran at.
    pub rate_hz: f64,
    /// Sample ranges `[a, b)` of intact frames carrying a source flag (docs/protocol.md §2).
    pub flagged: Vec<(u64, u64)>,
    /// Sample ranges `[a, b)` of intact frames written more than 100 ms (the stale timeout)
    /// after they were due.
    pub late: Vec<(u64, u64)>,
    /// Campaign events injected.
    pub injected: Injected,
}

impl NodeLog {
    /// Samples the decoder must report missing: lost frames and skipped samples between the
    /// first and the last intact frame (losses after the last one are never seen).
    pub fn expected_missing_samples(&self) -> u64 {
        let (Some(first), Some(last)) = (
            self.frames.iter().position(|f| f.fate == Fate::Intact),
            self.frames.iter().rposition(|f| f.fate == Fate::Intact),
        ) else {
            return 0;
        };
        let lo = self.frames[first].first_sample;
        let hi = self.frames[last].first_sample;
        let lost: u64 = self.frames[first..=last]
            .iter()
            .filter(|f| f.fate == Fate::Lost)
            .map(|f| f.samples)
            .sum();
        let skipped: u64 = self
            .skipped
            .iter()
            .filter(|(a, _)| *a > lo && *a < hi)
            .map(|(a, b)| b - a)
            .sum();
        lost + skipped
    }

    /// Sample ranges `[a, b)` the daemon never saw.
    pub fn lost_ranges(&self) -> Vec<(u64, u64)> {
        let mut r: Vec<(u64, u64)> = self
            .frames
            .iter()
            .filter(|f| f.fate == Fate::Lost)
            .map(|f| (f.first_sample, f.first_sample + f.samples))
            .collect();
        r.extend(self.skipped.iter().copied());
        r
    }

    /// Lost frames.
    pub fn lost_frames(&self) -> usize {
        self.frames.iter().filter(|f| f.fate == Fate::Lost).count()
    }
}
