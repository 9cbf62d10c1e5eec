//! Strain edges (stage 4 of the [module doc](super)): the steepest rise and fall of the strain
//! gauge's step at the patch, accepted only where the step stands clear of the strain noise
//! and of the strain's own slopes inside the patch.

use super::slope::{CachedSlope, OddSlope, steepest};
use super::tuning::{
    STRAIN_EDGE_DOMINANCE, STRAIN_EDGE_FRACTION, STRAIN_EDGE_SNR, STRAIN_NOISE_SAMPLES,
};
use crate::history::History;

/// What a strain edge must beat, for one pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct StrainGate {
    /// Smallest slope a strain edge may have, µε per sample.
    pub floor: f64,
}

impl StrainGate {
    /// The gate of a pass whose threshold crossings are `entry`, `exit`, timed with the wide
    /// radial half-width `h` (`h = window_fraction × duration / 2`); leaves the strain
    /// derivative of the pass in `kernel`.
    pub(super) fn of<const H: usize>(
        hist: &History<H>,
        entry: u64,
        exit: u64,
        h: u64,
        window_fraction: f32,
        kernel: &mut CachedSlope,
    ) -> Self {
        let pc = exit - entry;
        // Strain noise from the first differences of the in-patch plateau (white noise:
        // var(Δ) = 2σ²); the middle half of the crossings, at most STRAIN_NOISE_SAMPLES.
        let (q_lo, q_hi) = (
            entry + pc / 4,
            (exit - pc / 4).min(entry + pc / 4 + STRAIN_NOISE_SAMPLES),
        );
        let mut d2 = 0.0f64;
        for i in q_lo..q_hi {
            let d = (hist.strain(i + 1) - hist.strain(i)) as f64;
            d2 += d * d;
        }
        let noise = libm::sqrt(d2 / (2.0 * (q_hi - q_lo).max(1) as f64));
        // The patch duration `h` was scaled from.
        let scale = (h as f64 / window_fraction as f64) * 2.0;
        let hs = (libm::round(STRAIN_EDGE_FRACTION * scale) as u64).clamp(2, h - 1);
        // The steepest strain slope inside the patch (middle half, every `hs` samples): an
        // edge must stand out against it, so a strain that is smooth but not a step at the
        // patch (drift, a slow oscillation, another load case) is not taken for one.
        let line = kernel.get(hs);
        let strain = |i: u64| hist.strain(i);
        let mut inner = 0.0f64;
        let mut c = (entry + pc / 4).max(hs + 1);
        while c + hs + 1 < exit - pc / 4 {
            inner = inner.max(libm::fabs(line.at(&strain, c)));
            c += hs;
        }
        let floor =
            (STRAIN_EDGE_SNR * noise * line.noise_gain()).max(STRAIN_EDGE_DOMINANCE * inner);
        Self { floor }
    }

    /// The strain edge within `radial ± h` (clipped to `[lo, hi]`): steepest rise (`sign` +1)
    /// or fall (−1) of the strain on the linear derivative `line` of half-width `hs`; `None` unless
    /// that slope exceeds the floor: no gauge, a dead channel or a strain without a step at
    /// the patch give none.
    pub(super) fn edge<const H: usize>(
        &self,
        hist: &History<H>,
        radial: f64,
        (lo, hi): (u64, u64),
        h: u64,
        line: &OddSlope,
        sign: f32,
    ) -> Option<f64> {
        let c = libm::round(radial) as u64;
        let (a, b) = (c.saturating_sub(h).max(lo), (c + h).min(hi));
        if a >= b {
            return None;
        }
        let strain = |i: u64| hist.strain(i);
        let (pos, slope) = steepest(&strain, a, b, line, sign);
        (sign as f64 * slope as f64 > self.floor && (pos - radial).abs() <= h as f64).then_some(pos)
    }
}
