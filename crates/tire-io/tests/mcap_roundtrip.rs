//! MCAP: record → replay gives back the same frames (bit for bit), the same feature records
//! and estimates, with their log times; NaN/inf records are refused and counted.

mod common;

use tire_io::record::{Compression, Pace, RecordError, RecorderBuilder, Replay, ReplayItem};
use tire_io::records::{EstimateRecord, FeatureRecord};
use tire_io::{Encoder, EncoderConfig, Frame, RawSample, WheelPosition};

fn frames_for(wheel: WheelPosition, n_samples: u32) -> Vec<Frame> {
    let mut enc = Encoder::new(EncoderConfig {
        wheel,
        node_id: 0x40 + u16::from(wheel.0),
        ..EncoderConfig::default()
    })
    .unwrap();
    (0..n_samples)
        .filter_map(|i| {
            enc.push(RawSample::from_si(
                [0.1 * i as f32, -2.0, 300.0 + (i % 97) as f32],
                (i % 500) as f32 - 250.0,
            ))
        })
        .map(|w| *w.frame())
        .collect()
}

fn features(wheel: u8, k: u32) -> FeatureRecord {
    FeatureRecord {
        wheel,
        node_id: 7,
        time_s: f64::from(k) * 0.143,
        speed_mps: 13.9 + 0.01 * k as f32,
        strain_peak_ue: 812.5,
        contact_length_m: 0.1234567,
        accel_pp_mps2: 640.25,
        sigma_mps2: 15.4,
        flags: k % 3,
    }
}

#[test]
fn record_then_replay_returns_identical_frames_and_records() {
    for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let mut rec = RecorderBuilder::new()
            .compression(compression)
            .chunk_size_bytes(64 * 1024)
            .create(&path)
            .unwrap();
        let mut expected_frames = Vec::new();
        let per_wheel: Vec<Vec<Frame>> = WheelPosition::CAR
            .iter()
            .map(|&w| frames_for(w, 8000))
            .collect();
        for k in 0..per_wheel[0].len() {
            for frames in &per_wheel {
                let f = frames[k];
                let t = u64::from(f.header.first_sample) * 125_000 + 1;
                rec.write_frame(t, &f).unwrap();
                expected_frames.push((t, f));
            }
        }
        let mut expected_features = Vec::new();
        let mut expected_estimates = Vec::new();
        for k in 0..7 {
            let fr = features(2, k);
            rec.write_features(10_000 + u64::from(k), &fr).unwrap();
            expected_features.push(fr);
            let est = EstimateRecord {
                wheel: 2,
                node_id: 7,
                time_s: fr.time_s,
                mu: 0.23 + 0.01 * k as f32,
                confidence: 0.9,
                flags: 1,
                flag_names: vec!["VALID".into()],
                features: fr,
            };
            rec.write_estimate(10_000 + u64::from(k), &est).unwrap();
            expected_estimates.push(est);
        }
        let stats = rec.finish().unwrap();
        assert_eq!(stats.frames, expected_frames.len() as u64);

        let mut got_frames = Vec::new();
        let mut got_features = Vec::new();
        let mut got_estimates = Vec::new();
        for item in Replay::open(&path).unwrap() {
            let item = item.unwrap();
            match item.item {
                ReplayItem::Frame(f) => {
                    assert_eq!(
                        item.topic,
                        format!("/tire/{}/frames", f.header.wheel.short_name())
                    );
                    got_frames.push((item.log_time_ns, f));
                }
                ReplayItem::Features(r) => got_features.push(r),
                ReplayItem::Estimate(r) => got_estimates.push(r),
            }
        }
        assert_eq!(got_frames, expected_frames, "{compression:?}");
        // Bit for bit, including the f32 fields that went through JSON text.
        for (a, b) in got_features.iter().zip(&expected_features) {
            assert_eq!(
                a.to_array().map(f32::to_bits),
                b.to_array().map(f32::to_bits)
            );
            assert_eq!(a.time_s.to_bits(), b.time_s.to_bits());
        }
        assert_eq!(got_features, expected_features);
        assert_eq!(got_estimates, expected_estimates);
    }
}

#[test]
fn non_finite_records_are_refused_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nan.mcap");
    let mut rec = RecorderBuilder::new().create(&path).unwrap();
    let mut bad = features(0, 1);
    bad.sigma_mps2 = f32::NAN;
    let err = rec.write_features(1, &bad).unwrap_err();
    assert!(
        matches!(err, RecordError::NonFinite { source, .. } if source.field == "sigma_mps2"),
        "{err}"
    );
    let mut est = EstimateRecord {
        wheel: 0,
        node_id: 1,
        time_s: 0.0,
        mu: f32::INFINITY,
        confidence: 0.5,
        flags: 0,
        flag_names: vec![],
        features: features(0, 1),
    };
    assert!(rec.write_estimate(2, &est).is_err());
    est.mu = 0.5;
    est.features.speed_mps = f32::NEG_INFINITY;
    let err = rec.write_estimate(3, &est).unwrap_err();
    assert!(err.to_string().contains("features.speed_mps"), "{err}");
    rec.write_features(4, &features(0, 2)).unwrap();
    assert_eq!(rec.stats().rejected_non_finite, 3);
    assert_eq!(rec.stats().features, 1);
    rec.finish().unwrap();
    let n = Replay::open(&path).unwrap().count();
    assert_eq!(n, 1);
}

#[test]
fn dropping_a_recorder_still_leaves_a_readable_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dropped.mcap");
    {
        let mut rec = RecorderBuilder::new().create(&path).unwrap();
        for (i, f) in frames_for(WheelPosition::FRONT_LEFT, 270)
            .iter()
            .enumerate()
        {
            rec.write_frame(i as u64, f).unwrap();
        }
    }
    let frames: Vec<_> = Replay::open(&path).unwrap().frames().collect();
    assert_eq!(frames.len(), 10);
    assert!(frames.iter().all(Result::is_ok));
}

#[test]
fn recorded_pace_reproduces_log_time_spacing() {
    // Not a timing benchmark: only checks that pacing sleeps at least the recorded spacing.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("paced.mcap");
    let mut rec = RecorderBuilder::new().create(&path).unwrap();
    for (i, f) in frames_for(WheelPosition::FRONT_LEFT, 27 * 5)
        .iter()
        .enumerate()
    {
        rec.write_frame(i as u64 * 20_000_000, f).unwrap(); // 20 ms apart
    }
    rec.finish().unwrap();
    let t0 = std::time::Instant::now();
    let n = Replay::open(&path)
        .unwrap()
        .pace(Pace::Recorded { speed: 1.0 })
        .frames()
        .count();
    assert_eq!(n, 5);
    assert!(t0.elapsed() >= std::time::Duration::from_millis(80));
}

#[test]
fn json_records_round_trip_every_float_bit_for_bit() {
    // serde_json's default float parser can be one ulp off; tire-io enables its exact
    // `float_roundtrip` parser. Check on many awkward values, through a real recording.
    let mut x: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("floats.mcap");
    let mut rec = RecorderBuilder::new().create(&path).unwrap();
    let mut written = Vec::new();
    while written.len() < 5000 {
        let time_s = f64::from_bits(next() >> 2) % 1e6;
        let f = |r: u64| f32::from_bits((r >> 33) as u32 & 0x7F7F_FFFF);
        let record = FeatureRecord {
            wheel: 1,
            node_id: 2,
            time_s,
            speed_mps: f(next()),
            strain_peak_ue: f(next()),
            contact_length_m: f(next()),
            accel_pp_mps2: f(next()),
            sigma_mps2: f(next()),
            flags: 0,
        };
        if record.validate().is_ok() {
            rec.write_features(written.len() as u64, &record).unwrap();
            written.push(record);
        }
    }
    rec.finish().unwrap();
    let read: Vec<FeatureRecord> = Replay::open(&path)
        .unwrap()
        .map(|r| match r.unwrap().item {
            ReplayItem::Features(f) => f,
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(read.len(), written.len());
    for (a, b) in read.iter().zip(&written) {
        assert_eq!(a.time_s.to_bits(), b.time_s.to_bits());
        assert_eq!(
            a.to_array().map(f32::to_bits),
            b.to_array().map(f32::to_bits)
        );
    }
}

#[test]
fn replay_refuses_records_that_overflow_to_infinity() {
    // Written by another tool: 1e39 is valid JSON but overflows f32 to infinity.
    let good = serde_json::to_string(&features(0, 1)).unwrap();
    let bad = good.replace("15.4", "1e39");
    assert_ne!(good, bad);
    let bytes = common::foreign_recording(
        tire_io::records::FEATURES_SCHEMA_NAME,
        "/tire/FL/features",
        &[&good, &bad, &good],
    );
    let mut replay = Replay::from_reader(std::io::Cursor::new(&bytes), bytes.len() as u64);
    let items: Vec<_> = replay.by_ref().collect();
    assert_eq!(items.len(), 3);
    assert_eq!(items.iter().filter(|r| r.is_ok()).count(), 2);
    // serde_json already refuses an f32 overflow ("number out of range"); the finiteness
    // check behind it (counted in `rejected_non_finite`) is the second line of defence.
    let err = items[1].as_ref().unwrap_err().to_string();
    assert!(err.contains("out of range"), "{err}");
    assert_eq!(replay.rejected_non_finite(), 0);
}
