//! Reliability properties of the model-file loader (docs/reliability.md §1), beside the field-by-field
//! cases of `model_loader.rs`: random damage to the committed-format fixture — a leaf replaced
//! by an arbitrary value, a key removed, the text truncated or overwritten with random bytes —
//! never panics, and every rejection names the file and a field. Whatever loads still gives a
//! μ and a confidence in [0, 1] for any input, NaN and infinities included. Bounded case
//! counts; the cargo-fuzz target `model_loader` (fuzz/) runs the loader for longer.

use std::path::Path;

use proptest::prelude::*;
use serde_json::Value;
use tire_dsp::FeatureVector;
use tire_nn::{Model, ModelError};

fn fixture_text() -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/oracle_model.json"),
    )
    .unwrap()
}

/// Paths to every leaf of a JSON value.
fn leaves(v: &Value, path: &mut Vec<Value>, out: &mut Vec<Vec<Value>>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                path.push(Value::String(k.clone()));
                leaves(x, path, out);
                path.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(Value::from(i));
                leaves(x, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

fn at<'a>(v: &'a mut Value, path: &[Value]) -> &'a mut Value {
    path.iter().fold(v, |v, p| match p {
        Value::String(k) => &mut v[k.as_str()],
        Value::Number(i) => &mut v[i.as_u64().unwrap() as usize],
        _ => unreachable!(),
    })
}

fn replacement() -> impl Strategy<Value = Value> {
    prop_oneof![
        any::<f64>()
            .prop_map(|x| serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)),
        prop_oneof![
            Just(1e39),
            Just(-1e39),
            Just(0.0),
            Just(-0.0),
            Just(f64::from(f32::MAX)),
            Just(1e-45)
        ]
        .prop_map(|x| Value::Number(serde_json::Number::from_f64(x).unwrap())),
        any::<i64>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
        ".{0,12}".prop_map(Value::String),
        Just(Value::Null),
        Just(Value::Bool(true)),
        Just(Value::Array(vec![])),
        Just(serde_json::json!({})),
    ]
}

/// Load checks every outcome: Ok, or an error naming the file and a field.
fn check(text: &str) -> Result<Option<Model>, TestCaseError> {
    let path = Path::new("/models/fuzzed.json");
    match Model::from_json(text, path) {
        Ok(m) => Ok(Some(m)),
        Err(e) => {
            let msg = e.to_string();
            prop_assert!(
                msg.contains("/models/fuzzed.json"),
                "file not named: {}",
                msg
            );
            match &e {
                ModelError::Parse { field, .. } | ModelError::Invalid { field, .. } => {
                    prop_assert!(!field.is_empty(), "empty field: {}", msg);
                }
                other => prop_assert!(false, "unexpected error kind {:?}", other),
            }
            Ok(None)
        }
    }
}

fn inputs() -> impl Strategy<Value = [f32; 5]> {
    prop::array::uniform5(prop_oneof![
        4 => -1e4f32..1e4,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => any::<f32>(),
    ])
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn a_damaged_leaf_is_loaded_or_rejected_by_name(
        which in any::<prop::sample::Index>(),
        value in replacement(),
        x in inputs(),
    ) {
        let mut v: Value = serde_json::from_str(&fixture_text()).unwrap();
        let mut all = Vec::new();
        leaves(&v, &mut Vec::new(), &mut all);
        let path = &all[which.index(all.len())];
        *at(&mut v, path) = value;
        if let Some(model) = check(&serde_json::to_string(&v).unwrap())? {
            // Whatever loads predicts a bounded μ and confidence for any input.
            let p = model.network.predict(&FeatureVector::from_array(x));
            prop_assert!((0.0..=1.0).contains(&p.mu), "μ {} for {:?}", p.mu, x);
            prop_assert!((0.0..=1.0).contains(&p.confidence), "confidence {}", p.confidence);
            if x.iter().any(|f| !f.is_finite()) {
                prop_assert!(p.out_of_domain, "non-finite input not out of domain: {:?}", x);
            }
        }
    }

    #[test]
    fn a_removed_key_is_rejected_by_name(which in any::<prop::sample::Index>()) {
        let mut v: Value = serde_json::from_str(&fixture_text()).unwrap();
        let mut all = Vec::new();
        leaves(&v, &mut Vec::new(), &mut all);
        let path = all[which.index(all.len())].clone();
        let (last, parent) = path.split_last().unwrap();
        let parent = at(&mut v, parent);
        let removed = match (parent, last) {
            (Value::Object(m), Value::String(k)) => m.remove(k).is_some(),
            (Value::Array(a), Value::Number(i)) => {
                a.remove(i.as_u64().unwrap() as usize);
                true
            }
            _ => false,
        };
        prop_assume!(removed);
        // `cross_validation` is optional; everything else is required or sized.
        let optional = path.iter().any(|p| p == "cross_validation");
        let loaded = check(&serde_json::to_string(&v).unwrap())?;
        prop_assert!(loaded.is_none() || optional, "removing {:?} went unnoticed", path);
    }

    #[test]
    fn truncated_or_overwritten_text_is_rejected_by_name(
        cut in any::<prop::sample::Index>(),
        noise in prop::collection::vec(any::<u8>(), 0..64),
        at_noise in any::<prop::sample::Index>(),
    ) {
        let text = fixture_text();
        let mut bytes = text.as_bytes()[..cut.index(text.len())].to_vec();
        let i = at_noise.index(bytes.len() + 1);
        bytes.splice(i..i, noise);
        let garbled = String::from_utf8_lossy(&bytes);
        prop_assert!(check(&garbled)?.is_none());
    }
}
