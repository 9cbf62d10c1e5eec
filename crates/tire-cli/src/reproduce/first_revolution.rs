//! The first revolution on snow: over many runs of each of the paper's conditions, how soon
//! after the contact centre reaches the snow the first VALID low-μ estimate comes.

use std::fmt::Write as _;

use tire_dsp::ChainConfig;
use tire_nn::{EstimateFlags, Network};
use tire_sim::{Scenario, SurfaceKind};

use super::entry::snow_entry;
use super::render::{flags_text, verdict};
use super::stats::{max, median};
use crate::CliError;
use crate::dataset;

/// Seeds of the runs per condition.
const SEEDS: std::ops::RangeInclusive<u64> = 101..=140;

/// The study over all conditions.
pub(super) struct FirstRevolutionStudy {
    seeds: Vec<u64>,
    rows: Vec<FirstRevolution>,
}

impl FirstRevolutionStudy {
    /// Runs every condition over the study's seeds.
    pub(super) fn compute(
        network: &Network,
        chain: &ChainConfig,
        threads: usize,
    ) -> Result<Self, CliError> {
        let seeds: Vec<u64> = SEEDS.collect();
        let rows = conditions(network, chain, &seeds, threads)?;
        Ok(Self { seeds, rows })
    }
}

/// The first-revolution study of one driving condition.
pub(super) struct FirstRevolution {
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
fn conditions(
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
        let (trace, response) = snow_entry(&scenario, network, chain)?;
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

/// The section "The first revolution on snow".
pub(super) fn section(w: &mut String, study: &FirstRevolutionStudy) {
    let (rows, seeds) = (&study.rows, &study.seeds);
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
            max(&r.lags_revs),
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
        verdict(share >= 0.95 && wrong == 0),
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
