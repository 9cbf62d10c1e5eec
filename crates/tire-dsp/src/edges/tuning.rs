//! Every tuning value of the edge detector in one place: the settings a user may change
//! ([`EdgeConfig`]) and the fixed constants, each with the reason or the measurement behind it.
//! docs/method.md describes the method these values tune.

use crate::error::ConfigError;

/// Edge-detector settings, the `edges` part of [`ChainConfig`](crate::ChainConfig). The
/// defaults suit the ADXL372 + strain-gauge node of docs/method.md; nothing here is a g level
/// (every threshold scales with the measured centripetal level).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeConfig {
    /// Edge-timing derivative window as a fraction of the patch duration (0.35).
    pub window_fraction: f32,
    /// Largest edge-timing derivative window, samples: odd, 7 to [`MAX_EDGE_WINDOW`] (255).
    pub max_window: usize,
    /// A pass starts when the smoothed signal falls this fraction of the centripetal level
    /// below the off-patch level (0.15). Below the shallowest dip expected: fresh snow keeps
    /// about 70 % of the liner curvature in the patch, so its dip is only ≈ 0.3 v²/r.
    pub detect_fraction: f32,
    /// Time constant of the off-patch level tracker as a fraction of the revolution period
    /// (1/24): it follows the ±1 g gravity wobble without lag.
    pub level_tau_fraction: f32,
    /// Remove the window bias of the edge times with a running mean edge shape (true; see the
    /// module doc of [`edges`](crate::edges), stage 3).
    pub bias_correction: bool,
    /// Time each edge on the strain channel when its edge is clear of the strain noise, and
    /// take the radial definition from the running mean radial shape around it (true; stage
    /// 4). Off: radial channel only.
    pub strain_edges: bool,
}

impl Default for EdgeConfig {
    fn default() -> Self {
        Self {
            window_fraction: 0.35,
            max_window: 255,
            detect_fraction: 0.15,
            level_tau_fraction: 1.0 / 24.0,
            bias_correction: true,
            strain_edges: true,
        }
    }
}

/// Largest [`EdgeConfig::max_window`], samples: the slope kernels are fitted in fixed arrays
/// of this many points. 255 is 0.35 of a 729-sample patch (0.13 m at 5 km/h at 8 kHz); longer
/// patches keep the 255-sample window.
pub const MAX_EDGE_WINDOW: usize = 255;

impl EdgeConfig {
    /// Checks every field; errors name it as `edges.<field>`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let range = |field, value: f32, ok: bool, expected| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(ConfigError::OutOfRange {
                    field,
                    value: value as f64,
                    expected,
                })
            }
        };
        let f = self.window_fraction;
        range("edges.window_fraction", f, f > 0.0 && f <= 1.0, "in (0, 1]")?;
        let w = self.max_window;
        if w.is_multiple_of(2) || !(7..=MAX_EDGE_WINDOW).contains(&w) {
            return Err(ConfigError::OutOfRange {
                field: "edges.max_window",
                value: w as f64,
                expected: "odd, 7 to 255 samples",
            });
        }
        let f = self.detect_fraction;
        range("edges.detect_fraction", f, f > 0.0 && f < 1.0, "in (0, 1)")?;
        let f = self.level_tau_fraction;
        range(
            "edges.level_tau_fraction",
            f,
            f > 0.0 && f <= 1.0,
            "in (0, 1]",
        )
    }
}

// --- Coarse detection (stage 1) ---

/// Typical rigid-road contact length, m, for the start-up plausibility window only.
pub(super) const TYPICAL_CONTACT_M: f32 = 0.12;
/// Liner radius as a share of circumference / 2π, for the start-up period guess from the
/// centripetal level only (the sensor sits inside the tread).
pub(super) const LINER_RADIUS_SHARE: f32 = 0.95;
/// The detection threshold stays at least this many standard deviations of the off-patch
/// smoothed signal above the noise.
pub(super) const NOISE_SIGMAS: f32 = 3.0;
/// Floor on the centripetal level used for the start-up period guess, m/s² (≈ 4 km/h).
pub(super) const MIN_CENTRIPETAL_MPS2: f32 = 3.0;
/// The centripetal level averages over this many revolutions, where gravity averages out.
pub(super) const CENTRIPETAL_REVOLUTIONS: f64 = 2.0;
/// The noise variance tracker runs this much slower than the off-patch level (≈ 2
/// revolutions, like the centripetal level), so one edge pulse does not lift the floor.
pub(super) const NOISE_GAIN_SHARE: f32 = 0.05;
/// Bounds of the off-patch level tracker's time constant, s.
pub(super) const LEVEL_TAU_MIN_S: f64 = 0.5e-3;
/// See [`LEVEL_TAU_MIN_S`].
pub(super) const LEVEL_TAU_MAX_S: f64 = 0.06;
/// A candidate pass is kept only if it lasts at least this many samples …
pub(super) const MIN_PATCH_SAMPLES: f64 = 4.0;
/// … and this share of the expected patch duration (single-sample spikes, turned into short
/// shallow dips by the smoothing, are shorter) …
pub(super) const MIN_PATCH_SHARE: f64 = 0.25;
/// … and at most this many expected patch durations (and a quarter of the history).
pub(super) const MAX_PATCH_FACTOR: f64 = 5.0;

// --- Edge timing (stage 2) ---

/// Smallest half-width of the edge-timing derivative, samples.
pub(super) const MIN_EDGE_HALF: u64 = 3;
/// The recent steepest-to-steepest duration sets the derivative window when this pass's
/// threshold crossings are within this factor of it (else the crossings do).
pub(super) const PATCH_ESTIMATE_FACTOR: f64 = 2.0;
/// The edge search reaches this share of the crossing-to-crossing duration (plus 2 samples)
/// either side of each crossing.
pub(super) const SEARCH_REACH_DIVISOR: u64 = 4;
/// The slope vertex is fitted over the stretch where the slope stays above this share of its
/// peak: on broad, noisy edges (fresh snow) the top of the slope curve is flat and a 3-point
/// parabola mostly fits noise.
pub(super) const VERTEX_TOP: f32 = 0.7;

// --- Period and patch estimates ---

/// A period counts as plausible within these multiples of the smoothed period (a missed pass
/// would double it).
pub(super) const PERIOD_PLAUSIBLE: (f64, f64) = (0.5, 1.6);
/// Weight of a plausible new period in the smoothed period …
pub(super) const PERIOD_GAIN: f64 = 0.5;
/// … and of an implausible one (it still pulls, so a real speed change is followed).
pub(super) const PERIOD_GAIN_IMPLAUSIBLE: f64 = 0.25;
/// Weight of a new pass in the smoothed patch duration.
pub(super) const PATCH_GAIN: f64 = 0.5;

// --- When the next pass can come out (`EdgeDetector::samples_to_pass`) ---

/// Between passes the next patch is taken to last at least this share of the recent ones (a
/// change of surface changes it by about a third; a patch half as long as the last ones is
/// still accepted as a pass, one a quarter as long too, but the next entry then finds the
/// wheel read as its bytes come).
pub(super) const PREDICTED_PATCH_SHARE: f64 = 0.5;
/// Samples by which the edges' timing and bias correction may still move a pass window's end
/// earlier than its threshold crossings or timed edges put it.
pub(super) const EMISSION_SLACK: u64 = 24;

// --- Strain edges (stage 4) ---

/// Shortest patch (threshold crossings apart, samples; ~95 km/h) whose edges are timed on the
/// strain: the strain noise is estimated on the in-patch plateau, which needs some length.
pub(super) const STRAIN_MIN_PATCH: u64 = 32;
/// Longest in-patch plateau the strain noise is estimated on, samples.
pub(super) const STRAIN_NOISE_SAMPLES: u64 = 256;
/// Strain edge derivative half-width, in patch durations.
pub(super) const STRAIN_EDGE_FRACTION: f64 = 0.05;
/// A strain edge counts only if its slope is this many noise standard deviations of the
/// slope estimate: pure noise peaks at ~4 over an edge search.
pub(super) const STRAIN_EDGE_SNR: f64 = 10.0;
/// A strain edge's slope must also be this many times the steepest strain slope inside the
/// patch.
pub(super) const STRAIN_EDGE_DOMINANCE: f64 = 4.0;

// --- Mean edge shapes (stages 3 and 4) ---

/// Grid points of an edge template: 0.8 patch durations in 128 steps, a sixth of a sample
/// at 50 km/h on the default tire and two samples at 10 km/h. The refinement's work is a few
/// slope kernels over this grid per pass, so it scales with the points: 257 points cost 30 %
/// of the chain's instructions at 50 km/h, 129 cost 19 % (callgrind). Measured against the
/// simulator's truth (`tests/edges_vs_sim.rs`, every case) 129 points, with every grid point
/// averaging its cell (`EdgeTemplate::accumulate`), time the edges as 257 did: medians
/// within 0.03 samples, p99 within 0.06. 65 points (measured before the cell averaging)
/// missed the target on fresh snow at 10 km/h (p99 3.01 samples, bound 3).
pub(super) const TEMPLATE_POINTS: usize = 129;
/// Half-span of an edge template, in patch durations.
pub(super) const TEMPLATE_HALF_SPAN: f64 = 0.4;
/// The mean shape restarts when the patch duration differs from its reference by more than
/// this share (a new surface), so the first pass on snow uses its own shape.
pub(super) const TEMPLATE_RESTART_SHARE: f64 = 0.25;
/// Weight of a new pass in the template's reference patch duration.
pub(super) const TEMPLATE_PATCH_GAIN: f64 = 0.2;
/// Most sub-samples a grid point averages (its cell at low speed).
pub(super) const MAX_CELL_SAMPLES: usize = 8;
/// Derivative half-width used to locate the steepest point on the averaged template, in patch
/// durations (window ≈ 16 % of the patch). Narrower windows have less bias on noise-free
/// edges (0.025 P: < 0.3 samples) but lock onto the tread-block tone, which is phase-locked
/// to the tread and therefore does *not* average out over revolutions; 0.08 P was the best
/// compromise measured on simulated cement and fresh snow at 10–50 km/h (see the crate README).
pub(super) const TEMPLATE_FINE_HALF: f64 = 0.08;
/// Smallest weight of a new pass in the running mean shape (an exponential mean over about
/// 1/weight = 33 revolutions): the mean must be quiet for the narrow quintic window below, and
/// it restarts anyway when the patch duration jumps (new surface).
pub(super) const TEMPLATE_MIN_WEIGHT: f32 = 0.03;
/// Passes in the mean shape before its steepest point is taken with the edge-matched quintic
/// derivative. Before that the mean is a few noisy passes, on which the narrow window finds
/// noise peaks (measured: snow at 10 km/h, braking runs), so the 0.08 P linear-fit window
/// ([`TEMPLATE_FINE_HALF`]) is used, with its inward bias of ~0.2–1 sample on pulsed edges.
pub(super) const FINE_MIN_PASSES: u32 = 12;
/// Half-width of the short cubic derivative that measures the edge width on the mean shape,
/// patch durations.
pub(super) const WIDTH_PROBE_HALF: f64 = 0.05;
/// Weight of a new pass in the smoothed edge width.
pub(super) const WIDTH_GAIN: f64 = 0.2;
/// Half-width of the edge-matched (quintic) derivative, in units of the measured edge width
/// (FWHM of the slope pulse). 0.8 was less biased but noisier; 2.2 brought back most of the
/// linear window's bias (measured on tire-sim runs, cement and fresh snow).
pub(super) const FINE_WIDTH_FACTOR: f64 = 1.5;
/// The edge-matched derivative is used only on edges narrower than this (FWHM, patch
/// durations): there the 0.08 P linear window is about as wide as the edge and its bias is
/// large (≈ 1 sample inward on cement at 20 km/h). On broad edges that window is already small
/// against the edge, its bias is small, and the narrower quintic estimate only adds noise
/// (measured: the soft-dip synthetic shape and fresh snow got worse p99 with it).
pub(super) const SHARP_EDGE_WIDTH: f64 = 1.25 * TEMPLATE_FINE_HALF;
/// Share of the peak above which the least-squares vertex of a strain-anchored mean shape's
/// slope is fitted: wide enough to average the mean's residual noise, narrow enough that an
/// asymmetric slope pulse (edge pulse on one side) does not pull the vertex to its broad side.
pub(super) const LSQ_TOP: f32 = 0.5;
/// Passes in the running mean shape of a strain-anchored edge (its smallest weight is one
/// over this): strain anchoring keeps the passes aligned to a fraction of a sample, so the
/// mean can average longer than the radial-anchored one.
pub(super) const STRAIN_MEAN_PASSES: u32 = 100;
/// Smallest weight of a new pass in the running variance of single-pass offsets.
pub(super) const OFFSET_VAR_MIN_GAIN: f64 = 0.05;
/// Prior standard deviation of the offset between the strain edge and the radial edge,
/// samples, at a cold start (prior mean 0: the gauge and the accelerometer sit at the same
/// point).
pub(super) const STRAIN_OFFSET_PRIOR: f64 = 2.5;
/// The same after a restart of the mean shape (a new surface), whose prior mean is the offset
/// the previous shape measured: the offset is the sensors' geometry, which a surface changes
/// little (measured on tire-sim: cement and fresh snow differ by < 0.6 samples at 20–50 km/h).
pub(super) const STRAIN_OFFSET_CARRIED: f64 = 0.5;
/// Passes a strain-anchored mean shape needs before its offset is measured (before that, the
/// prior alone). With five, an offset measured on too few passes now and then sent an edge
/// 4–5 samples off (tire-sim).
pub(super) const STRAIN_MIN_PASSES: u32 = 8;
