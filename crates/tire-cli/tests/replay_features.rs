//! Record → replay → the same feature vectors bit for bit: `tire sim --out` records each
//! wheel's frames and the features/estimates the estimator computed from them while
//! recording; replaying the frames through a fresh estimator must give back exactly the
//! recorded features (f32 bits), estimates and flags. (Simulated data.)

use std::path::Path;
use std::process::Command;

use tire_dsp::ChainConfig;
use tire_io::record::{Replay, ReplayItem};
use tire_io::records::{EstimateRecord, FeatureRecord};
use tire_nn::{Estimator, Model};

#[test]
fn replayed_frames_reproduce_the_recorded_features_bit_for_bit() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let model_path = repo.join("models/default.json");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let status = Command::new(env!("CARGO_BIN_EXE_tire"))
        .args([
            "sim",
            "--wheels",
            "2",
            "--braking",
            "--speed-kmh",
            "40",
            "--seed",
            "5",
        ])
        .arg("--out")
        .arg(&path)
        .arg("--model")
        .arg(&model_path)
        .status()
        .unwrap();
    assert!(status.success());

    let model = Model::load(&model_path).unwrap();
    let mut estimators: Vec<Estimator> = (0..2)
        .map(|_| Estimator::new(model.network, &ChainConfig::default()).unwrap())
        .collect();
    let mut recorded: Vec<(FeatureRecord, EstimateRecord)> = Vec::new();
    let mut features = Vec::new();
    let mut replayed = Vec::new();
    for item in Replay::open(&path).unwrap() {
        match item.unwrap().item {
            ReplayItem::Frame(frame) => {
                let est = &mut estimators[usize::from(frame.header.wheel.0)];
                for sample in frame.chain_samples() {
                    if let Some(e) = est.push(sample) {
                        replayed.push((frame.header.wheel.0, e));
                    }
                }
            }
            ReplayItem::Features(f) => features.push(f),
            ReplayItem::Estimate(e) => recorded.push((e.features, e)),
        }
    }
    assert!(replayed.len() >= 10, "{} estimates", replayed.len());
    assert_eq!(replayed.len(), features.len());
    assert_eq!(replayed.len(), recorded.len());
    // Compare per wheel, in order.
    for wheel in 0..2u8 {
        let ours: Vec<_> = replayed.iter().filter(|(w, _)| *w == wheel).collect();
        let theirs: Vec<_> = recorded.iter().filter(|(f, _)| f.wheel == wheel).collect();
        assert_eq!(ours.len(), theirs.len());
        for ((_, e), (f, rec)) in ours.iter().zip(theirs) {
            assert_eq!(
                e.features.to_array().map(f32::to_bits),
                f.to_array().map(f32::to_bits)
            );
            assert_eq!(e.mu.to_bits(), rec.mu.to_bits());
            assert_eq!(e.confidence.to_bits(), rec.confidence.to_bits());
            assert_eq!(u32::from(e.flags.bits()), rec.flags);
            // The records carry the pass's patch entry (the stream starts at sample 0).
            assert_eq!(e.patch.entry_s.to_bits(), rec.time_s.to_bits());
        }
    }
}
