//! One wheel's processing against the simulator's frames: rejections, gaps, restarts,
//! lateness, implausibility and the status counters.

use super::*;
use crate::payload::flags;
use tire_io::{Encoder, EncoderConfig, FrameFlags, RawSample};
use tire_sim::{Road, Scenario, Simulator, SurfaceKind};

fn processor() -> WheelProcessor {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tire-nn/tests/data/oracle_model.json");
    let model = tire_nn::Model::load(path).unwrap();
    WheelProcessor::new(2, model.network, &ChainConfig::default(), 100_000_000).unwrap()
}

/// A processor for slot 2 with the committed model, whose estimates on clean cement are
/// VALID (the oracle model's are not).
fn trained_processor() -> WheelProcessor {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/default.json");
    let model = tire_nn::Model::load(path).unwrap();
    WheelProcessor::new(2, model.network, &ChainConfig::default(), 100_000_000).unwrap()
}

/// 4 s of cement at 30 km/h as wire frames of the rear-left node (the test wheel's slot 2),
/// each with the sensor time of its last sample.
fn frames() -> Vec<(f64, Vec<u8>)> {
    frames_from(EncoderConfig {
        wheel: WheelPosition::REAR_LEFT,
        ..EncoderConfig::default()
    })
}

fn frames_from(config: EncoderConfig) -> Vec<(f64, Vec<u8>)> {
    frames_with(config, |_, raw| raw)
}

/// Frames whose samples pass through `alter(time_s, sample)` first.
fn frames_with(
    config: EncoderConfig,
    alter: impl FnMut(f64, RawSample) -> RawSample,
) -> Vec<(f64, Vec<u8>)> {
    frames_at(30.0, config, alter)
}

/// 4 s of cement at `kmh`, through `alter`.
fn frames_at(
    kmh: f64,
    config: EncoderConfig,
    mut alter: impl FnMut(f64, RawSample) -> RawSample,
) -> Vec<(f64, Vec<u8>)> {
    let scenario = Scenario::constant(kmh / 3.6, Road::uniform(SurfaceKind::Cement), 4.0, 3);
    let mut encoder = Encoder::new(config).unwrap();
    let mut out = Vec::new();
    for s in Simulator::new(&scenario).unwrap() {
        let raw = alter(
            s.time_s,
            RawSample {
                accel_counts: s.accel_counts,
                strain_counts: RawSample::from_si([0.0; 3], s.strain_ue).strain_counts,
            },
        );
        if let Some(f) = encoder.push(raw) {
            out.push((s.time_s, f.as_bytes().to_vec()));
        }
    }
    out
}

fn estimates_of(wheel: &mut WheelProcessor, frames: &[(f64, Vec<u8>)]) -> Vec<EstimatePayload> {
    let mut out = Vec::new();
    for (t, bytes) in frames {
        wheel.process_bytes(bytes, (t * 1e9) as u64 + 1_000_000, &mut |e| {
            if let WheelEvent::Estimate { published, .. } = e {
                out.push(*published);
            }
        });
    }
    out
}

#[test]
fn frames_at_another_sample_rate_are_counted_and_never_reach_the_chain() {
    let mut wheel = processor();
    let frames = frames_from(EncoderConfig {
        wheel: WheelPosition::REAR_LEFT,
        sample_rate_hz: 16_000,
        ..EncoderConfig::default()
    });
    let estimates = estimates_of(&mut wheel, &frames);
    assert!(estimates.is_empty(), "{} estimates", estimates.len());
    let s = wheel.status(4_100_000_000);
    assert_eq!(s.frames, frames.len() as u64, "decoded intact");
    assert_eq!(s.rejected_frames, frames.len() as u64);
    assert_eq!((s.crc_errors, s.gaps, s.passes), (0, 0, 0));
    assert_eq!(s.stale, 1, "rejected frames do not keep the wheel fresh");
}

#[test]
fn frames_naming_another_wheel_are_rejected_unassigned_ones_are_not() {
    let mut wheel = processor();
    let front_left = frames_from(EncoderConfig::default());
    assert!(estimates_of(&mut wheel, &front_left).is_empty());
    assert_eq!(wheel.status(0).rejected_frames, front_left.len() as u64);

    let mut wheel = processor();
    let unassigned = frames_from(EncoderConfig {
        wheel: WheelPosition::UNASSIGNED,
        ..EncoderConfig::default()
    });
    assert!(estimates_of(&mut wheel, &unassigned).len() >= 14);
    assert_eq!(wheel.status(0).rejected_frames, 0);

    // A replay of another recorded wheel expects that wheel's position.
    let mut wheel = processor();
    wheel.set_expected_position(Some(WheelPosition::FRONT_LEFT));
    assert!(estimates_of(&mut wheel, &front_left).len() >= 14);
    assert_eq!(wheel.status(0).rejected_frames, 0);
}

#[test]
fn rejected_frames_inside_a_stream_are_a_gap_for_the_chain() {
    let mut wheel = processor();
    let good = frames();
    let bad = frames_from(EncoderConfig {
        wheel: WheelPosition::REAR_LEFT,
        sample_rate_hz: 16_000,
        ..EncoderConfig::default()
    });
    // The same node switches to 16 kHz for 100 frames (same counters), then back.
    let mixed: Vec<_> = (0..good.len())
        .map(|i| {
            if (400..500).contains(&i) {
                bad[i].clone()
            } else {
                good[i].clone()
            }
        })
        .collect();
    let estimates = estimates_of(&mut wheel, &mixed);
    let s = wheel.status(0);
    assert_eq!(s.rejected_frames, 100);
    let first_after = estimates
        .iter()
        .find(|e| e.sensor_time_s() > good[500].0)
        .unwrap();
    assert_ne!(
        first_after.flags & flags::GAP,
        0,
        "{:#x}",
        first_after.flags
    );
    assert!(!first_after.is_valid());
    assert!(
        estimates
            .iter()
            .filter(|e| (good[400].0..good[500].0).contains(&e.sensor_time_s()))
            .all(|e| !e.is_valid()),
        "no valid estimate from the skipped stretch"
    );
}

#[test]
fn a_stuck_sensor_is_implausible_while_stuck_and_clears_when_passes_resume() {
    const STUCK_S: std::ops::Range<f64> = 1.5..3.0;
    let mut held = None;
    let frames = frames_with(
        EncoderConfig {
            wheel: WheelPosition::REAR_LEFT,
            ..EncoderConfig::default()
        },
        |t, raw| {
            if STUCK_S.contains(&t) {
                *held.get_or_insert(raw)
            } else {
                raw
            }
        },
    );
    let mut wheel = processor();
    // (sensor time of the frame's end, implausible after it)
    let mut verdicts = Vec::new();
    for (t, bytes) in &frames {
        wheel.process_bytes(bytes, (t * 1e9) as u64 + 1_000_000, &mut |_| {});
        verdicts.push((*t, wheel.status((t * 1e9) as u64 + 1_000_000).implausible));
    }
    let flagged = |range: std::ops::Range<f64>| {
        verdicts
            .iter()
            .filter(|(t, _)| range.contains(t))
            .map(|&(_, v)| v)
            .collect::<Vec<_>>()
    };
    // A rolling tire (30 km/h: one pass per 0.24 s) is never flagged.
    assert!(flagged(0.0..1.5).iter().all(|&v| v == 0));
    assert!(flagged(0.0..4.0).contains(&1), "never flagged");
    // Three periods (0.72 s) plus at most one period since the last pass: flagged from
    // 1.5 + 0.96 s at the latest, to the end of the stuck stretch.
    assert!(
        flagged(2.5..3.0).iter().all(|&v| v == 1),
        "{:?}",
        flagged(2.5..3.0)
    );
    // Not before three periods without a pass: the last pass before the onset completed
    // at most one period (0.24 s) before it, so not before 1.5 − 0.24 + 0.72 = 1.98 s.
    assert!(
        flagged(0.0..1.95).iter().all(|&v| v == 0),
        "flagged too early"
    );
    // Cleared by the passes after it.
    assert!(
        flagged(3.6..4.0).iter().all(|&v| v == 0),
        "{:?}",
        flagged(3.6..4.0)
    );
    assert_eq!(wheel.status(0).reserved, 0);
}

#[test]
fn samples_delivered_late_in_a_burst_give_stale_estimates_only_while_late() {
    let mut wheel = processor();
    let host_origin_ns = 5_000_000_000u64;
    let mut estimates = Vec::new();
    for (t, bytes) in frames() {
        // Timely delivery (2 ms after acquisition), except that everything acquired
        // between 1.5 s and 2.0 s is held back by a link stall and arrives at 2.0 s + 2 ms.
        let arrival_s = if (1.5..2.0).contains(&t) {
            2.002
        } else {
            t + 0.002
        };
        let now_ns = host_origin_ns + (arrival_s * 1e9) as u64;
        wheel.process_bytes(&bytes, now_ns, &mut |e| {
            if let WheelEvent::Estimate { published, .. } = e {
                estimates.push(*published);
            }
        });
    }
    assert!(estimates.len() >= 14);
    for e in &estimates {
        let t = e.sensor_time_s();
        let stale = e.flags & flags::STALE != 0;
        // A pass is complete some 20-40 ms after its entry; it is stale when that moment
        // sat in the stall for more than the 100 ms timeout. Around the stall's edges the
        // verdict depends on the exact completion time and is not checked.
        if (1.5..1.85).contains(&t) {
            assert!(stale && !e.is_valid(), "t {t}: {:#x}", e.flags);
        } else if !(1.45..2.0).contains(&t) {
            assert!(!stale, "t {t}: {:#x}", e.flags);
        }
    }
    assert!(wheel.counters().stale_estimates >= 1);
    // Sequence numbers stay contiguous through it.
    assert!(
        estimates
            .iter()
            .enumerate()
            .all(|(i, e)| e.sequence == i as u64)
    );
    assert_eq!(estimates[0].wheel, 2);
}

#[test]
fn a_reconnect_that_lost_samples_is_a_gap_not_a_bridge() {
    let mut wheel = processor();
    let frames = frames();
    let mut estimates = Vec::new();
    let mut feed = |wheel: &mut WheelProcessor, i: usize| {
        let (t, bytes) = &frames[i];
        wheel.process_bytes(bytes, (t * 1e9) as u64 + 1_000_000, &mut |e| {
            if let WheelEvent::Estimate { published, .. } = e {
                estimates.push(*published);
            }
        });
    };
    for i in 0..400 {
        feed(&mut wheel, i);
    }
    // Unplugged for 100 frames (0.34 s), replugged; the node kept counting.
    wheel.set_state(SourceState::Disconnected);
    for i in 500..frames.len() {
        feed(&mut wheel, i);
    }
    let first_after = estimates
        .iter()
        .find(|e| e.sensor_time_s() > frames[500].0)
        .unwrap();
    assert!(!first_after.is_valid(), "{:#x}", first_after.flags);
    assert_ne!(first_after.flags & flags::GAP, 0);
    let s = wheel.status(10_000_000_000);
    assert_eq!((s.gaps, s.missing_samples), (1, 100 * 27));
    // Sensor time stays on the node's clock through the reconnect.
    assert!(
        estimates
            .windows(2)
            .all(|w| w[1].sensor_time_ns > w[0].sensor_time_ns)
    );
}

#[test]
fn the_status_counts_every_reason_a_block_or_frame_is_discarded() {
    let mut wheel = processor();
    let frames = frames();
    let mut wire = Vec::new();
    for (i, (_, bytes)) in frames.iter().enumerate().take(200) {
        match i {
            // Frame 50 again right after itself: a duplicate.
            51 => wire.extend_from_slice(&frames[50].1),
            // Frame 60 held back until after frame 62: a gap, then a late frame.
            60 => continue,
            63 => wire.extend_from_slice(&frames[60].1),
            // A block whose first COBS code byte runs past its end.
            70 => wire.extend_from_slice(&[0x09, 0x01, 0x02, 0x00]),
            // A COBS-valid block far shorter than any frame.
            80 => wire.extend_from_slice(&[0x03, 0x01, 0x02, 0x00]),
            // More than the longest encoded frame without a delimiter.
            90 => wire.extend(std::iter::repeat_n(0x55u8, 300).chain([0])),
            _ => {}
        }
        wire.extend_from_slice(bytes);
    }
    wheel.process_bytes(&wire, 1_000_000_000, &mut |_| {});
    let s = wheel.status(1_000_000_000);
    assert_eq!(s.duplicates, 1, "{s:?}");
    assert_eq!(s.late_frames, 1, "{s:?}");
    assert_eq!(s.cobs_errors, 1, "{s:?}");
    assert_eq!(s.length_errors, 2, "short and overlong: {s:?}");
    assert_eq!(s.crc_errors + s.format_errors, 0, "{s:?}");
    assert_eq!((s.gaps, s.missing_samples), (1, 27));
    assert_eq!(s.frames, 199, "duplicate and late frame are not in frames");
    assert_eq!(s.resyncs, 3, "every rejected block is a resync: {s:?}");
    assert_eq!((s.restarts, s.foreign_frames, s.evicted_streams), (0, 0, 0));
}

/// `bytes` re-encoded with `flags` added to the frame header.
fn with_frame_flags(bytes: &[u8], flags: FrameFlags) -> Vec<u8> {
    let mut decoder = Decoder::default();
    let (_, outcome) = decoder.push(bytes);
    let mut frame = outcome.unwrap().unwrap().frame;
    frame.header.flags = frame.header.flags | flags;
    let mut out = [0u8; tire_io::MAX_WIRE_FRAME_LEN];
    let n = frame.encode_wire(&mut out);
    out[..n].to_vec()
}

#[test]
fn each_source_flag_in_a_pass_flags_that_estimate_and_the_next_never_valid() {
    let clean_frames = frames();
    let clean = estimates_of(&mut trained_processor(), &clean_frames);
    // A VALID estimate in the middle of the run, and its successors.
    let k = clean.len() / 2;
    assert!(
        clean[k - 1..k + 3].iter().all(|e| e.is_valid()),
        "clean run"
    );
    // The frame holding the sample 5 ms after that pass's entry (inside the patch).
    let t_in_patch = clean[k].sensor_time_s() + 0.005;
    let hit = clean_frames
        .iter()
        .position(|(t, _)| *t >= t_in_patch)
        .unwrap();
    for (frame_flag, expected) in [
        (FrameFlags::SENSOR_FAULT, flags::SENSOR_FAULT),
        (FrameFlags::SOURCE_OVERRUN, flags::SENSOR_FAULT),
        (FrameFlags::ACCEL_SATURATED, flags::SATURATED),
        (FrameFlags::STRAIN_CLIPPED, flags::CLIPPED),
    ] {
        let mut faulty = clean_frames.clone();
        faulty[hit].1 = with_frame_flags(&faulty[hit].1, frame_flag);
        let got = estimates_of(&mut trained_processor(), &faulty);
        assert_eq!(got.len(), clean.len(), "{frame_flag:?}");
        let name = format!("{frame_flag:?}");
        for (i, (g, c)) in got.iter().zip(&clean).enumerate() {
            assert_eq!(g.sensor_time_ns, c.sensor_time_ns, "{name}: same passes");
            if i == k || i == k + 1 {
                // The pass itself, and the next, whose V is timed from its entry.
                assert!(!g.is_valid(), "{name}: estimate {i} {:#x}", g.flags);
                assert_ne!(g.flags & expected, 0, "{name}: estimate {i} {:#x}", g.flags);
            } else {
                assert_eq!(g.flags, c.flags, "{name}: estimate {i} untouched");
            }
        }
    }
}

#[test]
fn a_missed_pass_gives_an_implausible_period_counted_in_the_status() {
    // 40 km/h: above 30 km/h a doubled period is more than 1.2 g allows.
    let config = EncoderConfig {
        wheel: WheelPosition::REAR_LEFT,
        ..EncoderConfig::default()
    };
    let frames = frames_at(40.0, config, |_, raw| raw);
    let mut wheel = trained_processor();
    let clean = estimates_of(&mut trained_processor(), &frames);
    let k = clean.len() / 2;
    assert!(
        clean[k - 1..k + 2].iter().all(|e| e.is_valid()),
        "clean run"
    );
    // Hold the radial channel at its off-patch level through pass k's window: the
    // detector sees no pass there, so the next period spans two revolutions.
    let entry = clean[k].sensor_time_s();
    let mut level = [0i16; 3];
    let flattened = frames_at(40.0, config, |t, mut raw| {
        if t < entry - 0.02 {
            level = raw.accel_counts;
        } else if t < entry + 0.04 {
            raw.accel_counts = level;
        }
        raw
    });
    let got = estimates_of(&mut wheel, &flattened);
    assert_eq!(got.len(), clean.len() - 1, "one pass missed");
    let after = got.iter().position(|e| e.sensor_time_s() > entry).unwrap();
    let e = got[after];
    assert!(!e.is_valid(), "{:#x}", e.flags);
    assert_ne!(e.flags & flags::IMPLAUSIBLE_PERIOD, 0, "{:#x}", e.flags);
    // Re-anchored on the next good pair: the one after is VALID again.
    assert!(got[after + 1].is_valid(), "{:#x}", got[after + 1].flags);
    assert_eq!(wheel.status(0).implausible_periods, 1);
    assert_eq!(processor().status(0).implausible_periods, 0);
}

#[test]
fn garbage_bytes_do_not_keep_a_wheel_fresh() {
    let mut wheel = processor();
    let (_, bytes) = frames().swap_remove(0);
    wheel.process_bytes(&bytes, 1_000_000_000, &mut |_| {});
    // A babbling device: bytes keep coming, none forms a valid frame.
    for k in 1..=30u64 {
        let garbage = [0x55u8, 0xAA, 0x01, 0x7F, 0x00, 0x33, 0x00];
        wheel.process_bytes(&garbage, 1_000_000_000 + k * 10_000_000, &mut |_| {});
    }
    assert!(wheel.is_stale(1_300_000_000));
    assert!(wheel.decoder_stats().resyncs > 0);
}

#[test]
fn a_wheel_is_stale_when_no_frame_arrived_for_the_timeout() {
    let mut wheel = processor();
    assert!(wheel.is_stale(0), "never received anything");
    let (_, bytes) = frames().swap_remove(0);
    wheel.process_bytes(&bytes, 1_000_000_000, &mut |_| {});
    assert!(!wheel.is_stale(1_100_000_000));
    assert!(wheel.is_stale(1_100_000_001));
    let status = wheel.status(1_200_000_000);
    assert_eq!((status.stale, status.frames, status.configured), (1, 1, 1));
    assert_eq!(status.source_state, SourceState::Streaming as u32);
}
