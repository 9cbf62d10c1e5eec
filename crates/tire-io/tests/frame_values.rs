//! A decoded frame as a block of chain input (`impl tire_dsp::Samples for Frame`): its
//! one-pass `values` must agree with its `sample`, the path it replaces (the trait's default
//! reads `sample` one at a time): the same values bit for bit, and a flag reported whenever
//! one of the samples read carries one, or the chain would drop that flag.

use proptest::prelude::*;
use tire_dsp::Samples;
use tire_io::protocol::{
    ACCEL_CLIP_COUNTS, DATA_ID_ADXL372_STRAIN, DATA_ID_RADIAL_STRAIN_PACKED, FrameHeader,
    PROTOCOL_VERSION,
};
use tire_io::{Frame, FrameFlags, RawSample, WheelPosition};

/// Counts that reach the clip checks' edges as well as everyday values.
fn count() -> impl Strategy<Value = i16> {
    prop_oneof![
        4 => -300i16..300,
        1 => any::<i16>(),
        1 => prop::sample::select(vec![
            i16::MIN,
            i16::MAX,
            ACCEL_CLIP_COUNTS,
            -ACCEL_CLIP_COUNTS,
            ACCEL_CLIP_COUNTS - 1,
            1 - ACCEL_CLIP_COUNTS,
        ]),
    ]
}

fn raw() -> impl Strategy<Value = RawSample> {
    (count(), count(), count(), count()).prop_map(|(x, y, z, s)| RawSample {
        accel_counts: [x, y, z],
        strain_counts: s,
    })
}

/// A frame of either layout with any flags (each flag byte's bits at random).
fn frame() -> impl Strategy<Value = Frame> {
    (
        prop::bool::ANY,
        any::<u8>(),
        prop::collection::vec(raw(), 1..=tire_io::MAX_SAMPLES_PER_FRAME),
    )
        .prop_filter_map(
            "a frame of its layout's length",
            |(packed, flags, samples)| {
                let header = FrameHeader {
                    version: PROTOCOL_VERSION,
                    data_id: if packed {
                        DATA_ID_RADIAL_STRAIN_PACKED
                    } else {
                        DATA_ID_ADXL372_STRAIN
                    },
                    node_id: 7,
                    wheel: WheelPosition::FRONT_LEFT,
                    flags: FrameFlags(flags),
                    sequence: 0,
                    sample_rate_hz: 8000,
                    first_sample: 0,
                    sample_count: 0,
                };
                Frame::new(header, &samples)
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn a_frames_values_are_its_samples_values_and_flags(
        f in frame(),
        from in 0.0f64..1.0,
        share in 0.0f64..=1.0,
    ) {
        let n = f.count();
        let start = ((from * n as f64) as usize).min(n - 1);
        let len = (((n - start) as f64 * share).ceil() as usize).clamp(1, n - start);
        let (mut radial, mut strain) = (vec![f32::NAN; len], vec![f32::NAN; len]);
        let flagged = f.values(start, &mut radial, &mut strain);
        let mut any_flag = false;
        for k in 0..len {
            let s = f.sample(start + k);
            prop_assert_eq!(radial[k].to_bits(), s.radial_mps2.to_bits());
            prop_assert_eq!(strain[k].to_bits(), s.strain_ue.to_bits());
            any_flag |= s.saturated | s.strain_clipped | s.source_fault;
        }
        // Exactly the flags of the samples read: a false alarm would only cost the chain a
        // second, per-sample reading, but a missed one would drop the flag.
        prop_assert_eq!(flagged, any_flag);
    }
}
