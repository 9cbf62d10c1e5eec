//! NaN and infinities at the replay boundary (docs/reliability.md §2). The recorder refuses non-finite
//! feature and estimate records (`mcap_roundtrip.rs`); a recording written by
//! anything else must not smuggle them back in: JSON has no NaN, but a number beyond f32
//! (`1e39`) deserialises to ∞. Replay must reject such a record with an error (which the caller
//! counts), and go on with the next message.

mod common;

use std::io::Cursor;

use tire_io::record::{Replay, ReplayItem};
use tire_io::records::{ESTIMATE_SCHEMA_NAME, EstimateRecord, FeatureRecord};

fn record(mu: f32) -> EstimateRecord {
    let features = FeatureRecord {
        wheel: 0,
        node_id: 1,
        time_s: 1.0,
        speed_mps: 8.0,
        strain_peak_ue: 700.0,
        contact_length_m: 0.12,
        accel_pp_mps2: 300.0,
        sigma_mps2: 20.0,
        flags: 0,
    };
    EstimateRecord {
        wheel: 0,
        node_id: 1,
        time_s: 1.0,
        mu,
        confidence: 0.9,
        flags: 1,
        flag_names: vec!["valid".to_owned()],
        features,
    }
}

/// An MCAP with three estimate messages on the tire-io estimate schema: good, `mu` = `text`
/// (a JSON literal), good.
fn recording(text: &str) -> Vec<u8> {
    let good = serde_json::to_string(&record(0.5)).unwrap();
    let bad = serde_json::to_string(&record(0.25))
        .unwrap()
        .replace("0.25", text);
    common::foreign_recording(ESTIMATE_SCHEMA_NAME, "/FL/estimate", &[&good, &bad, &good])
}

/// Replays; returns (good records, errors).
fn replay(bytes: Vec<u8>) -> (Vec<EstimateRecord>, usize) {
    let mut good = Vec::new();
    let mut errors = 0;
    for item in Replay::from_reader(Cursor::new(&bytes), bytes.len() as u64) {
        match item {
            Ok(r) => {
                if let ReplayItem::Estimate(e) = r.item {
                    good.push(e);
                }
            }
            Err(_) => errors += 1,
        }
    }
    (good, errors)
}

#[test]
fn a_nan_token_is_rejected_and_replay_goes_on() {
    let (good, errors) = replay(recording("NaN"));
    assert_eq!(errors, 1);
    assert_eq!(good.len(), 2);
}

#[test]
fn an_f32_overflow_is_rejected_not_replayed_as_infinity() {
    for literal in ["1e39", "-1e39"] {
        let (good, errors) = replay(recording(literal));
        assert!(
            good.iter().all(|e| e.mu.is_finite()),
            "{literal}: replayed a non-finite μ: {:?}",
            good.iter().map(|e| e.mu).collect::<Vec<_>>()
        );
        assert_eq!((good.len(), errors), (2, 1), "{literal}");
    }
}
