//! Layout 2 (radial + strain, 12-bit packed) against layout 1 on the same simulated drive,
//! through the whole chain: encoder → wire → decoder → estimator, and `tire sim --out`
//! (MCAP record) → replay → estimator. (Simulated data.)
//!
//! What layout 2 changes is stated in `docs/protocol.md` (section 7): the radial channel is
//! bit for bit that of layout 1; the strain is rounded to 1 µε instead of 0.5 µε. So:
//! - with layout-1 frames carrying the same 1-µε strain, every estimate is equal bit for bit
//!   (features, μ, confidence, flags): the packing itself loses nothing;
//! - against layout 1 at its own 0.5 µε, estimates differ only by what that rounding moves,
//!   bounded below from the quantisation step;
//! - a layout-2 recording replays to its recorded estimates bit for bit.

use std::path::{Path, PathBuf};
use std::process::Command;

use tire_dsp::{ChainConfig, Sample};
use tire_io::record::{Replay, ReplayItem};
use tire_io::records::EstimateRecord;
use tire_io::{Continuity, Decoder, Encoder, EncoderConfig, Frame, Layout, RawSample};
use tire_nn::{Estimator, FrictionEstimate, Model};
use tire_sim::{Scenario, Simulator};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn estimator() -> Estimator {
    let model = Model::load(repo().join("models/default.json")).unwrap();
    Estimator::new(model.network, &ChainConfig::default()).unwrap()
}

fn chain_sample(r: &RawSample) -> Sample {
    r.chain_sample(tire_io::FrameFlags::empty())
}

/// The drives: braking from 35 km/h over the paper's snow patch, and 6 s at 30 km/h across
/// it and on over cement.
fn scenarios() -> [Scenario; 2] {
    let mut constant = Scenario::paper_constant(30.0, 7);
    constant.duration_s = 6.0;
    [Scenario::paper_braking(35.0, 3), constant]
}

/// The node's samples of a drive, strain rounded as `strain_layout` rounds it, all three
/// axes kept.
fn drive(scenario: &Scenario, strain_layout: Layout) -> Vec<RawSample> {
    Simulator::new(scenario)
        .unwrap()
        .map(|s| RawSample {
            accel_counts: s.accel_counts,
            strain_counts: strain_layout.strain_counts_from_ue(s.strain_ue),
        })
        .collect()
}

/// Frames the samples in `layout` (full frames) and returns the bytes on the wire.
fn wire(samples: &[RawSample], layout: Layout) -> Vec<u8> {
    let mut enc = Encoder::new(EncoderConfig::full_frames(layout)).unwrap();
    let mut out = Vec::new();
    for s in samples {
        if let Some(f) = enc.push(*s) {
            out.extend_from_slice(f.as_bytes());
        }
    }
    if let Some(f) = enc.flush() {
        out.extend_from_slice(f.as_bytes());
    }
    out
}

/// Decodes the wire bytes (every frame must pass, in order) and runs the estimator.
fn estimates(bytes: &[u8], layout: Layout) -> (Vec<RawSample>, Vec<FrictionEstimate>) {
    let mut decoder = Decoder::default();
    let mut est = estimator();
    let mut samples = Vec::new();
    let mut out = Vec::new();
    // Odd chunks, as a serial line delivers them.
    for chunk in bytes.chunks(61) {
        for item in decoder.feed(chunk) {
            let d = item.expect("every frame decodes");
            assert!(matches!(
                d.continuity,
                Continuity::First | Continuity::InOrder
            ));
            assert_eq!(d.frame.layout(), layout);
            for raw in d.frame.samples() {
                samples.push(*raw);
                out.extend(est.push(chain_sample(raw)));
            }
        }
    }
    assert_eq!(
        decoder.stats().crc_errors + decoder.stats().format_errors,
        0
    );
    (samples, out)
}

fn assert_bit_identical(a: &[FrictionEstimate], b: &[FrictionEstimate]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.time_s.to_bits(), y.time_s.to_bits());
        assert_eq!(
            x.features.to_array().map(f32::to_bits),
            y.features.to_array().map(f32::to_bits)
        );
        assert_eq!(x.mu.to_bits(), y.mu.to_bits());
        assert_eq!(x.confidence.to_bits(), y.confidence.to_bits());
        assert_eq!(x.flags, y.flags);
    }
}

#[test]
fn layout_2_frames_give_layout_1_estimates_bit_for_bit_at_equal_strain_resolution() {
    let mut total = 0;
    for scenario in scenarios() {
        total += bit_for_bit(&drive(&scenario, Layout::Compact));
    }
    assert!(total >= 20, "{total} estimates");
}

fn bit_for_bit(samples: &[RawSample]) -> usize {
    let one = wire(samples, Layout::Full);
    let two = wire(samples, Layout::Compact);
    // 74 instead of 27 samples per notification-sized frame: 37 % of the bytes.
    assert!(
        two.len() * 100 < one.len() * 40,
        "{} vs {}",
        two.len(),
        one.len()
    );
    let (s1, e1) = estimates(&one, Layout::Full);
    let (s2, e2) = estimates(&two, Layout::Compact);
    assert_eq!(s1.len(), samples.len());
    assert_eq!(s2.len(), samples.len());
    for (a, b) in s1.iter().zip(&s2) {
        assert_eq!(a.accel_counts[2], b.accel_counts[2]);
        assert_eq!(a.strain_counts, b.strain_counts);
        assert_eq!(b.accel_counts[..2], [0, 0]);
    }
    assert!(e1.iter().any(|e| e.flags.is_valid()));
    assert_bit_identical(&e1, &e2);
    e1.len()
}

/// Largest |Δ| the strain rounding can make in a feature or μ between the two layouts.
struct Bounds {
    strain_peak_ue: f32,
    mu: f32,
    /// Patch entry (the records' `time_s`), s: within one sample period.
    entry_s: f64,
}

// The two layouts round the same µε value to 0.5 µε and to 1 µε: the samples differ by at
// most 0.25 + 0.5 = 0.75 µε. The strain peak is taken on the smoothed strain (a
// Savitzky–Golay window of 51, order 2, whose |coefficients| sum to about 1.3), so it moves by
// at most ~1 µε; 1.5 µε leaves room. The radial channel is identical; the strain also
// anchors the contact-patch edges, so a rounding can shift an edge by a sample now and then
// and with it the contact length and μ slightly. μ is allowed 0.005 (a fiftieth of the
// cement / snow difference); the test prints what it measured (about 10⁻⁴ on these drives).
const BOUNDS: Bounds = Bounds {
    strain_peak_ue: 1.5,
    mu: 0.005,
    entry_s: 1.0 / 8000.0,
};

#[test]
fn layout_2_estimates_stay_within_the_strain_quantisation_of_layout_1() {
    let mut e1 = Vec::new();
    let mut e2 = Vec::new();
    for scenario in scenarios() {
        let full = drive(&scenario, Layout::Full);
        e1.extend(estimates(&wire(&full, Layout::Full), Layout::Full).1);
        let compact = drive(&scenario, Layout::Compact);
        e2.extend(estimates(&wire(&compact, Layout::Compact), Layout::Compact).1);
    }
    assert_eq!(e1.len(), e2.len());
    assert!(e1.len() >= 20, "{} estimates", e1.len());
    let mut worst_peak = 0f32;
    let mut worst_mu = 0f32;
    let mut same_validity = 0;
    for (a, b) in e1.iter().zip(&e2) {
        assert_eq!(a.time_s, b.time_s, "estimates at the same revolution");
        worst_peak = worst_peak.max((a.features.strain_peak_ue - b.features.strain_peak_ue).abs());
        worst_mu = worst_mu.max((a.mu - b.mu).abs());
        same_validity += usize::from(a.flags.is_valid() == b.flags.is_valid());
    }
    eprintln!(
        "layout 1 vs 2, {} estimates: max |Δ strain peak| = {worst_peak:.3} µε, max |Δμ| = {worst_mu:.5}, validity agrees on {same_validity}",
        e1.len()
    );
    assert!(worst_peak <= BOUNDS.strain_peak_ue, "{worst_peak}");
    assert!(worst_mu <= BOUNDS.mu, "{worst_mu}");
    assert_eq!(same_validity, e1.len());
}

fn sim_out(dir: &Path, name: &str, layout: &str) -> PathBuf {
    let path = dir.join(name);
    let status = Command::new(env!("CARGO_BIN_EXE_tire"))
        .args(["sim", "--braking", "--speed-kmh", "35", "--seed", "3"])
        .args(["--wheels", "2", "--layout", layout])
        .arg("--out")
        .arg(&path)
        .arg("--model")
        .arg(repo().join("models/default.json"))
        .status()
        .unwrap();
    assert!(status.success());
    path
}

/// Replays a recording: its frames per wheel and its recorded estimates per wheel.
fn replay(path: &Path) -> (Vec<Vec<Frame>>, Vec<Vec<EstimateRecord>>) {
    let mut frames = vec![Vec::new(), Vec::new()];
    let mut recorded = vec![Vec::new(), Vec::new()];
    for item in Replay::open(path).unwrap() {
        match item.unwrap().item {
            ReplayItem::Frame(f) => frames[usize::from(f.header.wheel.0)].push(f),
            ReplayItem::Estimate(e) => recorded[usize::from(e.wheel)].push(e),
            ReplayItem::Features(_) => {}
        }
    }
    (frames, recorded)
}

#[test]
fn recorded_layout_2_runs_replay_bit_for_bit_and_match_layout_1_within_the_rounding() {
    let dir = tempfile::tempdir().unwrap();
    let one = sim_out(dir.path(), "one.mcap", "1");
    let mixed = sim_out(dir.path(), "mixed.mcap", "2,1");
    let (frames1, recorded1) = replay(&one);
    let (frames_mixed, recorded_mixed) = replay(&mixed);
    // FL is layout 2 in the mixed run, FR layout 1: both stored and replayed as recorded.
    assert!(
        frames_mixed[0]
            .iter()
            .all(|f| f.layout() == Layout::Compact)
    );
    assert!(frames_mixed[1].iter().all(|f| f.layout() == Layout::Full));
    assert_eq!(frames_mixed[0][0].samples().len(), 74);
    // The FR wheel of both runs is the same layout-1 stream, and so are its estimates.
    assert_eq!(frames1[1], frames_mixed[1]);
    assert_eq!(recorded1[1], recorded_mixed[1]);
    // FL, same drive in both layouts: the radial counts are identical sample for sample.
    let radial = |frames: &[Frame]| -> Vec<i16> {
        frames
            .iter()
            .flat_map(|f| f.samples().iter().map(|s| s.accel_counts[2]))
            .collect()
    };
    assert_eq!(radial(&frames1[0]), radial(&frames_mixed[0]));

    // Replaying the recorded layout-2 frames gives back the recorded estimates bit for bit.
    let rec = &recorded_mixed[0];
    assert!(rec.len() >= 5, "{} estimates", rec.len());
    let mut est = estimator();
    let replayed: Vec<_> = frames_mixed[0]
        .iter()
        .flat_map(|f| f.samples().to_vec())
        .filter_map(|raw| est.push(chain_sample(&raw)))
        .collect();
    assert_eq!(replayed.len(), rec.len());
    for (e, r) in replayed.iter().zip(rec) {
        assert_eq!(e.mu.to_bits(), r.mu.to_bits());
        assert_eq!(e.confidence.to_bits(), r.confidence.to_bits());
        assert_eq!(u32::from(e.flags.bits()), r.flags);
        assert_eq!(
            e.features.to_array().map(f32::to_bits),
            r.features.to_array().map(f32::to_bits)
        );
    }
    // And the recorded layout-1 and layout-2 estimates of FL agree within the rounding.
    assert_eq!(recorded1[0].len(), rec.len());
    for (a, b) in recorded1[0].iter().zip(rec) {
        // `time_s` is the refined patch entry, which the strain rounding may move a little.
        assert!(
            (a.time_s - b.time_s).abs() <= BOUNDS.entry_s,
            "{} vs {}",
            a.time_s,
            b.time_s
        );
        assert!((a.mu - b.mu).abs() <= BOUNDS.mu, "{} vs {}", a.mu, b.mu);
        assert!(
            (a.features.strain_peak_ue - b.features.strain_peak_ue).abs() <= BOUNDS.strain_peak_ue
        );
        assert_eq!(a.flag_names, b.flag_names);
    }
}
