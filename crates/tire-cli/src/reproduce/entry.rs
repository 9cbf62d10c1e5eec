//! The cement→snow entry while braking: the paper's site driven through
//! [`tire_nn::Estimator`] from four initial speeds, and its table.

use std::fmt::Write as _;

use tire_dsp::ChainConfig;
use tire_nn::Network;
use tire_sim::{Scenario, SurfaceKind};

use super::render::flags_text;
use super::stats::{max, mean, median};
use crate::CliError;
use crate::dataset;
use crate::trace::{self, EntryResponse, Trace};

/// Initial speeds of the braking runs, km/h.
const V0_KMH: [f64; 4] = [35.0, 40.0, 45.0, 50.0];

/// The initial speed whose runs the claims table and the example run use, km/h.
pub(super) const CLAIM_V0_KMH: f64 = 35.0;

/// One braking run over the paper's site.
pub(super) struct EntryRun {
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
    let jobs: Vec<(f64, u64)> = V0_KMH
        .iter()
        .flat_map(|v| seeds.iter().map(move |s| (*v, *s)))
        .collect();
    dataset::parallel_map(jobs.len(), threads, |i| {
        let (v0_kmh, seed) = jobs[i];
        let (trace, response) = snow_entry(&Scenario::paper_braking(v0_kmh, seed), network, chain)?;
        Ok(EntryRun {
            v0_kmh,
            seed,
            trace,
            response,
        })
    })
}

/// One run through [`tire_nn::Estimator`] and how fast its estimate followed the road onto
/// the snow (from the paper's 0.75 to 0.23).
pub(super) fn snow_entry(
    scenario: &Scenario,
    network: &Network,
    chain: &ChainConfig,
) -> Result<(Trace, Option<EntryResponse>), CliError> {
    let trace = trace::run(scenario, *network, chain)?;
    let response = trace::entry_response(
        &trace,
        SurfaceKind::FreshSnow,
        0.75,
        0.23,
        f64::from(chain.circumference_m),
    );
    Ok((trace, response))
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

/// The runs from one initial speed, reduced to the samples the table summarises.
pub(super) struct EntrySpeed {
    v0_kmh: f64,
    /// Lag of the first snow-pass estimate, ms, per run that had one.
    pub(super) lag_ms: Vec<f64>,
    /// The same lag in revolutions at the entry speed.
    pub(super) lag_revs: Vec<f64>,
    /// μ̂ of the first estimate from a snow pass, per run.
    pub(super) first_mu: Vec<f64>,
    /// Lag of the first VALID snow estimate, ms.
    valid_lag_ms: Vec<f64>,
    /// μ̂ of every estimate from a snow pass.
    on_snow_mu: Vec<f64>,
}

/// The braking entry study: per initial speed, over all runs, and one example run.
pub(super) struct EntryStudy {
    speeds: Vec<EntrySpeed>,
    /// A_pp drop at the snow entry ([`app_drop`]) of the [`CLAIM_V0_KMH`] runs.
    pub(super) app_drops: Vec<f64>,
    /// Passes the simulator rolled on snow, all runs.
    truth_snow: usize,
    /// μ̂ of every estimate from a snow pass, all runs.
    snow_mu: Vec<f64>,
    /// How many of those were VALID.
    valid_snow: usize,
    /// The first [`CLAIM_V0_KMH`] run, shown pass by pass.
    example: Option<EntryRun>,
}

impl EntryStudy {
    /// Drives the braking runs (`seeds` per initial speed) and reduces them.
    pub(super) fn compute(
        network: &Network,
        chain: &ChainConfig,
        seeds: &[u64],
        threads: usize,
    ) -> Result<Self, CliError> {
        let mut entries = entry_runs(network, chain, seeds, threads)?;
        let on_snow =
            |p: &&trace::TracePoint| p.truth.is_some_and(|t| t.surface == SurfaceKind::FreshSnow);
        let speeds = V0_KMH
            .iter()
            .map(|&v0_kmh| {
                let runs = || entries.iter().filter(move |e| e.v0_kmh == v0_kmh);
                let responses = || runs().filter_map(|e| e.response);
                EntrySpeed {
                    v0_kmh,
                    lag_ms: responses()
                        .filter_map(|r| r.first_lag_s)
                        .map(|s| 1e3 * s)
                        .collect(),
                    lag_revs: responses().filter_map(|r| r.first_lag_revs).collect(),
                    first_mu: responses()
                        .filter_map(|r| r.first_on_surface)
                        .map(|p| f64::from(p.estimate.mu))
                        .collect(),
                    valid_lag_ms: responses()
                        .filter_map(|r| r.first_valid_lag_s)
                        .map(|s| 1e3 * s)
                        .collect(),
                    on_snow_mu: runs()
                        .flat_map(|e| e.trace.points.iter())
                        .filter(on_snow)
                        .map(|p| f64::from(p.estimate.mu))
                        .collect(),
                }
            })
            .collect();
        let app_drops = entries
            .iter()
            .filter(|e| e.v0_kmh == CLAIM_V0_KMH)
            .filter_map(|e| app_drop(&e.trace))
            .collect();
        let truth_snow = entries
            .iter()
            .map(|e| {
                e.trace
                    .truth_passes
                    .iter()
                    .filter(|t| t.surface == SurfaceKind::FreshSnow)
                    .count()
            })
            .sum();
        let snow_points = || {
            entries
                .iter()
                .flat_map(|e| e.trace.points.iter())
                .filter(on_snow)
        };
        let snow_mu = snow_points().map(|p| f64::from(p.estimate.mu)).collect();
        let valid_snow = snow_points()
            .filter(|p| p.estimate.flags.is_valid())
            .count();
        let example = entries
            .iter()
            .position(|e| e.v0_kmh == CLAIM_V0_KMH)
            .map(|i| entries.swap_remove(i));
        Ok(Self {
            speeds,
            app_drops,
            truth_snow,
            snow_mu,
            valid_snow,
            example,
        })
    }

    /// The runs from `v0_kmh`, if that is one of the initial speeds.
    pub(super) fn speed(&self, v0_kmh: f64) -> Option<&EntrySpeed> {
        self.speeds.iter().find(|s| s.v0_kmh == v0_kmh)
    }
}

/// The section "μ across the cement→snow entry, braking".
pub(super) fn section(w: &mut String, study: &EntryStudy) {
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
    for s in &study.speeds {
        let (l, r, vl) = (&s.lag_ms, &s.lag_revs, &s.valid_lag_ms);
        let _ = writeln!(
            w,
            "| {} km/h | {} | {:.3} | {:.0} / {:.0} | {:.2} / {:.2} | {}, {:.0} | {:.3} (n = {}) |",
            s.v0_kmh,
            l.len(),
            median(s.first_mu.clone()),
            median(l.clone()),
            max(l),
            median(r.clone()),
            max(r),
            vl.len(),
            median(vl.clone()),
            mean(s.on_snow_mu.iter().copied()),
            s.on_snow_mu.len()
        );
    }
    let _ = writeln!(
        w,
        "\nAll runs together: the simulator rolled {} passes on snow; the chain turned {} of them into estimates ({} VALID), mean μ̂ = {:.3} (reference 0.23).\n",
        study.truth_snow,
        study.snow_mu.len(),
        study.valid_snow,
        mean(study.snow_mu.iter().copied())
    );
    if let Some(e) = &study.example {
        example_run(w, e);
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
}

/// One run's estimates, pass by pass.
fn example_run(w: &mut String, e: &EntryRun) {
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
