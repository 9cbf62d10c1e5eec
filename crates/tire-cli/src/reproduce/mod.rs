//! `tire reproduce`: regenerates `docs/reproduction.md` — the rows of docs/method.md section 4, the paper's
//! value beside ours and the command that produced ours — from nothing but seeds.
//!
//! Everything is recomputed: the dataset is simulated, features are extracted by the chain,
//! the network is retrained with the default recipe (and compared bit for bit with the
//! committed model), cross-validation and ablation are rerun, and the cement→snow entry is
//! driven through [`tire_nn::Estimator`]. No number in the output is typed in by hand.
//!
//! [`compute`] runs all of it into a [`Reproduction`]; [`render`] writes that as Markdown.

use std::path::PathBuf;

use tire_nn::train::TrainConfig;

use crate::CliError;
use crate::dataset::DatasetConfig;

mod baseline;
mod compute;
mod entry;
mod first_revolution;
mod held_out;
mod render;
mod stats;

pub use compute::{Reproduction, compute};
pub use render::render;

const CEMENT: &str = "cement";
const SNOW: &str = "fresh_snow";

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

/// Runs the whole reproduction and returns the Markdown of docs/reproduction.md.
pub fn run(config: &ReproduceConfig) -> Result<String, CliError> {
    compute(config).map(|r| render(&r))
}
