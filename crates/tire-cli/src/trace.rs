//! A simulated run pushed through [`tire_nn::Estimator`] — the per-wheel chain the daemon
//! runs — with the simulator's truth beside every estimate: the μ trace across a road change.

use tire_dsp::ChainConfig;
use tire_nn::{Estimator, FrictionEstimate, Network};
use tire_sim::{PassTruth, Scenario, Simulator, SurfaceKind};

use crate::CliError;
use crate::dataset::chain_sample;

/// One estimate with its truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TracePoint {
    /// The estimate as the estimator produced it.
    pub estimate: FrictionEstimate,
    /// Truth of the pass it came from (matched by entry time), if found.
    pub truth: Option<PassTruth>,
}

/// A whole run's estimates plus the moments the road changed under the contact centre.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// Every estimate, in time order.
    pub points: Vec<TracePoint>,
    /// (time, new surface) each time the surface under the contact centre changed, s.
    pub surface_changes: Vec<(f64, SurfaceKind)>,
    /// Every pass of the run according to the simulator (including any the chain missed).
    pub truth_passes: Vec<PassTruth>,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Number of samples simulated.
    pub samples: u64,
}

/// Runs `scenario` through an [`Estimator`] built from `network` and `chain`.
pub fn run(scenario: &Scenario, network: Network, chain: &ChainConfig) -> Result<Trace, CliError> {
    let mut sim = Simulator::new(scenario).map_err(|source| CliError::Simulator {
        what: "trace".into(),
        source,
    })?;
    let mut estimator = Estimator::new(network, chain).map_err(CliError::Chain)?;
    let mut estimates = Vec::new();
    let mut changes = Vec::new();
    let mut last_surface = None;
    let mut truths = Vec::new();
    let mut samples = 0;
    while let Some(s) = sim.next() {
        samples += 1;
        if last_surface.is_some_and(|l| l != s.surface) {
            changes.push((s.time_s, s.surface));
        }
        last_surface = Some(s.surface);
        if let Some(e) = estimator.push(chain_sample(&s)) {
            estimates.push(e);
        }
        truths.extend(std::iter::from_fn(|| sim.pop_pass()));
    }
    truths.extend(sim.take_passes());
    let points = estimates
        .into_iter()
        .map(|estimate| {
            let tol = 0.5 * estimate.patch.duration_s().abs().max(1e-3);
            let truth = truths
                .iter()
                .filter(|t| (t.entry_s - estimate.patch.entry_s).abs() <= tol)
                .min_by(|a, b| {
                    (a.entry_s - estimate.patch.entry_s)
                        .abs()
                        .total_cmp(&(b.entry_s - estimate.patch.entry_s).abs())
                })
                .copied();
            TracePoint { estimate, truth }
        })
        .collect();
    Ok(Trace {
        points,
        surface_changes: changes,
        truth_passes: truths,
        sample_rate_hz: scenario.sample_rate_hz,
        samples,
    })
}

/// How fast the estimate followed a road change.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EntryResponse {
    /// When the contact centre reached the new surface, s.
    pub entry_s: f64,
    /// The first estimate from a pass on the new surface (truth-matched).
    pub first_on_surface: Option<TracePoint>,
    /// Its latency after the entry, s (available time − entry time).
    pub first_lag_s: Option<f64>,
    /// That latency in revolutions at the speed of the entry.
    pub first_lag_revs: Option<f64>,
    /// The first VALID estimate from a pass on the new surface.
    pub first_valid_on_surface: Option<TracePoint>,
    /// Its latency after the entry, s.
    pub first_valid_lag_s: Option<f64>,
    /// The first estimate after the entry whose μ is on the new surface's side of the
    /// midpoint between the old and new reference μ.
    pub first_reading_new: Option<TracePoint>,
    /// Its latency, s.
    pub reading_lag_s: Option<f64>,
    /// Revolution period at the entry, s.
    pub period_s: f64,
}

/// Response to the first change to `surface` in the trace; `mu_before` and `mu_after` are the
/// reference μ on either side (their midpoint decides what "reads the new surface" means).
pub fn entry_response(
    trace: &Trace,
    surface: SurfaceKind,
    mu_before: f32,
    mu_after: f32,
    circumference_m: f64,
) -> Option<EntryResponse> {
    let entry_s = trace
        .surface_changes
        .iter()
        .find(|(_, s)| *s == surface)
        .map(|(t, _)| *t)?;
    let speed = trace
        .points
        .iter()
        .filter_map(|p| p.truth)
        .min_by(|a, b| {
            (a.entry_s - entry_s)
                .abs()
                .total_cmp(&(b.entry_s - entry_s).abs())
        })
        .map_or(f64::NAN, |t| f64::from(t.speed_mps));
    let period_s = circumference_m / speed;
    let first_on_surface = trace
        .points
        .iter()
        .find(|p| p.truth.is_some_and(|t| t.surface == surface) && p.estimate.time_s >= entry_s)
        .copied();
    let first_valid_on_surface = trace
        .points
        .iter()
        .find(|p| {
            p.truth.is_some_and(|t| t.surface == surface)
                && p.estimate.time_s >= entry_s
                && p.estimate.flags.is_valid()
        })
        .copied();
    let mid = 0.5 * (mu_before + mu_after);
    let reads_new = |mu: f32| {
        if mu_after < mu_before {
            mu < mid
        } else {
            mu > mid
        }
    };
    let first_reading_new = trace
        .points
        .iter()
        .find(|p| p.estimate.time_s >= entry_s && reads_new(p.estimate.mu))
        .copied();
    let first_lag_s = first_on_surface.map(|p| p.estimate.time_s - entry_s);
    Some(EntryResponse {
        entry_s,
        first_on_surface,
        first_lag_s,
        first_lag_revs: first_lag_s.map(|l| l / period_s),
        first_valid_on_surface,
        first_valid_lag_s: first_valid_on_surface.map(|p| p.estimate.time_s - entry_s),
        first_reading_new,
        reading_lag_s: first_reading_new.map(|p| p.estimate.time_s - entry_s),
        period_s,
    })
}
