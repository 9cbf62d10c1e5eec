//! What a wheel reports besides its samples: the payload of each estimate, how late its
//! samples arrive, whether its signal still looks like a rolling tire, and its status entry.

use tire_nn::FrictionEstimate;

use super::{Report, WheelProcessor};
use crate::payload::{EstimatePayload, WheelStatus, flags};

/// Lateness tracking lets the sensor clock run up to this much slower than the host clock
/// (crystal tolerance, ppm) before the drift itself would read as lateness.
const CLOCK_DRIFT_ALLOWANCE_PPM: u64 = 200;

/// A wheel whose received samples yield no contact-patch pass for this many revolution
/// periods is flagged implausible in its status (a stuck or constant sensor, a wheel at
/// standstill, a link that cuts every revolution): a rolling tire shows one pass per period,
/// so three missed in a row are not chance.
const IMPLAUSIBLE_AFTER_PERIODS: f64 = 3.0;
/// The same limit before any revolution period was measured, s.
const IMPLAUSIBLE_AFTER_NO_PERIOD_S: f64 = 1.0;
/// Bounds of that limit, s: not shorter than a few frames at high speed, and not so long at
/// walking pace (or after a pass whose period spanned an outage) that a stuck sensor goes
/// unnoticed for long.
const IMPLAUSIBLE_LIMIT_BOUNDS_S: (f64, f64) = (0.25, 3.0);

impl Report {
    /// `pushed` more samples reached the chain.
    pub(super) fn count_pushed(&mut self, pushed: usize) {
        self.next_sample += pushed as u64;
        self.samples_since_pass = self.samples_since_pass.saturating_add(pushed as u64);
    }

    /// Host time minus sensor time of the newest sample, compared with its running minimum.
    pub(super) fn update_lateness(&mut self, now_ns: u64) {
        let sensor_ns = (self.next_sample as f64 / self.sample_rate_hz * 1e9) as i64;
        let offset = now_ns as i64 - sensor_ns;
        let baseline = match self.baseline_offset_ns {
            None => offset,
            Some(b) => {
                let drift = (now_ns.saturating_sub(self.baseline_at_ns) / 1_000_000
                    * CLOCK_DRIFT_ALLOWANCE_PPM) as i64;
                (b + drift).min(offset)
            }
        };
        self.baseline_offset_ns = Some(baseline);
        self.baseline_at_ns = now_ns;
        self.lateness_ns = (offset - baseline) as u64;
    }

    pub(super) fn make_payload(&mut self, e: &FrictionEstimate, now_ns: u64) -> EstimatePayload {
        // The estimator's bits are the payload's low 16 bits (see `payload::flags`).
        let mut bits = u32::from(e.flags.bits());
        // The chain drops the pass a gap touches; the first estimate after it carries GAP so a
        // subscriber knows why a revolution is missing (its speed, from the period across the
        // gap, is unknown, so it is not VALID either unless an external speed is used).
        if std::mem::take(&mut self.gap_pending) {
            bits |= flags::GAP;
        }
        if self.lateness_ns > self.stale_after_ns {
            bits |= flags::STALE;
            bits &= !flags::VALID;
            self.counters.stale_estimates += 1;
        }
        let entry_s = self.origin_sample as f64 / self.sample_rate_hz + e.patch.entry_s;
        let f = e.features;
        let out = EstimatePayload {
            sensor_time_ns: (entry_s.max(0.0) * 1e9) as u64,
            monotonic_ns: now_ns,
            sequence: self.sequence,
            wheel: self.index,
            flags: bits,
            mu: e.mu,
            confidence: e.confidence,
            speed_mps: f.speed_mps,
            strain_peak_ue: f.strain_peak_ue,
            contact_length_m: f.contact_length_m,
            accel_pp_mps2: f.accel_pp_mps2,
            sigma_mps2: f.sigma_mps2,
            reserved: 0,
        };
        if e.flags.contains(tire_nn::EstimateFlags::IMPLAUSIBLE_PERIOD) {
            self.counters.implausible_periods += 1;
        }
        self.sequence += 1;
        self.counters.passes += 1;
        self.samples_since_pass = 0;
        if let Some(p) = e.patch.period_s.filter(|p| p.is_finite() && *p > 0.0) {
            self.last_period_s = Some(p);
        }
        self.last_estimate_ns = Some(now_ns);
        self.last_mu = e.mu;
        out
    }
}

impl WheelProcessor {
    /// True when the samples received for about three revolution
    /// periods (1 s before a period is known) yielded no contact-patch pass: the signal does
    /// not look like a rolling tire, so the wheel's last μ must not be trusted. Clears with
    /// the next pass.
    pub fn is_implausible(&self) -> bool {
        let (min_s, max_s) = IMPLAUSIBLE_LIMIT_BOUNDS_S;
        let limit_s = self
            .report
            .last_period_s
            .map_or(IMPLAUSIBLE_AFTER_NO_PERIOD_S, |p| {
                IMPLAUSIBLE_AFTER_PERIODS * p
            })
            .clamp(min_s, max_s);
        self.report.samples_since_pass as f64 > limit_s * self.report.sample_rate_hz
    }

    /// The status entry of this wheel at `now_ns`.
    pub fn status(&self, now_ns: u64) -> WheelStatus {
        let d = self.decoder.stats();
        WheelStatus {
            frames: d.frames,
            crc_errors: d.crc_errors,
            rejected_frames: self.report.counters.rejected_frames,
            gaps: d.gaps + self.reconnect_gaps,
            missing_samples: d.missing_samples + self.reconnect_missing_samples,
            passes: self.report.counters.passes,
            bytes: d.bytes,
            last_estimate_age_ns: self
                .report
                .last_estimate_ns
                .map_or(u64::MAX, |t| now_ns.saturating_sub(t)),
            last_mu: self.report.last_mu,
            source_state: self.state as u32,
            stale: u32::from(self.is_stale(now_ns)),
            configured: 1,
            implausible: u32::from(self.is_implausible()),
            reserved: 0,
            cobs_errors: d.cobs_errors,
            length_errors: d.length_errors,
            format_errors: d.format_errors,
            duplicates: d.duplicates,
            late_frames: d.reordered,
            sequence_mismatches: d.sequence_mismatches,
            resyncs: d.resyncs,
            discarded_bytes: d.discarded_bytes,
            restarts: self.report.counters.restarts,
            foreign_frames: self.report.counters.foreign_frames,
            evicted_streams: d.evicted_streams,
            implausible_periods: self.report.counters.implausible_periods,
        }
    }
}
