//! Leave-one-tire-out: the model on installations outside its training draws, calibrated and
//! uncalibrated side by side (a section of `tire reproduce`; simulated data).
//!
//! Each held-out installation drives its own 20 s calibration drive on cement (fitted by the
//! same [`tire_nn::Calibration::fit`] a user runs), then the paper's nine conditions on cement
//! and on fresh snow. Every run is pushed through two [`Estimator`]s: one with that
//! calibration, one on the model's default calibration (the nominal tire's), so the only
//! difference between the two columns is the calibration.

use tire_dsp::ChainConfig;
use tire_nn::{Calibration, Estimator, Model};
use tire_sim::{Installation, InstallationSpread, Simulator, SurfaceKind};

use crate::CliError;
use crate::dataset::{self, CALIBRATION_SECONDS_PER_SPEED, Condition, chain_sample};

/// Passes slower than this are not scored (the paper's 10–50 km/h, see `DatasetConfig`).
const MIN_SPEED_KMH: f64 = 9.5;

/// A held-out installation.
#[derive(Debug, Clone, Copy)]
pub struct HeldOut {
    /// What is unusual about it.
    pub name: &'static str,
    /// Its parameters.
    pub installation: Installation,
}

/// The held-out installations: each one parameter at or beyond the edge of the training
/// ranges (`InstallationSpread::default`), and one with all of them at once.
pub fn held_out() -> Vec<HeldOut> {
    let n = Installation::default();
    vec![
        HeldOut {
            name: "strain gain ×2.5",
            installation: Installation {
                strain_gain: 2.5,
                ..n
            },
        },
        HeldOut {
            name: "circumference 2.25 m",
            installation: Installation {
                rolling_circumference_m: 2.25,
                ..n
            },
        },
        HeldOut {
            name: "snow strain ratio at the range end (curvature kept 0.85)",
            installation: Installation {
                snow_curvature_retained: 0.85,
                ..n
            },
        },
        HeldOut {
            name: "snow flattening the liner most (curvature kept 0.45, the range's other end)",
            installation: Installation {
                snow_curvature_retained: 0.45,
                ..n
            },
        },
        HeldOut {
            name: "snow strain ×0.55 beyond its curvature (A_pp's ratio unchanged)",
            installation: Installation {
                snow_strain_factor: 0.55,
                ..n
            },
        },
        HeldOut {
            name: "snow strain ×1.7 beyond its curvature (A_pp's ratio unchanged)",
            installation: Installation {
                snow_strain_factor: 1.7,
                ..n
            },
        },
        HeldOut {
            name: "another vibration spectrum (texture 2800 Hz, Q 1.6, snow low-pass 1600 Hz)",
            installation: Installation {
                texture_centre_hz: 2800.0,
                texture_q: 1.6,
                snow_lowpass_hz: 1600.0,
                ..n
            },
        },
        HeldOut {
            name: "all at once, strain gain ×0.35, circumference 1.85 m",
            installation: Installation {
                strain_gain: 0.35,
                rolling_circumference_m: 1.85,
                snow_curvature_retained: 0.85,
                texture_centre_hz: 2800.0,
                texture_q: 1.6,
                snow_lowpass_hz: 1600.0,
                ..n
            },
        },
    ]
}

/// Ranges beyond the training ones (`InstallationSpread::default`) on every axis, for
/// [`beyond_training`]: each range reaches past both ends of its training range, so a draw
/// is typically outside it on several axes at once.
pub fn beyond_spread() -> InstallationSpread {
    InstallationSpread {
        rolling_circumference_m: [1.75, 2.35],
        load_factor: [0.7, 1.35],
        pressure_factor: [0.8, 1.2],
        accel_gain: [0.85, 1.15],
        strain_gain: [0.2, 5.0],
        vibration_gain: [0.4, 2.5],
        texture_centre_hz: [1000.0, 3000.0],
        texture_q: [0.4, 1.8],
        snow_curvature_retained: [0.40, 0.90],
        snow_contact_factor: [1.6, 2.6],
        snow_vibration_gain: [0.25, 0.8],
        snow_lowpass_hz: [500.0, 1800.0],
        edge_width_factor: [0.6, 1.6],
        snow_strain_factor: [0.5, 2.0],
    }
}

/// `count` installations drawn at random from [`beyond_spread`] (seeds fixed).
pub fn beyond_training(count: u64) -> Vec<HeldOut> {
    let spread = beyond_spread();
    (0..count)
        .map(|k| HeldOut {
            name: "drawn beyond the training ranges",
            installation: Installation::draw(&spread, 0xAB5E_0000 + k),
        })
        .collect()
}

/// Scores of one estimator mode on one installation.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Score {
    /// Passes scored: chain-trusted, truth-matched, at ≥ 9.5 km/h.
    pub passes: usize,
    /// Of those, VALID.
    pub valid: usize,
    /// VALID and within 0.15 of the true μ.
    pub valid_within: usize,
    /// VALID on the wrong side of the midpoint between cement and snow.
    pub valid_wrong_side: usize,
    /// Sum of squared errors over VALID passes.
    sq_valid: f64,
    /// Sum of |μ̂ − μ|/μ over VALID passes.
    rel_valid: f64,
    /// Sum of squared errors over all scored passes.
    sq_all: f64,
}

impl Score {
    fn add(&mut self, mu_hat: f32, mu: f32, valid: bool, midpoint: f32) {
        let e = f64::from(mu_hat - mu);
        self.passes += 1;
        self.sq_all += e * e;
        if valid {
            self.valid += 1;
            self.sq_valid += e * e;
            self.rel_valid += e.abs() / f64::from(mu);
            if e.abs() <= 0.15 {
                self.valid_within += 1;
            }
            if (mu > midpoint) != (mu_hat > midpoint) {
                self.valid_wrong_side += 1;
            }
        }
    }

    /// Accumulates another score.
    pub fn merge(&mut self, o: &Score) {
        self.passes += o.passes;
        self.valid += o.valid;
        self.valid_within += o.valid_within;
        self.valid_wrong_side += o.valid_wrong_side;
        self.sq_valid += o.sq_valid;
        self.rel_valid += o.rel_valid;
        self.sq_all += o.sq_all;
    }

    /// RMSE over the VALID passes.
    pub fn rmse_valid(&self) -> f64 {
        (self.sq_valid / self.valid.max(1) as f64).sqrt()
    }

    /// RMSE over every scored pass, VALID or not (what a user ignoring the flags would see).
    pub fn rmse_all(&self) -> f64 {
        (self.sq_all / self.passes.max(1) as f64).sqrt()
    }

    /// Accuracy 1 − mean(|μ̂ − μ|/μ) over the VALID passes.
    pub fn accuracy_valid(&self) -> f64 {
        1.0 - self.rel_valid / self.valid.max(1) as f64
    }

    /// Share of scored passes that are VALID and within 0.15.
    pub fn share_valid_within(&self) -> f64 {
        self.valid_within as f64 / self.passes.max(1) as f64
    }

    /// Share of scored passes that are VALID.
    pub fn share_valid(&self) -> f64 {
        self.valid as f64 / self.passes.max(1) as f64
    }
}

/// The calibrated and the uncalibrated scores of `results`, each merged over all of them.
pub fn totals<'a>(results: impl IntoIterator<Item = &'a TransferResult>) -> (Score, Score) {
    let mut calibrated = Score::default();
    let mut uncalibrated = Score::default();
    for r in results {
        calibrated.merge(&r.calibrated);
        uncalibrated.merge(&r.uncalibrated);
    }
    (calibrated, uncalibrated)
}

/// The result on one held-out installation.
#[derive(Debug, Clone)]
pub struct TransferResult {
    /// Which one.
    pub name: &'static str,
    /// Its calibration, or why the calibration drive failed.
    pub calibration: Result<Calibration, String>,
    /// With its calibration.
    pub calibrated: Score,
    /// On the model's default calibration.
    pub uncalibrated: Score,
    /// What a calibration drive on fresh snow gave: `Err` (the reason) is the right answer.
    pub snow_calibration: Result<Calibration, String>,
}

/// Runs the leave-one-tire-out evaluation of `model` (on `threads`).
pub fn evaluate(
    model: &Model,
    chain: &ChainConfig,
    seeds_per_condition: u64,
    threads: usize,
) -> Result<Vec<TransferResult>, CliError> {
    evaluate_cases(model, chain, &held_out(), seeds_per_condition, threads)
}

/// [`evaluate`] on any list of installations (on `threads`), in its order.
pub fn evaluate_cases(
    model: &Model,
    chain: &ChainConfig,
    cases: &[HeldOut],
    seeds_per_condition: u64,
    threads: usize,
) -> Result<Vec<TransferResult>, CliError> {
    let midpoint = 0.5 * (0.75 + 0.23);
    dataset::parallel_map(cases.len(), threads, |k| {
        let case = cases[k];
        let seed = 0x7E57_0000 + k as u64;
        let mut chain = *chain;
        chain.circumference_m = case.installation.rolling_circumference_m as f32;
        let drive = |surface| {
            dataset::calibration_drive(
                &case.installation,
                surface,
                &[15.0, 40.0],
                CALIBRATION_SECONDS_PER_SPEED,
                seed,
                &chain,
                &model.calibration_prior(),
            )
            .map_err(|e| e.to_string())
        };
        let calibration = drive(SurfaceKind::Cement);
        let snow_calibration = drive(SurfaceKind::FreshSnow);
        let mut calibrated = Score::default();
        let mut uncalibrated = Score::default();
        let default_net = model.network;
        let own_net = calibration
            .as_ref()
            .ok()
            .and_then(|c| model.network_for(Some(c)).ok());
        for (c, condition) in Condition::PAPER.iter().enumerate() {
            for surface in [SurfaceKind::Cement, SurfaceKind::FreshSnow] {
                for s in 0..seeds_per_condition {
                    let run_seed =
                        dataset::mix(seed, ((c as u64) << 16) | (s << 1) | surface.index() as u64);
                    let mut scenario = dataset::run_scenario(*condition, surface, 8, run_seed);
                    case.installation.apply(&mut scenario);
                    let mut sim =
                        Simulator::new(&scenario).map_err(|source| CliError::Simulator {
                            what: format!("held-out run ({})", case.name),
                            source,
                        })?;
                    let mut on_default =
                        Estimator::new(default_net, &chain).map_err(CliError::Chain)?;
                    let mut on_own = match own_net {
                        Some(n) => Some(Estimator::new(n, &chain).map_err(CliError::Chain)?),
                        None => None,
                    };
                    let mut pairs = Vec::new();
                    for sample in sim.by_ref() {
                        let x = chain_sample(&sample);
                        let d = on_default.push(x);
                        let o = on_own.as_mut().and_then(|e| e.push(x));
                        if let Some(d) = d {
                            pairs.push((d, o));
                        }
                    }
                    let truths = sim.take_passes();
                    for (d, o) in pairs {
                        let tol = 0.5 * d.patch.duration_s().abs().max(1e-3);
                        let Some(t) = truths
                            .iter()
                            .find(|t| (t.entry_s - d.patch.entry_s).abs() <= tol)
                        else {
                            continue;
                        };
                        let chain_trusted = !d.flags.intersects(
                            tire_nn::EstimateFlags::GAP
                                | tire_nn::EstimateFlags::NO_SPEED
                                | tire_nn::EstimateFlags::NO_PERIOD
                                | tire_nn::EstimateFlags::SATURATED
                                | tire_nn::EstimateFlags::CLIPPED
                                | tire_nn::EstimateFlags::NON_FINITE
                                | tire_nn::EstimateFlags::SENSOR_FAULT
                                | tire_nn::EstimateFlags::UNVERIFIED_PERIOD,
                        );
                        let fast = f64::from(t.speed_mps) * 3.6 >= MIN_SPEED_KMH
                            && f64::from(d.features.speed_mps) * 3.6 >= MIN_SPEED_KMH;
                        if !(chain_trusted && fast && t.surface == surface) {
                            continue;
                        }
                        uncalibrated.add(d.mu, t.mu, d.flags.is_valid(), midpoint);
                        if let Some(o) = o {
                            calibrated.add(o.mu, t.mu, o.flags.is_valid(), midpoint);
                        }
                    }
                }
            }
        }
        Ok(TransferResult {
            name: case.name,
            calibration,
            calibrated,
            uncalibrated,
            snow_calibration,
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every range of [`beyond_spread`] reaches past both ends of its training range, as the
    /// reproduction's section says; a field added to the spread is checked too.
    #[test]
    fn the_beyond_spread_reaches_past_both_ends_of_every_training_range() {
        let train = serde_json::to_value(InstallationSpread::default()).unwrap();
        let beyond = serde_json::to_value(beyond_spread()).unwrap();
        let train = train.as_object().unwrap();
        assert!(!train.is_empty());
        for (field, range) in train {
            let t: [f64; 2] = serde_json::from_value(range.clone()).unwrap();
            let b: [f64; 2] = serde_json::from_value(beyond[field].clone()).unwrap();
            assert!(b[0] < t[0] && b[1] > t[1], "{field}: {b:?} against {t:?}");
        }
    }

    /// The draws are fixed (the reproduction regenerates bit for bit) and inside the ranges.
    #[test]
    fn draws_beyond_training_are_fixed_and_inside_their_ranges() {
        let a = beyond_training(6);
        let b = beyond_training(6);
        let s = beyond_spread();
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.installation, y.installation);
            let c = x.installation.rolling_circumference_m;
            assert!(c >= s.rolling_circumference_m[0] && c <= s.rolling_circumference_m[1]);
            let g = x.installation.strain_gain;
            assert!(g >= s.strain_gain[0] && g <= s.strain_gain[1]);
        }
        assert_ne!(a[0].installation, a[1].installation);
    }
}
