//! The model-file loader on arbitrary text: never a panic; a rejection names a field; a model
//! that loads predicts μ and confidence in [0, 1] for any input, non-finite ones included.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tire_dsp::FeatureVector;
use tire_nn::{Model, ModelError};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match Model::from_json(text, Path::new("fuzz.json")) {
        Ok(model) => {
            for x in [
                [8.0, 600.0, 0.15, 300.0, 20.0],
                [f32::NAN; 5],
                [f32::INFINITY, -1e30, 0.0, f32::NEG_INFINITY, 1e30],
            ] {
                let p = model.network.predict(&FeatureVector::from_array(x));
                assert!((0.0..=1.0).contains(&p.mu), "mu {}", p.mu);
                assert!(
                    (0.0..=1.0).contains(&p.confidence),
                    "confidence {}",
                    p.confidence
                );
            }
        }
        Err(ModelError::Parse { field, .. } | ModelError::Invalid { field, .. }) => {
            assert!(!field.is_empty());
        }
        Err(e) => panic!("unexpected error kind: {e:?}"),
    }
});
