//! The edge detector's state machine (stages 1–2 of the [module doc](super)): coarse pass
//! detection on the smoothed signal, then each pass moved through edge timing, bias correction
//! and emission as soon as the samples each step needs are held.

use super::slope::{CachedSlope, steepest};
use super::strain::StrainGate;
use super::template::{EdgeTemplate, Locate, PassScale};
use super::tuning::*;
use super::{ContactPatch, DetectedPass, EdgeConfig};
use crate::error::ConfigError;
use crate::history::History;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Off,
    In {
        entry: u64,
        min: f32,
    },
    /// Patch left at `exit`; the edges are timed at `ready_at`. The entry's samples are
    /// usually all held when the patch is left, so its timing is done then (`early`), on a
    /// push that has nothing else to do, not on the push that times the exit.
    Tail {
        entry: u64,
        exit: u64,
        ready_at: u64,
        early: Option<EntryTiming>,
    },
    /// Edges timed; the bias correction is due at `ready_at`.
    Timed {
        timed: TimedEdges,
        ready_at: u64,
    },
    /// The correction due, with the scale `pass` taken on the push it became due (so the
    /// result does not depend on which push runs it); the exit's correction starts on this
    /// push, or on the next when this one timed the edges.
    Scaled {
        timed: TimedEdges,
        pass: PassScale,
    },
    /// The exit's pass added to its mean shape (`fitted`, where to measure its steepest
    /// point; `None`: the exit keeps its timed position); measured on the next push.
    ExitFitted {
        timed: TimedEdges,
        pass: PassScale,
        fitted: Option<Locate>,
    },
    /// The exit corrected (`exit`), the entry's correction left to the next push.
    Correcting {
        timed: TimedEdges,
        pass: PassScale,
        exit: f64,
    },
    /// The entry's pass added to its mean shape; its steepest point is measured on the next
    /// push.
    EntryFitted {
        timed: TimedEdges,
        pass: PassScale,
        exit: f64,
        fitted: Option<Locate>,
    },
    /// Edges final; the pass is emitted at `ready_at`, once its whole window is held.
    Ready {
        timed: TimedEdges,
        ready_at: u64,
    },
}

/// The per-sample trackers of the smoothed signal. Every update is one of these methods, so
/// the run between passes ([`EdgeDetector::advance_off_run`], on a local copy held in
/// registers) does exactly the operations of [`EdgeDetector::advance`].
#[derive(Debug, Clone, Copy, Default)]
struct Trackers {
    /// Off-patch level `R`, m/s² (frozen inside the patch): Brown's double exponential
    /// smoothing `2·s1 − s2`, which follows a ramp (the gravity wobble) without lag.
    level: f32,
    s1: f32,
    s2: f32,
    /// Centripetal level `C`, m/s².
    centripetal: f32,
    /// Variance of the smoothed signal about the off-patch level, (m/s²)².
    noise_var: f32,
}

impl Trackers {
    #[inline(always)]
    fn finite(&self) -> bool {
        self.level.is_finite() && self.centripetal.is_finite() && self.noise_var.is_finite()
    }

    /// Every tracker at `y` (the first sample, or after a restart).
    fn start(&mut self, y: f32) {
        self.level = y;
        self.s1 = y;
        self.s2 = y;
        self.centripetal = y.abs();
    }

    #[inline(always)]
    fn follow_centripetal(&mut self, a_c: f32, y: f32) {
        self.centripetal = (1.0 - a_c) * self.centripetal + a_c * y;
    }

    #[inline(always)]
    fn track_level(&mut self, a: f32, y: f32) {
        let d = y - self.level;
        // Written as `(1 − a)·s + a·x`, not `s + a·(x − s)`: the loop-carried dependency of
        // each tracker is then one multiply and one add per sample instead of three
        // operations, and these chains bound the per-sample cost.
        let b = NOISE_GAIN_SHARE * a;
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

    /// Depth below the off-patch level that starts and ends a pass, m/s².
    ///
    /// It follows the centripetal level, but never sinks into the noise: at 5 km/h v²/r is
    /// only 6.4 m/s² and 15 % of it is ~1.5σ of the smoothed sensor noise, which would start
    /// a candidate pass every few milliseconds.
    #[inline(always)]
    fn threshold_level(&self, detect_fraction: f32) -> f32 {
        (detect_fraction * self.centripetal.max(0.0))
            .max(NOISE_SIGMAS * libm::sqrtf(self.noise_var))
    }

    /// [`threshold_level`](Self::threshold_level), or +∞ while it is not positive (no pass
    /// can start on a zero threshold).
    #[inline(always)]
    fn threshold(&self, detect_fraction: f32) -> f32 {
        let t = self.threshold_level(detect_fraction);
        if t > 0.0 { t } else { f32::INFINITY }
    }

    /// Whether `y` is deep enough below the level to start a pass.
    ///
    /// The same answer as `level − y > threshold(detect_fraction)`, but the noise term (a
    /// square root) is computed only when the depth already exceeds the centripetal term:
    /// `d > max(a, b)` needs `d > a`, and between passes `d` rarely is.
    #[inline(always)]
    fn enters(&self, y: f32, detect_fraction: f32) -> bool {
        let d = self.level - y;
        d > detect_fraction * self.centripetal.max(0.0) && d > self.threshold(detect_fraction)
    }

    /// Whether `y` is back above the line that ends a pass.
    #[inline(always)]
    fn leaves(&self, y: f32, detect_fraction: f32) -> bool {
        y > self.level - self.threshold_level(detect_fraction)
    }
}

/// Streaming contact-patch detector over a [`History`] of smoothed and raw samples.
#[derive(Debug, Clone)]
pub struct EdgeDetector {
    config: EdgeConfig,
    fs: f64,
    /// Rolling circumference, m: used only to guess the revolution period from the
    /// centripetal level before the first two entries have been seen.
    circumference_m: f32,
    /// Liner radius guess, m (circumference / 2π × 0.95), only for the start-up period guess.
    radius_m: f32,
    initialised: bool,
    /// The level, centripetal and noise trackers.
    trackers: Trackers,
    phase: Phase,
    /// Smoothed revolution period, s.
    period_est_s: Option<f64>,
    /// Smoothed patch duration, samples.
    patch_est: Option<f64>,
    last_entry_s: Option<f64>,
    /// The last entry-to-entry interval judged a revolution period, s (None after start or a
    /// gap), and the last interval whatever it was.
    period_ref_s: Option<f64>,
    last_interval_s: Option<f64>,
    /// Mean shapes anchored at the edges in use (strain edges where the gauge gives them).
    entry_template: EdgeTemplate,
    exit_template: EdgeTemplate,
    /// Cached tracker gains `(a_c, a_r)` and the period estimate they were computed for
    /// (NaN: recompute).
    gains: (f32, f32),
    gains_period_s: f64,
    /// The linear kernels of the wide radial derivative and of the strain edges.
    wide_slope: CachedSlope,
    strain_slope: CachedSlope,
    /// A pass was emitted: the kernel caches fit the widths the next pass may need, one fit
    /// per push between passes, so that no refit lands on the push completing a pass.
    prefetch_due: bool,
}

impl EdgeDetector {
    /// New detector for samples at `sample_rate_hz` from a tire of rolling circumference
    /// `circumference_m` (both finite and positive; errors name the [`ChainConfig`] field).
    ///
    /// [`ChainConfig`]: crate::ChainConfig
    pub fn new(
        config: EdgeConfig,
        sample_rate_hz: f32,
        circumference_m: f32,
    ) -> Result<Self, ConfigError> {
        config.validate()?;
        if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
            return Err(ConfigError::SampleRate { hz: sample_rate_hz });
        }
        if !(circumference_m.is_finite() && circumference_m > 0.0) {
            return Err(ConfigError::Circumference { m: circumference_m });
        }
        Ok(Self::fresh(config, sample_rate_hz as f64, circumference_m))
    }

    fn fresh(config: EdgeConfig, fs: f64, circumference_m: f32) -> Self {
        Self {
            config,
            fs,
            circumference_m,
            radius_m: circumference_m / core::f32::consts::TAU * LINER_RADIUS_SHARE,
            initialised: false,
            trackers: Trackers::default(),
            phase: Phase::Off,
            period_est_s: None,
            patch_est: None,
            last_entry_s: None,
            period_ref_s: None,
            last_interval_s: None,
            entry_template: EdgeTemplate::new(),
            exit_template: EdgeTemplate::new(),
            gains: (0.0, 0.0),
            gains_period_s: f64::NAN,
            wide_slope: CachedSlope::new(1),
            strain_slope: CachedSlope::new(1),
            prefetch_due: false,
        }
    }

    /// Back to the freshly constructed state.
    pub fn reset(&mut self) {
        *self = Self::fresh(self.config, self.fs, self.circumference_m);
    }

    /// A discontinuity: the pass in progress is dropped and the next pass has no period.
    /// Level estimates are kept (the road and speed rarely change during a short gap).
    pub fn invalidate(&mut self) {
        self.phase = Phase::Off;
        self.entry_template.forget();
        self.exit_template.forget();
        self.last_entry_s = None;
        self.period_ref_s = None;
        self.last_interval_s = None;
    }

    /// Measured centripetal level (≈ v²/r at the sensor), m/s².
    pub fn centripetal_mps2(&self) -> f32 {
        self.trackers.centripetal
    }

    /// Revolution period the detector currently assumes, s.
    pub fn period_estimate_s(&self) -> f64 {
        match self.period_est_s {
            Some(t) => t,
            None => {
                let c = self.trackers.centripetal.max(MIN_CENTRIPETAL_MPS2);
                let v = libm::sqrtf(c * self.radius_m);
                (self.circumference_m / v) as f64
            }
        }
    }

    /// How many more samples the detector can advance, from `next` (the index of its next
    /// [`advance`](Self::advance)), before an advance may emit a pass; 0: the next may.
    ///
    /// A pass comes out once one patch length past its exit is held (its window's end), so
    /// inside a pass this is a lower bound: while the patch lasts, twice the patch it has
    /// already become (at least the shortest it is accepted as) from its entry; after the exit,
    /// the window's end, less a slack (`EMISSION_SLACK`, 24 samples) for the edge timing and
    /// bias correction moving the edges. Between passes it is a prediction: the next entry one
    /// revolution period after the last, as early as accelerating at `max_accel_mps2` makes
    /// it, then a pass of twice `PREDICTED_PATCH_SHARE` (one half) of the recent patches.
    /// `None` when there is no prediction (start, reset, or a gap: no entry since).
    pub fn samples_to_pass(&self, next: u64, max_accel_mps2: f32) -> Option<u64> {
        // Entry at `entry`, a patch of at least `patch` samples: out at its exit plus one
        // patch length at the earliest.
        let out_after = |entry: u64, patch: u64| (entry + 2 * patch).saturating_sub(EMISSION_SLACK);
        let expected = self.expected_patch_samples();
        let earliest = match self.phase {
            Phase::Off => {
                // The shortest period in sight: after a missed pass the smoothed one runs
                // long for a few revolutions, and a prediction that is late delays a pass.
                let (last, period) = (self.last_entry_s?, self.period_est_s?);
                let period = [self.period_ref_s, self.last_interval_s]
                    .into_iter()
                    .flatten()
                    .fold(period, f64::min);
                // One revolution at `a` from the speed C/T shortens the period by
                // T·aT/(C/T + aT) = aT³/(C + aT²).
                let a = max_accel_mps2.max(0.0) as f64;
                let c = self.circumference_m as f64;
                let lead = a * period * period * period / (c + a * period * period);
                let entry = libm::floor((last + period - lead) * self.fs).max(0.0) as u64;
                let patch = libm::ceil(PREDICTED_PATCH_SHARE * expected) as u64;
                out_after(entry.max(next), patch)
            }
            Phase::In { entry, .. } => {
                let shortest = libm::ceil((MIN_PATCH_SHARE * expected).max(MIN_PATCH_SAMPLES));
                let patch = (next.saturating_sub(entry)).max(shortest as u64);
                out_after(entry, patch)
            }
            Phase::Tail {
                entry,
                exit,
                ready_at,
                ..
            } => out_after(entry, exit.saturating_sub(entry)).max(ready_at),
            Phase::Timed { timed, .. }
            | Phase::Scaled { timed, .. }
            | Phase::ExitFitted { timed, .. }
            | Phase::Correcting { timed, .. }
            | Phase::EntryFitted { timed, .. } => {
                pass_window(&timed).1.saturating_sub(1 + EMISSION_SLACK)
            }
            Phase::Ready { ready_at, .. } => ready_at,
        };
        Some(earliest.saturating_sub(next))
    }

    fn expected_patch_samples(&self) -> f64 {
        match self.patch_est {
            Some(p) => p,
            None => {
                let v = (self.circumference_m as f64) / self.period_estimate_s();
                TYPICAL_CONTACT_M as f64 / v * self.fs
            }
        }
    }

    /// Advances to the sample at `index`, which must already be written to `hist` (the
    /// detector reads the history, it holds no samples of its own). Returns a pass once its
    /// trailing window has been seen.
    ///
    /// The per-sample part (trackers, the search for a patch) is inlined into the caller's
    /// loop; the stages of a pass run out of line, so their stack frame is not set up for
    /// every sample.
    #[inline(always)]
    pub fn advance<const H: usize>(
        &mut self,
        hist: &History<H>,
        index: u64,
    ) -> Option<DetectedPass> {
        let y = hist.smooth(index);
        if !y.is_finite() {
            return None;
        }
        if !self.trackers.finite() {
            // Absurd but finite input (e.g. 1e38 m/s²) overflowed a tracker: start afresh
            // rather than stay stuck on NaN.
            self.initialised = false;
            self.trackers.noise_var = 0.0;
            self.phase = Phase::Off;
        }
        if !self.initialised {
            self.initialised = true;
            self.trackers.start(y);
        }
        let (a_c, a_r) = self.gains();
        self.trackers.follow_centripetal(a_c, y);

        match self.phase {
            Phase::Off => {
                if self.prefetch_due {
                    self.prefetch_due = self.prefetch_kernel();
                }
                if self.trackers.enters(y, self.config.detect_fraction) {
                    self.phase = Phase::In {
                        entry: index,
                        min: y,
                    };
                } else {
                    self.trackers.track_level(a_r, y);
                }
                None
            }
            Phase::In { entry, min } => {
                let min = min.min(y);
                let dur = (index - entry) as f64;
                let expected = self.expected_patch_samples();
                // A quarter of the history: the pass window (three patches) and its margins must fit.
                let max_patch = (MAX_PATCH_FACTOR * expected).min(H as f64 / 4.0);
                if self.trackers.leaves(y, self.config.detect_fraction) {
                    if dur >= MIN_PATCH_SAMPLES
                        && dur >= MIN_PATCH_SHARE * expected
                        && dur <= max_patch
                    {
                        self.leave_patch(hist, entry, index);
                    } else {
                        self.phase = Phase::Off;
                    }
                } else if dur > max_patch {
                    // Stuck below the line (speed collapsed, or a bad level): start afresh.
                    self.phase = Phase::Off;
                    self.trackers.restart_level(y);
                } else {
                    self.phase = Phase::In { entry, min };
                }
                None
            }
            Phase::Tail { .. }
            | Phase::Timed { .. }
            | Phase::Scaled { .. }
            | Phase::ExitFitted { .. }
            | Phase::Correcting { .. }
            | Phase::EntryFitted { .. }
            | Phase::Ready { .. } => {
                self.trackers.track_level(a_r, y);
                self.advance_pass(hist, index)
            }
        }
    }

    /// [`advance`](Self::advance) over a run of samples between passes, from the sample at
    /// `first` on, with smoothed values `ys`: exactly what that many `advance` calls do (the
    /// same operations in the same order, on the trackers held in registers), for as long as
    /// nothing but the trackers can change. Returns how many samples it took, at most
    /// `ys.len()`; the last one taken may have started a pass. It takes none unless the
    /// detector is between passes with its gains fixed by a measured period and no kernel
    /// prefetch due, and it stops before a non-finite value or an overflowed tracker, which
    /// `advance` then handles.
    ///
    /// `each(i)` is called for every sample taken, `i` its position in `ys`, before the
    /// trackers take it. The run reads no history, so `each` may write that sample to it: the
    /// chain does, in the same loop, so that the stores fill the time the trackers' serial
    /// multiply–add chains leave idle.
    #[inline(always)]
    pub fn advance_off_run(
        &mut self,
        ys: &[f32],
        first: u64,
        mut each: impl FnMut(usize),
    ) -> usize {
        if !(matches!(self.phase, Phase::Off)
            && self.initialised
            && !self.prefetch_due
            && self.period_est_s == Some(self.gains_period_s))
        {
            return 0;
        }
        let (a_c, a_r) = self.gains;
        let fraction = self.config.detect_fraction;
        let mut t = self.trackers;
        let mut taken = ys.len();
        for (i, &y) in ys.iter().enumerate() {
            if !(y.is_finite() && t.finite()) {
                taken = i;
                break;
            }
            each(i);
            t.follow_centripetal(a_c, y);
            if t.enters(y, fraction) {
                self.phase = Phase::In {
                    entry: first + i as u64,
                    min: y,
                };
                taken = i + 1;
                break;
            }
            t.track_level(a_r, y);
        }
        self.trackers = t;
        taken
    }

    /// The patch entered at `entry` was left at `exit` (the sample now): the pass moves to
    /// its tail, and the entry is timed now if its samples are held.
    #[inline(never)]
    fn leave_patch<const H: usize>(&mut self, hist: &History<H>, entry: u64, exit: u64) {
        let pc = exit - entry;
        let h = self.edge_half_width(pc);
        // The edge search reaches `pc/4 + 2 + h` past the exit crossing and its last slope
        // needs `h + 1` more raw samples (median + derivative half-width; see `time_edges`).
        let ready_at = exit + pc / SEARCH_REACH_DIVISOR + 2 * h + 3;
        let early = self.time_entry(hist, entry, exit);
        self.phase = Phase::Tail {
            entry,
            exit,
            ready_at,
            early,
        };
    }

    /// One step of the kernel prefetch ([`CachedSlope::prefetch`]): at most one fit; false
    /// when every cache holds the neighbours of its width.
    #[inline(never)]
    fn prefetch_kernel(&mut self) -> bool {
        self.wide_slope.prefetch()
            || self.strain_slope.prefetch()
            || self.entry_template.prefetch()
            || self.exit_template.prefetch()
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
        let a_c = (1.0 / (CENTRIPETAL_REVOLUTIONS * period * self.fs)).min(1.0) as f32;
        let tau = (period * self.config.level_tau_fraction as f64)
            .clamp(LEVEL_TAU_MIN_S, LEVEL_TAU_MAX_S);
        let a_r = (1.0 / (tau * self.fs)).min(1.0) as f32;
        self.gains = (a_c, a_r);
        // Only a measured period is stable; the start-up guess follows `C` every sample.
        self.gains_period_s = self.period_est_s.unwrap_or(f64::NAN);
        self.gains
    }

    /// Half-width of the edge-timing derivative for a pass whose threshold crossings are
    /// `pc` samples apart.
    fn edge_half_width(&self, pc: u64) -> u64 {
        let max_h = (self.config.max_window / 2) as u64;
        // Window from the steepest-to-steepest duration of the recent passes when known (the
        // threshold crossings of this pass sit inside the edges by an amount that depends on
        // the threshold), else from this pass's crossings.
        let scale = match self.patch_est {
            Some(p)
                if (p / pc as f64) < PATCH_ESTIMATE_FACTOR
                    && (p / pc as f64) > 1.0 / PATCH_ESTIMATE_FACTOR =>
            {
                p as f32
            }
            _ => pc as f32,
        };
        (libm::roundf(self.config.window_fraction * scale * 0.5) as u64).clamp(MIN_EDGE_HALF, max_h)
    }

    /// Moves a pass that has left the patch through its stages as soon as the samples each
    /// needs are held: edge timing (the in-use derivative window past the exit), bias
    /// correction (the template span past the exit edge), then emission (the pass window:
    /// one patch length past the exit). Waiting for exactly those samples, not for the
    /// largest derivative window, is pure latency: ~30 ms less at 50 km/h.
    ///
    /// No push runs more than one of the exit's timing, the two halves of the exit's
    /// correction (the pass added to the mean shape; the mean's steepest point), the two of
    /// the entry's, and the emission (each 1–3 µs here; a caller pushing one sample at a
    /// time waits for its slowest push): a correction due on the push that timed the edges
    /// starts on the next one, each half and the entry's after the exit's take a push of
    /// their own, and the emission waits for the push after the last at least. On a steady
    /// surface at 10–50 km/h the window ends later than that anyway
    /// (`tests/pass_schedule.rs`), so the spreading adds no latency there; with short patches
    /// (80 km/h and more) and on the first passes after snow, whose derivative window still
    /// has the snow's width, a pass comes out up to 5 samples (0.625 ms at 8 kHz) later than
    /// with every step on one push (simulated runs, 10–250 km/h; 6 samples once at 160 km/h).
    #[inline(never)]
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
                    early,
                } if index >= ready_at => match self.time_edges(hist, entry, exit, early) {
                    Some(timed) if !self.config.bias_correction => {
                        self.finish_correction(timed, timed.entry_pos, timed.exit_pos, index)?;
                    }
                    Some(timed) => {
                        let span = TEMPLATE_HALF_SPAN * (timed.exit_pos - timed.entry_pos);
                        let ready_at = (timed.exit_pos + span).max(0.0) as u64 + 2;
                        if index >= ready_at {
                            // Due at once: the correction starts on the next push.
                            let pass = self.pass_scale(&timed);
                            self.phase = Phase::Scaled { timed, pass };
                            return None;
                        }
                        self.phase = Phase::Timed { timed, ready_at };
                    }
                    None => {
                        self.phase = Phase::Off;
                        return None;
                    }
                },
                Phase::Timed { timed, ready_at } if index >= ready_at => {
                    let pass = self.pass_scale(&timed);
                    self.phase = Phase::Scaled { timed, pass };
                }
                Phase::Scaled { timed, pass } => {
                    let fitted = self.fit_edge(hist, &timed, &pass, Edge::Exit);
                    self.phase = Phase::ExitFitted {
                        timed,
                        pass,
                        fitted,
                    };
                    return None;
                }
                Phase::ExitFitted {
                    timed,
                    pass,
                    fitted,
                } => {
                    let exit = self.locate_edge(&timed, &pass, Edge::Exit, fitted);
                    self.phase = Phase::Correcting { timed, pass, exit };
                    return None;
                }
                Phase::Correcting { timed, pass, exit } => {
                    let fitted = self.fit_edge(hist, &timed, &pass, Edge::Entry);
                    self.phase = Phase::EntryFitted {
                        timed,
                        pass,
                        exit,
                        fitted,
                    };
                    return None;
                }
                Phase::EntryFitted {
                    timed,
                    pass,
                    exit,
                    fitted,
                } => {
                    let entry = self.locate_edge(&timed, &pass, Edge::Entry, fitted);
                    // The emission waits for the next push at least.
                    self.finish_correction(timed, entry, exit, index + 1)?;
                    return None;
                }
                Phase::Ready { timed, ready_at } if index >= ready_at => {
                    self.phase = Phase::Off;
                    return Some(self.emit(hist, timed));
                }
                _ => return None,
            }
        }
    }

    /// The search ranges of a pass whose threshold crossings are `entry`, `exit`: the
    /// derivative half-width and the entry and exit windows.
    fn search(&self, entry: u64, exit: u64) -> Search {
        let pc = exit - entry;
        let h = self.edge_half_width(pc);
        let reach = pc / SEARCH_REACH_DIVISOR + 2;
        Search {
            h,
            entry: (entry.saturating_sub(reach + h), entry + reach),
            exit: (exit.saturating_sub(reach), exit + reach + h),
        }
    }

    /// The entry's timing (stage 2 on the entry alone, with the strain gate of the pass), if
    /// every sample it reads is held; `None` otherwise (then [`time_edges`](Self::time_edges)
    /// does it).
    fn time_entry<const H: usize>(
        &mut self,
        hist: &History<H>,
        entry: u64,
        exit: u64,
    ) -> Option<EntryTiming> {
        let Search {
            h,
            entry: (e_lo, e_hi),
            ..
        } = self.search(entry, exit);
        // The entry's radial slopes need h + 1 samples past `e_hi`, its strain slopes fewer.
        if !hist.holds(e_lo.saturating_sub(2 * h + 2), e_hi + h + 2) || e_lo < 2 * h + 2 {
            return None;
        }
        let despiked = |i: u64| hist.raw_despiked(i);
        let line = self.wide_slope.get(h);
        let (pos, slope) = steepest(&despiked, e_lo, e_hi, line, -1.0);
        let mut timing = EntryTiming {
            pos,
            slope,
            strain: None,
        };
        let pc = exit - entry;
        if self.config.strain_edges && pc >= STRAIN_MIN_PATCH {
            let fraction = self.config.window_fraction;
            let gate = StrainGate::of(hist, entry, exit, h, fraction, &mut self.strain_slope);
            let line = self.strain_slope.current();
            // Strain rises into the patch (the flattened liner is in tension).
            let edge = gate.edge(hist, pos, (e_lo, e_hi), h, line, 1.0);
            timing.strain = Some((gate, edge));
        }
        Some(timing)
    }

    /// Steepest fall and rise around the threshold crossings (stage 2 of the module doc); the
    /// entry's from `early` when [`time_entry`](Self::time_entry) could do it already.
    fn time_edges<const H: usize>(
        &mut self,
        hist: &History<H>,
        entry: u64,
        exit: u64,
        early: Option<EntryTiming>,
    ) -> Option<TimedEdges> {
        let Search {
            h,
            entry: (e_lo, _),
            exit: (x_lo, x_hi),
        } = self.search(entry, exit);
        let h2 = 2 * h;
        // Slopes need h + 1 samples either side (median + derivative half-width); the older
        // side keeps a wider margin, it costs no latency.
        if !hist.holds(e_lo.saturating_sub(h2 + 2), x_hi + h + 2) || e_lo < h2 + 2 {
            return None;
        }
        let entry_timing = match early {
            Some(timing) => timing,
            None => self.time_entry(hist, entry, exit)?,
        };
        let despiked = |i: u64| hist.raw_despiked(i);
        let line = self.wide_slope.get(h);
        let (exit_pos, exit_slope) = steepest(&despiked, x_lo, x_hi, line, 1.0);
        let mut t = TimedEdges {
            entry_pos: entry_timing.pos,
            exit_pos,
            entry_slope: entry_timing.slope,
            exit_slope,
            h,
            entry_strain: false,
            exit_strain: false,
        };
        if let Some((gate, entry_edge)) = entry_timing.strain {
            // The gate left the strain derivative of this pass in the cache, and nothing has
            // fitted a strain kernel since (the prefetch runs only between passes).
            let line = self.strain_slope.current();
            if let Some(e) = entry_edge {
                t.entry_pos = e;
                t.entry_strain = true;
            }
            // Strain falls out of the patch.
            if let Some(x) = gate.edge(hist, exit_pos, (x_lo, x_hi), h, line, -1.0) {
                t.exit_pos = x;
                t.exit_strain = true;
            }
        }
        Some(t)
    }

    /// What the mean shapes are told of a pass: its timed duration and derivative width, and
    /// the detector's level and period estimate when the correction is due.
    fn pass_scale(&self, t: &TimedEdges) -> PassScale {
        PassScale {
            patch: t.exit_pos - t.entry_pos,
            h: t.h,
            scale: self.trackers.centripetal.abs().max(MIN_CENTRIPETAL_MPS2),
            // Revolution period in samples, 0 before one is measured (no carried offset).
            rev_samples: self.period_est_s.map_or(0.0, |t| t * self.fs),
        }
    }

    /// Bias correction of one edge with its running mean shape (stage 3), first half: the
    /// pass added to the edge's mean shape ([`EdgeTemplate::add_pass`]). Each edge is
    /// corrected from its timed position, independently of the other.
    fn fit_edge<const H: usize>(
        &mut self,
        hist: &History<H>,
        t: &TimedEdges,
        pass: &PassScale,
        edge: Edge,
    ) -> Option<Locate> {
        let (pos, strain, sign, shape) = self.edge_parts(t, edge);
        // Radial anchor: the wide extremum less the bias its mean shape shows (stage 3).
        // Strain anchor: the strain edge plus the offset of the radial edge that the
        // strain-anchored mean shape measures (stage 4).
        shape.add_pass(hist, pos, pass, sign, strain)
    }

    /// Second half of an edge's correction: the corrected position, or the timed one when
    /// the mean shape cannot correct it.
    fn locate_edge(
        &mut self,
        t: &TimedEdges,
        pass: &PassScale,
        edge: Edge,
        fitted: Option<Locate>,
    ) -> f64 {
        let (pos, strain, sign, shape) = self.edge_parts(t, edge);
        fitted
            .and_then(|at| shape.locate(pos, at, pass, sign, strain))
            .unwrap_or(pos)
    }

    /// An edge's timed position, whether it is the strain edge, its slope sign and its
    /// mean shape.
    fn edge_parts(&mut self, t: &TimedEdges, edge: Edge) -> (f64, bool, f32, &mut EdgeTemplate) {
        match edge {
            Edge::Entry => (
                t.entry_pos,
                t.entry_strain,
                -1.0f32,
                &mut self.entry_template,
            ),
            Edge::Exit => (t.exit_pos, t.exit_strain, 1.0, &mut self.exit_template),
        }
    }

    /// The corrected edges take effect: the pass waits for its window (and for push `earliest`
    /// at least), or is dropped when the edges cross (`None`).
    fn finish_correction(
        &mut self,
        mut t: TimedEdges,
        entry: f64,
        exit: f64,
        earliest: u64,
    ) -> Option<()> {
        (t.entry_pos, t.exit_pos) = (entry, exit);
        if t.exit_pos > t.entry_pos {
            let (_, window_end) = pass_window(&t);
            self.phase = Phase::Ready {
                timed: t,
                ready_at: (window_end - 1).max(earliest),
            };
            Some(())
        } else {
            self.phase = Phase::Off;
            None
        }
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
        // An interval is a revolution period only if it lies within 0.5–1.6 of the last one
        // that was: a missed pass doubles it, a spurious one halves it, a stall stretches it.
        // Two intervals in a row that agree with each other become the new reference (the
        // speed did change, e.g. during an outage), so a wheel is never judged against a
        // speed it has left.
        let in_band = |t: f64, r: f64| t > PERIOD_PLAUSIBLE.0 * r && t < PERIOD_PLAUSIBLE.1 * r;
        let period_plausible = match (period_s, self.period_ref_s) {
            (Some(t), Some(r)) => in_band(t, r),
            _ => true,
        };
        if let Some(t) = period_s
            && (period_plausible || self.last_interval_s.is_some_and(|l| in_band(t, l)))
        {
            self.period_ref_s = Some(t);
        }
        self.last_interval_s = period_s;
        if let Some(t) = period_s {
            // Plausible periods only: a missed pass would double it.
            let ok = match self.period_est_s {
                Some(est) => t > PERIOD_PLAUSIBLE.0 * est && t < PERIOD_PLAUSIBLE.1 * est,
                None => t > 0.0,
            };
            if ok || self.period_est_s.is_none() {
                self.period_est_s = Some(match self.period_est_s {
                    Some(est) if ok => (1.0 - PERIOD_GAIN) * est + PERIOD_GAIN * t,
                    _ => t,
                });
            } else {
                let est = self.period_est_s.unwrap_or(t);
                self.period_est_s =
                    Some((1.0 - PERIOD_GAIN_IMPLAUSIBLE) * est + PERIOD_GAIN_IMPLAUSIBLE * t);
            }
        }
        self.prefetch_due = true;
        let dur = exit_pos - entry_pos;
        self.patch_est = Some(match self.patch_est {
            Some(p) => (1.0 - PATCH_GAIN) * p + PATCH_GAIN * dur,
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
            period_plausible,
        }
    }
}

/// Search ranges of one pass (samples): the wide derivative's half-width and the windows the
/// entry and exit are searched in.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Search {
    h: u64,
    entry: (u64, u64),
    exit: (u64, u64),
}

/// The entry's edge timing, done as soon as its samples are held.
#[derive(Debug, Clone, Copy, PartialEq)]
struct EntryTiming {
    /// Wide-window steepest fall, samples, and its slope per sample.
    pos: f64,
    slope: f32,
    /// The pass's strain gate and the strain edge at the entry, when strain edges are timed.
    strain: Option<(StrainGate, Option<f64>)>,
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

/// One edge of a pass.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Edge {
    Entry,
    Exit,
}

/// Pass window `[start, end)`: the patch plus one patch length on either side.
fn pass_window(t: &TimedEdges) -> (u64, u64) {
    let p = libm::round(t.exit_pos - t.entry_pos) as u64;
    let e_idx = libm::floor(t.entry_pos) as u64;
    let x_idx = libm::ceil(t.exit_pos) as u64;
    (e_idx.saturating_sub(p), x_idx + p + 1)
}
