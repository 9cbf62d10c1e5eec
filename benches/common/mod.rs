//! Inputs shared by the criterion benches and the latency programs in `scripts/bench/`:
//! simulated sensor streams (tire-sim, nuisance on), the committed model, and framing.
//!
//! Every signal here is simulated: there is no public in-tire recording.
#![allow(dead_code)] // each bench target uses a different subset

use std::path::PathBuf;

use tire_dsp::Sample;
use tire_io::{Encoder, EncoderConfig, RawSample, WheelPosition};
use tire_nn::{Model, Network};
use tire_sim::{Road, Scenario, Simulator, kmh_to_mps};

/// Sample rate of every bench stream, Hz (docs/method.md §2).
pub const SAMPLE_RATE_HZ: f64 = 8000.0;

/// Cement with a 10 m fresh-snow patch every 40 m, the first at 30 m, so a long run keeps
/// exercising surface changes instead of settling on cement.
pub fn patchy_road(length_m: f64) -> Road {
    Road::snow_patches(30.0, 10.0, 40.0, length_m).expect("valid snow patches")
}

/// `duration_s` of one simulated wheel at a constant `speed_kmh` on [`patchy_road`], as the
/// node puts it on the wire (ADXL372 counts, strain in 0.5 µε counts).
pub fn simulated_counts(speed_kmh: f64, duration_s: f64, seed: u64) -> Vec<RawSample> {
    let v = kmh_to_mps(speed_kmh);
    let scenario = Scenario::constant(v, patchy_road(v * duration_s), duration_s, seed);
    Simulator::new(&scenario)
        .expect("valid bench scenario")
        .map(|s| tire_io::sim::raw_sample(&s, tire_io::Layout::Full))
        .collect()
}

/// The chain's input for one wire sample, converted exactly as the daemon does
/// (`tire_io::RawSample::chain_sample`, here with no frame flags set).
#[inline]
pub fn to_sample(raw: &RawSample) -> Sample {
    raw.chain_sample(tire_io::FrameFlags::empty())
}

/// Hands `counts` on a daemon frame's worth (74) at a time, to be fed as the daemon feeds a
/// frame ([`push_frame`] does).
pub fn for_frame_blocks(counts: &[RawSample], f: impl FnMut(&[RawSample])) {
    counts.chunks(tire_io::MAX_SAMPLES_PER_FRAME).for_each(f);
}

/// One frame's counts through `est` as the daemon pushes a frame (`Estimator::push_samples`
/// on the frame's [`counts_block`]).
#[inline]
pub fn push_frame(
    est: &mut tire_nn::Estimator,
    frame: &[RawSample],
    on_estimate: impl FnMut(usize, tire_nn::FrictionEstimate),
) {
    est.push_samples(&counts_block(frame), on_estimate);
}

/// A frame's counts as a block of chain input, as a decoded frame hands them to the chain
/// (`tire_io::ChainBlock`, here with no frame flags set: the block converted in one pass,
/// each sample as [`to_sample`] makes it).
#[inline]
pub fn counts_block(frame: &[RawSample]) -> tire_io::ChainBlock<'_> {
    tire_io::ChainBlock {
        samples: frame,
        flags: tire_io::FrameFlags::empty(),
    }
}

/// Median of `v` (the mean of the middle two for an even count); NaN-free input.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Path of the committed model.
pub fn model_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/default.json")
}

/// The committed model's network (`models/default.json`).
pub fn network() -> Network {
    let path = model_path();
    Model::load(&path)
        .unwrap_or_else(|e| panic!("bench needs the committed model {}: {e}", path.display()))
        .network
}

/// Frames the samples like a node would (27 samples per BLE notification), one wire frame
/// (COBS + delimiter) per entry.
pub fn encode(samples: &[RawSample], node_id: u16, wheel: WheelPosition) -> Vec<Vec<u8>> {
    let mut encoder = Encoder::new(EncoderConfig {
        node_id,
        wheel,
        ..EncoderConfig::default()
    })
    .expect("default encoder config");
    let mut frames = Vec::new();
    for s in samples {
        if let Some(f) = encoder.push(*s) {
            frames.push(f.as_bytes().to_vec());
        }
    }
    if let Some(f) = encoder.flush() {
        frames.push(f.as_bytes().to_vec());
    }
    frames
}
