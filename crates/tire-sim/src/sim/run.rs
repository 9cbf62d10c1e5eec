//! A whole run collected into columns.

use serde::{Deserialize, Serialize};

use super::{PassTruth, RunParams, Simulator};
use crate::error::SimError;
use crate::scenario::Scenario;
use crate::surface::SurfaceKind;

/// A whole run collected into columns (convenience for analysis, tests and datasets).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SimRun {
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Time of each sample, s.
    pub time_s: Vec<f64>,
    /// Radial acceleration (quantised), m/s².
    pub radial_mps2: Vec<f32>,
    /// Tangential acceleration (quantised), m/s².
    pub tangential_mps2: Vec<f32>,
    /// Lateral acceleration (quantised), m/s².
    pub lateral_mps2: Vec<f32>,
    /// ADXL372 counts `[tangential, lateral, radial]`.
    pub accel_counts: Vec<[i16; 3]>,
    /// Strain, µε.
    pub strain_ue: Vec<f32>,
    /// Truth: speed, m/s.
    pub speed_mps: Vec<f32>,
    /// Truth: surface under the contact centre.
    pub surface: Vec<SurfaceKind>,
    /// Truth: μ under the contact centre.
    pub mu: Vec<f32>,
    /// Any axis clipped.
    pub saturated: Vec<bool>,
    /// Truth: noise-free radial acceleration, m/s².
    pub radial_clean_mps2: Vec<f32>,
    /// Truth: sensor inside a pass.
    pub in_patch: Vec<bool>,
    /// Truth of every complete pass.
    pub passes: Vec<PassTruth>,
    /// The run's drawn values.
    pub params: Option<RunParams>,
}

impl SimRun {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// True when the run has no samples.
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }
}

/// Runs a scenario to the end and collects every channel and every pass truth.
pub fn simulate(scenario: &Scenario) -> Result<SimRun, SimError> {
    let mut sim = Simulator::new(scenario)?;
    let n = sim.size_hint().1.unwrap_or(0);
    let mut run = SimRun {
        sample_rate_hz: scenario.sample_rate_hz,
        time_s: Vec::with_capacity(n),
        radial_mps2: Vec::with_capacity(n),
        tangential_mps2: Vec::with_capacity(n),
        lateral_mps2: Vec::with_capacity(n),
        accel_counts: Vec::with_capacity(n),
        strain_ue: Vec::with_capacity(n),
        speed_mps: Vec::with_capacity(n),
        surface: Vec::with_capacity(n),
        mu: Vec::with_capacity(n),
        saturated: Vec::with_capacity(n),
        radial_clean_mps2: Vec::with_capacity(n),
        in_patch: Vec::with_capacity(n),
        passes: Vec::new(),
        params: Some(*sim.params()),
    };
    while let Some(s) = sim.next() {
        run.time_s.push(s.time_s);
        run.tangential_mps2.push(s.accel_mps2[0]);
        run.lateral_mps2.push(s.accel_mps2[1]);
        run.radial_mps2.push(s.accel_mps2[2]);
        run.accel_counts.push(s.accel_counts);
        run.strain_ue.push(s.strain_ue);
        run.speed_mps.push(s.speed_mps);
        run.surface.push(s.surface);
        run.mu.push(s.mu);
        run.saturated.push(s.saturated);
        run.radial_clean_mps2.push(s.radial_clean_mps2);
        run.in_patch.push(s.in_patch);
        while let Some(p) = sim.pop_pass() {
            run.passes.push(p);
        }
    }
    run.passes.extend(sim.take_passes());
    Ok(run)
}
