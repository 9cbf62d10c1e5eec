//! Contact-patch edge detection: one [`ContactPatch`] per pass of the sensor through the patch.
//!
//! Two stages, both allocation-free:
//!
//! 1. **Coarse detection** on the smoothed radial acceleration `y`. An off-patch level `R`
//!    follows `y` with a time constant of 1/40 of the revolution period (fast enough to follow
//!    the ±1 g gravity wobble, which changes `y` by at most g·ω·τ = v/40·g/v·… ≈ 0.16 g within τ
//!    slower than the edge itself) and is frozen inside the patch. The centripetal level `C`
//!    (≈ v²/r) is the mean of `y` over about two revolutions, where gravity averages out. A
//!    pass starts when `y` falls more than `C/2` below `R` and ends when it comes back above
//!    that line. No fixed g levels: every threshold scales with the measured `C`, so the same
//!    code runs from 5 to 60 km/h. A candidate is kept only if its duration is plausible
//!    against the previous passes (or, before the first pass, against the speed implied by
//!    `C`), which rejects single-sample spikes: the 51-sample smoothing turns a spike into a
//!    short shallow dip.
//! 2. **Edge timing.** The entry is the steepest fall and the exit the steepest rise (SPEC §3),
//!    but *not* of the 51-smoothed signal: at 30–50 km/h that window is as wide as the edge
//!    pulses and its slope extrema move inward by 10–20 % of the patch. The slope is instead a
//!    local least-squares (Savitzky–Golay order 1/2) derivative of the 3-point-median raw
//!    signal over a window scaled to the patch: `2h+1 ≈ edge_window_fraction × patch length`
//!    (clamped to 7…`max` samples). The median removes single-sample spikes without moving a
//!    monotone edge. The extremum is refined to sub-sample precision by a parabola through the
//!    three slope values around it.

use crate::history::History;

/// One pass of the sensor through the contact patch.
///
/// Times are seconds since the chain (or detector) started, with sub-sample resolution; they
/// refer to the *input* time axis (the smoothing lag is already taken out).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactPatch {
    /// Entry: steepest fall of the radial acceleration, s.
    pub entry_s: f64,
    /// Exit: steepest rise of the radial acceleration, s.
    pub exit_s: f64,
    /// Slope at the entry (negative), m/s³.
    pub entry_slope_mps3: f32,
    /// Slope at the exit (positive), m/s³.
    pub exit_slope_mps3: f32,
    /// Largest smoothed radial acceleration in the pass window before the entry (leading-edge
    /// pulse), m/s².
    pub entry_peak_mps2: f32,
    /// Largest smoothed radial acceleration in the pass window after the exit (trailing-edge
    /// pulse), m/s².
    pub exit_peak_mps2: f32,
    /// Smallest smoothed radial acceleration between entry and exit, m/s².
    pub min_mps2: f32,
    /// Time since the previous entry, s; `None` for the first pass or after a gap.
    pub period_s: Option<f64>,
}

impl ContactPatch {
    /// Time spent in the patch, `exit_s − entry_s`, s.
    #[inline]
    pub fn duration_s(&self) -> f64 {
        self.exit_s - self.entry_s
    }
}

/// Tuning of the edge detector. Defaults suit the SPEC sensor; nothing here is a g level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeConfig {
    /// Sample rate, Hz.
    pub sample_rate_hz: f32,
    /// Rolling circumference, m: used only to guess the revolution period from the centripetal
    /// level before the first two entries have been seen.
    pub circumference_m: f32,
    /// Edge-timing derivative window as a fraction of the patch duration.
    pub edge_window_fraction: f32,
    /// Largest edge-timing derivative window, samples (odd).
    pub max_edge_window: usize,
}

impl Default for EdgeConfig {
    fn default() -> Self {
        Self {
            sample_rate_hz: 8000.0,
            circumference_m: 1.99,
            edge_window_fraction: 0.15,
            max_edge_window: 51,
        }
    }
}

/// A detected pass: the patch and the pass window the features are taken over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectedPass {
    /// Edge times and levels.
    pub patch: ContactPatch,
    /// First sample index of the pass window (entry minus one patch length).
    pub window_start: u64,
    /// One past the last sample index of the pass window (exit plus one patch length).
    pub window_end: u64,
    /// True when the whole window was available (no gap or start-up inside it).
    pub window_complete: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Off,
    In { entry: u64, min: f32 },
    Tail { entry: u64, exit: u64, ready_at: u64 },
}

/// Streaming contact-patch detector over a [`History`] of smoothed and raw samples.
#[derive(Debug, Clone)]
pub struct EdgeDetector {
    config: EdgeConfig,
    fs: f64,
    /// Liner radius guess, m (circumference / 2π × 0.95), only for the start-up period guess.
    radius_m: f32,
    initialised: bool,
    /// Off-patch level `R`, m/s² (frozen inside the patch).
    level: f32,
    /// Centripetal level `C`, m/s².
    centripetal: f32,
    phase: Phase,
    /// Smoothed revolution period, s.
    period_est_s: Option<f64>,
    /// Smoothed patch duration, samples.
    patch_est: Option<f64>,
    last_entry_s: Option<f64>,
}

/// Typical rigid-road contact length, m, for the start-up plausibility window only.
const TYPICAL_CONTACT_M: f32 = 0.12;
/// Floor on the centripetal level used for the start-up period guess, m/s² (≈ 4 km/h).
const MIN_CENTRIPETAL_MPS2: f32 = 3.0;

impl EdgeDetector {
    /// New detector.
    pub fn new(config: EdgeConfig) -> Self {
        Self {
            config,
            fs: config.sample_rate_hz as f64,
            radius_m: config.circumference_m / core::f32::consts::TAU * 0.95,
            initialised: false,
            level: 0.0,
            centripetal: 0.0,
            phase: Phase::Off,
            period_est_s: None,
            patch_est: None,
            last_entry_s: None,
        }
    }

    /// Back to the freshly constructed state.
    pub fn reset(&mut self) {
        *self = Self::new(self.config);
    }

    /// A discontinuity: the pass in progress is dropped and the next pass has no period.
    /// Level estimates are kept (the road and speed rarely change during a short gap).
    pub fn invalidate(&mut self) {
        self.phase = Phase::Off;
        self.last_entry_s = None;
    }

    /// Measured centripetal level (≈ v²/r at the sensor), m/s².
    pub fn centripetal_mps2(&self) -> f32 {
        self.centripetal
    }

    /// Revolution period the detector currently assumes, s.
    pub fn period_estimate_s(&self) -> f64 {
        match self.period_est_s {
            Some(t) => t,
            None => {
                let c = self.centripetal.max(MIN_CENTRIPETAL_MPS2);
                let v = libm::sqrtf(c * self.radius_m);
                (self.config.circumference_m / v) as f64
            }
        }
    }

    fn expected_patch_samples(&self) -> f64 {
        match self.patch_est {
            Some(p) => p,
            None => {
                let v = (self.config.circumference_m as f64) / self.period_estimate_s();
                TYPICAL_CONTACT_M as f64 / v * self.fs
            }
        }
    }

    /// Feeds the sample at `index`, which must already be written to `hist`. Returns a pass
    /// once its trailing window has been seen.
    pub fn push<const H: usize>(&mut self, hist: &History<H>, index: u64) -> Option<DetectedPass> {
        let y = hist.smooth(index);
        if !y.is_finite() {
            return None;
        }
        if !self.initialised {
            self.initialised = true;
            self.level = y;
            self.centripetal = y.abs();
        }
        let period = self.period_estimate_s();
        let a_c = (1.0 / (2.0 * period * self.fs)).min(1.0) as f32;
        self.centripetal += a_c * (y - self.centripetal);
        let tau = (period / 40.0).clamp(0.5e-3, 0.04);
        let a_r = (1.0 / (tau * self.fs)).min(1.0) as f32;
        let threshold = 0.5 * self.centripetal.max(0.0);
        let max_patch = (5.0 * self.expected_patch_samples()).min(H as f64 / 4.0);

        match self.phase {
            Phase::Off => {
                if self.level - y > threshold && threshold > 0.0 {
                    self.phase = Phase::In { entry: index, min: y };
                } else {
                    self.level += a_r * (y - self.level);
                }
                None
            }
            Phase::In { entry, min } => {
                let min = min.min(y);
                let dur = (index - entry) as f64;
                if y > self.level - threshold {
                    let expected = self.expected_patch_samples();
                    if dur >= 4.0 && dur >= 0.25 * expected && dur <= max_patch {
                        let p = dur as u64;
                        let ready_at = index + p + p / 4 + self.config.max_edge_window as u64 + 4;
                        self.phase = Phase::Tail { entry, exit: index, ready_at };
                    } else {
                        self.phase = Phase::Off;
                    }
                } else if dur > max_patch {
                    // Stuck below the line (speed collapsed, or a bad level): start afresh.
                    self.phase = Phase::Off;
                    self.level = y;
                } else {
                    self.phase = Phase::In { entry, min };
                }
                None
            }
            Phase::Tail { entry, exit, ready_at } => {
                self.level += a_r * (y - self.level);
                if index < ready_at {
                    return None;
                }
                self.phase = Phase::Off;
                self.finish(hist, entry, exit)
            }
        }
    }

    /// Least-squares slope (per sample) of the despiked raw signal at `c`, half-width `h`.
    fn slope_at<const H: usize>(hist: &History<H>, c: u64, h: u64) -> f32 {
        let mut acc = 0.0f32;
        for k in 1..=h {
            acc += k as f32 * (hist.raw_despiked(c + k) - hist.raw_despiked(c - k));
        }
        let s2 = (h * (h + 1) * (2 * h + 1) / 3) as f32;
        acc / s2
    }

    /// Sub-sample extremum of the slope over `[lo, hi]`; `sign` −1 for the steepest fall, +1
    /// for the steepest rise. Returns (position in samples, slope per sample).
    fn steepest<const H: usize>(hist: &History<H>, lo: u64, hi: u64, h: u64, sign: f32) -> (f64, f32) {
        let mut best = lo;
        let mut best_v = f32::NEG_INFINITY;
        for c in lo..=hi {
            let v = sign * Self::slope_at(hist, c, h);
            if v > best_v {
                best_v = v;
                best = c;
            }
        }
        let mut pos = best as f64;
        let mut val = best_v;
        if best > lo && best < hi {
            let sm = sign * Self::slope_at(hist, best - 1, h);
            let sp = sign * Self::slope_at(hist, best + 1, h);
            let den = sm - 2.0 * best_v + sp;
            if den < 0.0 {
                let d = (0.5 * (sm - sp) / den).clamp(-0.5, 0.5);
                pos += d as f64;
                val = best_v - 0.25 * (sm - sp) * d;
            }
        }
        (pos, sign * val)
    }

    fn finish<const H: usize>(&mut self, hist: &History<H>, entry: u64, exit: u64) -> Option<DetectedPass> {
        let pc = exit - entry;
        let max_h = (self.config.max_edge_window / 2).max(3) as u64;
        let h = (libm::roundf(self.config.edge_window_fraction * pc as f32 * 0.5) as u64).clamp(3, max_h);
        let reach = pc / 4 + 2;
        let e_lo = entry.saturating_sub(reach + h);
        let e_hi = entry + reach;
        let x_lo = exit.saturating_sub(reach);
        let x_hi = exit + reach + h;
        // Slopes need h + 1 samples either side (median + derivative half-width).
        if !hist.holds(e_lo.saturating_sub(h + 2), x_hi + h + 2) || e_lo < h + 2 {
            return None;
        }
        let (entry_pos, entry_slope) = Self::steepest(hist, e_lo, e_hi, h, -1.0);
        let (exit_pos, exit_slope) = Self::steepest(hist, x_lo, x_hi, h, 1.0);
        if exit_pos <= entry_pos {
            return None;
        }
        let entry_s = entry_pos / self.fs;
        let exit_s = exit_pos / self.fs;
        let p = libm::round(exit_pos - entry_pos) as u64;
        let e_idx = libm::floor(entry_pos) as u64;
        let x_idx = libm::ceil(exit_pos) as u64;
        let window_start = e_idx.saturating_sub(p);
        let window_end = x_idx + p + 1;
        let window_complete = hist.holds(window_start, window_end);
        let (ws, we) = (window_start.max(hist.first()), window_end.min(hist.end()));

        let mut entry_peak = f32::NEG_INFINITY;
        for i in ws..=e_idx.min(we.saturating_sub(1)) {
            entry_peak = entry_peak.max(hist.smooth(i));
        }
        let mut exit_peak = f32::NEG_INFINITY;
        for i in x_idx.max(ws)..we {
            exit_peak = exit_peak.max(hist.smooth(i));
        }
        let mut min = f32::INFINITY;
        for i in e_idx.max(ws)..=x_idx.min(we.saturating_sub(1)) {
            min = min.min(hist.smooth(i));
        }

        let period_s = self.last_entry_s.map(|t| entry_s - t);
        self.last_entry_s = Some(entry_s);
        if let Some(t) = period_s {
            // Plausible periods only: a missed pass would double it.
            let ok = match self.period_est_s {
                Some(est) => t > 0.5 * est && t < 1.6 * est,
                None => t > 0.0,
            };
            if ok || self.period_est_s.is_none() {
                self.period_est_s = Some(match self.period_est_s {
                    Some(est) if ok => 0.5 * est + 0.5 * t,
                    _ => t,
                });
            } else {
                self.period_est_s = Some(0.75 * self.period_est_s.unwrap_or(t) + 0.25 * t);
            }
        }
        let dur = exit_pos - entry_pos;
        self.patch_est = Some(match self.patch_est {
            Some(p) => 0.5 * p + 0.5 * dur,
            None => dur,
        });
        let fs = self.fs as f32;
        Some(DetectedPass {
            patch: ContactPatch {
                entry_s,
                exit_s,
                entry_slope_mps3: entry_slope * fs,
                exit_slope_mps3: exit_slope * fs,
                entry_peak_mps2: entry_peak,
                exit_peak_mps2: exit_peak,
                min_mps2: min,
                period_s,
            },
            window_start,
            window_end,
            window_complete,
        })
    }
}
