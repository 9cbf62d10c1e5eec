//! Training data: feature vectors extracted by the real chain from simulated signals.
//!
//! Features are never drawn directly. Every vector is one contact-patch pass of a
//! [`tire_sim::Simulator`] run pushed sample by sample through [`tire_dsp::FeatureChain`] — the
//! same chain [`tire_nn::Estimator`] wraps — and labelled with the simulator's ground truth
//! for that pass (surface, μ). μ is drawn per run from the paper's reference values
//! (cement 0.75 ± 0.013, fresh snow 0.23 ± 0.011), and every run draws its own nuisance
//! parameters (contact length, pulse shape, vibration spectrum, noise, load, pressure, gain).
//!
//! The default recipe (1200 vectors) is balanced over the paper's nine driving conditions
//! (constant 10/20/30/40/50 km/h, each run within ±7 %, braking from 35/40/45/50 km/h) × two
//! surfaces. Each run rolls on one surface only, so every label is unambiguous; the
//! cement→snow transition is kept for the μ trace in `tire reproduce`, which the net never
//! sees in training.

use tire_dsp::{ChainConfig, FeatureChain, FeatureVector, Pass, Sample};
use tire_nn::calibration::REFERENCED;
use tire_nn::train::LabelledVector;
use tire_nn::{Calibration, CalibrationPrior};
use tire_sim::{
    BrakeStart, Installation, InstallationSpread, PassTruth, Road, Scenario, SimSample, Simulator,
    SpeedProfile, SurfaceKind, kmh_to_mps,
};

use crate::CliError;

mod file;

pub use file::{
    CSV_HEADER, CSV_REFERENCE_COLUMNS, default_path, describe, read_csv, read_feature_csv,
    write_csv,
};
pub(crate) use file::{csv_error, read_text};

/// A driving condition of the paper (§2.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Condition {
    /// Constant speed, km/h.
    Constant {
        /// Speed, km/h.
        speed_kmh: f64,
    },
    /// Braking from this speed, km/h.
    Braking {
        /// Initial speed, km/h.
        initial_kmh: f64,
    },
}

impl Condition {
    /// The paper's nine conditions.
    pub const PAPER: [Condition; 9] = [
        Condition::Constant { speed_kmh: 10.0 },
        Condition::Constant { speed_kmh: 20.0 },
        Condition::Constant { speed_kmh: 30.0 },
        Condition::Constant { speed_kmh: 40.0 },
        Condition::Constant { speed_kmh: 50.0 },
        Condition::Braking { initial_kmh: 35.0 },
        Condition::Braking { initial_kmh: 40.0 },
        Condition::Braking { initial_kmh: 45.0 },
        Condition::Braking { initial_kmh: 50.0 },
    ];

    /// `"constant"` or `"braking"`.
    pub fn kind(&self) -> &'static str {
        match self {
            Condition::Constant { .. } => "constant",
            Condition::Braking { .. } => "braking",
        }
    }

    /// Nominal (initial) speed, km/h.
    pub fn nominal_kmh(&self) -> f64 {
        match *self {
            Condition::Constant { speed_kmh } => speed_kmh,
            Condition::Braking { initial_kmh } => initial_kmh,
        }
    }
}

/// How a dataset is generated.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetConfig {
    /// Number of feature vectors (paper: 1200).
    pub size: usize,
    /// Seed of every run (each run derives its own from it).
    pub seed: u64,
    /// Surfaces, each with an equal share.
    pub surfaces: Vec<SurfaceKind>,
    /// Driving conditions, each with an equal share.
    pub conditions: Vec<Condition>,
    /// At most this many vectors from one run, so that the set spans many nuisance draws.
    pub passes_per_run: usize,
    /// Passes slower than this, by truth or by the chain's measured V, are not used, km/h.
    /// 9.5: the paper's valid range is 10–50 km/h (less 5 % so that the 10 km/h runs, whose
    /// measured V scatters by a few ‰ around 10, stay in), and the last revolutions of a
    /// hard stop (below ≈ 9 km/h at 0.75 g) are where the chain's edge timing breaks down.
    pub min_speed_kmh: f64,
    /// The signal chain (same defaults as the daemon). With installations, its circumference
    /// is replaced by each installation's (the user configures the tire they drive).
    pub chain: ChainConfig,
    /// Randomised installations, each with its own calibration drive; `None` simulates the
    /// nominal tire only and writes no reference columns.
    pub installations: Option<InstallationPlan>,
}

/// How many installations a dataset draws and from which ranges.
#[derive(Debug, Clone, PartialEq)]
pub struct InstallationPlan {
    /// Number of installations; every run belongs to one of them.
    pub count: usize,
    /// Ranges they are drawn from.
    pub spread: InstallationSpread,
}

/// Installations a dataset draws by default. With 1200 vectors from about 200 runs, most runs
/// get an installation of their own: the net then sees the installation spread itself, not
/// the quirks of a few dozen draws, each repeated over several runs. The feature ablation
/// measures the difference (docs/reproduction.md): with 60, a handful of installations whose
/// snow looks cement-like in eps_peak and A_pp at once made W carry more than half of it.
pub const DEFAULT_INSTALLATIONS: usize = 200;

impl Default for InstallationPlan {
    fn default() -> Self {
        Self {
            count: DEFAULT_INSTALLATIONS,
            spread: InstallationSpread::default(),
        }
    }
}

/// Seconds driven at each of the two speeds of a simulated calibration drive (20 s in all:
/// the shortest drive docs/calibration.md promises to work).
pub const CALIBRATION_SECONDS_PER_SPEED: f64 = 10.0;

/// The calibration drive of an installation: constant speed on cement at each of `speeds_kmh`
/// for `seconds_each`, through the chain, fitted by [`Calibration::fit`] — the same code a
/// user's `tire calibrate` runs. Both speeds share `seed`, so they are one drive of one
/// installation (same nuisance draw).
pub fn calibration_drive(
    installation: &Installation,
    surface: SurfaceKind,
    speeds_kmh: &[f64],
    seconds_each: f64,
    seed: u64,
    chain: &ChainConfig,
    prior: &CalibrationPrior,
) -> Result<Calibration, CliError> {
    let mut chain = *chain;
    chain.circumference_m = installation.rolling_circumference_m as f32;
    let mut passes = Vec::new();
    for &kmh in speeds_kmh {
        let mut scenario =
            Scenario::constant(kmh_to_mps(kmh), Road::uniform(surface), seconds_each, seed);
        installation.apply(&mut scenario);
        passes.extend(trusted_passes(&scenario, &chain, "calibration drive")?);
    }
    Calibration::fit(&passes, chain.circumference_m, prior).map_err(|source| {
        CliError::Calibration {
            what: format!("simulated drive on {surface} at {speeds_kmh:?} km/h, seed {seed}"),
            source,
        }
    })
}

/// Feature vectors of the passes the chain trusts in one simulated run.
pub fn trusted_passes(
    scenario: &Scenario,
    chain: &ChainConfig,
    what: &str,
) -> Result<Vec<FeatureVector>, CliError> {
    let mut sim = Simulator::new(scenario).map_err(|source| CliError::Simulator {
        what: what.to_owned(),
        source,
    })?;
    let mut fc = FeatureChain::new(chain).map_err(CliError::Chain)?;
    Ok(sim
        .by_ref()
        .filter_map(|s| fc.push(chain_sample(&s)))
        .filter(|p| p.flags.trusted())
        .map(|p| p.features)
        .collect())
}

/// The two speeds of installation `k`'s calibration drive: one slow (10–25 km/h), one fast
/// (30–50 km/h), drawn from its seed.
pub fn calibration_speeds_kmh(seed: u64) -> [f64; 2] {
    let u = |k: u64| (mix(seed, k) >> 11) as f64 / (1u64 << 53) as f64;
    [10.0 + 15.0 * u(1), 30.0 + 20.0 * u(2)]
}

/// The nominal paper tire's calibration drive (20 and 40 km/h, seed 0): the default
/// calibration shipped in the model file.
pub fn nominal_calibration(chain: &ChainConfig) -> Result<Calibration, CliError> {
    calibration_drive(
        &Installation::default(),
        SurfaceKind::Cement,
        &[20.0, 40.0],
        CALIBRATION_SECONDS_PER_SPEED,
        0,
        chain,
        &CalibrationPrior::default(),
    )
}

/// One drawn installation of a dataset, with its calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimInstallation {
    /// Its parameters.
    pub installation: Installation,
    /// Its calibration drive, fitted.
    pub calibration: Calibration,
}

/// Draws the dataset's installations and runs each one's calibration drive (on `threads`).
pub fn installations(
    config: &DatasetConfig,
    plan: &InstallationPlan,
    threads: usize,
) -> Result<Vec<SimInstallation>, CliError> {
    parallel_map(plan.count, threads, |k| {
        let seed = mix(config.seed, 0xCA1B_0000_0000 | k as u64);
        let installation = Installation::draw(&plan.spread, seed);
        let calibration = calibration_drive(
            &installation,
            SurfaceKind::Cement,
            &calibration_speeds_kmh(seed),
            CALIBRATION_SECONDS_PER_SPEED,
            seed,
            &config.chain,
            &CalibrationPrior::default(),
        )?;
        Ok(SimInstallation {
            installation,
            calibration,
        })
    })
}

/// `f(0..n)` on up to `threads` threads, results in index order (the first error wins).
pub fn parallel_map<T: Send>(
    n: usize,
    threads: usize,
    f: impl Fn(usize) -> Result<T, CliError> + Sync,
) -> Result<Vec<T>, CliError> {
    tire_nn::train::parallel(n, threads, f)
        .into_iter()
        .collect()
}

impl Default for DatasetConfig {
    fn default() -> Self {
        Self {
            size: 1200,
            seed: 1,
            surfaces: vec![SurfaceKind::Cement, SurfaceKind::FreshSnow],
            conditions: Condition::PAPER.to_vec(),
            passes_per_run: 8,
            min_speed_kmh: 9.5,
            chain: ChainConfig::default(),
            installations: Some(InstallationPlan::default()),
        }
    }
}

/// One row of the dataset: features from the chain plus the simulator's truth.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetRow {
    /// Run number within the dataset.
    pub run: u32,
    /// Seed of that run's simulation.
    pub run_seed: u64,
    /// `"constant"` or `"braking"`.
    pub condition: String,
    /// Nominal (initial) speed of the run, km/h.
    pub nominal_kmh: f64,
    /// Surface name ([`SurfaceKind::name`]).
    pub surface: String,
    /// Entry time of the pass, s since the start of the run (chain's estimate).
    pub entry_s: f64,
    /// Exit time of the pass, s (chain's estimate).
    pub exit_s: f64,
    /// The five features, as the chain extracted them.
    pub features: FeatureVector,
    /// Truth: μ of the surface for this run (the label).
    pub mu: f32,
    /// Truth: vehicle speed at mid-pass, m/s.
    pub true_speed_mps: f32,
    /// Truth: contact length, m.
    pub true_contact_length_m: f32,
    /// Truth: entry time, s.
    pub true_entry_s: f64,
    /// Truth: exit time, s.
    pub true_exit_s: f64,
    /// Wheel position (`FL`, `FR`, …) of a recorded pass; empty for simulated rows (one
    /// simulated tire, no position on a car).
    pub wheel: String,
    /// What the row belongs to for grouped splits (`tire train --group-by group`): the
    /// recording's file stem; for simulated rows the installation (`sim-installation-7`: one
    /// randomised tire, gauge and accelerometer with its own calibration drive), or the run
    /// (`run7`) when the rows come from no installation. Cross-validation by group never
    /// validates on a group it trained on.
    pub group: String,
    /// The installation's calibration reference of `eps_peak`, `W`, `A_pp`, `sigma` at this
    /// pass's V (columns `ref_eps_peak_ue`, `ref_W_m`, `ref_A_pp_mps2`, `ref_sigma_mps2`).
    pub reference: Option<[f32; REFERENCED]>,
}

impl DatasetRow {
    /// The features the net is trained on: relative to the row's reference when it has one
    /// (V unchanged, the others divided by their reference level), else absolute.
    pub fn net_features(&self) -> FeatureVector {
        match &self.reference {
            Some(r) => tire_nn::calibration::relative_to(&self.features, r),
            None => self.features,
        }
    }

    /// The trainer's view of the row.
    pub fn labelled(&self) -> LabelledVector {
        LabelledVector {
            features: self.net_features(),
            mu: self.mu,
            surface: self.surface.clone(),
        }
    }
}

/// Converts a simulator sample into the chain's input (radial channel, strain, clip flag).
#[inline]
pub fn chain_sample(s: &SimSample) -> Sample {
    Sample {
        radial_mps2: s.accel_mps2[2],
        strain_ue: s.strain_ue,
        saturated: s.saturated,
        ..Default::default()
    }
}

/// The chain's pass matched to the simulator's truth by entry time, if one lies within half
/// a contact duration of it.
pub fn match_truth<'a>(pass: &Pass, truths: &'a [PassTruth]) -> Option<&'a PassTruth> {
    let tol = 0.5 * pass.patch.duration_s().abs().max(1e-3);
    truths
        .iter()
        .filter(|t| (t.entry_s - pass.patch.entry_s).abs() <= tol)
        .min_by(|a, b| {
            (a.entry_s - pass.patch.entry_s)
                .abs()
                .total_cmp(&(b.entry_s - pass.patch.entry_s).abs())
        })
}

/// How far a constant-speed run's speed lies from its condition's nominal speed, relative:
/// the run holds `nominal × (1 ± HELD_SPEED_SPREAD)`, drawn per run.
///
/// A driver holding "50 km/h" holds 47–53, and the chain's V on the first pass after a
/// surface change jumps by up to ≈ 5 % (the new surface moves the entry edge, which shortens
/// that one period). Trained on the nominal speeds alone, the model's V domain would end at
/// about 50.3 km/h and the first snow pass at a steady 50 km/h would be withheld as out of
/// domain, a revolution before the next one.
pub const HELD_SPEED_SPREAD: f64 = 0.07;

/// The lowest speed a constant-speed run holds, km/h: the paper's range starts at 10 km/h,
/// and so does the edge detector's specification (docs/method.md §4). Below it the detector
/// can lose the exit edge on soft snow without a flag (seen at 9.7 km/h: W shrinking from
/// 0.20 to 0.02 m over five unflagged passes), so a model trained there would extend its
/// V domain into speeds where its features cannot be trusted.
pub const HELD_SPEED_MIN_KMH: f64 = 10.0;

/// The speed a constant-speed run with `seed` holds, km/h: `nominal × (1 ± HELD_SPEED_SPREAD)`,
/// never below [`HELD_SPEED_MIN_KMH`].
pub fn held_speed_kmh(nominal_kmh: f64, seed: u64) -> f64 {
    let u = (mix(seed, 0x5BEE_D000) >> 11) as f64 / (1u64 << 53) as f64;
    (nominal_kmh * (1.0 + HELD_SPEED_SPREAD * (2.0 * u - 1.0))).max(HELD_SPEED_MIN_KMH)
}

/// The scenario of one dataset run: `condition` on a road of one `surface` (a constant
/// speed held as [`held_speed_kmh`] draws it).
pub fn run_scenario(
    condition: Condition,
    surface: SurfaceKind,
    passes: usize,
    seed: u64,
) -> Scenario {
    let road = Road::uniform(surface);
    match condition {
        Condition::Constant { speed_kmh } => {
            let v = kmh_to_mps(held_speed_kmh(speed_kmh, seed));
            // Two revolutions for the chain to lock on (first pass has no period), then
            // `passes` revolutions, plus one for the last pass window to complete.
            let revs = passes as f64 + 3.0;
            Scenario::constant(v, road, revs * 1.99 / v, seed)
        }
        Condition::Braking { initial_kmh } => {
            let v = kmh_to_mps(initial_kmh);
            let mut s = Scenario::constant(0.0, road, 30.0, seed);
            // Brakes on after two revolutions, so the chain knows the period when
            // deceleration starts; the run ends at standstill.
            s.speed = SpeedProfile::Braking {
                initial_mps: v,
                start: BrakeStart::AtTime {
                    time_s: 2.0 * 1.99 / v,
                },
                ramp_s: 0.0,
            };
            s
        }
    }
}

/// Simulates one run and returns its trusted, truth-matched passes (at most `max_rows`).
#[allow(clippy::too_many_arguments)]
fn run_rows(
    config: &DatasetConfig,
    installs: &[SimInstallation],
    run: u32,
    condition: Condition,
    surface: SurfaceKind,
    seed: u64,
    max_rows: usize,
) -> Result<Vec<DatasetRow>, CliError> {
    let mut scenario = run_scenario(condition, surface, config.passes_per_run, seed);
    let mut chain_config = config.chain;
    // Which installation this run drives, from its seed.
    let install = (!installs.is_empty()).then(|| {
        let k = (mix(seed, 7) % installs.len() as u64) as usize;
        (k, &installs[k])
    });
    if let Some((_, i)) = install {
        i.installation.apply(&mut scenario);
        chain_config.circumference_m = i.installation.rolling_circumference_m as f32;
    }
    let mut sim = Simulator::new(&scenario).map_err(|source| CliError::Simulator {
        what: format!("dataset run {run}"),
        source,
    })?;
    let mut chain = FeatureChain::new(&chain_config).map_err(CliError::Chain)?;
    let mut passes = Vec::new();
    for s in sim.by_ref() {
        if let Some(p) = chain.push(chain_sample(&s)) {
            passes.push(p);
        }
    }
    let truths = sim.take_passes();
    let mut rows = Vec::new();
    for p in passes {
        if rows.len() >= max_rows {
            break;
        }
        if !p.flags.trusted() {
            continue;
        }
        let Some(t) = match_truth(&p, &truths) else {
            continue;
        };
        // Below the paper's speed range by truth or by the chain's own measurement: a
        // revolution that slow is mostly the last one before standstill, where the measured
        // V (and with it W) is an extrapolation.
        let too_slow = |v_mps: f32| f64::from(v_mps) * 3.6 < config.min_speed_kmh;
        if too_slow(t.speed_mps) || too_slow(p.features.speed_mps) || t.surface != surface {
            continue;
        }
        rows.push(DatasetRow {
            run,
            run_seed: seed,
            condition: condition.kind().to_owned(),
            nominal_kmh: condition.nominal_kmh(),
            surface: surface.name().to_owned(),
            entry_s: p.patch.entry_s,
            exit_s: p.patch.exit_s,
            features: p.features,
            mu: t.mu,
            true_speed_mps: t.speed_mps,
            true_contact_length_m: t.contact_length_m,
            true_entry_s: t.entry_s,
            true_exit_s: t.exit_s,
            wheel: String::new(),
            group: install.map_or_else(String::new, |(k, _)| format!("sim-installation-{k}")),
            reference: install.map(|(_, i)| i.calibration.reference(p.features.speed_mps)),
        });
    }
    Ok(rows)
}

/// SplitMix64 step: derives independent run seeds from the dataset seed.
pub fn mix(seed: u64, k: u64) -> u64 {
    let mut z = seed
        .wrapping_add(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(k.wrapping_mul(0xBF58_476D_1CE4_E5B9));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Generates the dataset: for every (condition, surface) cell, runs with fresh seeds until
/// its share of `size` vectors is collected. Cells are simulated on up to `threads` threads;
/// the result does not depend on the thread count.
pub fn generate(config: &DatasetConfig, threads: usize) -> Result<Vec<DatasetRow>, CliError> {
    if config.size == 0 || config.surfaces.is_empty() || config.conditions.is_empty() {
        return Err(CliError::Usage(
            "a dataset needs size > 0, at least one surface and one condition".into(),
        ));
    }
    let installs = match &config.installations {
        Some(plan) => installations(config, plan, threads)?,
        None => Vec::new(),
    };
    let cells: Vec<(usize, Condition, SurfaceKind)> = config
        .conditions
        .iter()
        .flat_map(|c| config.surfaces.iter().map(move |s| (*c, *s)))
        .enumerate()
        .map(|(i, (c, s))| (i, c, s))
        .collect();
    let per_cell = config.size / cells.len();
    let extra = config.size % cells.len();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, cells.len()) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(&(cell, condition, surface)) = cells.get(i) else {
                        break;
                    };
                    let quota = per_cell + usize::from(cell < extra);
                    let r = cell_rows(config, &installs, cell, condition, surface, quota);
                    if let Ok(mut guard) = results.lock() {
                        guard.push((cell, r));
                    }
                }
            });
        }
    });
    let mut results = results.into_inner().unwrap_or_default();
    results.sort_by_key(|(cell, _)| *cell);
    let mut rows = Vec::with_capacity(config.size);
    for (_, r) in results {
        rows.extend(r?);
    }
    // Number runs globally in cell order, so the CSV reads naturally.
    let mut last = None;
    let mut run = 0u32;
    for row in &mut rows {
        if last != Some(row.run_seed) {
            last = Some(row.run_seed);
            run += 1;
        }
        row.run = run - 1;
        if row.group.is_empty() {
            row.group = format!("run{}", row.run);
        }
    }
    Ok(rows)
}

fn cell_rows(
    config: &DatasetConfig,
    installs: &[SimInstallation],
    cell: usize,
    condition: Condition,
    surface: SurfaceKind,
    quota: usize,
) -> Result<Vec<DatasetRow>, CliError> {
    let mut rows = Vec::with_capacity(quota);
    // A braking run on cement yields only a few passes above 10 km/h; allow plenty of runs.
    let max_runs = 20 * quota.max(1);
    for k in 0..max_runs {
        if rows.len() >= quota {
            break;
        }
        let seed = mix(config.seed, ((cell as u64) << 32) | k as u64);
        let take = (quota - rows.len()).min(config.passes_per_run);
        rows.extend(run_rows(
            config, installs, k as u32, condition, surface, seed, take,
        )?);
    }
    if rows.len() < quota {
        return Err(CliError::Dataset(format!(
            "{} {} km/h on {}: only {} of {} vectors after {} runs",
            condition.kind(),
            condition.nominal_kmh(),
            surface,
            rows.len(),
            quota,
            max_runs
        )));
    }
    Ok(rows)
}
