//! Contact-patch edge detection: one [`ContactPatch`] per pass of the sensor through the patch.
//!
//! Four stages, all allocation-free:
//!
//! 1. **Coarse detection** on the smoothed radial acceleration `y`. An off-patch level `R`
//!    follows `y` (Brown's double exponential smoothing, time constant 1/24 of the revolution
//!    period, so it follows the ±1 g gravity wobble without lag) and is frozen inside the
//!    patch. The centripetal level `C` (≈ v²/r) is the mean of `y` over about two
//!    revolutions, where gravity averages out. A pass starts when `y` falls more than
//!    `0.15·C` below `R` (fresh snow keeps ~70 % of the liner curvature, so its dip is only
//!    ≈ 0.3 C) and ends when it comes back above that line. No fixed g levels: every
//!    threshold scales with the measured `C`. A candidate is kept only if its duration is
//!    plausible against the previous passes (or, before the first pass, against the speed
//!    implied by `C`); this rejects single-sample spikes, which the 51-sample smoothing turns
//!    into short shallow dips.
//! 2. **Edge timing.** Entry = steepest fall, exit = steepest rise (SPEC §3), but *not* of the
//!    51-smoothed signal: at 30–50 km/h that window is as wide as the edge pulses and its
//!    slope extrema move inward by 10–20 % of the patch. The slope is a local least-squares
//!    derivative (`Σ k·x / Σ k²`, the Savitzky–Golay first-derivative weights of order 1/2) of
//!    the 3-point-median raw signal, over a window scaled to the patch: `2h+1 ≈ 0.35 ×` the
//!    coarse patch duration (7…255 samples). The median removes single-sample spikes and
//!    leaves every monotone stretch (an edge) untouched. The extremum is refined by a
//!    least-squares parabola through the top of the slope curve.
//! 3. **Bias correction.** A window that wide rejects noise and the tread-block tone but, on
//!    an asymmetric edge (pulse on one side, flat patch on the other), moves the extremum by
//!    several samples. The bias belongs to the edge *shape*, so each edge keeps a running
//!    mean shape in units of the patch duration (speed-invariant), and the difference between
//!    the wide-window extremum and a narrow-window (0.16 P) extremum on that quiet mean is
//!    subtracted.
//!    The mean restarts when the patch duration jumps by > 25 % (new surface). The narrow
//!    extremum on the mean is itself biased inward when its window is not small against the
//!    edge (pulse outside, flat patch inside: the smoothed slope peak leans to the broad side),
//!    so once the mean holds enough passes, and if the edge is sharp (slope pulse narrower
//!    than 0.1 P at half maximum), it is taken with a *quintic* least-squares derivative
//!    whose half-width is matched to the edge (1.5 × that width, measured on the mean and
//!    smoothed over passes), not to the patch. The wide-window side of the difference is the
//!    template centre itself (every pass is anchored at its own wide extremum), so the
//!    correction also removes the part of the bias that the noise causes.
//! 4. **Strain edges** (when the gauge gives them). The radial channel alone cannot time a
//!    shallow, broad edge under sensor noise: fresh snow at 10 km/h keeps a 7.7 m/s² dip over
//!    ~140 samples under ~3.4 m/s² of white noise, which bounds any single-pass estimate at
//!    ~2.5 samples s.d. (Cramér–Rao); the tread-block tone scatters it on cement at low
//!    speed. The strain gauge sees the same liner bending as a step of hundreds of µε under
//!    a few µε of noise and no tread tone, so its steepest rise (entry) and fall (exit),
//!    taken on a linear derivative of half-width 0.05 P, are timed to a fraction of a sample.
//!    The SPEC definition stays radial: each edge's mean radial shape is then anchored at the
//!    strain edge (the passes line up to that fraction of a sample, so the mean averages the
//!    noise and the tone away), and the steepest point of that mean (edge-matched quintic
//!    derivative, least-squares vertex) is the offset added to the strain edge. The offset is
//!    shrunk toward its prior (0 ± 2.5 samples at a cold start; after a new surface restarts
//!    the mean shape, the offset the previous shape measured ± 0.5, kept as a share of the
//!    revolution) by how well the mean pins it (single-pass scatter / passes), and not used
//!    before the mean holds eight passes (measured on tire-sim: with five, an offset measured
//!    on too few passes now and then sent an edge 4–5 samples off). A strain edge counts only
//!    if its slope is 10 noise standard deviations of the slope estimate and 4 times the
//!    steepest strain slope inside the patch, and lies within the wide radial window of the
//!    radial edge; otherwise (no gauge, a dead or drifting channel, a patch shorter than
//!    32 samples, ~95 km/h) that edge is timed by stages 2–3 alone.
//!
//! Measured on simulated signals (tire-sim, nuisance on) and on synthetic edge shapes the
//! simulator does not produce: see `tests/edges_synthetic.rs` here and `tests/edges_vs_sim.rs`
//! at the workspace root; the crate README lists the numbers and the limits.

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
    /// A pass starts when the smoothed signal falls this fraction of the centripetal level
    /// below the off-patch level. Below the shallowest dip expected: fresh snow keeps about
    /// 70 % of the liner curvature in the patch, so its dip is only ≈ 0.3 v²/r.
    pub detect_fraction: f32,
    /// Time constant of the off-patch level tracker as a fraction of the revolution period.
    pub level_tau_fraction: f32,
    /// Remove the window bias of the edge times with a running mean edge shape (see
    /// [`EdgeDetector`]).
    pub bias_correction: bool,
    /// Time each edge on the strain channel when its edge is clear of the strain noise, and
    /// take the radial definition from the running mean radial shape around it (see the
    /// module doc, stage 4). Off: radial channel only.
    pub strain_edges: bool,
}

impl Default for EdgeConfig {
    fn default() -> Self {
        Self {
            sample_rate_hz: 8000.0,
            circumference_m: 1.99,
            edge_window_fraction: 0.35,
            max_edge_window: 255,
            detect_fraction: 0.15,
            level_tau_fraction: 1.0 / 24.0,
            bias_correction: true,
            strain_edges: true,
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
    In {
        entry: u64,
        min: f32,
    },
    /// Patch left at `exit`; the edges are timed at `ready_at`.
    Tail {
        entry: u64,
        exit: u64,
        ready_at: u64,
    },
    /// Edges timed; the bias correction runs at `ready_at`.
    Timed {
        timed: TimedEdges,
        ready_at: u64,
    },
    /// Edges final; the pass is emitted at `ready_at`, once its whole window is held.
    Ready {
        timed: TimedEdges,
        ready_at: u64,
    },
}

/// Streaming contact-patch detector over a [`History`] of smoothed and raw samples.
#[derive(Debug, Clone)]
pub struct EdgeDetector {
    config: EdgeConfig,
    fs: f64,
    /// Liner radius guess, m (circumference / 2π × 0.95), only for the start-up period guess.
    radius_m: f32,
    initialised: bool,
    /// Off-patch level `R`, m/s² (frozen inside the patch): Brown's double exponential
    /// smoothing `2·s1 − s2`, which follows a ramp (the gravity wobble) without lag.
    level: f32,
    s1: f32,
    s2: f32,
    /// Centripetal level `C`, m/s².
    centripetal: f32,
    /// Variance of the smoothed signal about the off-patch level, (m/s²)².
    noise_var: f32,
    phase: Phase,
    /// Smoothed revolution period, s.
    period_est_s: Option<f64>,
    /// Smoothed patch duration, samples.
    patch_est: Option<f64>,
    last_entry_s: Option<f64>,
    /// Mean shapes anchored at the edges in use (strain edges where the gauge gives them).
    entry_template: EdgeTemplate,
    exit_template: EdgeTemplate,
    /// Cached tracker gains `(a_c, a_r)` and the period estimate they were computed for
    /// (NaN: recompute).
    gains: (f32, f32),
    gains_period_s: f64,
}

/// Typical rigid-road contact length, m, for the start-up plausibility window only.
const TYPICAL_CONTACT_M: f32 = 0.12;
/// The detection threshold stays at least this many standard deviations of the off-patch
/// smoothed signal above the noise.
const NOISE_SIGMAS: f32 = 3.0;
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
            s1: 0.0,
            s2: 0.0,
            centripetal: 0.0,
            noise_var: 0.0,
            phase: Phase::Off,
            period_est_s: None,
            patch_est: None,
            last_entry_s: None,
            entry_template: EdgeTemplate::new(),
            exit_template: EdgeTemplate::new(),
            gains: (0.0, 0.0),
            gains_period_s: f64::NAN,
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
        self.entry_template.count = 0;
        self.exit_template.count = 0;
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
        if !(self.level.is_finite() && self.centripetal.is_finite() && self.noise_var.is_finite()) {
            // Absurd but finite input (e.g. 1e38 m/s²) overflowed a tracker: start afresh
            // rather than stay stuck on NaN.
            self.initialised = false;
            self.noise_var = 0.0;
            self.phase = Phase::Off;
        }
        if !self.initialised {
            self.initialised = true;
            self.level = y;
            self.s1 = y;
            self.s2 = y;
            self.centripetal = y.abs();
        }
        let (a_c, a_r) = self.gains();
        self.centripetal = (1.0 - a_c) * self.centripetal + a_c * y;

        match self.phase {
            Phase::Off => {
                if self.level - y > self.threshold() {
                    self.phase = Phase::In {
                        entry: index,
                        min: y,
                    };
                } else {
                    self.track_level(a_r, y);
                }
                None
            }
            Phase::In { entry, min } => {
                let min = min.min(y);
                let dur = (index - entry) as f64;
                let expected = self.expected_patch_samples();
                let max_patch = (5.0 * expected).min(H as f64 / 4.0);
                if y > self.level - self.threshold_level() {
                    if dur >= 4.0 && dur >= 0.25 * expected && dur <= max_patch {
                        let pc = index - entry;
                        let h = self.edge_half_width(pc);
                        // The edge search reaches `pc/4 + 2 + h` past the exit crossing and
                        // its last slope needs `h + 1` more raw samples (median + derivative
                        // half-width; see `time_edges`).
                        let ready_at = index + pc / 4 + 2 * h + 3;
                        self.phase = Phase::Tail {
                            entry,
                            exit: index,
                            ready_at,
                        };
                    } else {
                        self.phase = Phase::Off;
                    }
                } else if dur > max_patch {
                    // Stuck below the line (speed collapsed, or a bad level): start afresh.
                    self.phase = Phase::Off;
                    self.restart_level(y);
                } else {
                    self.phase = Phase::In { entry, min };
                }
                None
            }
            Phase::Tail { .. } | Phase::Timed { .. } | Phase::Ready { .. } => {
                self.track_level(a_r, y);
                self.advance_pass(hist, index)
            }
        }
    }

    #[inline]
    fn track_level(&mut self, a: f32, y: f32) {
        let d = y - self.level;
        // Written as `(1 − a)·s + a·x`, not `s + a·(x − s)`: the loop-carried dependency of
        // each tracker is then one multiply and one add per sample instead of three
        // operations, and these chains bound the per-sample cost.
        let b = 0.05 * a;
        // Slow (≈ 2 revolutions, like C) so one edge pulse does not lift the floor.
        self.noise_var = (1.0 - b) * self.noise_var + b * (d * d);
        self.s1 = (1.0 - a) * self.s1 + a * y;
        self.s2 = (1.0 - a) * self.s2 + a * self.s1;
        self.level = 2.0 * self.s1 - self.s2;
    }

    fn restart_level(&mut self, y: f32) {
        self.s1 = y;
        self.s2 = y;
        self.level = y;
    }

    /// Gains of the centripetal (`a_c`, ≈ 2 revolutions) and off-patch level (`a_r`, 1/24
    /// revolution) trackers. They change only with the period estimate, so they are kept
    /// from one sample to the next instead of two f64 divisions per sample.
    #[inline]
    fn gains(&mut self) -> (f32, f32) {
        if self.period_est_s == Some(self.gains_period_s) {
            return self.gains;
        }
        let period = self.period_estimate_s();
        let a_c = (1.0 / (2.0 * period * self.fs)).min(1.0) as f32;
        let tau = (period * self.config.level_tau_fraction as f64).clamp(0.5e-3, 0.06);
        let a_r = (1.0 / (tau * self.fs)).min(1.0) as f32;
        self.gains = (a_c, a_r);
        // Only a measured period is stable; the start-up guess follows `C` every sample.
        self.gains_period_s = self.period_est_s.unwrap_or(f64::NAN);
        self.gains
    }

    /// Depth below the off-patch level that starts and ends a pass, m/s².
    ///
    /// It follows the centripetal level, but never sinks into the noise: at 5 km/h v²/r is
    /// only 6.4 m/s² and 15 % of it is ~1.5σ of the smoothed sensor noise, which would start
    /// a candidate pass every few milliseconds.
    #[inline]
    fn threshold_level(&self) -> f32 {
        (self.config.detect_fraction * self.centripetal.max(0.0))
            .max(NOISE_SIGMAS * libm::sqrtf(self.noise_var))
    }

    /// [`threshold_level`](Self::threshold_level), or +∞ while it is not positive (no pass
    /// can start on a zero threshold).
    #[inline]
    fn threshold(&self) -> f32 {
        let t = self.threshold_level();
        if t > 0.0 { t } else { f32::INFINITY }
    }

    /// Half-width of the edge-timing derivative for a pass whose threshold crossings are
    /// `pc` samples apart.
    fn edge_half_width(&self, pc: u64) -> u64 {
        let max_h = (self.config.max_edge_window / 2).max(3) as u64;
        // Window from the steepest-to-steepest duration of the recent passes when known (the
        // threshold crossings of this pass sit inside the edges by an amount that depends on
        // the threshold), else from this pass's crossings.
        let scale = match self.patch_est {
            Some(p) if (p / pc as f64) < 2.0 && (p / pc as f64) > 0.5 => p as f32,
            _ => pc as f32,
        };
        (libm::roundf(self.config.edge_window_fraction * scale * 0.5) as u64).clamp(3, max_h)
    }

    /// Moves a pass that has left the patch through its stages as soon as the samples each
    /// needs are held: edge timing (the in-use derivative window past the exit), bias
    /// correction (the template span past the exit edge), then emission (the pass window:
    /// one patch length past the exit). Waiting for exactly those samples, not for the
    /// largest derivative window, is pure latency: ~30 ms less at 50 km/h.
    fn advance_pass<const H: usize>(
        &mut self,
        hist: &History<H>,
        index: u64,
    ) -> Option<DetectedPass> {
        loop {
            match self.phase {
                Phase::Tail {
                    entry,
                    exit,
                    ready_at,
                } if index >= ready_at => match self.time_edges(hist, entry, exit) {
                    Some(timed) => {
                        let ready_at = if self.config.bias_correction {
                            let span = TEMPLATE_HALF_SPAN * (timed.exit_pos - timed.entry_pos);
                            (timed.exit_pos + span).max(0.0) as u64 + 2
                        } else {
                            index
                        };
                        self.phase = Phase::Timed { timed, ready_at };
                    }
                    None => {
                        self.phase = Phase::Off;
                        return None;
                    }
                },
                Phase::Timed { timed, ready_at } if index >= ready_at => {
                    match self.correct_edges(hist, timed) {
                        Some(timed) => {
                            let (_, window_end) = pass_window(&timed);
                            self.phase = Phase::Ready {
                                timed,
                                ready_at: window_end - 1,
                            };
                        }
                        None => {
                            self.phase = Phase::Off;
                            return None;
                        }
                    }
                }
                Phase::Ready { timed, ready_at } if index >= ready_at => {
                    self.phase = Phase::Off;
                    return Some(self.emit(hist, timed));
                }
                _ => return None,
            }
        }
    }

    /// Steepest fall and rise around the threshold crossings (stage 2 of the module doc).
    fn time_edges<const H: usize>(
        &self,
        hist: &History<H>,
        entry: u64,
        exit: u64,
    ) -> Option<TimedEdges> {
        let pc = exit - entry;
        let h = self.edge_half_width(pc);
        let reach = pc / 4 + 2;
        let e_lo = entry.saturating_sub(reach + h);
        let e_hi = entry + reach;
        let x_lo = exit.saturating_sub(reach);
        let x_hi = exit + reach + h;
        let h2 = 2 * h;
        // Slopes need h + 1 samples either side (median + derivative half-width); the older
        // side keeps a wider margin, it costs no latency.
        if !hist.holds(e_lo.saturating_sub(h2 + 2), x_hi + h + 2) || e_lo < h2 + 2 {
            return None;
        }
        let despiked = |i: u64| hist.raw_despiked(i);
        let (entry_pos, entry_slope) = steepest(&despiked, e_lo, e_hi, h, -1.0);
        let (exit_pos, exit_slope) = steepest(&despiked, x_lo, x_hi, h, 1.0);
        let mut t = TimedEdges {
            entry_pos,
            exit_pos,
            entry_slope,
            exit_slope,
            h,
            entry_strain: false,
            exit_strain: false,
        };
        if self.config.strain_edges && pc >= STRAIN_MIN_PATCH {
            // Strain noise from the first differences of the in-patch plateau (white noise:
            // var(Δ) = 2σ²); the middle half of the crossings, at most 256 samples.
            let (q_lo, q_hi) = (entry + pc / 4, (exit - pc / 4).min(entry + pc / 4 + 256));
            let mut d2 = 0.0f64;
            for i in q_lo..q_hi {
                let d = (hist.strain(i + 1) - hist.strain(i)) as f64;
                d2 += d * d;
            }
            let noise = libm::sqrt(d2 / (2.0 * (q_hi - q_lo).max(1) as f64));
            // The patch duration `h` was scaled from (h = fraction × duration / 2).
            let scale = (h as f64 / self.config.edge_window_fraction as f64) * 2.0;
            let hs = (libm::round(STRAIN_EDGE_FRACTION * scale) as u64).clamp(2, h - 1);
            // The steepest strain slope inside the patch (middle half, every `hs` samples): an
            // edge must stand out against it, so a strain that is smooth but not a step at the
            // patch (drift, a slow oscillation, another load case) is not taken for one.
            let strain = |i: u64| hist.strain(i);
            let mut inner = 0.0f32;
            let mut c = (entry + pc / 4).max(hs + 1);
            while c + hs + 1 < exit - pc / 4 {
                inner = inner.max(libm::fabsf(slope_at(&strain, c, hs)));
                c += hs;
            }
            // Noise of the slope estimate: σ / √Σk².
            let s2 = (hs * (hs + 1) * (2 * hs + 1) / 3) as f64;
            let floor = (STRAIN_EDGE_SNR * noise / libm::sqrt(s2))
                .max(STRAIN_EDGE_DOMINANCE * inner as f64);
            // Strain rises into the patch (the flattened liner is in tension) and falls out.
            if let Some(e) = strain_edge(hist, entry_pos, e_lo, e_hi, h, hs, floor, 1.0) {
                t.entry_pos = e;
                t.entry_strain = true;
            }
            if let Some(x) = strain_edge(hist, exit_pos, x_lo, x_hi, h, hs, floor, -1.0) {
                t.exit_pos = x;
                t.exit_strain = true;
            }
        }
        Some(t)
    }

    /// Bias correction with the running mean shapes (stage 3); `None` when the edges cross.
    fn correct_edges<const H: usize>(
        &mut self,
        hist: &History<H>,
        mut t: TimedEdges,
    ) -> Option<TimedEdges> {
        if self.config.bias_correction {
            let p = t.exit_pos - t.entry_pos;
            let scale = self.centripetal.abs().max(MIN_CENTRIPETAL_MPS2);
            // Revolution period in samples, 0 before one is measured (no carried offset).
            let pass = PassScale {
                patch: p,
                h: t.h,
                scale,
                rev_samples: self.period_est_s.map_or(0.0, |t| t * self.fs),
            };
            let edges = [
                (t.entry_pos, t.entry_strain, -1.0f32),
                (t.exit_pos, t.exit_strain, 1.0),
            ];
            let mut out = [t.entry_pos, t.exit_pos];
            for (k, (pos, strain, sign)) in edges.into_iter().enumerate() {
                let shape = if k == 0 {
                    &mut self.entry_template
                } else {
                    &mut self.exit_template
                };
                // Radial anchor: the wide extremum less the bias its mean shape shows (stage
                // 3). Strain anchor: the strain edge plus the offset of the radial edge that
                // the strain-anchored mean shape measures (stage 4).
                if let Some(e) = shape.refine(hist, pos, &pass, sign, strain) {
                    out[k] = e;
                }
            }
            [t.entry_pos, t.exit_pos] = out;
        }
        (t.exit_pos > t.entry_pos).then_some(t)
    }

    /// The pass with its levels over the pass window; updates the period and patch
    /// estimates.
    fn emit<const H: usize>(&mut self, hist: &History<H>, t: TimedEdges) -> DetectedPass {
        let TimedEdges {
            entry_pos,
            exit_pos,
            entry_slope,
            exit_slope,
            ..
        } = t;
        let entry_s = entry_pos / self.fs;
        let exit_s = exit_pos / self.fs;
        let e_idx = libm::floor(entry_pos) as u64;
        let x_idx = libm::ceil(exit_pos) as u64;
        let (window_start, window_end) = pass_window(&t);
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
        DetectedPass {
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
        }
    }
}

/// Edge times of a pass in progress, samples.
#[derive(Debug, Clone, Copy, PartialEq)]
struct TimedEdges {
    entry_pos: f64,
    exit_pos: f64,
    /// Slopes at the edges, per sample.
    entry_slope: f32,
    exit_slope: f32,
    /// Derivative half-width in use, samples.
    h: u64,
    /// The entry / exit time is the strain edge (else the radial wide-window extremum).
    entry_strain: bool,
    exit_strain: bool,
}

/// Shortest patch (threshold crossings apart, samples; ~95 km/h) whose edges are timed on the
/// strain: the strain noise is estimated on the in-patch plateau, which needs some length.
const STRAIN_MIN_PATCH: u64 = 32;
/// Strain edge derivative half-width, in patch durations.
const STRAIN_EDGE_FRACTION: f64 = 0.05;
/// A strain edge counts only if its slope is this many noise standard deviations of the
/// slope estimate: pure noise peaks at ~4 over an edge search.
const STRAIN_EDGE_SNR: f64 = 10.0;

/// A strain edge's slope must also be this many times the steepest strain slope inside the
/// patch.
const STRAIN_EDGE_DOMINANCE: f64 = 4.0;

/// The strain edge within `radial ± h` (clipped to `[lo, hi]`): steepest rise (`sign` +1) or
/// fall (−1) of the strain on a linear derivative of half-width `hs`; `None` unless that slope
/// exceeds `floor` (per sample): no gauge, a dead channel or a strain without a step at the
/// patch give none.
#[allow(clippy::too_many_arguments)]
fn strain_edge<const H: usize>(
    hist: &History<H>,
    radial: f64,
    lo: u64,
    hi: u64,
    h: u64,
    hs: u64,
    floor: f64,
    sign: f32,
) -> Option<f64> {
    let c = libm::round(radial) as u64;
    let (a, b) = (c.saturating_sub(h).max(lo), (c + h).min(hi));
    if a >= b {
        return None;
    }
    let strain = |i: u64| hist.strain(i);
    let (pos, slope) = steepest(&strain, a, b, hs, sign);
    (sign as f64 * slope as f64 > floor && (pos - radial).abs() <= h as f64).then_some(pos)
}

/// Pass window `[start, end)`: the patch plus one patch length on either side.
fn pass_window(t: &TimedEdges) -> (u64, u64) {
    let p = libm::round(t.exit_pos - t.entry_pos) as u64;
    let e_idx = libm::floor(t.entry_pos) as u64;
    let x_idx = libm::ceil(t.exit_pos) as u64;
    (e_idx.saturating_sub(p), x_idx + p + 1)
}

/// Least-squares slope (per sample) of the signal `x` at `c`, half-width `h` (the SG
/// first-derivative weights of order 1 and 2 are the same: `k / Σk²`).
fn slope_at<F: Fn(u64) -> f32>(x: &F, c: u64, h: u64) -> f32 {
    let mut acc = 0.0f32;
    for k in 1..=h {
        acc += k as f32 * (x(c + k) - x(c - k));
    }
    let s2 = (h * (h + 1) * (2 * h + 1) / 3) as f32;
    acc / s2
}

/// Most slope values [`steepest`] keeps at once (the edge search spans at most a quarter of
/// the longest plausible patch, `H / 4`, on either side plus one derivative window; a longer
/// span falls back to evaluating every slope directly).
const SLOPE_SCRATCH: usize = 2048;

/// Sub-sample extremum of the slope over `[lo, hi]`; `sign` −1 for the steepest fall, +1
/// for the steepest rise. Returns (position in samples, slope per sample).
///
/// The slopes of consecutive centres are slid in O(1) each instead of O(h): with the window
/// sum `A(c)`, `S(c + 1) = S(c) + h·x(c − h) + (h + 1)·x(c + h + 1) − A(c + 1)` for
/// `S(c) = Σₖ k·(x(c + k) − x(c − k))`. In f64 the terms (integer multiples of f32 values)
/// add exactly, so nothing drifts along the span; this was ~70 % of the detector's time.
fn steepest<F: Fn(u64) -> f32>(x: &F, lo: u64, hi: u64, h: u64, sign: f32) -> (f64, f32) {
    let n = (hi - lo + 1) as usize;
    if n > SLOPE_SCRATCH {
        let (pos, v) = steepest_of(&|c| sign * slope_at(x, c, h), lo, hi, h, 0.7);
        return (pos, sign * v);
    }
    let mut slopes = [0.0f32; SLOPE_SCRATCH];
    let s2 = (h * (h + 1) * (2 * h + 1) / 3) as f64;
    let hf = h as f64;
    let (mut a, mut acc) = (0.0f64, 0.0f64);
    for k in 0..=2 * h {
        let v = x(lo - h + k) as f64;
        a += v;
        acc += (k as f64 - hf) * v;
    }
    slopes[0] = sign * (acc / s2) as f32;
    for (i, slot) in slopes.iter_mut().enumerate().take(n).skip(1) {
        let c = lo + i as u64 - 1;
        let out = x(c - h) as f64;
        let inn = x(c + h + 1) as f64;
        a += inn - out;
        acc += hf * out + (hf + 1.0) * inn - a;
        *slot = sign * (acc / s2) as f32;
    }
    let (pos, v) = steepest_of(&|c| slopes[(c - lo) as usize], lo, hi, h, 0.7);
    (pos, sign * v)
}

/// [`steepest`] on given (sign-applied) slope values `v(c)` for `c` in `[lo, hi]`; returns the
/// position and the sign-applied slope there. The vertex is fitted over the stretch above
/// `top` × the peak.
fn steepest_of<V: Fn(u64) -> f32>(v: &V, lo: u64, hi: u64, h: u64, top: f32) -> (f64, f32) {
    let mut best = lo;
    let mut best_v = f32::NEG_INFINITY;
    for c in lo..=hi {
        let value = v(c);
        if value > best_v {
            best_v = value;
            best = c;
        }
    }
    // Sub-sample vertex: least-squares parabola through the slope values around the
    // maximum, over the stretch where the slope stays above `top` (0.7 in the edge search)
    // of its peak (at least ±1 sample, at most ±2h). On broad, noisy edges (fresh snow) the
    // top of the slope curve is flat and a 3-point parabola mostly fits noise; the wider fit
    // averages it.
    let mut pos = best as f64;
    let mut val = best_v;
    if best > lo && best < hi && best_v > 0.0 {
        let floor = top * best_v;
        let span = 2 * h;
        let mut l = 1u64;
        while l < span && best - l > lo && v(best - l - 1) > floor {
            l += 1;
        }
        let mut r = 1u64;
        while r < span && best + r < hi && v(best + r + 1) > floor {
            r += 1;
        }
        // Fit v(t) = a + b t + c t² on t = −l..r (t relative to `best`).
        let (mut s0, mut s1, mut s2, mut s3, mut s4) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
        let (mut y0, mut y1, mut y2) = (0.0f64, 0.0, 0.0);
        for i in 0..=(l + r) {
            let t = i as f64 - l as f64;
            let y = v(best - l + i) as f64;
            let t2 = t * t;
            s0 += 1.0;
            s1 += t;
            s2 += t2;
            s3 += t2 * t;
            s4 += t2 * t2;
            y0 += y;
            y1 += y * t;
            y2 += y * t2;
        }
        // Solve the 3×3 normal equations by Cramer's rule.
        let det3 = |m: [[f64; 3]; 3]| {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let a = [[s0, s1, s2], [s1, s2, s3], [s2, s3, s4]];
        let d = det3(a);
        if d.abs() > 1e-12 {
            let db = det3([[s0, y0, s2], [s1, y1, s3], [s2, y2, s4]]);
            let dc = det3([[s0, s1, y0], [s1, s2, y1], [s2, s3, y2]]);
            let da = det3([[y0, s1, s2], [y1, s2, s3], [y2, s3, s4]]);
            let (ca, cb, cc) = (da / d, db / d, dc / d);
            if cc < 0.0 {
                let t = (-cb / (2.0 * cc)).clamp(-(l as f64), r as f64);
                pos += t;
                val = (ca + cb * t + cc * t * t) as f32;
            }
        }
    }
    (pos, val)
}

/// Largest half-width of the odd-polynomial derivatives on a template, grid points.
const MAX_ODD_HALF: usize = TEMPLATE_POINTS / 2;

/// Least-squares slope (per sample) from a fit of odd polynomial terms to the antisymmetric
/// part `x(c + k) − x(c − k)`, `k = 1..=m`: order 3 (`k, k³`) has much less bias on a curved
/// slope than the linear fit of the same width, order 5 (`k, k³, k⁵`) less again (bias falls
/// with the sixth power of the window instead of the fourth). The fit is linear in the data,
/// so it is kept as fixed weights: one multiply-add per `k` and candidate centre instead of
/// the normal equations at every centre.
#[derive(Debug, Clone)]
struct OddSlope {
    w: [f64; MAX_ODD_HALF + 1],
    m: u64,
}

impl OddSlope {
    /// Cubic fit over `c ± m`.
    fn cubic(m: u64) -> Self {
        let m = m.min(MAX_ODD_HALF as u64);
        let (mut s2, mut s4, mut s6) = (0.0f64, 0.0, 0.0);
        for k in 1..=m {
            let k2 = (k * k) as f64;
            s2 += 2.0 * k2;
            s4 += 2.0 * k2 * k2;
            s6 += 2.0 * k2 * k2 * k2;
        }
        let det = s2 * s6 - s4 * s4;
        let mut w = [0.0f64; MAX_ODD_HALF + 1];
        for k in 1..=m {
            let kf = k as f64;
            w[k as usize] = if det.abs() < 1e-300 {
                kf / s2.max(1.0)
            } else {
                (s6 * kf - s4 * kf * kf * kf) / det
            };
        }
        Self { w, m }
    }

    /// Quintic fit over `c ± m` (`k` scaled by `m` for conditioning); the cubic one below
    /// three points.
    fn quintic(m: u64) -> Self {
        let m = m.min(MAX_ODD_HALF as u64);
        let inv = 1.0 / m as f64;
        let (mut s2, mut s4, mut s6, mut s8, mut s10) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
        for k in 1..=m {
            let t = k as f64 * inv;
            let t2 = t * t;
            let t4 = t2 * t2;
            s2 += t2;
            s4 += t4;
            s6 += t4 * t2;
            s8 += t4 * t4;
            s10 += t4 * t4 * t2;
        }
        // Normal equations of d = 2 (a₁ t + a₃ t³ + a₅ t⁵); the slope is a₁ / m, and a₁ is
        // the first row of their inverse (cofactors over the determinant) times Σ tⁱ·d.
        let det = s2 * (s6 * s10 - s8 * s8) - s4 * (s4 * s10 - s8 * s6) + s6 * (s4 * s8 - s6 * s6);
        if m < 3 || det.abs() < 1e-300 {
            return Self::cubic(m);
        }
        let (c1, c3, c5) = (s6 * s10 - s8 * s8, s6 * s8 - s4 * s10, s4 * s8 - s6 * s6);
        let mut w = [0.0f64; MAX_ODD_HALF + 1];
        for k in 1..=m {
            let t = k as f64 * inv;
            let t2 = t * t;
            w[k as usize] = 0.5 * inv * t * (c1 + t2 * (c3 + t2 * c5)) / det;
        }
        Self { w, m }
    }

    /// Slope of `x` at `c`, per sample.
    #[inline]
    fn at<F: Fn(u64) -> f32>(&self, x: &F, c: u64) -> f64 {
        let mut acc = 0.0f64;
        for k in 1..=self.m {
            acc += self.w[k as usize] * (x(c + k) - x(c - k)) as f64;
        }
        acc
    }

    /// Sub-sample extremum of this slope over `[lo, hi]`, refined by the least-squares
    /// parabola of [`steepest_of`] over the top [`LSQ_TOP`] of the slope pulse: on a noisy mean
    /// with a flat-topped slope (broad edges) three points mostly fit the noise.
    fn steepest_lsq(&self, x: &[f32; TEMPLATE_POINTS], lo: u64, hi: u64, sign: f64) -> f64 {
        let mut v = [0.0f32; TEMPLATE_POINTS];
        for c in lo..=hi {
            v[c as usize] = (sign * self.at_grid(x, c as usize)) as f32;
        }
        steepest_of(&|c| v[c as usize], lo, hi, self.m, LSQ_TOP).0
    }

    /// [`at`](Self::at) on a template grid: slices instead of a closure, four partial sums
    /// (the sum is latency-bound otherwise). `m ≤ c < TEMPLATE_POINTS − m` (the callers'
    /// ranges keep `m + 2` points from either end).
    #[inline]
    fn at_grid(&self, v: &[f32; TEMPLATE_POINTS], c: usize) -> f64 {
        let m = self.m as usize;
        let (right, left, w) = (&v[c + 1..=c + m], &v[c - m..c], &self.w[1..=m]);
        let mut acc = [0.0f64; 4];
        for (i, ((&wk, &r), &l)) in w.iter().zip(right).zip(left.iter().rev()).enumerate() {
            acc[i % 4] += wk * (r - l) as f64;
        }
        (acc[0] + acc[1]) + (acc[2] + acc[3])
    }

    /// Sub-sample extremum of this slope over `[lo, hi]` (see [`steepest`]), refined by a
    /// 3-point parabola: for the quiet mean shape on its fine grid.
    fn steepest<F: Fn(u64) -> f32>(&self, x: &F, lo: u64, hi: u64, sign: f64) -> f64 {
        let mut best = lo;
        let mut best_v = f64::NEG_INFINITY;
        for c in lo..=hi {
            let v = sign * self.at(x, c);
            if v > best_v {
                best_v = v;
                best = c;
            }
        }
        let mut pos = best as f64;
        if best > lo && best < hi {
            let a = sign * self.at(x, best - 1);
            let c = sign * self.at(x, best + 1);
            let den = a - 2.0 * best_v + c;
            if den < 0.0 {
                pos += (0.5 * (a - c) / den).clamp(-0.5, 0.5);
            }
        }
        pos
    }
}

/// Share of the peak above which the least-squares vertex of a strain-anchored mean shape's
/// slope is fitted: wide enough to average the mean's residual noise, narrow enough that an
/// asymmetric slope pulse (edge pulse on one side) does not pull the vertex to its broad side.
const LSQ_TOP: f32 = 0.5;

/// Grid points of an edge template.
const TEMPLATE_POINTS: usize = 257;
/// Half-span of an edge template, in patch durations.
const TEMPLATE_HALF_SPAN: f64 = 0.4;
/// Derivative half-width used to locate the steepest point on the averaged template, in patch
/// durations (window ≈ 16 % of the patch). Narrower windows have less bias on noise-free
/// edges (0.025 P: < 0.3 samples) but lock onto the tread-block tone, which is phase-locked
/// to the tread and therefore does *not* average out over revolutions; 0.08 P was the best
/// compromise measured on simulated cement and fresh snow at 10–50 km/h (see the crate README).
const TEMPLATE_FINE_HALF: f64 = 0.08;
/// Smallest weight of a new pass in the running mean shape (an exponential mean over about
/// 1/weight = 33 revolutions): the mean must be quiet for the narrow quintic window below, and
/// it restarts anyway when the patch duration jumps (new surface).
const TEMPLATE_MIN_WEIGHT: f32 = 0.03;
/// Passes in the mean shape before its steepest point is taken with the edge-matched quintic
/// derivative. Before that the mean is a few noisy passes, on which the narrow window finds
/// noise peaks (measured: snow at 10 km/h, braking runs), so the 0.08 P linear-fit window
/// ([`TEMPLATE_FINE_HALF`]) is used, with its inward bias of ~0.2–1 sample on pulsed edges.
const FINE_MIN_PASSES: u32 = 12;
/// Half-width of the short cubic derivative that measures the edge width on the mean shape,
/// patch durations.
const WIDTH_PROBE_HALF: f64 = 0.05;
/// Half-width of the edge-matched (quintic) derivative, in units of the measured edge width (FWHM
/// of the slope pulse). With the cubic fit used before, 0.8 was less biased but noisier; 2.2
/// brought back most of the linear
/// window's bias (measured on tire-sim runs, cement and fresh snow).
const FINE_WIDTH_FACTOR: f64 = 1.5;
/// The edge-matched derivative is used only on edges narrower than this (FWHM, patch durations):
/// there the 0.08 P linear window is about as wide as the edge and its bias is large (≈ 1
/// sample inward on cement at 20 km/h). On broad edges that window is already small against
/// the edge, its bias is small, and the narrower quintic estimate only adds noise (measured: the
/// soft-dip synthetic shape and fresh snow got worse p99 with it).
const SHARP_EDGE_WIDTH: f64 = 1.25 * TEMPLATE_FINE_HALF;

/// Passes in the running mean shape of a strain-anchored edge (its smallest weight is one
/// over this): strain anchoring keeps the passes aligned to a fraction of a sample, so the
/// mean can average longer than the radial-anchored one.
const STRAIN_MEAN_PASSES: u32 = 100;
/// Prior standard deviation of the offset between the strain edge and the radial edge, samples,
/// at a cold start (prior mean 0: the gauge and the accelerometer sit at the same point).
const STRAIN_OFFSET_PRIOR: f64 = 2.5;
/// The same after a restart of the mean shape (a new surface), whose prior mean is the offset
/// the previous shape measured: the offset is the sensors' geometry, which a surface changes
/// little (measured on tire-sim: cement and fresh snow differ by < 0.6 samples at 20–50 km/h).
const STRAIN_OFFSET_CARRIED: f64 = 0.5;
/// Passes a strain-anchored mean shape needs before its offset is measured (before that, the
/// prior alone).
const STRAIN_MIN_PASSES: u32 = 8;

/// What the mean shapes need to know of the pass being refined.
#[derive(Debug, Clone, Copy)]
struct PassScale {
    /// Pass duration (entry to exit), samples.
    patch: f64,
    /// Half-width of the wide edge-timing derivative, samples.
    h: u64,
    /// Centripetal level the shapes are normalised by, m/s².
    scale: f32,
    /// Revolution period, samples (0: not yet measured).
    rev_samples: f64,
}

/// Where a template's steepest point is measured.
enum Locate {
    /// Linear least-squares slope of half-width `h` over `[lo, hi]`.
    Linear { lo: u64, hi: u64, h: u64 },
    /// Edge-matched quintic slope over `[lo, hi]`.
    Quintic { lo: u64, hi: u64, slope: OddSlope },
    /// The same, its extremum refined by a least-squares parabola over the top of the pulse.
    QuinticLsq { lo: u64, hi: u64, slope: OddSlope },
}

impl Locate {
    /// Sub-sample grid position of the steepest fall (`sign` −1) or rise (+1) of `v`.
    fn at(&self, v: &[f32; TEMPLATE_POINTS], sign: f32) -> f64 {
        let x = |i: u64| v[i as usize];
        match self {
            Locate::Linear { lo, hi, h } => steepest(&x, *lo, *hi, *h, sign).0,
            Locate::Quintic { lo, hi, slope } => slope.steepest(&x, *lo, *hi, sign as f64),
            Locate::QuinticLsq { lo, hi, slope } => slope.steepest_lsq(v, *lo, *hi, sign as f64),
        }
    }
}

/// Running mean shape of one edge, on a grid in units of the patch duration, used to remove
/// the bias of the wide edge-timing derivative.
///
/// Why: a derivative window wide enough to reject tread-block tones and sensor noise (a
/// quarter of the patch) moves the slope extremum by several samples on asymmetric edges
/// (edge pulse on one side, patch on the other) — the SPEC §3 caution. The bias depends on
/// the edge *shape* only, which changes slowly (surface, load), while the noise changes every
/// pass. So each pass is resampled around its wide-window edge time in units of its own patch
/// duration (speed-invariant), normalised by the centripetal level, and averaged; on the quiet
/// average the wide-window and a narrow-window extremum are both measured, and their
/// difference is the bias to remove. The template restarts when the patch duration jumps by
/// more than 25 % (a new surface), so the first pass on snow uses its own shape.
#[derive(Debug, Clone)]
struct EdgeTemplate {
    values: [f32; TEMPLATE_POINTS],
    count: u32,
    ref_patch: f64,
    /// Smoothed edge width (FWHM of the slope), patch durations; 0 = not yet measured.
    width: f64,
    /// The passes are anchored at their strain edge (else at the radial wide extremum).
    strain_anchor: bool,
    /// Running variance of single-pass offsets about the mean's, samples² (strain anchor).
    offset_var: f64,
    /// Strain anchor: the offset this mean shape started from, and the last one it gave, as
    /// shares of the revolution period.
    prior_offset_rev: f64,
    last_offset_rev: f64,
    /// The prior is an offset measured on an earlier mean shape (not the cold-start 0).
    carried: bool,
}

impl EdgeTemplate {
    fn new() -> Self {
        Self {
            values: [0.0; TEMPLATE_POINTS],
            count: 0,
            ref_patch: 0.0,
            width: 0.0,
            strain_anchor: false,
            offset_var: 0.0,
            prior_offset_rev: 0.0,
            last_offset_rev: 0.0,
            carried: false,
        }
    }

    /// Refines the edge time of one pass and updates the template with it.
    ///
    /// `coarse` is the anchor (the wide-window slope extremum, or the strain edge when
    /// `strain_anchor`), samples. Returns the refined edge time, samples.
    fn refine<const H: usize>(
        &mut self,
        hist: &History<H>,
        coarse: f64,
        pass: &PassScale,
        sign: f32,
        strain_anchor: bool,
    ) -> Option<f64> {
        let PassScale {
            patch,
            h,
            scale,
            rev_samples,
        } = *pass;
        let du = 2.0 * TEMPLATE_HALF_SPAN / (TEMPLATE_POINTS - 1) as f64;
        let span = TEMPLATE_HALF_SPAN * patch;
        // Everything below reads the history within `coarse ± span`.
        let (lo, hi) = (coarse - span, coarse + span);
        // `patch` may be NaN only on absurd input; `is_nan` keeps that case out explicitly.
        if patch.is_nan() || patch <= 4.0 || lo < 2.0 || !hist.holds(lo as u64 - 1, hi as u64 + 3) {
            return None;
        }
        if self.count == 0
            || (patch / self.ref_patch - 1.0).abs() > 0.25
            || strain_anchor != self.strain_anchor
        {
            if strain_anchor != self.strain_anchor {
                (self.prior_offset_rev, self.carried) = (0.0, false);
            } else if self.count >= STRAIN_MIN_PASSES || self.carried {
                // The previous mean shape measured the offset (or carried a measured one).
                self.prior_offset_rev = self.last_offset_rev;
                self.carried = true;
            }
            self.count = 0;
            self.strain_anchor = strain_anchor;
            self.ref_patch = patch;
            self.width = 0.0;
        }
        self.ref_patch += 0.2 * (patch - self.ref_patch);
        let step = du * patch;
        let centre = (TEMPLATE_POINTS / 2) as u64;
        let at = |t: f64| {
            // t ≥ lo ≥ 2 here, so truncation is the floor (libm's floor was not inlined).
            let i = t as u64;
            let f = (t - i as f64) as f32;
            hist.raw_despiked(i) * (1.0 - f) + hist.raw_despiked(i + 1) * f
        };
        // Strain anchor: each grid point averages the samples of its own cell (points
        // `step / k` apart) instead of interpolating two, so at low speed, where the grid is
        // coarser than the samples, the mean uses every sample's noise averaging. (Kept to the
        // span the history was checked for.)
        let k = if strain_anchor {
            (libm::ceil(step) as usize).clamp(1, 8)
        } else {
            1
        };
        let sub = step / k as f64;
        let first_sub = -0.5 * (k - 1) as f64 * sub;
        let sample = |t: f64| {
            let mut acc = 0.0f32;
            for j in 0..k {
                acc += at((t + first_sub + j as f64 * sub).clamp(lo, hi));
            }
            acc / (k as f32 * scale)
        };

        // The pass is added around its anchor, then the bias is measured on the updated mean
        // (so the first pass corrects itself).
        let mut single = [0.0f32; TEMPLATE_POINTS];
        self.add(&sample, coarse, step, &mut single);
        // Radial anchor: every pass is anchored at its own wide-window extremum, so the
        // template centre is where the wide window puts the edge *on average over noisy
        // passes*; where the edge really is comes from a narrow window on the (quiet) mean (on
        // sharp edges an edge-matched quintic one). Their difference is the bias to remove.
        // (Measuring the wide window again on the quiet mean instead of taking the centre
        // misses the part of the bias that noise itself causes: on an asymmetric slope peak
        // the noisy argmax leans to the broad side.) Strain anchor: the same difference is the
        // offset of the radial edge from the strain edge.
        let wide = libm::round(h as f64 / step).max(1.0) as u64;
        let fine = libm::round(TEMPLATE_FINE_HALF / du).max(1.0) as u64;
        // Saturating: a wide window as long as the template half (very broad edges, e.g. deep
        // snow on a large tire at low speed) leaves no reach rather than underflowing.
        let reach = (wide + wide / 2).min(centre.saturating_sub(wide + 2));
        let fine_reach = reach.min(centre.saturating_sub(fine + 2));
        let mut locate = Locate::Linear {
            lo: centre - fine_reach,
            hi: centre + fine_reach,
            h: fine,
        };
        if self.count >= FINE_MIN_PASSES || strain_anchor {
            // Edge width (FWHM of the slope on a short cubic window), smoothed over passes;
            // the final derivative is matched to it.
            let vals = &self.values;
            let x = |i: u64| vals[i as usize];
            let m0 = libm::round(WIDTH_PROBE_HALF / du).max(2.0) as u64;
            let r0 = reach.min(centre - m0 - 2);
            let (lo0, hi0) = (centre - r0, centre + r0);
            let probe = OddSlope::cubic(m0);
            let u0 = libm::round(probe.steepest(&x, lo0, hi0, sign as f64)) as u64;
            let peak = sign as f64 * probe.at(&x, u0);
            let mut l = u0;
            while l > lo0 && sign as f64 * probe.at(&x, l - 1) > 0.5 * peak {
                l -= 1;
            }
            let mut r = u0;
            while r < hi0 && sign as f64 * probe.at(&x, r + 1) > 0.5 * peak {
                r += 1;
            }
            let fwhm = (r - l + 1) as f64 * du;
            self.width = if self.width > 0.0 {
                self.width + 0.2 * (fwhm - self.width)
            } else {
                fwhm
            };
            let fine = libm::round(FINE_WIDTH_FACTOR * self.width / du).max(2.0) as u64;
            let fine = fine.min(centre / 2);
            let fine_reach = reach.min(centre - fine - 2);
            if self.width < SHARP_EDGE_WIDTH || strain_anchor {
                // Quintic, not cubic: on the noise-free simulated signal the cubic fit of
                // this width still left ≈ 1 sample of inward bias at 10 km/h (0.003 P).
                let (lo, hi, slope) = (
                    centre - fine_reach,
                    centre + fine_reach,
                    OddSlope::quintic(fine),
                );
                locate = if strain_anchor {
                    // The radial edge is near the strain edge (the offset prior is a few
                    // samples): candidates within one derivative half-width of it (1.5 FWHM
                    // of the slope pulse, so the vertex fit over its top half stays inside),
                    // not the whole wide reach — the offset locate is most of the per-pass
                    // cost.
                    let r = fine.max(4).min(fine_reach);
                    Locate::QuinticLsq {
                        lo: centre - r,
                        hi: centre + r,
                        slope,
                    }
                } else {
                    Locate::Quintic { lo, hi, slope }
                };
            }
        }
        let offset = |v: &[f32; TEMPLATE_POINTS]| (locate.at(v, sign) - centre as f64) * step;
        let mut c = offset(&self.values);
        if strain_anchor {
            // Shrink the offset measured on the mean toward 0 (the strain edge itself) by how
            // well the mean pins it: single-pass offsets scatter with variance `var`, the
            // mean of `n` passes with `var / n`; the prior is 0 ± STRAIN_OFFSET_PRIOR.
            let d = offset(&single) - c;
            let n = self.count.min(STRAIN_MEAN_PASSES) as f64;
            let a = (1.0 / n).max(0.05);
            self.offset_var = if self.count <= 1 {
                d * d
            } else {
                self.offset_var + a * (d * d - self.offset_var)
            };
            // The prior's mean is the offset the previous mean shape ended with (a new surface
            // restarts the shape, not the sensors' geometry): kept as a share of the
            // revolution, since the offset is a distance along the liner, not a time.
            let prior_mean = self.prior_offset_rev * rev_samples;
            let sd = if self.carried {
                STRAIN_OFFSET_CARRIED
            } else {
                STRAIN_OFFSET_PRIOR
            };
            let prior = sd * sd;
            let var = if self.count < STRAIN_MIN_PASSES {
                f64::INFINITY
            } else {
                self.offset_var
            };
            c = prior_mean + (c - prior_mean) * prior / (prior + var / n);
            if rev_samples > 0.0 {
                self.last_offset_rev = c / rev_samples;
            }
        }
        // Never move an edge by more than the wide window itself.
        (c.abs() <= h as f64).then_some(coarse + c)
    }

    /// Adds a pass, resampled around `anchor` (samples), to the running mean shape; the pass
    /// alone is left in `single`.
    fn add<F: Fn(f64) -> f32>(
        &mut self,
        sample: &F,
        anchor: f64,
        step: f64,
        single: &mut [f32; TEMPLATE_POINTS],
    ) {
        let centre = (TEMPLATE_POINTS / 2) as f64;
        let floor = if self.strain_anchor {
            1.0 / STRAIN_MEAN_PASSES as f32
        } else {
            TEMPLATE_MIN_WEIGHT
        };
        let alpha = (1.0 / (self.count + 1) as f32).max(floor);
        let first = self.count == 0;
        for (g, (v, one)) in self.values.iter_mut().zip(single.iter_mut()).enumerate() {
            let x = sample(anchor + (g as f64 - centre) * step);
            *one = x;
            *v = if first { x } else { *v + alpha * (x - *v) };
        }
        self.count = self.count.saturating_add(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reproducible test signal: a noisy smooth step (an edge) on a slow wave.
    fn signal(n: usize) -> [f32; 1024] {
        let mut x = [0.0f32; 1024];
        let mut state = 0x2545_f491_4f6c_dd1du64;
        for (i, v) in x.iter_mut().enumerate().take(n) {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let noise = (state >> 40) as f32 / (1u64 << 24) as f32 - 0.5;
            let t = (i as f32 - 500.0) / 40.0;
            *v = 300.0 / (1.0 + libm::expf(-t)) + 20.0 * libm::sinf(i as f32 * 0.01) + 3.0 * noise;
        }
        x
    }

    #[test]
    fn sliding_slopes_find_the_same_extremum_as_direct_ones() {
        let x = signal(1024);
        let f = |i: u64| x[i as usize];
        for h in [3u64, 17, 60, 127] {
            for sign in [-1.0f32, 1.0] {
                let (lo, hi) = (h + 2, 1023 - h - 2);
                let (p, v) = steepest(&f, lo, hi, h, sign);
                let (pd, vd) = steepest_of(&|c| sign * slope_at(&f, c, h), lo, hi, h, 0.7);
                let vd = sign * vd;
                assert!((p - pd).abs() < 1e-3, "h {h} sign {sign}: {p} vs {pd}");
                assert!(
                    (v - vd).abs() <= 1e-4 * vd.abs().max(1.0),
                    "h {h}: {v} vs {vd}"
                );
            }
        }
    }

    #[test]
    fn odd_fits_are_exact_on_polynomials_of_their_order() {
        // Slope at c of p(t) = Σ aⱼ (t − c)ʲ is a₁: the cubic fit must be exact up to degree
        // 4 (even terms cancel in x(c + k) − x(c − k)), the quintic up to degree 6.
        let c = 200u64;
        fn poly(coef: [f64; 7], c: u64) -> impl Fn(u64) -> f32 {
            move |i: u64| {
                let t = (i as f64 - c as f64) / 50.0;
                coef.iter().rev().fold(0.0, |acc, a| acc * t + a) as f32
            }
        }
        let quartic = poly([1.0, 2.0, -3.0, 0.5, 0.25, 0.0, 0.0], c);
        let sextic = poly([1.0, 2.0, -3.0, 0.5, 0.25, -0.4, 0.1], c);
        for m in [4u64, 20, 60] {
            let cubic = OddSlope::cubic(m).at(&quartic, c);
            assert!((cubic - 2.0 / 50.0).abs() < 2e-5, "cubic m {m}: {cubic}");
            let quintic = OddSlope::quintic(m).at(&sextic, c);
            assert!(
                (quintic - 2.0 / 50.0).abs() < 2e-5,
                "quintic m {m}: {quintic}"
            );
        }
        // And the quintic fit is not exact by accident of a too-low order: the cubic one
        // misses the fifth-degree term.
        let cubic = OddSlope::cubic(60).at(&sextic, c);
        assert!(
            (cubic - 2.0 / 50.0).abs() > 1e-4,
            "cubic on a sextic: {cubic}"
        );
    }
}
