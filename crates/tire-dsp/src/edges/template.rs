//! Running mean edge shapes (stages 3 and 4 of the [module doc](super)): the bias of the wide
//! edge-timing derivative, and the offset of the radial edge from the strain edge, measured on
//! a quiet average of many passes instead of on one noisy pass.

use super::slope::{CachedSlope, OddSlope, steepest};
use super::tuning::{
    FINE_MIN_PASSES, FINE_WIDTH_FACTOR, MAX_CELL_SAMPLES, OFFSET_VAR_MIN_GAIN, SHARP_EDGE_WIDTH,
    STRAIN_MEAN_PASSES, STRAIN_MIN_PASSES, STRAIN_OFFSET_CARRIED, STRAIN_OFFSET_PRIOR,
    TEMPLATE_FINE_HALF, TEMPLATE_HALF_SPAN, TEMPLATE_MIN_WEIGHT, TEMPLATE_PATCH_GAIN,
    TEMPLATE_POINTS, TEMPLATE_RESTART_SHARE, WIDTH_GAIN, WIDTH_PROBE_HALF,
};
use crate::history::History;

/// What the mean shapes need to know of the pass being refined.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PassScale {
    /// Pass duration (entry to exit), samples.
    pub patch: f64,
    /// Half-width of the wide edge-timing derivative, samples.
    pub h: u64,
    /// Centripetal level the shapes are normalised by, m/s².
    pub scale: f32,
    /// Revolution period, samples (0: not yet measured).
    pub rev_samples: f64,
}

/// Where a template's steepest point is measured: what the first half of a refinement
/// ([`EdgeTemplate::add_pass`]) leaves to the second ([`EdgeTemplate::locate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Locate {
    /// The linear slope of half-width [`FINE_HALF`] over `[lo, hi]`.
    Linear { lo: u64, hi: u64 },
    /// The edge-matched quintic slope over `[lo, hi]`.
    Quintic { lo: u64, hi: u64 },
    /// The same, its extremum refined by a least-squares parabola over the top of the pulse.
    QuinticLsq { lo: u64, hi: u64 },
}

/// Which of a template's shapes a locate measures.
#[derive(Debug, Clone, Copy)]
enum Shape {
    /// The running mean.
    Mean,
    /// The pass being refined, alone.
    Single,
}

/// Longest span, samples, whose despiked values [`EdgeTemplate::accumulate_pass`] computes
/// once into a scratch array (8 KB on the stack): the template span of a 2 500-sample patch, fresh snow
/// at about 5 km/h.
const DESPIKED_SCRATCH: usize = 2048;
/// Grid spacing of a template, patch durations.
const GRID_STEP: f64 = 2.0 * TEMPLATE_HALF_SPAN / (TEMPLATE_POINTS - 1) as f64;
/// Index of the template's centre point (the anchor).
const CENTRE: u64 = (TEMPLATE_POINTS / 2) as u64;
/// Half-width of the linear derivative on the template, grid points.
const FINE_HALF: u64 = round_half(TEMPLATE_FINE_HALF / GRID_STEP, 1);
/// Half-width of the cubic probe of the edge width, grid points.
const PROBE_HALF: u64 = round_half(WIDTH_PROBE_HALF / GRID_STEP, 2);

/// `max(round(x), min)` for a positive `x`, at compile time.
const fn round_half(x: f64, min: u64) -> u64 {
    let r = (x + 0.5) as u64;
    if r < min { min } else { r }
}

/// Running mean shape of one edge, on a grid in units of the patch duration, used to remove
/// the bias of the wide edge-timing derivative.
///
/// Why: a derivative window wide enough to reject tread-block tones and sensor noise (a
/// quarter of the patch) moves the slope extremum by several samples on asymmetric edges
/// (edge pulse on one side, patch on the other; docs/method.md). The bias depends on the edge
/// *shape* only, which changes slowly (surface, load), while the noise changes every pass. So
/// each pass is resampled around its wide-window edge time in units of its own patch duration
/// (speed-invariant), normalised by the centripetal level, and averaged; on the quiet average
/// the wide-window and a narrow-window extremum are both measured, and their difference is the
/// bias to remove. The template restarts when the patch duration jumps by more than 25 % (a
/// new surface), so the first pass on snow uses its own shape.
#[derive(Debug, Clone)]
pub(super) struct EdgeTemplate {
    values: [f32; TEMPLATE_POINTS],
    /// The pass being refined, alone, on the same grid.
    single: [f32; TEMPLATE_POINTS],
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
    /// The derivatives on the grid: the linear one, the width probe and the edge-matched
    /// quintic one.
    fine_linear: OddSlope,
    probe: OddSlope,
    quintic: CachedSlope,
    /// Scratch of the grid slopes (each use writes the centres it reads; nothing is carried
    /// from one use to the next): kept here so that no refinement zeroes 2 KB on the stack.
    grid_slopes: [f64; TEMPLATE_POINTS],
}

impl EdgeTemplate {
    pub(super) fn new() -> Self {
        Self {
            values: [0.0; TEMPLATE_POINTS],
            single: [0.0; TEMPLATE_POINTS],
            count: 0,
            ref_patch: 0.0,
            width: 0.0,
            strain_anchor: false,
            offset_var: 0.0,
            prior_offset_rev: 0.0,
            last_offset_rev: 0.0,
            carried: false,
            fine_linear: OddSlope::linear(FINE_HALF),
            probe: OddSlope::cubic(PROBE_HALF),
            quintic: CachedSlope::new(5),
            grid_slopes: [0.0; TEMPLATE_POINTS],
        }
    }

    /// Fits one kernel the next passes are likely to ask for ([`CachedSlope::prefetch`]);
    /// false when there was none to fit.
    pub(super) fn prefetch(&mut self) -> bool {
        self.quintic.prefetch()
    }

    /// Forgets the mean shape (a discontinuity); the carried offset prior is kept.
    pub(super) fn forget(&mut self) {
        self.count = 0;
    }

    /// Refines the edge time of one pass and updates the template with it, in two halves
    /// that the edge detector runs on two pushes. First half: adds the pass to the mean
    /// shape around its anchor `coarse` (the wide-window slope extremum, or the strain edge
    /// when `strain_anchor`, samples) and chooses where the steepest point is measured.
    /// `None` when the pass cannot be used (too short, or its span not held); the edge then
    /// keeps `coarse`.
    pub(super) fn add_pass<const H: usize>(
        &mut self,
        hist: &History<H>,
        coarse: f64,
        pass: &PassScale,
        sign: f32,
        strain_anchor: bool,
    ) -> Option<Locate> {
        let patch = pass.patch;
        let span = TEMPLATE_HALF_SPAN * patch;
        // Everything below reads the history within `coarse ± span`.
        let (lo, hi) = (coarse - span, coarse + span);
        // `patch` may be NaN only on absurd input; `is_nan` keeps that case out explicitly.
        if patch.is_nan() || patch <= 4.0 || lo < 2.0 || !hist.holds(lo as u64 - 1, hi as u64 + 3) {
            return None;
        }
        self.restart_on_new_shape(patch, strain_anchor);
        self.ref_patch += TEMPLATE_PATCH_GAIN * (patch - self.ref_patch);
        let step = GRID_STEP * patch;
        // The pass is added around its anchor, then the bias is measured on the updated mean
        // (so the first pass corrects itself).
        self.accumulate_pass(hist, coarse, step, (lo, hi), pass.scale);
        Some(self.choose_locate(pass.h, step, sign))
    }

    /// Second half of a refinement ([`add_pass`](Self::add_pass) first, with the same
    /// anchor `coarse`, `pass`, `sign` and `strain_anchor`, and nothing else done to this
    /// template in between): the steepest point of the updated mean where `locate` says,
    /// and the refined edge time it gives, samples.
    pub(super) fn locate(
        &mut self,
        coarse: f64,
        locate: Locate,
        pass: &PassScale,
        sign: f32,
        strain_anchor: bool,
    ) -> Option<f64> {
        let step = GRID_STEP * pass.patch;
        let mut c = (self.steepest(locate, Shape::Mean, sign) - CENTRE as f64) * step;
        if strain_anchor {
            let single = (self.steepest(locate, Shape::Single, sign) - CENTRE as f64) * step;
            c = self.shrink_offset(c, single, pass.rev_samples);
        }
        // Never move an edge by more than the wide window itself.
        (c.abs() <= pass.h as f64).then_some(coarse + c)
    }

    /// Restarts the mean shape on a new surface (the patch duration jumped) or a change of
    /// anchor, carrying the offset the old shape measured as the prior of the new one.
    fn restart_on_new_shape(&mut self, patch: f64, strain_anchor: bool) {
        let jumped = (patch / self.ref_patch - 1.0).abs() > TEMPLATE_RESTART_SHARE;
        if self.count == 0 || jumped || strain_anchor != self.strain_anchor {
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
    }

    /// Resamples the pass around `anchor` (samples) onto the grid of `step` samples, normalised
    /// by `scale`, into `single`, and adds it to the running mean.
    fn accumulate_pass<const H: usize>(
        &mut self,
        hist: &History<H>,
        anchor: f64,
        step: f64,
        (lo, hi): (f64, f64),
        scale: f32,
    ) {
        // The despiked samples the grid interpolates between, `lo` to `hi + 1`, computed once
        // each rather than twice per grid point (a span longer than the scratch, below
        // ~5 km/h, reads the history directly).
        let n = (hi as u64 + 2 - lo as u64) as usize;
        // The scratch is zeroed on every pass: sized to the span, not always the largest.
        match n {
            0..=512 => self.add_buffered::<H, 512>(hist, anchor, step, (lo, hi), scale),
            513..=DESPIKED_SCRATCH => {
                self.add_buffered::<H, DESPIKED_SCRATCH>(hist, anchor, step, (lo, hi), scale)
            }
            _ => self.accumulate(&|i| hist.raw_despiked(i), anchor, step, (lo, hi), scale),
        }
    }

    /// [`accumulate_pass`](Self::accumulate_pass) through a scratch of `S` despiked samples,
    /// `S` at least the span.
    fn add_buffered<const H: usize, const S: usize>(
        &mut self,
        hist: &History<H>,
        anchor: f64,
        step: f64,
        (lo, hi): (f64, f64),
        scale: f32,
    ) {
        let base = lo as u64;
        let n = (hi as u64 + 2 - base) as usize;
        let mut despiked = [0.0f32; S];
        for (j, v) in despiked[..n].iter_mut().enumerate() {
            *v = hist.raw_despiked(base + j as u64);
        }
        let at = |i: u64| despiked[(i - base) as usize];
        self.accumulate(&at, anchor, step, (lo, hi), scale);
    }

    /// [`accumulate_pass`](Self::accumulate_pass) on the despiked raw signal `despiked(i)`,
    /// held for every `i` from `lo` to `hi + 1`. Its grid loops run with AVX2 where the CPU
    /// has it ([`isa`](crate::isa)): the same results bit for bit.
    fn accumulate<D: Fn(u64) -> f32>(
        &mut self,
        despiked: &D,
        anchor: f64,
        step: f64,
        span: (f64, f64),
        scale: f32,
    ) {
        crate::isa::with_active_isa(
            #[inline(always)]
            || self.accumulate_body(despiked, anchor, step, span, scale),
        );
    }

    /// The body of [`accumulate`](Self::accumulate), inlined into each instruction set's copy.
    #[inline(always)]
    fn accumulate_body<D: Fn(u64) -> f32>(
        &mut self,
        despiked: &D,
        anchor: f64,
        step: f64,
        (lo, hi): (f64, f64),
        scale: f32,
    ) {
        let at = |t: f64| {
            // t ≥ lo ≥ 2 here, so truncation is the floor (libm's floor was not inlined); via
            // i64, one instruction, where the saturating u64 conversion takes a dozen.
            let i = t as i64 as u64;
            let f = (t - i as f64) as f32;
            despiked(i) * (1.0 - f) + despiked(i + 1) * f
        };
        // Each grid point averages the samples of its own cell (points `step / k` apart)
        // instead of interpolating two, so at low speed, where the grid is coarser than the
        // samples, the mean uses every sample's noise averaging. (Kept to the span the
        // history was checked for.) Once only with the strain anchor; with the grid at 129
        // points the radial anchor needs it too: interpolating alone, the soft-medium radial
        // edges at 10 km/h (a 4.5-sample grid) went from 11.1 to 14.4 samples p99
        // (tire-dsp `edges_synthetic`), and with the cells they time as on 257 points.
        let k = (libm::ceil(step) as usize).clamp(1, MAX_CELL_SAMPLES);
        let sub = step / k as f64;
        let first_sub = -0.5 * (k - 1) as f64 * sub;
        let centre = CENTRE as f64;
        // The cell sums first (a gather, one point at a time), then the normalisation and the
        // mean update as whole-grid loops of the same operations, which run in vector lanes.
        for (g, one) in self.single.iter_mut().enumerate() {
            let t = anchor + (g as f64 - centre) * step;
            let mut acc = 0.0f32;
            for j in 0..k {
                acc += at((t + first_sub + j as f64 * sub).clamp(lo, hi));
            }
            *one = acc;
        }
        let denom = k as f32 * scale;
        for one in self.single.iter_mut() {
            *one /= denom;
        }
        let floor = if self.strain_anchor {
            1.0 / STRAIN_MEAN_PASSES as f32
        } else {
            TEMPLATE_MIN_WEIGHT
        };
        let alpha = (1.0 / (self.count + 1) as f32).max(floor);
        if self.count == 0 {
            self.values = self.single;
        } else {
            for (v, &x) in self.values.iter_mut().zip(&self.single) {
                *v += alpha * (x - *v);
            }
        }
        self.count = self.count.saturating_add(1);
    }

    /// The derivative and search range that locate the edge on the mean shape.
    ///
    /// Radial anchor: every pass is anchored at its own wide-window extremum, so the template
    /// centre is where the wide window puts the edge *on average over noisy passes*; where the
    /// edge really is comes from a narrow window on the (quiet) mean (on sharp edges an
    /// edge-matched quintic one). Their difference is the bias to remove. (Measuring the wide
    /// window again on the quiet mean instead of taking the centre misses the part of the bias
    /// that noise itself causes: on an asymmetric slope peak the noisy argmax leans to the
    /// broad side.) Strain anchor: the same difference is the offset of the radial edge from
    /// the strain edge.
    fn choose_locate(&mut self, h: u64, step: f64, sign: f32) -> Locate {
        let wide = libm::round(h as f64 / step).max(1.0) as u64;
        let fine = FINE_HALF;
        // Saturating: a wide window as long as the template half (very broad edges, e.g. deep
        // snow on a large tire at low speed) leaves no reach rather than underflowing.
        let reach = (wide + wide / 2).min(CENTRE.saturating_sub(wide + 2));
        let fine_reach = reach.min(CENTRE.saturating_sub(fine + 2));
        let linear = Locate::Linear {
            lo: CENTRE - fine_reach,
            hi: CENTRE + fine_reach,
        };
        if self.count < FINE_MIN_PASSES && !self.strain_anchor {
            return linear;
        }
        self.update_width(reach, sign);
        let fine = libm::round(FINE_WIDTH_FACTOR * self.width / GRID_STEP).max(2.0) as u64;
        let fine = fine.min(CENTRE / 2);
        let fine_reach = reach.min(CENTRE - fine - 2);
        if self.width >= SHARP_EDGE_WIDTH && !self.strain_anchor {
            return linear;
        }
        // Quintic, not cubic: on the noise-free simulated signal the cubic fit of this width
        // still left ≈ 1 sample of inward bias at 10 km/h (0.003 P).
        self.quintic.get(fine);
        if self.strain_anchor {
            // The radial edge is near the strain edge (the offset prior is a few samples):
            // candidates within one derivative half-width of it (1.5 FWHM of the slope pulse,
            // so the vertex fit over its top half stays inside), not the whole wide reach —
            // the offset locate is most of the per-pass cost.
            let r = fine.max(4).min(fine_reach);
            Locate::QuinticLsq {
                lo: CENTRE - r,
                hi: CENTRE + r,
            }
        } else {
            Locate::Quintic {
                lo: CENTRE - fine_reach,
                hi: CENTRE + fine_reach,
            }
        }
    }

    /// Sub-sample grid position of the steepest fall (`sign` −1) or rise (+1) of `shape`.
    fn steepest(&mut self, locate: Locate, shape: Shape, sign: f32) -> f64 {
        let v = match shape {
            Shape::Mean => &self.values,
            Shape::Single => &self.single,
        };
        let x = |i: u64| v[i as usize];
        let quintic = self.quintic.current();
        let slopes = &mut self.grid_slopes;
        match locate {
            Locate::Linear { lo, hi } => steepest(&x, lo, hi, &self.fine_linear, sign).0,
            Locate::Quintic { lo, hi } => quintic.steepest_grid(v, lo, hi, sign as f64, slopes),
            Locate::QuinticLsq { lo, hi } => quintic.steepest_lsq(v, lo, hi, sign as f64, slopes),
        }
    }

    /// Measures the edge width (FWHM of the slope on a short cubic window) on the mean shape
    /// and smooths it over passes; the final derivative is matched to it.
    fn update_width(&mut self, reach: u64, sign: f32) {
        let vals = &self.values;
        let m0 = PROBE_HALF;
        let r0 = reach.min(CENTRE - m0 - 2);
        let (lo0, hi0) = (CENTRE - r0, CENTRE + r0);
        let slopes = &mut self.grid_slopes;
        let sign = sign as f64;
        let u0 = libm::round(self.probe.steepest_grid(vals, lo0, hi0, sign, slopes)) as u64;
        // The probe's slopes over [lo0, hi0], as `probe.at` gives them.
        let at = |c: u64| sign * slopes[c as usize];
        let peak = at(u0);
        let mut l = u0;
        while l > lo0 && at(l - 1) > 0.5 * peak {
            l -= 1;
        }
        let mut r = u0;
        while r < hi0 && at(r + 1) > 0.5 * peak {
            r += 1;
        }
        let fwhm = (r - l + 1) as f64 * GRID_STEP;
        self.width = if self.width > 0.0 {
            self.width + WIDTH_GAIN * (fwhm - self.width)
        } else {
            fwhm
        };
    }

    /// Shrinks the offset `mean` measured on the mean shape toward its prior by how well the
    /// mean pins it: single-pass offsets (`single`) scatter with variance `var`, the mean of
    /// `n` passes with `var / n`; the prior is the carried offset ± its standard deviation.
    fn shrink_offset(&mut self, mean: f64, single: f64, rev_samples: f64) -> f64 {
        let d = single - mean;
        let n = self.count.min(STRAIN_MEAN_PASSES) as f64;
        let a = (1.0 / n).max(OFFSET_VAR_MIN_GAIN);
        self.offset_var = if self.count <= 1 {
            d * d
        } else {
            self.offset_var + a * (d * d - self.offset_var)
        };
        // The prior's mean is the offset the previous mean shape ended with (a new surface
        // restarts the shape, not the sensors' geometry): kept as a share of the revolution,
        // since the offset is a distance along the liner, not a time.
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
        let c = prior_mean + (mean - prior_mean) * prior / (prior + var / n);
        if rev_samples > 0.0 {
            self.last_offset_rev = c / rev_samples;
        }
        c
    }
}
