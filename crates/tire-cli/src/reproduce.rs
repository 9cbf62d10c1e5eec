//! `tire reproduce`: regenerates `docs/reproduction.md` — the rows of docs/method.md section 4, the paper's
//! value beside ours and the command that produced ours — from nothing but seeds.
//!
//! Everything is recomputed: the dataset is simulated, features are extracted by the chain,
//! the network is retrained with the default recipe (and compared bit for bit with the
//! committed model), cross-validation and ablation are rerun, and the cement→snow entry is
//! driven through [`tire_nn::Estimator`]. No number in the output is typed in by hand.

use std::fmt::Write as _;
use std::path::PathBuf;

use tire_dsp::{ChainConfig, FEATURE_NAMES};
use tire_nn::train::{self, LabelledVector, TrainConfig};
use tire_nn::{EstimateFlags, Model, Network};
use tire_sim::{Scenario, SurfaceKind};

use crate::CliError;
use crate::dataset::{self, DatasetConfig, DatasetRow};
use crate::trace::{self, EntryResponse, Trace};
use crate::training::{self, DatasetOrigin};

/// Settings of a reproduction run. `Default` is the recipe behind the committed files.
#[derive(Debug, Clone, PartialEq)]
pub struct ReproduceConfig {
    /// The committed model, compared bit for bit with the retrained one.
    pub committed_model: PathBuf,
    /// Dataset recipe (default: 1200 vectors, seed 1).
    pub dataset: DatasetConfig,
    /// Training recipe (default: the paper's, seed 1).
    pub train: TrainConfig,
    /// Seeds of the simulated braking runs over the paper's site.
    pub entry_seeds: Vec<u64>,
    /// Worker threads.
    pub threads: usize,
    /// Runs per (condition, surface) on each held-out installation.
    pub transfer_seeds: u64,
}

impl Default for ReproduceConfig {
    fn default() -> Self {
        Self {
            committed_model: PathBuf::from("models/default.json"),
            dataset: DatasetConfig::default(),
            train: TrainConfig {
                progress: false,
                ..TrainConfig::default()
            },
            entry_seeds: (1..=10).collect(),
            threads: 2,
            transfer_seeds: 2,
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn percentile(mut v: Vec<f64>, p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let k = ((v.len() - 1) as f64 * p).round() as usize;
    v[k.min(v.len() - 1)]
}

fn mean(v: impl IntoIterator<Item = f64>) -> f64 {
    let (s, n) = v
        .into_iter()
        .fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

const CEMENT: &str = "cement";
const SNOW: &str = "fresh_snow";

/// Mean of a feature over constant-speed rows of one surface and speed.
fn feature_mean(
    rows: &[DatasetRow],
    surface: &str,
    kmh: f64,
    f: impl Fn(&DatasetRow) -> f64,
) -> f64 {
    mean(
        rows.iter()
            .filter(|r| r.surface == surface && r.condition == "constant" && r.nominal_kmh == kmh)
            .map(f),
    )
}

/// A_pp of the first pass on snow relative to the last cement pass before it.
fn app_drop(trace: &Trace) -> Option<f64> {
    let idx = trace
        .points
        .iter()
        .position(|p| p.truth.is_some_and(|t| t.surface == SurfaceKind::FreshSnow))?;
    let before = trace.points[..idx]
        .iter()
        .rev()
        .find(|p| p.truth.is_some_and(|t| t.surface == SurfaceKind::Cement))?;
    Some(f64::from(
        trace.points[idx].estimate.features.accel_pp_mps2 / before.estimate.features.accel_pp_mps2,
    ))
}

struct EntryRun {
    v0_kmh: f64,
    seed: u64,
    trace: Trace,
    response: Option<EntryResponse>,
}

fn entry_runs(
    network: &Network,
    chain: &ChainConfig,
    seeds: &[u64],
    threads: usize,
) -> Result<Vec<EntryRun>, CliError> {
    let jobs: Vec<(f64, u64)> = [35.0, 40.0, 45.0, 50.0]
        .iter()
        .flat_map(|v| seeds.iter().map(move |s| (*v, *s)))
        .collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let out = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, jobs.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(&(v0_kmh, seed)) = jobs.get(i) else {
                        break;
                    };
                    let scenario = Scenario::paper_braking(v0_kmh, seed);
                    let r = trace::run(&scenario, *network, chain).map(|trace| {
                        let response = trace::entry_response(
                            &trace,
                            SurfaceKind::FreshSnow,
                            0.75,
                            0.23,
                            f64::from(chain.circumference_m),
                        );
                        EntryRun {
                            v0_kmh,
                            seed,
                            trace,
                            response,
                        }
                    });
                    if let Ok(mut g) = out.lock() {
                        g.push((i, r));
                    }
                }
            });
        }
    });
    let mut v = out.into_inner().unwrap_or_default();
    v.sort_by_key(|(i, _)| *i);
    v.into_iter().map(|(_, r)| r).collect()
}

fn flags_text(f: EstimateFlags) -> String {
    if f.is_empty() {
        "–".into()
    } else {
        f.iter_names().map(|(n, _)| n).collect::<Vec<_>>().join(" ")
    }
}

/// The deceleration baseline against our network, on the dataset's passes.
struct Baseline {
    braking_passes: usize,
    decel_rmse: f64,
    decel_mae: f64,
    tire_decel_rmse: f64,
    ours_braking_rmse: f64,
    constant_passes: usize,
    decel_constant_rmse: f64,
    ours_constant_rmse: f64,
}

fn deceleration_baseline(rows: &[DatasetRow], net: &Network) -> Baseline {
    let g = tire_sim::STANDARD_GRAVITY_MPS2;
    // Each row is already expressed against its own installation's calibration
    // (`net_features`), so the net must not apply its default reference on top.
    let net = (*net).without_reference();
    let (mut braking, mut constant) = (Vec::new(), Vec::new());
    for pair in rows.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        if a.run_seed != b.run_seed || b.entry_s <= a.entry_s {
            continue;
        }
        // Ideal wheel speed: the simulator's true speed at the two passes.
        let decel =
            f64::from(a.true_speed_mps - b.true_speed_mps) / (b.true_entry_s - a.true_entry_s);
        let mu_decel = (decel / g).max(0.0) as f32;
        // The tire's own speed: V of the two passes (a revolution-mean, so it lags).
        let decel_tire =
            f64::from(a.features.speed_mps - b.features.speed_mps) / (b.entry_s - a.entry_s);
        let mu_tire = (decel_tire / g).max(0.0) as f32;
        let ours = net.predict(&b.net_features()).mu;
        let truly_braking = b.true_speed_mps < 0.99 * a.true_speed_mps;
        if truly_braking {
            braking.push((mu_decel, ours, b.mu, mu_tire));
        } else if b.condition == "constant" {
            constant.push((mu_decel, ours, b.mu, mu_tire));
        }
    }
    type Row = (f32, f32, f32, f32);
    let metric = |v: &[Row], pick: fn(&Row) -> f32| {
        let p: Vec<f32> = v.iter().map(pick).collect();
        let t: Vec<f32> = v.iter().map(|x| x.2).collect();
        train::Metrics::compute(&p, &t)
    };
    let d = metric(&braking, |x| x.0);
    Baseline {
        braking_passes: braking.len(),
        decel_rmse: d.rmse,
        decel_mae: d.mae,
        tire_decel_rmse: metric(&braking, |x| x.3).rmse,
        ours_braking_rmse: metric(&braking, |x| x.1).rmse,
        constant_passes: constant.len(),
        decel_constant_rmse: metric(&constant, |x| x.0).rmse,
        ours_constant_rmse: metric(&constant, |x| x.1).rmse,
    }
}

fn transfer_section(w: &mut String, results: &[crate::transfer::TransferResult], model: &Model) {
    let _ = writeln!(
        w,
        "## Leave-one-tire-out: installations the model never saw\n"
    );
    let _ = writeln!(
        w,
        "The model is trained on randomised installations (`InstallationSpread::default`, \
         docs/calibration.md), each expressed relative to its own simulated calibration drive. \
         Here it meets installations outside those draws. Each drives 10 s at 15 and 10 s at \
         40 km/h on cement (its calibration, fitted by `Calibration::fit`), then the paper's \
         nine conditions on cement and on fresh snow; every run goes through two estimators, \
         one with that calibration and one on the model's default (the nominal tire's). Scored: \
         every pass the chain trusts (not the first two passes of a run: the first has no period, the second's period has nothing yet to be checked against) at \
         ≥ 9.5 km/h. Wrong side = VALID with μ̂ across the midpoint 0.49 from the true μ. \
         Simulated data.\n"
    );
    let _ = writeln!(
        w,
        "| installation | passes | calibrated: VALID | VALID within 0.15 | VALID wrong side | RMSE (VALID) | accuracy (VALID) | uncalibrated: VALID | VALID wrong side | RMSE (VALID) | RMSE, all passes, flags ignored | calibration drive on snow |"
    );
    let _ = writeln!(
        w,
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"
    );
    let mut cal_all = crate::transfer::Score::default();
    let mut unc_all = crate::transfer::Score::default();
    for r in results {
        cal_all.merge(&r.calibrated);
        unc_all.merge(&r.uncalibrated);
        let c = &r.calibrated;
        let u = &r.uncalibrated;
        let snow = match &r.snow_calibration {
            Err(e) => format!(
                "rejected: {}",
                e.split_once("): ").map_or(e.as_str(), |(_, m)| m)
            ),
            Ok(_) => "**accepted** (not detected)".to_owned(),
        };
        let cal_cols = if r.calibration.is_ok() {
            format!(
                "{:.1} % | {:.1} % | {} | {:.4} | {:.2} %",
                100.0 * c.share_valid(),
                100.0 * c.share_valid_within(),
                c.valid_wrong_side,
                c.rmse_valid(),
                100.0 * c.accuracy_valid()
            )
        } else {
            format!(
                "calibration failed: {} | – | – | – | –",
                r.calibration.as_ref().err().map_or("", |e| e.as_str())
            )
        };
        let _ = writeln!(
            w,
            "| {} | {} | {cal_cols} | {:.1} % | {} | {:.4} | {:.4} | {snow} |",
            r.name,
            u.passes,
            100.0 * u.share_valid(),
            u.valid_wrong_side,
            u.rmse_valid(),
            u.rmse_all(),
        );
    }
    let _ = writeln!(
        w,
        "| **all held-out** | {} | {:.1} % | {:.1} % | {} | {:.4} | {:.2} % | {:.1} % | {} | {:.4} | {:.4} | |\n",
        unc_all.passes,
        100.0 * cal_all.share_valid(),
        100.0 * cal_all.share_valid_within(),
        cal_all.valid_wrong_side,
        cal_all.rmse_valid(),
        100.0 * cal_all.accuracy_valid(),
        100.0 * unc_all.share_valid(),
        unc_all.valid_wrong_side,
        unc_all.rmse_valid(),
        unc_all.rmse_all(),
    );
    let _ = writeln!(
        w,
        "Targets: calibrated ≥ 90 % of passes VALID and within 0.15, 0 VALID \
         on the wrong side; uncalibrated 0 VALID on the wrong side. Measured: calibrated {:.1} % \
         VALID within 0.15 ({}), {} on the wrong side ({}); uncalibrated {} on the wrong side ({}).\n",
        100.0 * cal_all.share_valid_within(),
        if cal_all.share_valid_within() >= 0.9 {
            "met"
        } else {
            "**missed**"
        },
        cal_all.valid_wrong_side,
        if cal_all.valid_wrong_side == 0 {
            "met"
        } else {
            "**missed**"
        },
        unc_all.valid_wrong_side,
        if unc_all.valid_wrong_side == 0 {
            "met"
        } else {
            "**missed**"
        },
    );
    if let Some(r) = &model.reference {
        let p = &r.prior;
        let _ = writeln!(
            w,
            "The model's calibration prior (from its training installations): speed exponents \
             eps_peak {:.2} ± {:.2}, W {:.2} ± {:.2}, A_pp {:.2} ± {:.2}, sigma {:.2} ± {:.2}; \
             W at 36 km/h {:.3}–{:.3} m; A_pp over the centripetal level at 36 km/h {:.2}–{:.2}. Default calibration: {}.\n",
            p.exponents[0],
            p.exponent_tolerance[0],
            p.exponents[1],
            p.exponent_tolerance[1],
            p.exponents[2],
            p.exponent_tolerance[2],
            p.exponents[3],
            p.exponent_tolerance[3],
            p.contact_length_m[0],
            p.contact_length_m[1],
            p.centripetal_ratio[0],
            p.centripetal_ratio[1],
            r.default_calibration.summary()
        );
    }
}

/// The first-revolution study of one driving condition.
struct FirstRevolution {
    label: String,
    runs: usize,
    /// Runs whose first VALID estimate below 0.4 came within one revolution + 50 ms.
    met: usize,
    /// Lag of that estimate in revolutions, per run that had one.
    lags_revs: Vec<f64>,
    /// VALID estimates on the wrong side of the midpoint (by the pass's true surface).
    wrong_side: usize,
    /// Missed runs whose first pass on snow itself ended later than one revolution + 50 ms
    /// (the sensor met the snow just after the patch had: no check could help).
    missed_late_pass: usize,
    /// Flags of the first snow pass of the other missed runs (it came in time but was
    /// withheld).
    missed_withheld: Vec<EstimateFlags>,
}

/// Over `seeds` runs of each condition across the paper's site: when does the first VALID
/// estimate below 0.4 come after the contact centre reaches the snow?
fn first_revolution(
    network: &Network,
    chain: &ChainConfig,
    seeds: &[u64],
    threads: usize,
) -> Result<Vec<FirstRevolution>, CliError> {
    let conditions: Vec<(String, bool, f64)> = [35.0, 40.0, 45.0, 50.0]
        .iter()
        .map(|v| (format!("braking from {v} km/h"), true, *v))
        .chain(
            [10.0, 20.0, 30.0, 40.0, 50.0]
                .iter()
                .map(|v| (format!("constant {v} km/h"), false, *v)),
        )
        .collect();
    let jobs: Vec<(usize, u64)> = (0..conditions.len())
        .flat_map(|c| seeds.iter().map(move |s| (c, *s)))
        .collect();
    let results = dataset::parallel_map(jobs.len(), threads, |i| {
        let (c, seed) = jobs[i];
        let (_, braking, v) = &conditions[c];
        let scenario = if *braking {
            Scenario::paper_braking(*v, seed)
        } else {
            Scenario::paper_constant(*v, seed)
        };
        let trace = trace::run(&scenario, *network, chain)?;
        let response = trace::entry_response(
            &trace,
            SurfaceKind::FreshSnow,
            0.75,
            0.23,
            f64::from(chain.circumference_m),
        );
        let lag = response.and_then(|r| {
            trace
                .points
                .iter()
                .find(|p| {
                    p.estimate.time_s >= r.entry_s
                        && p.estimate.flags.is_valid()
                        && p.estimate.mu < 0.4
                })
                .map(|p| (p.estimate.time_s - r.entry_s, r.period_s))
        });
        // Why a run misses: its first snow pass came too late, or it was withheld.
        let miss = response.and_then(|r| {
            let first = trace
                .points
                .iter()
                .find(|p| p.truth.is_some_and(|t| t.surface == SurfaceKind::FreshSnow))?;
            let met = lag.is_some_and(|(lag, period)| lag <= period + 0.05);
            let too_late = first.estimate.time_s - r.entry_s > r.period_s + 0.05;
            (!met).then_some((!too_late).then_some(first.estimate.flags))
        });
        let wrong = trace
            .points
            .iter()
            .filter(|p| p.estimate.flags.is_valid())
            .filter(|p| {
                p.truth.is_some_and(|t| {
                    (t.surface == SurfaceKind::FreshSnow) != (p.estimate.mu < 0.49)
                })
            })
            .count();
        Ok((c, lag, wrong, miss))
    })?;
    Ok(conditions
        .iter()
        .enumerate()
        .map(|(c, (label, _, _))| {
            let mine: Vec<_> = results.iter().filter(|r| r.0 == c).collect();
            FirstRevolution {
                label: label.clone(),
                runs: mine.len(),
                met: mine
                    .iter()
                    .filter(|r| r.1.is_some_and(|(lag, period)| lag <= period + 0.05))
                    .count(),
                lags_revs: mine
                    .iter()
                    .filter_map(|r| r.1.map(|(lag, period)| lag / period))
                    .collect(),
                wrong_side: mine.iter().map(|r| r.2).sum(),
                missed_late_pass: mine.iter().filter(|r| r.3 == Some(None)).count(),
                missed_withheld: mine.iter().filter_map(|r| r.3.flatten()).collect(),
            }
        })
        .collect())
}

fn first_revolution_section(w: &mut String, rows: &[FirstRevolution], seeds: &[u64]) {
    let _ = writeln!(w, "## The first revolution on snow\n");
    let _ = writeln!(
        w,
        "Goal: the first VALID estimate below 0.4 within one revolution + 50 ms of the contact \
         centre reaching the snow, in ≥ 95 % of runs, with no VALID estimate on the wrong side \
         of 0.49 (by the pass's true surface). `Scenario::paper_braking` / `paper_constant` over \
         the paper's site, seeds {}–{}, nominal tire on the model's default calibration, through \
         `tire_nn::Estimator`. Simulated data.\n",
        seeds.first().copied().unwrap_or(0),
        seeds.last().copied().unwrap_or(0)
    );
    let _ = writeln!(
        w,
        "| condition | runs | within 1 rev + 50 ms | lag, revolutions (median / max) | VALID on the wrong side | missed: first snow pass too late | missed: first snow pass withheld |"
    );
    let _ = writeln!(w, "|---|---:|---:|---:|---:|---:|---:|");
    let (mut runs, mut met, mut wrong) = (0, 0, 0);
    let (mut late, mut withheld) = (0, 0);
    for r in rows {
        runs += r.runs;
        met += r.met;
        wrong += r.wrong_side;
        let _ = writeln!(
            w,
            "| {} | {} | {} ({:.1} %) | {:.2} / {:.2} | {} | {} | {} |",
            r.label,
            r.runs,
            r.met,
            100.0 * r.met as f64 / r.runs.max(1) as f64,
            median(r.lags_revs.clone()),
            r.lags_revs.iter().copied().fold(f64::NAN, f64::max),
            r.wrong_side,
            r.missed_late_pass,
            if r.missed_withheld.is_empty() {
                "0".to_owned()
            } else {
                r.missed_withheld
                    .iter()
                    .map(|f| flags_text(*f))
                    .collect::<Vec<_>>()
                    .join("; ")
            }
        );
        late += r.missed_late_pass;
        withheld += r.missed_withheld.len();
    }
    let share = met as f64 / runs.max(1) as f64;
    let _ = writeln!(
        w,
        "| **all** | {runs} | {met} ({:.1} %) | | {wrong} | {late} | {withheld} |\n\nGoal {}: {:.1} % of runs (target ≥ 95 %), {wrong} VALID on the wrong side (target 0).\n",
        100.0 * share,
        if share >= 0.95 && wrong == 0 {
            "met"
        } else {
            "**missed**"
        },
        100.0 * share
    );
    let _ = writeln!(
        w,
        "Of the {} missed runs, {late} are physics: the patch met the snow just after the \
         sensor had passed through it, so the first pass on snow starts almost a revolution \
         later and, with one patch length of window after it and the smoothing delay, ends \
         beyond one revolution + 50 ms (most likely at 10 km/h, where 50 ms is a small share \
         of the 714 ms revolution); {withheld} came in time but were withheld (flags in the \
         table).\n",
        runs - met
    );
}

/// Runs the whole reproduction and returns the Markdown of docs/reproduction.md.
pub fn run(config: &ReproduceConfig) -> Result<String, CliError> {
    let rows = dataset::generate(&config.dataset, config.threads)?;
    let data: Vec<LabelledVector> = rows.iter().map(DatasetRow::labelled).collect();
    let tc = TrainConfig {
        threads: config.threads,
        ..config.train.clone()
    };
    let outcome = training::train_model(
        &rows,
        &DatasetOrigin {
            seed: config.dataset.seed,
        },
        &tc,
    )?;
    let (ablation_cv, ablation) = train::ablation(&data, &tc)?;
    let pearson = train::pearson(&data);
    let t = &outcome.trained;
    let m = t.test.overall;
    let cv = outcome.cross_validation.as_ref();

    let committed = Model::load(&config.committed_model).ok();
    let identical = committed
        .as_ref()
        .map(|c| c.network == outcome.model.network);

    // Feature statistics from the dataset's constant-speed rows.
    let sigma = |s: &str, v: f64| feature_mean(&rows, s, v, |r| f64::from(r.features.sigma_mps2));
    let w_gain: Vec<f64> = [10.0, 20.0, 30.0, 40.0, 50.0]
        .iter()
        .map(|&v| {
            let w = |s: &str| feature_mean(&rows, s, v, |r| f64::from(r.features.contact_length_m));
            100.0 * (w(SNOW) / w(CEMENT) - 1.0)
        })
        .collect();
    let entry_err: Vec<f64> = rows
        .iter()
        .map(|r| 1e3 * (r.entry_s - r.true_entry_s).abs())
        .collect();
    let exit_err: Vec<f64> = rows
        .iter()
        .map(|r| 1e3 * (r.exit_s - r.true_exit_s).abs())
        .collect();

    // The cement→snow entry while braking, through the Estimator.
    let entries = entry_runs(
        &outcome.model.network,
        &config.dataset.chain,
        &config.entry_seeds,
        config.threads,
    )?;
    let lag_ms = |v0: f64| -> Vec<f64> {
        entries
            .iter()
            .filter(|e| e.v0_kmh == v0)
            .filter_map(|e| e.response.and_then(|r| r.first_lag_s))
            .map(|s| 1e3 * s)
            .collect()
    };
    let lag_revs = |v0: f64| -> Vec<f64> {
        entries
            .iter()
            .filter(|e| e.v0_kmh == v0)
            .filter_map(|e| e.response.and_then(|r| r.first_lag_revs))
            .collect()
    };
    let first_mu = |v0: f64| -> Vec<f64> {
        entries
            .iter()
            .filter(|e| e.v0_kmh == v0)
            .filter_map(|e| e.response.and_then(|r| r.first_on_surface))
            .map(|p| f64::from(p.estimate.mu))
            .collect()
    };
    let valid_lag_ms = |v0: f64| -> Vec<f64> {
        entries
            .iter()
            .filter(|e| e.v0_kmh == v0)
            .filter_map(|e| e.response.and_then(|r| r.first_valid_lag_s))
            .map(|s| 1e3 * s)
            .collect()
    };
    let drops: Vec<f64> = entries
        .iter()
        .filter(|e| e.v0_kmh == 35.0)
        .filter_map(|e| app_drop(&e.trace))
        .collect();
    let snow_mu: Vec<f64> = entries
        .iter()
        .flat_map(|e| e.trace.points.iter())
        .filter(|p| p.truth.is_some_and(|t| t.surface == SurfaceKind::FreshSnow))
        .map(|p| f64::from(p.estimate.mu))
        .collect();
    let example = entries.iter().find(|e| e.v0_kmh == 35.0);
    let base = deceleration_baseline(&rows, &outcome.model.network);
    let first_rev_seeds: Vec<u64> = (101..=140).collect();
    let first_rev = first_revolution(
        &outcome.model.network,
        &config.dataset.chain,
        &first_rev_seeds,
        config.threads,
    )?;
    let transfer = crate::transfer::evaluate(
        &outcome.model,
        &config.dataset.chain,
        config.transfer_seeds,
        config.threads,
    )?;

    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(
        w,
        "# Reproduction of the paper's results — on simulated data\n"
    );
    let _ = writeln!(
        w,
        "> **The data here are simulated.** There is no public in-tire recording, so every signal \
         below comes from `tire-sim` (a physics-based simulator calibrated to the paper's \
         ratios) and every feature from the real signal chain (`tire-dsp`). Agreement with the \
         paper shows that the method works on signals *like* the paper's, not that our \
         simulator is the paper's tire.\n"
    );
    let _ = writeln!(
        w,
        "Regenerate this page with `tire reproduce` (from the repository root; the same as \
         `cargo run --release -p tire-cli -- reproduce`). Everything is recomputed from seeds: \
         dataset seed {}, training seed {}, braking runs seeds {}–{}.\n",
        config.dataset.seed,
        tc.seed,
        config.entry_seeds.first().copied().unwrap_or(0),
        config.entry_seeds.last().copied().unwrap_or(0)
    );

    let _ = writeln!(w, "## Setup\n");
    let _ = writeln!(
        w,
        "- Dataset (`tire dataset`): {}",
        dataset::describe(&rows).lines().next().unwrap_or("")
    );
    let _ = writeln!(
        w,
        "  balanced over the paper's nine conditions (constant 10–50 km/h, each run holding \
         its nominal speed within ±{:.0} % but not below {} km/h; braking from 35/40/45/50 km/h) × cement and fresh \
         snow; μ drawn per run from 0.75 ± 0.013 and 0.23 ± 0.011; nuisance parameters drawn \
         per run; passes below {} km/h dropped.",
        100.0 * dataset::HELD_SPEED_SPREAD,
        dataset::HELD_SPEED_MIN_KMH,
        config.dataset.min_speed_kmh
    );
    let _ = writeln!(
        w,
        "- Chain: Savitzky–Golay {}/{}, sample rate {} Hz, circumference {} m.",
        config.dataset.chain.smoothing_window,
        config.dataset.chain.smoothing_order,
        config.dataset.chain.sample_rate_hz,
        config.dataset.chain.circumference_m
    );
    let _ = writeln!(
        w,
        "- Training (`tire train`): {}.",
        tc.optimizer_description()
    );
    let _ = writeln!(
        w,
        "- Split {}/{}/{} (train/validation/test); {} epochs run (limit {}), weights of epoch {} kept{}.",
        t.split.train.len(),
        t.split.validation.len(),
        t.split.test.len(),
        t.fit.epochs_run(),
        tc.max_epochs,
        t.fit.kept_epoch,
        if t.fit.stopped_early {
            ", early stop fired"
        } else {
            ""
        }
    );
    let _ = writeln!(
        w,
        "- Retrained model bit-identical to `{}`: {}.\n",
        config.committed_model.display(),
        match identical {
            Some(true) => "**yes**",
            Some(false) => "**no** (the committed model is stale: run `tire train`)",
            None => "(committed model missing or unreadable)",
        }
    );

    let _ = writeln!(
        w,
        "## The paper's claims, side by side (docs/method.md, section 4)\n"
    );
    let _ = writeln!(w, "| claim | paper | ours (simulated) | command |");
    let _ = writeln!(w, "|---|---|---|---|");
    let _ = writeln!(
        w,
        "| test RMSE | < 0.015 (≈ 0.012) | {:.4} | `tire train` |",
        m.rmse
    );
    let _ = writeln!(w, "| R² | > 0.96 | {:.4} | `tire train` |", m.r2);
    let _ = writeln!(
        w,
        "| identification accuracy 1 − mean(\\|μ̂ − μ\\|/μ) | 96.2 % | {:.2} % | `tire train` |",
        100.0 * m.accuracy
    );
    if let Some(cv) = cv {
        let _ = writeln!(
            w,
            "| 10-fold cross-validation | \"favorable stability\" (no figures) | RMSE {:.4} ± {:.4}, R² {:.4} ± {:.4}, accuracy {:.2} ± {:.2} % (mean ± sample s.d. over folds) | `tire train` |",
            cv.rmse.mean,
            cv.rmse.std,
            cv.r2.mean,
            cv.r2.std,
            100.0 * cv.accuracy.mean,
            100.0 * cv.accuracy.std
        );
    }
    let (sc20, ss20, ss10) = (sigma(CEMENT, 20.0), sigma(SNOW, 20.0), sigma(SNOW, 10.0));
    let _ = writeln!(
        w,
        "| σ, cement vs snow, 20 km/h | 15.4 vs 4.2 (−73 %); snow at 10 km/h 0.6 | {sc20:.1} vs {ss20:.1} m/s² ({:+.0} %); snow at 10 km/h {ss10:.1} m/s² | `tire reproduce` (on the `tire dataset` vectors) |",
        100.0 * (ss20 / sc20 - 1.0)
    );
    let _ = writeln!(
        w,
        "| W on snow vs cement, same speed | +105.8 % | {:+.1} % (mean of 10–50 km/h; {}) | `tire reproduce` (on the `tire dataset` vectors) |",
        mean(w_gain.iter().copied()),
        w_gain
            .iter()
            .map(|g| format!("{g:+.0} %"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        w,
        "| A_pp at snow entry, 35 km/h braking | falls to ≈ 30 % within one revolution | first snow pass at {:.0} % of the last cement pass (median of {} runs; range {:.0}–{:.0} %) | `tire reproduce` |",
        100.0 * median(drops.clone()),
        drops.len(),
        100.0 * drops.iter().copied().fold(f64::INFINITY, f64::min),
        100.0 * drops.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    );
    let l35 = lag_ms(35.0);
    let r35 = lag_revs(35.0);
    let _ = writeln!(
        w,
        "| μ trace at snow entry (35 km/h braking) | 0.75 → 0.23 within the first revolution | first estimate from a snow pass: μ = {:.3} (median of {} runs), available {:.0} ms = {:.2} revolutions after the contact centre reached the snow (median; max {:.0} ms = {:.2} rev) | `tire reproduce` |",
        median(first_mu(35.0)),
        l35.len(),
        median(l35.clone()),
        median(r35.clone()),
        l35.iter().copied().fold(f64::NAN, f64::max),
        r35.iter().copied().fold(f64::NAN, f64::max)
    );
    let mut order: Vec<_> = ablation.iter().collect();
    order.sort_by(|a, b| b.contribution_pct.total_cmp(&a.contribution_pct));
    let _ = writeln!(
        w,
        "| feature contributions (ablation) | W 32.7 % > sigma 24.1 % > A_pp 18.5 % > eps_peak 15.3 % > V 9.4 % | {} | `tire reproduce` |",
        order
            .iter()
            .map(|a| format!("{} {:.1} %", a.feature, a.contribution_pct))
            .collect::<Vec<_>>()
            .join(" > ")
    );
    let max_r = (0..5)
        .flat_map(|i| ((i + 1)..5).map(move |j| (i, j)))
        .map(|(i, j)| (pearson[i][j], i, j))
        .fold((0.0f64, 0, 0), |best, c| {
            if c.0.abs() > best.0.abs() { c } else { best }
        });
    let below = (0..5)
        .flat_map(|i| ((i + 1)..5).map(move |j| (i, j)))
        .filter(|&(i, j)| pearson[i][j].abs() < 0.6)
        .count();
    let _ = writeln!(
        w,
        "| pairwise Pearson correlation | all below 0.6 | {below} of 10 pairs below 0.6; largest {:+.2} ({}–{}) | `tire reproduce` |",
        max_r.0, FEATURE_NAMES[max_r.1], FEATURE_NAMES[max_r.2]
    );
    let _ = writeln!(
        w,
        "| pulse timing error | < 0.1 ms | entry: median {:.3} ms, 95th pct {:.3} ms; exit: median {:.3} ms, 95th pct {:.3} ms (chain vs simulator truth, all {} dataset passes) | `tire reproduce` (on the `tire dataset` vectors) |",
        median(entry_err.clone()),
        percentile(entry_err.clone(), 0.95),
        median(exit_err.clone()),
        percentile(exit_err.clone(), 0.95),
        rows.len()
    );
    let _ = writeln!(
        w,
        "| traditional estimators (Pacejka, brush, slip-based) | RMSE > 0.035, need large slip | slip-based and brush models not reproduced (the simulator rolls without slip); a vehicle-dynamics baseline μ̂ = deceleration / g: RMSE {:.4} on {} passes while braking, from an ideal wheel-speed signal (ours on the same passes: {:.4}); at constant speed it has no excitation and cannot identify μ at all (ours: RMSE {:.4} on {} passes) — see below | `tire reproduce` |\n",
        base.decel_rmse,
        base.braking_passes,
        base.ours_braking_rmse,
        base.ours_constant_rmse,
        base.constant_passes
    );

    transfer_section(w, &transfer, &outcome.model);
    first_revolution_section(w, &first_rev, &first_rev_seeds);

    let _ = writeln!(
        w,
        "## Baseline: μ from the deceleration (vehicle dynamics)\n"
    );
    let _ = writeln!(
        w,
        "A conventional estimator without slip: assume the tire is at its friction limit while \
         braking (ABS) and read μ̂ = −dV/dt / g, with dV/dt between consecutive passes of the \
         same run from an ideal wheel-speed sensor (the simulator's true speed). The \
         simulator brakes at exactly μ·g, which favours this baseline: its error comes only \
         from passes where the brake was applied part-way through the interval. Evaluated on \
         the {} dataset passes whose true speed fell by more than 1 % since the previous pass: \
         RMSE {:.4} (MAE {:.4}); with the tire's own revolution-mean speed V instead of the \
         ideal one, RMSE {:.4} (V lags by a revolution); our network on the same passes: \
         RMSE {:.4}. On the {} \
         constant-speed passes the deceleration is ≈ 0 and the baseline would report μ̂ ≈ 0 \
         (RMSE {:.4}): it has no information until the tire is pushed to its limit, which is the \
         paper's argument for sensing in the tire.\n",
        base.braking_passes,
        base.decel_rmse,
        base.decel_mae,
        base.tire_decel_rmse,
        base.ours_braking_rmse,
        base.constant_passes,
        base.decel_constant_rmse
    );

    let _ = writeln!(w, "## Test split, per surface and speed\n");
    let _ = writeln!(w, "{}", training::evaluation_table(&t.test));
    let _ = writeln!(
        w,
        "Within one surface the label varies only by the per-run μ draw (s.d. 0.013 cement, \
         0.011 snow), which no feature carries: an RMSE of about 0.012 is the floor, and the \
         per-surface R² would be ≤ 0 by construction, so it is not shown.\n"
    );
    if let Some(cv) = cv {
        let _ = writeln!(w, "### Cross-validation folds\n");
        let _ = writeln!(w, "| fold | n | RMSE | R² | accuracy | epochs |");
        let _ = writeln!(w, "|---:|---:|---:|---:|---:|---:|");
        for (k, (f, e)) in cv.folds.iter().zip(&cv.epochs).enumerate() {
            let _ = writeln!(
                w,
                "| {} | {} | {:.4} | {:.4} | {:.2} % | {} |",
                k + 1,
                f.count,
                f.rmse,
                f.r2,
                100.0 * f.accuracy,
                e
            );
        }
        let _ = writeln!(w, "\n{}\n", training::cv_line(cv));
        // The per-run μ draw is Gaussian; name the most extreme one so that a fold with a
        // larger RMSE can be traced to its labels rather than to the net.
        let class_mean = |s: &str| {
            mean(
                rows.iter()
                    .filter(|r| r.surface == s)
                    .map(|r| f64::from(r.mu)),
            )
        };
        let class_sd = |s: &str| if s == SNOW { 0.011 } else { 0.013 };
        if let Some(r) = rows.iter().max_by(|a, b| {
            let z = |r: &DatasetRow| {
                ((f64::from(r.mu) - class_mean(&r.surface)) / class_sd(&r.surface)).abs()
            };
            z(a).total_cmp(&z(b))
        }) {
            let n = rows.iter().filter(|x| x.run_seed == r.run_seed).count();
            let _ = writeln!(
                w,
                "The most extreme label draw in the dataset: a {} run on {} at {} km/h with μ = {:.4} ({:+.1} σ of the paper's spread from the {} mean), {} vectors. The net cannot know a run's μ draw from its signals (it answers ≈ the surface mean), so a fold holding such a run shows a larger RMSE.\n",
                r.condition,
                r.surface,
                r.nominal_kmh,
                r.mu,
                (f64::from(r.mu) - class_mean(&r.surface)) / class_sd(&r.surface),
                r.surface,
                n
            );
        }
    }

    let _ = writeln!(w, "## Feature ablation\n");
    let _ = writeln!(
        w,
        "Each feature in turn is held at 0 (normalised) through training and test and the net \
         retrained under the same 10 folds; contribution = its RMSE increase over the full \
         model's CV RMSE ({:.4}), as a share of the summed positive increases.\n",
        ablation_cv.rmse.mean
    );
    let _ = writeln!(
        w,
        "| feature removed | CV RMSE | increase | contribution | paper |"
    );
    let _ = writeln!(w, "|---|---:|---:|---:|---:|");
    let paper = [9.4, 15.3, 32.7, 18.5, 24.1];
    for (a, p) in ablation.iter().zip(paper) {
        let _ = writeln!(
            w,
            "| {} | {:.4} ± {:.4} | {:+.4} | {:.1} % | {p} % |",
            a.feature, a.rmse.mean, a.rmse.std, a.rmse_increase, a.contribution_pct
        );
    }
    let top = order.first().copied();
    // The net's inputs (relative to each row's calibration reference), per surface.
    let ratio_range = |surface: &str, k: usize, keep: &dyn Fn(&DatasetRow) -> bool| {
        let v: Vec<f64> = rows
            .iter()
            .filter(|r| r.surface == surface && keep(r))
            .map(|r| f64::from(r.net_features().to_array()[k]))
            .collect();
        (percentile(v.clone(), 0.01), percentile(v, 0.99))
    };
    let all = |_: &DatasetRow| true;
    let gap = |k: usize| {
        let (c, s) = (ratio_range(CEMENT, k, &all), ratio_range(SNOW, k, &all));
        format!("cement {:.2}–{:.2}, snow {:.2}–{:.2}", c.0, c.1, s.0, s.1)
    };
    let slow = |r: &DatasetRow| r.condition == "constant" && r.nominal_kmh == 10.0;
    let sigma_slow = (ratio_range(CEMENT, 4, &slow), ratio_range(SNOW, 4, &slow));
    let worst = top.filter(|a| a.contribution_pct > 50.0);
    let _ = writeln!(
        w,
        "\nGoal (no feature above 50 %): {}.\n",
        match worst {
            Some(a) => format!(
                "**missed**, {} carries {:.1} %",
                a.feature, a.contribution_pct
            ),
            None => "met".to_owned(),
        }
    );
    let _ = writeln!(
        w,
        "Why: the net's inputs are each feature over its installation's reference (1st–99th \
         percentile of the ratio over the dataset): eps_peak {}, W {}, A_pp {}, sigma {}. \
         eps_peak and A_pp both measure how far the liner flattens in the patch, which on \
         snow is set by one simulator parameter, the curvature the snow leaves \
         (`snow_curvature_retained`, docs/simulator.md): they approach the gap between the \
         classes together, on the same runs (Pearson of the two inputs {:+.2}). sigma is the \
         weakest separator: at 10 km/h its ratio spans {:.2}–{:.2} on cement and {:.2}–{:.2} on \
         snow, where the tread vibration is near the accelerometer's noise and quantisation \
         floor, which the power-law reference (docs/calibration.md) does not model, and each \
         run draws its own vibration level and speed exponent around the calibration drive's. \
         W, a length free of every sensor gain, is the one input independent of the retained \
         curvature: without it, the runs nearest the eps_peak/A_pp gap are scored toward the \
         middle, which is most of the increase; every other feature is covered by W plus the \
         rest. The increases are small against the RMSE floor of the per-run μ draw (about \
         0.012), and increases smaller than the ± column are fold-to-fold noise. The paper's \
         order comes from field data whose gauge, snow and noise we do not know; ours \
         measures the simulator's redundancy, not the physical importance.\n",
        gap(1),
        gap(2),
        gap(3),
        gap(4),
        pearson[1][3],
        sigma_slow.0.0,
        sigma_slow.0.1,
        sigma_slow.1.0,
        sigma_slow.1.1,
    );

    let _ = writeln!(
        w,
        "## Pearson correlation of the features (whole dataset)\n"
    );
    let _ = writeln!(w, "| | {} |", FEATURE_NAMES.join(" | "));
    let _ = writeln!(w, "|---|{}", "---:|".repeat(5));
    for i in 0..5 {
        let _ = writeln!(
            w,
            "| {} | {} |",
            FEATURE_NAMES[i],
            (0..5)
                .map(|j| format!("{:+.2}", pearson[i][j]))
                .collect::<Vec<_>>()
                .join(" | ")
        );
    }
    let _ = writeln!(
        w,
        "\nWhy ours may differ: A_pp and σ both grow with speed (centripetal level ∝ V², tread \
         vibration ∝ V^k) on either surface, so over 10–50 km/h they correlate strongly with \
         each other and with V; eps_peak and W are both set mainly by the surface, so across a \
         two-surface dataset they anti-correlate. The paper does not say over which data its \
         coefficients were computed (per surface, per speed, or pooled); pooled over our \
         balanced dataset they are not all below 0.6.\n"
    );

    let _ = writeln!(w, "## μ across the cement→snow entry, braking\n");
    let _ = writeln!(
        w,
        "`Scenario::paper_braking(v0, seed)`: the paper's site (cement, 5 m of fresh snow, \
         cement), brakes applied 3.2 m before the snow. Each run is pushed sample by sample \
         through `tire_nn::Estimator`, the same per-wheel chain the daemon runs. Lag = time the \
         estimate became available (the sample that completed its pass, SG delay included) \
         minus the time the contact centre reached the snow; revolutions at the speed of \
         that moment.\n"
    );
    let _ = writeln!(
        w,
        "| v0 | runs | first snow-pass μ (median) | lag, ms (median / max) | lag, revolutions (median / max) | first VALID snow estimate: runs, lag ms (median) | μ on snow passes |"
    );
    let _ = writeln!(w, "|---:|---:|---:|---:|---:|---:|---:|");
    for v0 in [35.0, 40.0, 45.0, 50.0] {
        let l = lag_ms(v0);
        let r = lag_revs(v0);
        let on_snow: Vec<f64> = entries
            .iter()
            .filter(|e| e.v0_kmh == v0)
            .flat_map(|e| e.trace.points.iter())
            .filter(|p| p.truth.is_some_and(|t| t.surface == SurfaceKind::FreshSnow))
            .map(|p| f64::from(p.estimate.mu))
            .collect();
        let vl = valid_lag_ms(v0);
        let _ = writeln!(
            w,
            "| {v0} km/h | {} | {:.3} | {:.0} / {:.0} | {:.2} / {:.2} | {}, {:.0} | {:.3} (n = {}) |",
            l.len(),
            median(first_mu(v0)),
            median(l.clone()),
            l.iter().copied().fold(f64::NAN, f64::max),
            median(r.clone()),
            r.iter().copied().fold(f64::NAN, f64::max),
            vl.len(),
            median(vl.clone()),
            mean(on_snow.iter().copied()),
            on_snow.len()
        );
    }
    let truth_snow: usize = entries
        .iter()
        .map(|e| {
            e.trace
                .truth_passes
                .iter()
                .filter(|t| t.surface == SurfaceKind::FreshSnow)
                .count()
        })
        .sum();
    let valid_snow = entries
        .iter()
        .flat_map(|e| e.trace.points.iter())
        .filter(|p| {
            p.truth.is_some_and(|t| t.surface == SurfaceKind::FreshSnow)
                && p.estimate.flags.is_valid()
        })
        .count();
    let _ = writeln!(
        w,
        "\nAll runs together: the simulator rolled {truth_snow} passes on snow; the chain turned {} of them into estimates ({valid_snow} VALID), mean μ̂ = {:.3} (reference 0.23).\n",
        snow_mu.len(),
        mean(snow_mu.iter().copied())
    );
    if let Some(e) = example {
        let _ = writeln!(w, "### One run: 35 km/h, seed {}\n", e.seed);
        if let Some(r) = e.response {
            let _ = writeln!(
                w,
                "Contact centre on snow at t = {:.4} s; revolution period there {:.0} ms.\n",
                r.entry_s,
                1e3 * r.period_s
            );
        }
        let _ = writeln!(
            w,
            "| available at t, s | pass entry, s | true surface | true μ | μ̂ | confidence | A_pp, m/s² | W, mm | σ, m/s² | flags |"
        );
        let _ = writeln!(w, "|---:|---:|---|---:|---:|---:|---:|---:|---:|---|");
        for p in &e.trace.points {
            let f = p.estimate.features;
            let _ = writeln!(
                w,
                "| {:.4} | {:.4} | {} | {} | {:.3} | {:.2} | {:.0} | {:.0} | {:.1} | {} |",
                p.estimate.time_s,
                p.estimate.patch.entry_s,
                p.truth.map_or("?".into(), |t| t.surface.to_string()),
                p.truth.map_or("?".into(), |t| format!("{:.3}", t.mu)),
                p.estimate.mu,
                p.estimate.confidence,
                f.accel_pp_mps2,
                1e3 * f.contact_length_m,
                f.sigma_mps2,
                flags_text(p.estimate.flags)
            );
        }
        let _ = writeln!(w);
    }
    let _ = writeln!(
        w,
        "Where ours differs from the paper's one-revolution claim, the reason is mechanical: an \
         estimate needs a complete pass through the patch on the new surface, plus one patch \
         length of window after it and the smoothing delay. Depending on where the sensor is \
         on the wheel when the patch meets the snow, that pass starts 0 to 1 revolution after \
         the entry, so the lag lies between about one patch duration and a little over one \
         revolution."
    );
    Ok(s)
}
