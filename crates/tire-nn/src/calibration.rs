//! Per-installation calibration: each installation-dependent feature's level on a reference
//! surface (dry, high μ) as a curve over speed, so the net can read features relative to it.
//!
//! The absolute levels of `eps_peak`, `W`, `A_pp` and `sigma` depend on the installation as
//! much as on the road: the gauge factor, bridge gain and placement scale the strain, the tire
//! size and load scale the contact length, the liner radius the centripetal level, the tread
//! and the accelerometer the vibration. What the road changes is each feature *relative to
//! the same installation on a reference surface at the same speed*. A calibration holds that
//! reference, one power law per feature,
//!
//! ```text
//!     f_ref(V) = scale · (V / V₀)^exponent,      V₀ = REFERENCE_SPEED_MPS,
//! ```
//!
//! fitted by least squares on `ln f = ln scale + exponent · ln(V / V₀)` over passes driven on
//! the reference surface. The physics gives each exponent a centre (A_pp ∝ V², the centripetal
//! level; σ grows with the texture excitation; W and eps nearly flat); with passes at one speed
//! only, the exponents come from a [`CalibrationPrior`] (carried by the model file) and only the
//! scales are fitted. A fit whose levels contradict a high-μ surface (a contact patch as long
//! as on snow, a vibration growing with speed as on snow) is rejected, not stored.
//!
//! `no_std`: the fit works on a slice of feature vectors with fixed-size sums and allocates
//! nothing; the JSON file is in `calibration_file` (feature `std`). docs/calibration.md has the
//! file format and the steps.

use core::fmt;

use tire_dsp::FeatureVector;

/// Number of features a calibration references: `eps_peak`, `W`, `A_pp`, `sigma` (feature
/// indices 1–4; `V` is the abscissa).
pub const REFERENCED: usize = 4;

/// Names of the referenced features, in order (the same names as [`tire_dsp::FEATURE_NAMES`]).
pub const REFERENCED_NAMES: [&str; REFERENCED] = ["eps_peak", "W", "A_pp", "sigma"];

/// Speed the curves are normalised at, m/s (36 km/h, mid-range of the paper's 10–50 km/h, so
/// that `scale` is a level a reader can check against a pass and is well conditioned).
pub const REFERENCE_SPEED_MPS: f32 = 10.0;

/// Fewest trusted reference passes a calibration is fitted from.
pub const MIN_PASSES: usize = 16;

/// Fewest passes at each end of the speed range for the exponents to be fitted.
pub const MIN_PASSES_PER_END: usize = 6;

/// Highest-to-lowest speed ratio above which the exponents are fitted rather than taken from
/// the prior (e.g. 20 and 30 km/h: 1.5). Below it, ln V spans too little for a slope.
pub const MIN_SPEED_RATIO_FOR_EXPONENTS: f32 = 1.4;

/// Lowest speed a reference pass may have, m/s (9 km/h: the chain's edge timing breaks
/// down in the last revolutions before standstill, see `tire dataset`).
pub const MIN_SPEED_MPS: f32 = 2.5;

/// Passes whose log-residual exceeds this many times the feature's rms residual are dropped
/// in the second fitting round (a mistimed edge, a pothole).
const OUTLIER_RMS: f32 = 4.0;

/// One feature's reference curve: `scale · (V / V₀)^exponent`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReferenceCurve {
    /// Level at [`REFERENCE_SPEED_MPS`], in the feature's unit (µε, m, m/s², m/s²).
    pub scale: f32,
    /// Speed exponent (dimensionless).
    pub exponent: f32,
    /// Rms of `ln f − ln f_ref(V)` over the passes kept (dimensionless: 0.05 ≈ 5 %).
    pub residual_rms: f32,
}

impl ReferenceCurve {
    /// The reference level at `speed_mps`.
    #[inline]
    pub fn at(&self, speed_mps: f32) -> f32 {
        self.scale * libm::powf(speed_mps / REFERENCE_SPEED_MPS, self.exponent)
    }
}

/// What a model expects of a reference installation: the exponent centres used when the data
/// span one speed only, and the envelope a reference drive must fall in to be accepted.
///
/// The trainer fills it from its own simulated installations (their calibration drives, fitted
/// by this module); `Default` is the physics alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationPrior {
    /// Speed exponent of each referenced feature used when it cannot be fitted.
    pub exponents: [f32; REFERENCED],
    /// A fitted exponent further than this from the prior's rejects the data (naming the
    /// feature): on snow σ grows faster with speed than on a rigid road.
    pub exponent_tolerance: [f32; REFERENCED],
    /// Contact length at [`REFERENCE_SPEED_MPS`] a reference surface may have, m `[min, max]`.
    /// W is a length (edge timing × speed), independent of any sensor gain, and fresh snow
    /// doubles it: this is the surest sign the drive was not on a rigid road.
    pub contact_length_m: [f32; 2],
    /// `A_pp` at [`REFERENCE_SPEED_MPS`] over the centripetal level `V² · 2π / C` there
    /// (`C` the rolling circumference) a reference surface may have `[min, max]`. Free of the
    /// strain gain and of the tire size: on a rigid road the liner is flattened and the edge
    /// pulses add to the full centripetal level (≈ 2), on snow the patch keeps most of its
    /// curvature (≈ 0.6).
    pub centripetal_ratio: [f32; 2],
}

impl Default for CalibrationPrior {
    fn default() -> Self {
        Self {
            // eps, W nearly flat; A_pp a little below the centripetal V² (the edge pulses
            // widen with speed); σ (texture excitation plus the edge pulses the smoothing
            // does not follow) ≈ V^2.2, measured on tire-sim's nominal tire.
            exponents: [0.0, 0.0, 1.8, 2.2],
            exponent_tolerance: [0.6, 0.4, 0.6, 1.5],
            contact_length_m: [0.05, 0.20],
            centripetal_ratio: [1.2, 3.5],
        }
    }
}

impl CalibrationPrior {
    /// Checks that every value is finite and every range ordered.
    pub fn is_valid(&self) -> bool {
        let finite = self
            .exponents
            .iter()
            .chain(&self.exponent_tolerance)
            .chain(&self.contact_length_m)
            .chain(&self.centripetal_ratio)
            .all(|x| x.is_finite());
        finite
            && self.exponent_tolerance.iter().all(|t| *t > 0.0)
            && self.contact_length_m[0] > 0.0
            && self.contact_length_m[0] < self.contact_length_m[1]
            && self.centripetal_ratio[0] > 0.0
            && self.centripetal_ratio[0] < self.centripetal_ratio[1]
    }
}

/// A calibration: the reference curves of one installation (one wheel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// Reference curves of `eps_peak`, `W`, `A_pp`, `sigma`.
    pub curves: [ReferenceCurve; REFERENCED],
    /// Slowest and fastest reference pass kept, m/s.
    pub speed_range_mps: [f32; 2],
    /// Passes the curves were fitted from (after outliers were dropped).
    pub passes: u32,
    /// True when the exponents were fitted; false when they came from the prior (one speed).
    pub exponents_fitted: bool,
}

/// Why reference passes cannot support a calibration. Every variant names what is missing or
/// which feature contradicts the reference surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CalibrationError {
    /// Too few trusted passes at or above [`MIN_SPEED_MPS`].
    TooFewPasses {
        /// Passes usable.
        found: usize,
        /// Passes needed ([`MIN_PASSES`]).
        needed: usize,
    },
    /// A feature was zero, negative or not finite on a pass that was otherwise usable.
    NonPositiveFeature {
        /// Feature name.
        feature: &'static str,
    },
    /// The contact length is not one of a rigid road (snow makes it about twice as long).
    ContactLength {
        /// Fitted W at [`REFERENCE_SPEED_MPS`], m.
        found_m: f32,
        /// Accepted range, m.
        range_m: [f32; 2],
    },
    /// `A_pp` over the centripetal level is not one of a rigid road (on snow the patch keeps
    /// its curvature).
    CentripetalRatio {
        /// Fitted A_pp / (V² 2π/C) at [`REFERENCE_SPEED_MPS`].
        found: f32,
        /// Accepted range.
        range: [f32; 2],
    },
    /// A fitted speed exponent is far from what the physics and the model expect.
    Exponent {
        /// Feature name.
        feature: &'static str,
        /// Fitted exponent.
        found: f32,
        /// Prior exponent.
        expected: f32,
        /// Accepted distance from it.
        tolerance: f32,
    },
    /// The passes scatter too much around the fitted curve to be one reference surface.
    Scatter {
        /// Feature name.
        feature: &'static str,
        /// Rms log-residual found.
        found: f32,
        /// Largest accepted.
        limit: f32,
    },
    /// The prior handed to the fit is not usable (non-finite or unordered ranges).
    InvalidPrior,
}

/// Rms log-residual above which a reference fit is rejected as not one surface (30 %).
pub const MAX_RESIDUAL_RMS: f32 = 0.3;

impl fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kmh = REFERENCE_SPEED_MPS * 3.6;
        match *self {
            Self::TooFewPasses { found, needed } => write!(
                f,
                "{found} usable reference passes, {needed} needed: drive about 20 s at two \
                 speeds or 40 s at one speed (≥ {:.0} km/h) on the reference surface",
                MIN_SPEED_MPS * 3.6
            ),
            Self::NonPositiveFeature { feature } => {
                write!(
                    f,
                    "feature {feature} is zero, negative or not finite on a trusted pass"
                )
            }
            Self::ContactLength { found_m, range_m } => write!(
                f,
                "contact length {found_m:.3} m at {kmh:.0} km/h is outside [{:.3}, {:.3}] m of a \
                 rigid reference surface: was the drive on snow or another soft surface, or is \
                 the rolling circumference wrong?",
                range_m[0], range_m[1]
            ),
            Self::CentripetalRatio { found, range } => write!(
                f,
                "A_pp is {found:.2} × the centripetal level at {kmh:.0} km/h, outside \
                 [{:.2}, {:.2}] of a rigid reference surface: was the drive on snow or another \
                 soft surface, or is the rolling circumference wrong?",
                range[0], range[1]
            ),
            Self::Exponent {
                feature,
                found,
                expected,
                tolerance,
            } => write!(
                f,
                "{feature} grows with speed as V^{found:.2}, expected V^{expected:.2} ± \
                 {tolerance:.2} on a rigid reference surface"
            ),
            Self::Scatter {
                feature,
                found,
                limit,
            } => write!(
                f,
                "{feature} scatters {:.0} % rms around its reference curve (limit {:.0} %): \
                 the passes are not from one reference surface",
                100.0 * found,
                100.0 * limit
            ),
            Self::InvalidPrior => {
                f.write_str("the calibration prior holds non-finite or unordered values")
            }
        }
    }
}

impl core::error::Error for CalibrationError {}

/// The referenced features of a pass, in [`REFERENCED_NAMES`] order.
#[inline]
fn referenced(f: &FeatureVector) -> [f32; REFERENCED] {
    [
        f.strain_peak_ue,
        f.contact_length_m,
        f.accel_pp_mps2,
        f.sigma_mps2,
    ]
}

/// Running sums of one least-squares round (f64: thousands of passes, sums of squares).
#[derive(Default, Clone, Copy)]
struct Sums {
    n: f64,
    x: f64,
    xx: f64,
    y: [f64; REFERENCED],
    xy: [f64; REFERENCED],
}

// Parallel fixed arrays indexed by feature read like the formulas; the negated comparisons
// are deliberate: a NaN must fail every plausibility check.
#[allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]
impl Calibration {
    /// Fits a calibration to passes driven on the reference surface. `passes` are the chain's
    /// feature vectors of trusted passes (the caller drops passes the chain flagged); passes
    /// slower than [`MIN_SPEED_MPS`] are ignored here.
    ///
    /// Two rounds: a least-squares fit, then a refit without passes further than four rms from
    /// the first curve. Then the plausibility checks against `prior`. `circumference_m` is
    /// the rolling circumference the chain measured V with.
    pub fn fit(
        passes: &[FeatureVector],
        circumference_m: f32,
        prior: &CalibrationPrior,
    ) -> Result<Self, CalibrationError> {
        if !prior.is_valid() {
            return Err(CalibrationError::InvalidPrior);
        }
        let usable = |p: &FeatureVector| p.speed_mps.is_finite() && p.speed_mps >= MIN_SPEED_MPS;
        let mut count = 0usize;
        for p in passes.iter().filter(|p| usable(p)) {
            count += 1;
            for (k, v) in referenced(p).iter().enumerate() {
                if !(v.is_finite() && *v > 0.0) {
                    return Err(CalibrationError::NonPositiveFeature {
                        feature: REFERENCED_NAMES[k],
                    });
                }
            }
        }
        if count < MIN_PASSES {
            return Err(CalibrationError::TooFewPasses {
                found: count,
                needed: MIN_PASSES,
            });
        }
        let (v_min, v_max) = passes
            .iter()
            .filter(|p| usable(p))
            .fold((f32::INFINITY, 0.0f32), |(lo, hi), p| {
                (lo.min(p.speed_mps), hi.max(p.speed_mps))
            });
        // Exponents only when both ends of a wide enough speed range hold enough passes.
        let end = |near: f32| {
            passes
                .iter()
                .filter(|p| usable(p) && libm::logf(p.speed_mps / near).abs() < 0.1)
                .count()
        };
        let fit_exponents = v_max / v_min >= MIN_SPEED_RATIO_FOR_EXPONENTS
            && end(v_min) >= MIN_PASSES_PER_END
            && end(v_max) >= MIN_PASSES_PER_END;

        let first = Self::round(passes, &usable, fit_exponents, prior, None);
        let mut cal = Self::round(passes, &usable, fit_exponents, prior, Some(&first));
        if (cal.passes as usize) < MIN_PASSES {
            // The outlier cut left too few: keep the first round rather than fail on it.
            cal = first;
        }
        cal.check(circumference_m, prior)?;
        Ok(cal)
    }

    /// One least-squares round; with `previous`, passes far from its curves are left out.
    fn round(
        passes: &[FeatureVector],
        usable: &impl Fn(&FeatureVector) -> bool,
        fit_exponents: bool,
        prior: &CalibrationPrior,
        previous: Option<&Calibration>,
    ) -> Calibration {
        let keep = |p: &FeatureVector| {
            usable(p)
                && previous.is_none_or(|c| {
                    let r = c.log_residuals(p);
                    (0..REFERENCED).all(|k| {
                        let limit = OUTLIER_RMS * c.curves[k].residual_rms.max(0.01);
                        r[k].abs() <= limit
                    })
                })
        };
        let mut s = Sums::default();
        let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
        for p in passes.iter().filter(|p| keep(p)) {
            let x = f64::from(libm::logf(p.speed_mps / REFERENCE_SPEED_MPS));
            s.n += 1.0;
            s.x += x;
            s.xx += x * x;
            for (k, v) in referenced(p).iter().enumerate() {
                let y = f64::from(libm::logf(*v));
                s.y[k] += y;
                s.xy[k] += x * y;
            }
            lo = lo.min(p.speed_mps);
            hi = hi.max(p.speed_mps);
        }
        let n = s.n.max(1.0);
        let mut curves = [ReferenceCurve::default(); REFERENCED];
        for k in 0..REFERENCED {
            let b = if fit_exponents {
                let den = n * s.xx - s.x * s.x;
                if den > 1e-12 {
                    (n * s.xy[k] - s.x * s.y[k]) / den
                } else {
                    f64::from(prior.exponents[k])
                }
            } else {
                f64::from(prior.exponents[k])
            };
            let a = (s.y[k] - b * s.x) / n;
            curves[k] = ReferenceCurve {
                scale: libm::exp(a) as f32,
                exponent: b as f32,
                residual_rms: 0.0,
            };
        }
        let mut cal = Calibration {
            curves,
            speed_range_mps: [lo, hi],
            passes: s.n as u32,
            exponents_fitted: fit_exponents,
        };
        let mut sq = [0.0f64; REFERENCED];
        for p in passes.iter().filter(|p| keep(p)) {
            for (k, r) in cal.log_residuals(p).iter().enumerate() {
                sq[k] += f64::from(*r) * f64::from(*r);
            }
        }
        for k in 0..REFERENCED {
            cal.curves[k].residual_rms = libm::sqrt(sq[k] / n) as f32;
        }
        cal
    }

    /// `ln f − ln f_ref(V)` of each referenced feature of a pass.
    fn log_residuals(&self, p: &FeatureVector) -> [f32; REFERENCED] {
        let r = self.reference(p.speed_mps);
        let f = referenced(p);
        core::array::from_fn(|k| libm::logf(f[k] / r[k]))
    }

    /// The checks that the fitted curves belong to a rigid, high-μ reference surface.
    fn check(
        &self,
        circumference_m: f32,
        prior: &CalibrationPrior,
    ) -> Result<(), CalibrationError> {
        let at_ref = self.reference(REFERENCE_SPEED_MPS);
        let w = at_ref[1];
        if !(w >= prior.contact_length_m[0] && w <= prior.contact_length_m[1]) {
            return Err(CalibrationError::ContactLength {
                found_m: w,
                range_m: prior.contact_length_m,
            });
        }
        let centripetal =
            REFERENCE_SPEED_MPS * REFERENCE_SPEED_MPS * core::f32::consts::TAU / circumference_m;
        let ratio = at_ref[2] / centripetal;
        if !(ratio >= prior.centripetal_ratio[0] && ratio <= prior.centripetal_ratio[1]) {
            return Err(CalibrationError::CentripetalRatio {
                found: ratio,
                range: prior.centripetal_ratio,
            });
        }
        for k in 0..REFERENCED {
            let c = &self.curves[k];
            if self.exponents_fitted
                && (c.exponent - prior.exponents[k]).abs() > prior.exponent_tolerance[k]
            {
                return Err(CalibrationError::Exponent {
                    feature: REFERENCED_NAMES[k],
                    found: c.exponent,
                    expected: prior.exponents[k],
                    tolerance: prior.exponent_tolerance[k],
                });
            }
            if !(c.residual_rms <= MAX_RESIDUAL_RMS) {
                return Err(CalibrationError::Scatter {
                    feature: REFERENCED_NAMES[k],
                    found: c.residual_rms,
                    limit: MAX_RESIDUAL_RMS,
                });
            }
        }
        Ok(())
    }

    /// The reference levels of `eps_peak`, `W`, `A_pp`, `sigma` at `speed_mps`.
    #[inline]
    pub fn reference(&self, speed_mps: f32) -> [f32; REFERENCED] {
        core::array::from_fn(|k| self.curves[k].at(speed_mps))
    }

    /// The features relative to this installation's reference at the pass's own speed:
    /// `V` unchanged, every other feature divided by its reference level (dimensionless;
    /// 1 on the reference surface). Non-finite inputs stay non-finite, so the net's domain
    /// check still sees them.
    #[inline]
    pub fn relative(&self, f: &FeatureVector) -> FeatureVector {
        relative_to(f, &self.reference(f.speed_mps))
    }

    /// True when every curve value is finite and every scale positive (what a loader checks).
    pub fn is_valid(&self) -> bool {
        self.curves.iter().all(|c| {
            c.scale.is_finite()
                && c.scale > 0.0
                && c.exponent.is_finite()
                && c.residual_rms.is_finite()
        }) && self.speed_range_mps.iter().all(|v| v.is_finite())
    }
}

/// `f` relative to the reference levels `r` (of `eps_peak`, `W`, `A_pp`, `sigma`, in that
/// order): `V` unchanged, every other feature divided by its level.
#[inline]
pub fn relative_to(f: &FeatureVector, r: &[f32; REFERENCED]) -> FeatureVector {
    FeatureVector {
        speed_mps: f.speed_mps,
        strain_peak_ue: f.strain_peak_ue / r[0],
        contact_length_m: f.contact_length_m / r[1],
        accel_pp_mps2: f.accel_pp_mps2 / r[2],
        sigma_mps2: f.sigma_mps2 / r[3],
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    /// Passes exactly on known power laws, at the given speeds.
    fn passes_on(curves: [(f32, f32); REFERENCED], speeds: &[f32]) -> [FeatureVector; 40] {
        core::array::from_fn(|i| {
            let v = speeds[i % speeds.len()];
            let f = |k: usize| curves[k].0 * (v / REFERENCE_SPEED_MPS).powf(curves[k].1);
            FeatureVector::from_array([v, f(0), f(1), f(2), f(3)])
        })
    }

    const RIGID: [(f32, f32); REFERENCED] = [(500.0, 0.1), (0.12, 0.05), (630.0, 1.8), (40.0, 2.2)];
    const C: f32 = 1.99;

    #[test]
    fn two_speeds_recover_scales_and_exponents() {
        let c = Calibration::fit(
            &passes_on(RIGID, &[5.0, 12.0]),
            C,
            &CalibrationPrior::default(),
        )
        .unwrap();
        assert!(c.exponents_fitted);
        for (k, (scale, exponent)) in RIGID.iter().enumerate() {
            assert!((c.curves[k].scale / scale - 1.0).abs() < 1e-4, "{k}");
            assert!((c.curves[k].exponent - exponent).abs() < 1e-4, "{k}");
        }
    }

    #[test]
    fn one_speed_fits_scales_with_prior_exponents() {
        let prior = CalibrationPrior::default();
        let c = Calibration::fit(&passes_on(RIGID, &[8.0]), C, &prior).unwrap();
        assert!(!c.exponents_fitted);
        for k in 0..REFERENCED {
            assert_eq!(c.curves[k].exponent, prior.exponents[k]);
            // Right level at the speed driven, whatever the exponent.
            let truth = RIGID[k].0 * (8.0f32 / REFERENCE_SPEED_MPS).powf(RIGID[k].1);
            assert!((c.curves[k].at(8.0) / truth - 1.0).abs() < 1e-4, "{k}");
        }
    }

    #[test]
    fn a_snow_length_contact_patch_is_rejected() {
        let mut snow = RIGID;
        snow[1].0 = 0.25;
        let e = Calibration::fit(
            &passes_on(snow, &[5.0, 12.0]),
            C,
            &CalibrationPrior::default(),
        );
        assert!(
            matches!(e, Err(CalibrationError::ContactLength { .. })),
            "{e:?}"
        );
    }

    #[test]
    fn a_snow_like_centripetal_level_is_rejected() {
        let mut snow = RIGID;
        snow[2].0 = 200.0;
        let e = Calibration::fit(
            &passes_on(snow, &[5.0, 12.0]),
            C,
            &CalibrationPrior::default(),
        );
        assert!(
            matches!(e, Err(CalibrationError::CentripetalRatio { .. })),
            "{e:?}"
        );
    }

    #[test]
    fn too_few_passes_say_how_many_are_missing() {
        let p = passes_on(RIGID, &[8.0]);
        let e = Calibration::fit(&p[..10], C, &CalibrationPrior::default()).unwrap_err();
        assert_eq!(
            e,
            CalibrationError::TooFewPasses {
                found: 10,
                needed: MIN_PASSES
            }
        );
        assert!(e.to_string().contains("20 s at two speeds"));
    }

    #[test]
    fn relative_features_are_one_on_the_reference() {
        let p = passes_on(RIGID, &[5.0, 12.0]);
        let c = Calibration::fit(&p, C, &CalibrationPrior::default()).unwrap();
        let r = c.relative(&p[3]).to_array();
        assert_eq!(r[0], p[3].speed_mps);
        for x in &r[1..] {
            assert!((x - 1.0).abs() < 1e-4);
        }
    }

    #[test]
    fn one_outlier_pass_does_not_move_the_curve() {
        let mut p = passes_on(RIGID, &[5.0, 12.0]);
        p[7].strain_peak_ue *= 3.0;
        let c = Calibration::fit(&p, C, &CalibrationPrior::default()).unwrap();
        assert_eq!(c.passes, 39);
        assert!((c.curves[0].scale / RIGID[0].0 - 1.0).abs() < 1e-3);
    }
}
