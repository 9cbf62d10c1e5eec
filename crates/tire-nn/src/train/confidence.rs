//! The surface classes of the confidence model, summarised from the training rows.

use std::collections::BTreeMap;

use crate::network::{
    ConfidenceModel, DEFAULT_FREE_DISTANCE, FeatureBounds, INPUTS, MIN_SPREAD, SurfaceClass,
};

use super::{LabelledVector, Spread, TrainError};

/// Summarises the training rows per surface for the confidence model.
pub(super) fn surface_classes(
    data: &[LabelledVector],
    rows: &[usize],
    bounds: &FeatureBounds,
) -> Result<(ConfidenceModel, Vec<String>, Vec<usize>), TrainError> {
    let mut groups: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for &r in rows {
        groups.entry(data[r].surface.as_str()).or_default().push(r);
    }
    if groups.len() > crate::MAX_CLASSES {
        return Err(TrainError::TooManySurfaces {
            found: groups.len(),
        });
    }
    let mut classes = Vec::new();
    for (name, members) in &groups {
        let n = members.len() as f64;
        let mu = members.iter().map(|&r| f64::from(data[r].mu)).sum::<f64>() / n;
        let scaled: Vec<[f32; INPUTS]> = members
            .iter()
            .map(|&r| bounds.scale(&data[r].features.to_array()))
            .collect();
        let mut centroid = [0.0f32; INPUTS];
        let mut spread = [0.0f32; INPUTS];
        for i in 0..INPUTS {
            let s = Spread::of(scaled.iter().map(|z| f64::from(z[i])));
            centroid[i] = s.mean as f32;
            spread[i] = (s.std as f32).max(MIN_SPREAD);
        }
        classes.push((
            SurfaceClass {
                mu: mu as f32,
                centroid,
                spread,
            },
            name.to_string(),
            members.len(),
        ));
    }
    classes.sort_by(|a, b| a.0.mu.total_cmp(&b.0.mu));
    let model = ConfidenceModel::new(
        &classes.iter().map(|c| c.0).collect::<Vec<_>>(),
        DEFAULT_FREE_DISTANCE,
    )
    .map_err(|_| TrainError::Config {
        what: "surface classes must have distinct mean μ in (0, 1)",
    })?;
    Ok((
        model,
        classes.iter().map(|c| c.1.clone()).collect(),
        classes.iter().map(|c| c.2).collect(),
    ))
}
