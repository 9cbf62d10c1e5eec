//! Contact-patch edge detection: one [`ContactPatch`] per pass of the sensor through the patch.
//!
//! Four stages, all allocation-free, one file each: the state machine and stages 1–2 in
//! `detector.rs`, the slope kernels in `slope.rs`, the mean edge shapes of stages 3–4 in
//! `template.rs`, the strain edges of stage 4 in `strain.rs`, and every tuning value in
//! `tuning.rs`:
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
//! 2. **Edge timing.** Entry = steepest fall, exit = steepest rise (docs/method.md), but *not* of the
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
//!    The edge definition stays radial: each edge's mean radial shape is then anchored at the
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
//! The work of a pass is spread over the pushes so that none carries much of it (a caller
//! pushing one sample at a time waits for the slowest push): the entry is timed on the push
//! that leaves the patch, the exit once its samples are held, and each half of each edge's
//! correction (the pass added to the mean shape; the mean's steepest point) and the emission
//! run on a later push of their own; kernels the next passes may need are fitted on pushes
//! between passes. A step's result does not depend on the push that runs it; the emission's
//! push can move (by up to 5 samples with short patches or just after snow, never on a
//! steady surface at 10–50 km/h: `advance_pass` in `detector.rs`), and the level trackers
//! then take the new period that much later.
//!
//! Measured on simulated signals (tire-sim, nuisance on) and on synthetic edge shapes the
//! simulator does not produce: see `tests/edges_synthetic.rs` here and `tests/edges_vs_sim.rs`
//! at the workspace root; the crate README lists the numbers and the limits.

mod detector;
mod slope;
mod strain;
mod template;
mod tuning;

pub use detector::EdgeDetector;
pub use tuning::{EdgeConfig, MAX_EDGE_WINDOW};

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
    /// False when the entry-to-entry interval lies outside 0.5–1.6 of the last interval that
    /// was a revolution period: it spans a missed (or a spurious) pass or a stall. The
    /// chain's 1.2 g period check cannot see that at low speed: a pass missed at 20 km/h
    /// halves V, which braking could do over two revolutions.
    pub period_plausible: bool,
}
