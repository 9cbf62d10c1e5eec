//! `tire calibrate`: a per-wheel calibration from a recording driven on the reference surface.
//!
//! The recording's frames (`/tire/W/frames`, docs/protocol.md) are pushed through the signal
//! chain per wheel, the passes the chain trusts are kept, and [`Calibration::fit`] fits the
//! reference curves with the model's prior — the same fit the trainer runs on its simulated
//! installations. docs/calibration.md has the steps and the limits.

use std::collections::BTreeMap;
use std::path::Path;

use tire_dsp::{ChainConfig, FeatureChain, FeatureVector};
use tire_io::record::{Replay, ReplayItem};
use tire_nn::{Calibration, CalibrationPrior};

use crate::CliError;

/// Trusted passes per wheel name (`FL`, `FR`, …) of a recording.
pub fn recording_passes(
    path: &Path,
    chain: &ChainConfig,
) -> Result<BTreeMap<String, Vec<FeatureVector>>, CliError> {
    let bad = |e: &dyn std::fmt::Display| CliError::Dataset(format!("{}: {e}", path.display()));
    let replay = Replay::open(path).map_err(|e| bad(&e))?;
    // Per wheel: its chain and the sample index it expects next (to see lost frames).
    let mut wheels: BTreeMap<u8, (FeatureChain, Option<u64>, Vec<FeatureVector>)> = BTreeMap::new();
    for item in replay {
        let item = item.map_err(|e| bad(&e))?;
        let ReplayItem::Frame(frame) = item.item else {
            continue;
        };
        let h = &frame.header;
        let entry = match wheels.entry(h.wheel.0) {
            std::collections::btree_map::Entry::Occupied(o) => o.into_mut(),
            std::collections::btree_map::Entry::Vacant(v) => v.insert((
                FeatureChain::new(chain).map_err(CliError::Chain)?,
                None,
                Vec::new(),
            )),
        };
        let (fc, expected, passes) = entry;
        let first = u64::from(h.first_sample);
        if let Some(next) = *expected {
            if first > next {
                fc.gap(first - next);
            } else if first < next {
                // A repeated or reordered frame: its samples are already in (or lost).
                continue;
            }
        }
        let samples = frame.samples();
        *expected = Some(first + samples.len() as u64);
        for raw in samples {
            // The one wire-to-chain mapping: a flagged frame's passes are untrusted, dropped.
            if let Some(p) = fc.push(raw.chain_sample(h.flags))
                && p.flags.trusted()
            {
                passes.push(p.features);
            }
        }
    }
    Ok(wheels
        .into_iter()
        .map(|(w, (_, _, p))| (tire_io::WheelPosition(w).to_string(), p))
        .collect())
}

/// Fits one wheel's calibration from a recording; `wheel` may be omitted when the recording
/// holds one wheel only.
pub fn calibrate_recording(
    path: &Path,
    wheel: Option<&str>,
    chain: &ChainConfig,
    prior: &CalibrationPrior,
) -> Result<(String, Calibration), CliError> {
    let mut per_wheel = recording_passes(path, chain)?;
    let names: Vec<String> = per_wheel.keys().cloned().collect();
    let name = match wheel {
        Some(w) => w.to_owned(),
        None if names.len() == 1 => names[0].clone(),
        None => {
            return Err(CliError::Usage(format!(
                "{} holds wheels {}: choose one with --wheel",
                path.display(),
                names.join(", ")
            )));
        }
    };
    let passes = per_wheel.remove(&name).ok_or_else(|| {
        CliError::Usage(format!(
            "{} has no frames of wheel {name} (it has {})",
            path.display(),
            if names.is_empty() {
                "none".to_owned()
            } else {
                names.join(", ")
            }
        ))
    })?;
    let cal = Calibration::fit(&passes, chain.circumference_m, prior).map_err(|source| {
        CliError::Calibration {
            what: format!("{} wheel {name}", path.display()),
            source,
        }
    })?;
    Ok((name, cal))
}
