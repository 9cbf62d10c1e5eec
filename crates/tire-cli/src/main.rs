//! The `tire` tool: build datasets from the simulator, train and evaluate the 5-7-1 network,
//! predict μ from feature vectors, and regenerate the paper's table (docs/reproduction.md).
//!
//! Every command works from the repository root with its defaults. Each subcommand is one
//! variant of [`Command`] with its own `Args` struct and `run` function; a new subcommand is
//! a module, a variant and a match arm.

use std::error::Error;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::{Args, Parser, Subcommand};

mod sim_cmd;
use tire_cli::calibrate;
use tire_cli::dataset::{self, DatasetConfig};
use tire_cli::field;
use tire_cli::reproduce::{self, ReproduceConfig};
use tire_cli::training::{self, DatasetOrigin};
use tire_dsp::FeatureVector;
use tire_nn::CalibrationRecord;
use tire_nn::train::{self as trainer, TrainConfig};

/// Road-friction estimation from an in-tire accelerometer and strain gauge (simulated data).
#[derive(Debug, Parser)]
#[command(name = "tire", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Sensor emulator: simulated frames for 1–4 wheels to MCAP (--out), a new pty (--pty) or a tty.
    Sim(sim_cmd::SimArgs),
    /// Extract features with the signal chain from simulated runs, or from your own recordings
    /// (--recording, --labels), and write a labelled CSV.
    Dataset(DatasetArgs),
    /// Train the 5-7-1 network (Adam, 10-fold CV) and write the model file.
    Train(TrainArgs),
    /// Evaluate a model file on a dataset (by default a freshly simulated, independent one).
    Eval(EvalArgs),
    /// Predict μ, confidence and the out-of-domain flag for feature vectors.
    Predict(PredictArgs),
    /// Regenerate docs/reproduction.md: the paper's results beside ours, with commands.
    Reproduce(ReproduceArgs),
    /// Fit a wheel's calibration from a recording driven on the reference surface.
    Calibrate(CalibrateArgs),
}

#[derive(Debug, Args)]
struct CalibrateArgs {
    /// Recording (MCAP, e.g. from `tire-daemon --record` or `tire sim --out`) driven on the
    /// reference surface: about 20 s at two speeds or 40 s at one, 10–50 km/h.
    #[arg(long, value_name = "REF.mcap")]
    recording: PathBuf,
    /// Wheel (FL, FR, RL, RR, W4…); may be omitted when the recording holds one wheel.
    #[arg(long)]
    wheel: Option<String>,
    /// The surface driven; only a rigid, high-μ surface can be a reference.
    #[arg(long, default_value = "cement")]
    surface: String,
    /// Rolling circumference of the tire, m (the chain's V and W depend on it).
    #[arg(long, default_value_t = tire_dsp::ChainConfig::default().circumference_m)]
    circumference_m: f32,
    /// Model whose prior the fit uses (speed exponents, the reference envelope; default: the
    /// built-in model).
    #[arg(long, short)]
    model: Option<PathBuf>,
    /// Calibration file to write.
    #[arg(long, short)]
    out: PathBuf,
}

/// How to simulate a dataset.
#[derive(Debug, Args)]
struct GenArgs {
    /// Number of feature vectors.
    #[arg(long, default_value_t = 1200)]
    size: usize,
    /// Seed of the simulated runs.
    #[arg(long, default_value_t = 1)]
    data_seed: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

impl GenArgs {
    fn config(&self) -> DatasetConfig {
        DatasetConfig {
            size: self.size,
            seed: self.data_seed,
            ..DatasetConfig::default()
        }
    }
}

fn threads(t: Option<usize>) -> usize {
    t.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1)
}

#[derive(Debug, Args)]
struct DatasetArgs {
    #[command(flatten)]
    gen_args: GenArgs,
    /// Output CSV.
    #[arg(long, short, default_value = "data/dataset.csv")]
    out: PathBuf,
    /// An MCAP recording (`tire-daemon --record`, `tire sim --out`) to take passes from
    /// instead of simulating (repeatable; the file stem becomes the row's `group`).
    #[arg(long, value_name = "RUN.mcap", requires = "labels")]
    recording: Vec<PathBuf>,
    /// Label file: CSV with columns wheel,start_s,end_s,surface,mu (sensor time, s) and
    /// optionally recording (repeatable: one per --recording, in order, or files whose
    /// `recording` column names the recording). See docs/field-data.md.
    #[arg(long, value_name = "RUN.labels.csv", requires = "recording")]
    labels: Vec<PathBuf>,
    /// Calibration file (`tire calibrate`) of a recorded wheel (repeatable, one per wheel; a
    /// file whose `wheel` is empty serves every wheel): rows then carry its reference, and
    /// `tire train` on them builds a reference-relative model. See docs/field-data.md.
    #[arg(long, value_name = "cal.json", requires = "recording")]
    calibration: Vec<PathBuf>,
}

/// How `tire train` splits the dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum GroupBy {
    /// Row by row (the paper's recipe).
    None,
    /// By the CSV's `group` column: the test split and every cross-validation fold hold whole
    /// groups (recordings, or simulated runs).
    #[value(alias = "recording")]
    Group,
}

#[derive(Debug, Args)]
struct TrainArgs {
    /// Dataset CSV to train on; by default one is simulated (see --size, --data-seed).
    #[arg(long)]
    dataset: Option<PathBuf>,
    #[command(flatten)]
    gen_args: GenArgs,
    /// Model file to write.
    #[arg(long, short, default_value = "models/default.json")]
    out: PathBuf,
    /// Seed of initialisation, shuffling and the split.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Epoch limit.
    #[arg(long, default_value_t = 500)]
    epochs: usize,
    /// Mini-batch size.
    #[arg(long, default_value_t = TrainConfig::default().batch_size)]
    batch_size: usize,
    /// Cross-validation folds (0 to skip).
    #[arg(long, default_value_t = 10)]
    folds: usize,
    /// Split by the dataset's `group` column (`group`, alias `recording`) so that no model is
    /// validated or tested on a drive it trained on; `none` splits row by row.
    #[arg(long, value_enum, default_value_t = GroupBy::None)]
    group_by: GroupBy,
    /// Hide the progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Debug, Args)]
struct EvalArgs {
    /// Model file (default: the built-in model, the committed models/default.json).
    #[arg(long, short)]
    model: Option<PathBuf>,
    /// Dataset CSV; by default an independent one is simulated with --data-seed 2.
    #[arg(long)]
    dataset: Option<PathBuf>,
    /// Number of vectors to simulate when no dataset is given.
    #[arg(long, default_value_t = 1200)]
    size: usize,
    /// Seed of the simulated evaluation set (the model is trained on seed 1).
    #[arg(long, default_value_t = 2)]
    data_seed: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Calibration file of the installation the dataset came from; by default the rows' own
    /// reference columns are used, else the model's default calibration.
    #[arg(long)]
    calibration: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct PredictArgs {
    /// Model file (default: the built-in model, the committed models/default.json).
    #[arg(long, short)]
    model: Option<PathBuf>,
    /// Calibration file of the installation (default: the model's default calibration).
    #[arg(long)]
    calibration: Option<PathBuf>,
    /// One feature vector "V_mps,eps_peak_ue,W_m,A_pp_mps2,sigma_mps2" (repeatable).
    #[arg(long, short, value_name = "V,EPS,W,APP,SIGMA")]
    features: Vec<String>,
    /// A CSV with columns V_mps, eps_peak_ue, W_m, A_pp_mps2, sigma_mps2 (e.g. a dataset).
    #[arg(long, short)]
    input: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct ReproduceArgs {
    /// Markdown file to write.
    #[arg(long, short, default_value = "docs/reproduction.md")]
    out: PathBuf,
    /// The committed model, compared bit for bit with the retrained one.
    #[arg(long, default_value = "models/default.json")]
    model: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

fn run_dataset(a: DatasetArgs) -> Result<(), Box<dyn Error>> {
    if !a.recording.is_empty() {
        return run_dataset_from_recordings(a);
    }
    let t0 = Instant::now();
    let rows = dataset::generate(&a.gen_args.config(), threads(a.gen_args.threads))?;
    dataset::write_csv(&a.out, &rows)?;
    eprint!("{}", dataset::describe(&rows));
    eprintln!(
        "wrote {} in {:.1} s (simulated data)",
        a.out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

fn run_dataset_from_recordings(a: DatasetArgs) -> Result<(), Box<dyn Error>> {
    let t0 = Instant::now();
    let config = DatasetConfig::default();
    let labels = field::assign_labels(&a.recording, &a.labels)?;
    let calibrations = field::WheelCalibrations::load(&a.calibration)?;
    let mut rows = Vec::new();
    let mut total = field::PassCounts::default();
    for (k, (path, labels)) in a.recording.iter().zip(&labels).enumerate() {
        if labels.is_empty() {
            eprintln!("warning: no label names {}", path.display());
        }
        let r = field::recording_rows(
            path,
            labels,
            &config.chain,
            &calibrations,
            config.min_speed_kmh,
            k as u32,
            &field::recording_group(path),
        )?;
        eprint!("{}", field::describe_recording(path, &r));
        for l in field::labels_without_frames(labels, &r) {
            eprintln!(
                "warning: {}:{}: wheel {} has no frames in {}",
                l.origin.0.display(),
                l.origin.1,
                l.wheel,
                path.display()
            );
        }
        total += r.total();
        rows.extend(r.rows);
    }
    if rows.is_empty() {
        return Err(format!(
            "no labelled trusted pass in {} recording(s) ({} passes: {} untrusted, {} too slow, {} outside every label, {} straddling); nothing written",
            a.recording.len(),
            total.passes,
            total.untrusted,
            total.too_slow,
            total.unlabelled,
            total.straddling
        )
        .into());
    }
    dataset::write_csv(&a.out, &rows)?;
    eprint!("{}", dataset::describe(&rows));
    eprintln!(
        "passes: {} found, {} kept; dropped {} untrusted, {} too slow (< {} km/h), {} outside every label, {} straddling a label boundary",
        total.passes,
        total.kept,
        total.untrusted,
        total.too_slow,
        config.min_speed_kmh,
        total.unlabelled,
        total.straddling
    );
    eprintln!(
        "wrote {} in {:.1} s (recorded data; {})",
        a.out.display(),
        t0.elapsed().as_secs_f64(),
        if calibrations.is_empty() {
            "absolute features: no --calibration"
        } else {
            "with each wheel's calibration reference"
        }
    );
    Ok(())
}

fn run_train(a: TrainArgs) -> Result<(), Box<dyn Error>> {
    let t0 = Instant::now();
    let (rows, seed) = match &a.dataset {
        Some(path) => (dataset::read_csv(path)?, a.gen_args.data_seed),
        None => (
            dataset::generate(&a.gen_args.config(), threads(a.gen_args.threads))?,
            a.gen_args.data_seed,
        ),
    };
    eprint!("{}", dataset::describe(&rows));
    let t_data = t0.elapsed();
    let config = TrainConfig {
        max_epochs: a.epochs,
        batch_size: a.batch_size,
        folds: a.folds,
        seed: a.seed,
        threads: threads(a.gen_args.threads),
        progress: !a.quiet,
        groups: match a.group_by {
            GroupBy::None => None,
            GroupBy::Group => Some(training::group_indices(&rows)),
        },
        ..TrainConfig::default()
    };
    let outcome = training::train_model(&rows, &DatasetOrigin { seed }, &config)?;
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    outcome.model.save(&a.out)?;
    let t = &outcome.trained;
    println!(
        "epochs run: {} (kept epoch {}, early stop: {})",
        t.fit.epochs_run(),
        t.fit.kept_epoch,
        t.fit.stopped_early
    );
    println!(
        "test split ({} vectors, {}{}):",
        t.split.test.len(),
        training::data_kind(&rows),
        if a.group_by == GroupBy::Group {
            format!(
                ", {} whole groups",
                training::groups_in(&rows, &t.split.test)
            )
        } else {
            String::new()
        }
    );
    print!("{}", training::evaluation_table(&t.test));
    if let Some(cv) = &outcome.cross_validation {
        println!("{}", training::cv_line(cv));
    }
    println!(
        "wrote {} — dataset {:.1} s, training + CV {:.1} s, total {:.1} s",
        a.out.display(),
        t_data.as_secs_f64(),
        (t0.elapsed() - t_data).as_secs_f64(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

fn run_eval(a: EvalArgs) -> Result<(), Box<dyn Error>> {
    let model = tire_cli::load_model(a.model.as_deref())?;
    let rows = match &a.dataset {
        Some(path) => dataset::read_csv(path)?,
        None => dataset::generate(
            &DatasetConfig {
                size: a.size,
                seed: a.data_seed,
                ..DatasetConfig::default()
            },
            threads(a.threads),
        )?,
    };
    // One calibration for all rows when given; else each row's own reference columns (the
    // net then sees the relative features directly); else the model's default.
    let own_references = rows.iter().all(|r| r.reference.is_some()) && model.reference.is_some();
    let (network, data): (_, Vec<_>) = match &a.calibration {
        Some(path) => {
            let cal = CalibrationRecord::load(path)?;
            let net = model.network_for(Some(&cal.calibration))?;
            let data = rows
                .iter()
                .map(|r| trainer::LabelledVector {
                    features: r.features,
                    ..r.labelled()
                })
                .collect();
            (net, data)
        }
        None if own_references => (
            model.network.without_reference(),
            rows.iter().map(|r| r.labelled()).collect(),
        ),
        None => (
            model.network,
            rows.iter()
                .map(|r| trainer::LabelledVector {
                    features: r.features,
                    ..r.labelled()
                })
                .collect(),
        ),
    };
    let all: Vec<usize> = (0..data.len()).collect();
    let e = trainer::evaluate(&network, &data, &all);
    println!(
        "{} on {} vectors ({}{}):",
        tire_cli::model_name(a.model.as_deref()),
        data.len(),
        training::data_kind(&rows),
        a.dataset
            .as_ref()
            .map_or(format!(", data seed {}", a.data_seed), |p| format!(
                ", {}",
                p.display()
            ))
    );
    print!("{}", training::evaluation_table(&e));
    Ok(())
}

fn parse_features(text: &str) -> Result<FeatureVector, Box<dyn Error>> {
    let v: Vec<f32> = text
        .split(',')
        .map(|s| s.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("--features {text:?}: {e}"))?;
    let a: [f32; 5] = v.try_into().map_err(|v: Vec<f32>| {
        format!("--features {text:?}: expected 5 values, got {}", v.len())
    })?;
    Ok(FeatureVector::from_array(a))
}

fn run_predict(a: PredictArgs) -> Result<(), Box<dyn Error>> {
    let mut vectors = Vec::new();
    for f in &a.features {
        vectors.push(parse_features(f)?);
    }
    if let Some(path) = &a.input {
        vectors.extend(dataset::read_feature_csv(path)?);
    }
    if vectors.is_empty() {
        return Err("give --features V,EPS,W,APP,SIGMA or --input FILE.csv".into());
    }
    let model = tire_cli::load_model(a.model.as_deref())?;
    let network = match &a.calibration {
        Some(path) => model.network_for(Some(&CalibrationRecord::load(path)?.calibration))?,
        None => model.network,
    };
    println!(
        "V_mps,eps_peak_ue,W_m,A_pp_mps2,sigma_mps2,mu,confidence,out_of_domain,clamped_features"
    );
    for f in vectors {
        let p = network.predict(&f);
        let x = f.to_array();
        println!(
            "{},{},{},{},{},{:.6},{:.6},{},{}",
            x[0], x[1], x[2], x[3], x[4], p.mu, p.confidence, p.out_of_domain, p.clamped_features
        );
    }
    Ok(())
}

fn run_reproduce(a: ReproduceArgs) -> Result<(), Box<dyn Error>> {
    let t0 = Instant::now();
    let config = ReproduceConfig {
        committed_model: a.model,
        threads: threads(a.threads),
        ..ReproduceConfig::default()
    };
    let text = reproduce::run(&config)?;
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(&a.out, text)?;
    eprintln!(
        "wrote {} in {:.1} s",
        a.out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

fn run_calibrate(a: CalibrateArgs) -> Result<(), Box<dyn Error>> {
    let model = tire_cli::load_model(a.model.as_deref())?;
    if a.surface != "cement" {
        return Err(format!(
            "--surface {}: the reference must be a rigid, high-μ surface like the model's \
             (this model knows \"cement\")",
            a.surface
        )
        .into());
    }
    let chain = tire_dsp::ChainConfig {
        circumference_m: a.circumference_m,
        ..tire_dsp::ChainConfig::default()
    };
    let (wheel, cal) = calibrate::calibrate_recording(
        &a.recording,
        a.wheel.as_deref(),
        &chain,
        &model.calibration_prior(),
    )?;
    let mut record = CalibrationRecord::new(cal, &a.surface, a.circumference_m);
    record.wheel = wheel;
    record.source = format!(
        "tire calibrate {} from {}",
        env!("CARGO_PKG_VERSION"),
        a.recording.display()
    );
    record.created_utc = trainer::utc_timestamp();
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    record.save(&a.out)?;
    println!("{}", record.summary());
    println!("wrote {}", a.out.display());
    Ok(())
}

fn try_main() -> Result<(), Box<dyn Error>> {
    match Cli::parse().command {
        Command::Sim(a) => sim_cmd::run(a),
        Command::Dataset(a) => run_dataset(a),
        Command::Train(a) => run_train(a),
        Command::Eval(a) => run_eval(a),
        Command::Predict(a) => run_predict(a),
        Command::Reproduce(a) => run_reproduce(a),
        Command::Calibrate(a) => run_calibrate(a),
    }
}

fn main() -> ExitCode {
    match try_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            let mut shown = e.to_string();
            let mut source = e.source();
            while let Some(s) = source {
                // Our errors already quote their source; print only what is new.
                let text = s.to_string();
                if !shown.contains(&text) {
                    eprintln!("  caused by: {text}");
                    shown.push_str(&text);
                }
                source = s.source();
            }
            ExitCode::FAILURE
        }
    }
}
