//! Per-stage criterion benchmarks of the per-wheel chain, on simulated signals (tire-sim,
//! nuisance on; no public in-tire recording exists).
//!
//! Throughputs are per sample (`Elements` = samples), per pass, per call, per frame or per
//! byte, so criterion prints rates directly. `scripts/bench/run-all.sh` runs these with short
//! warm-up/measurement times and writes the medians into `docs/performance.md`.
//!
//! - `savgol/{direct_f64,direct_f32}/W`: streaming Savitzky–Golay (order 2) at windows
//!   11, 51, 201: a W-tap dot product per sample (grows with W).
//! - `savgol/direct_f64_block/W`: the float block form for whole arrays
//!   (`smooth_valid_vectorised`: taps outer, axpy over a block of outputs inner, symmetric
//!   taps folded), what the Python `savgol` runs on float input.
//! - `savgol/integer_sliding/W`: the fixed-window exact path (`SlidingSavGol<2>`), window
//!   moments slid by the O(p) recurrence, value and slope numerators evaluated in i64;
//!   streaming, one sample per call.
//! - `savgol/integer_block/W`: the same fixed-window path over a whole slice of counts
//!   (`SlidingSavGolCoeffs::value_valid`, "valid" part, scaled to f32 m/s²): the moments stay
//!   in registers for the whole block.
//! - `derivative/*`: value + slope from one fit (streaming), and the block slope.
//! - `edge_detector/*`: coarse detection, patch-scaled edge timing and bias correction fed from
//!   a pre-smoothed stream (history writes included).
//! - `feature_extractor/*`: the five features over one pass window.
//! - `inference/*`: the 5-7-1 net with scaling, clamping and confidence (`single`, `batch`:
//!   the fused load-time form; `reference`: the same prediction from the definitions).
//! - `decode/*`: COBS + CRC-32C + header checks of protocol v1 frames (27 samples each).
//! - `crc32c/*`: the CRC of one full frame (236 bytes) by the path the decoder takes
//!   (`frame_crc`: the CPU's CRC-32C instruction where present) and by the portable
//!   software path (`FRAME_CRC`, slice-by-16), in the same run.

mod common;
mod cpu_time;

use std::hint::black_box;

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use tire_dsp::{
    DEFAULT_MAX_WINDOW, DetectedPass, EdgeConfig, EdgeDetector, FeatureExtractor, FeatureVector,
    History, SavGol, SavGolCoeffs, SlidingSavGol, SlidingSavGolCoeffs,
};
use tire_io::protocol::{FRAME_CRC, MAX_FRAME_LEN, frame_crc};
use tire_io::{Decoder, WheelPosition};
use tire_nn::{Estimator, Prediction};

use common::{encode, network, simulated_counts, to_sample};
use cpu_time::ThreadCpuTime;

const WINDOWS: [usize; 3] = [11, 51, 201];
/// ADXL372 scale (100 mg per count), for the scaled integer block output.
const ADXL372_MPS2_PER_COUNT: f64 = 0.980665;
/// One second of signal per iteration of the per-sample benches.
const BLOCK_S: f64 = 1.0;

fn savgol(c: &mut Criterion<ThreadCpuTime>) {
    let counts = simulated_counts(50.0, BLOCK_S, 11);
    let radial_i16: Vec<i16> = counts.iter().map(|r| r.accel_counts[2]).collect();
    let radial_f32: Vec<f32> = counts.iter().map(|r| r.radial_mps2()).collect();
    let radial_f64: Vec<f64> = radial_f32.iter().map(|&x| f64::from(x)).collect();
    let n = counts.len() as u64;

    let mut g = c.benchmark_group("savgol");
    g.throughput(Throughput::Elements(n));
    for w in WINDOWS {
        let c64 = SavGolCoeffs::<f64, DEFAULT_MAX_WINDOW>::new(w, 2).unwrap();
        let mut s64 = SavGol::new(&c64);
        g.bench_with_input(BenchmarkId::new("direct_f64", w), &radial_f64, |b, x| {
            b.iter(|| {
                let mut acc = 0.0f64;
                for &v in x {
                    if let Some(y) = s64.push(&c64, v) {
                        acc += y;
                    }
                }
                black_box(acc)
            })
        });
        let c32 = SavGolCoeffs::<f32, DEFAULT_MAX_WINDOW>::new(w, 2).unwrap();
        let mut s32 = SavGol::new(&c32);
        g.bench_with_input(BenchmarkId::new("direct_f32", w), &radial_f32, |b, x| {
            b.iter(|| {
                let mut acc = 0.0f32;
                for &v in x {
                    if let Some(y) = s32.push(&c32, v) {
                        acc += y;
                    }
                }
                black_box(acc)
            })
        });
        // The chain's block path: bit for bit the streaming f32 outputs, eight side by side.
        let mut out32 = vec![0.0f32; radial_f32.len()];
        g.bench_with_input(
            BenchmarkId::new("direct_f32_block", w),
            &radial_f32,
            |b, x| {
                b.iter(|| {
                    let n = c32.smooth_valid(black_box(x), &mut out32);
                    black_box(out32[n / 2])
                })
            },
        );
        let mut out64 = vec![0.0f64; radial_f64.len()];
        g.bench_with_input(
            BenchmarkId::new("direct_f64_block", w),
            &radial_f64,
            |b, x| {
                b.iter(|| {
                    let n = c64.smooth_valid_vectorised(black_box(x), &mut out64);
                    black_box(out64[n / 2])
                })
            },
        );
        let cs = SlidingSavGolCoeffs::<2>::new(w).unwrap();
        let mut ss = SlidingSavGol::<2>::new(&cs).unwrap();
        g.bench_with_input(
            BenchmarkId::new("integer_sliding", w),
            &radial_i16,
            |b, x| {
                b.iter(|| {
                    let mut acc = 0i128;
                    for &v in x {
                        if let Some(o) = ss.push(&cs, v) {
                            acc = acc.wrapping_add(o.value.num).wrapping_add(o.slope.num);
                        }
                    }
                    black_box(acc)
                })
            },
        );
        let mut out = vec![0.0f32; radial_i16.len()];
        g.bench_with_input(BenchmarkId::new("integer_block", w), &radial_i16, |b, x| {
            b.iter(|| {
                let n = cs.value_valid(black_box(x), ADXL372_MPS2_PER_COUNT, &mut out);
                black_box(out[n / 2])
            })
        });
    }
    g.finish();
}

fn derivative(c: &mut Criterion<ThreadCpuTime>) {
    let counts = simulated_counts(50.0, BLOCK_S, 12);
    let radial_f32: Vec<f32> = counts.iter().map(|r| r.radial_mps2()).collect();
    let radial_f64: Vec<f64> = radial_f32.iter().map(|&x| f64::from(x)).collect();
    let n = counts.len() as u64;
    let mut g = c.benchmark_group("derivative");
    g.throughput(Throughput::Elements(n));

    let c32 = SavGolCoeffs::<f32, DEFAULT_MAX_WINDOW>::new(51, 2).unwrap();
    let mut s32 = SavGol::new(&c32);
    g.bench_function("value_and_slope_f32/51", |b| {
        b.iter(|| {
            let mut acc = 0.0f32;
            for &v in &radial_f32 {
                if let Some((y, d)) = s32.push_with_slope(&c32, v) {
                    acc += y + d;
                }
            }
            black_box(acc)
        })
    });
    let c64 = SavGolCoeffs::<f64, DEFAULT_MAX_WINDOW>::new(51, 2).unwrap();
    let mut s64 = SavGol::new(&c64);
    g.bench_function("value_and_slope_f64/51", |b| {
        b.iter(|| {
            let mut acc = 0.0f64;
            for &v in &radial_f64 {
                if let Some((y, d)) = s64.push_with_slope(&c64, v) {
                    acc += y + d;
                }
            }
            black_box(acc)
        })
    });
    let mut out = vec![0.0f32; radial_f32.len()];
    g.bench_function("slope_block_f32/51", |b| {
        b.iter(|| black_box(c32.slope_valid(black_box(&radial_f32), &mut out)))
    });
    g.finish();
}

/// A simulated stream already smoothed and aligned the way `FeatureChain` aligns it: index
/// `i` holds raw, smoothed (SG 51/2) and strain of the same instant.
struct Aligned {
    raw: Vec<f32>,
    smooth: Vec<f32>,
    strain: Vec<f32>,
    /// First aligned index (the smoothing lag).
    first: usize,
}

fn aligned(speed_kmh: f64, duration_s: f64, seed: u64) -> Aligned {
    let counts = simulated_counts(speed_kmh, duration_s, seed);
    let raw: Vec<f32> = counts.iter().map(|r| r.radial_mps2()).collect();
    let strain: Vec<f32> = counts.iter().map(|r| r.strain_ue()).collect();
    let coeffs = SavGolCoeffs::<f32, DEFAULT_MAX_WINDOW>::new(51, 2).unwrap();
    let m = coeffs.delay_samples();
    let mut valid = vec![0.0f32; raw.len()];
    let k = coeffs.smooth_valid(&raw, &mut valid);
    // smooth[i] is the smoothed value at raw[i]; defined for m <= i < m + k.
    let mut smooth = vec![f32::NAN; raw.len()];
    smooth[m..m + k].copy_from_slice(&valid[..k]);
    Aligned {
        raw: raw[..m + k].to_vec(),
        smooth: smooth[..m + k].to_vec(),
        strain: strain[..m + k].to_vec(),
        first: m,
    }
}

fn detector() -> EdgeDetector {
    let chain = tire_dsp::ChainConfig::default();
    EdgeDetector::new(
        EdgeConfig::default(),
        chain.sample_rate_hz,
        chain.circumference_m,
    )
    .expect("default edge settings")
}

/// Runs the detector over the whole stream; returns the passes found.
fn detect(a: &Aligned, hist: &mut History, det: &mut EdgeDetector) -> Vec<DetectedPass> {
    let mut passes = Vec::new();
    for i in a.first..a.raw.len() {
        hist.record(i as u64, a.raw[i], a.smooth[i], a.strain[i]);
        if let Some(p) = det.advance(hist, i as u64) {
            passes.push(p);
        }
    }
    passes
}

fn edge_detector(c: &mut Criterion<ThreadCpuTime>) {
    let mut g = c.benchmark_group("edge_detector");
    for kmh in [20.0, 50.0] {
        let a = aligned(kmh, 4.0, 21);
        let passes = detect(&a, &mut History::new(), &mut detector()).len() as u64;
        assert!(
            passes > 0,
            "bench stream at {kmh} km/h has no detected pass"
        );
        let samples = (a.raw.len() - a.first) as u64;
        for (unit, elements) in [("per_sample", samples), ("per_pass", passes)] {
            g.throughput(Throughput::Elements(elements));
            g.bench_function(BenchmarkId::new(unit, format!("{kmh}kmh")), |b| {
                b.iter_batched_ref(
                    || (Box::new(History::new()), detector()),
                    |(hist, det)| black_box(detect(&a, hist, det).len()),
                    BatchSize::LargeInput,
                )
            });
        }
    }
    g.finish();
}

fn feature_extractor(c: &mut Criterion<ThreadCpuTime>) {
    let mut g = c.benchmark_group("feature_extractor");
    for kmh in [20.0, 50.0] {
        // One history's worth (8192 samples), so every detected window is still held.
        let a = aligned(kmh, 8150.0 / 8000.0, 31);
        let mut hist = Box::new(History::new());
        let passes: Vec<DetectedPass> = detect(&a, &mut hist, &mut detector())
            .into_iter()
            .filter(|p| p.window_complete && hist.holds(p.window_start, p.window_end))
            .collect();
        assert!(!passes.is_empty(), "no complete pass window at {kmh} km/h");
        g.throughput(Throughput::Elements(passes.len() as u64));
        let v = (kmh / 3.6) as f32;
        g.bench_function(BenchmarkId::new("per_pass", format!("{kmh}kmh")), |b| {
            b.iter(|| {
                let mut acc = FeatureVector::default();
                for p in &passes {
                    let f = FeatureExtractor.extract(
                        &hist,
                        p.window_start,
                        p.window_end,
                        p.patch.duration_s(),
                        Some(v),
                    );
                    acc.sigma_mps2 += f.sigma_mps2;
                }
                black_box(acc)
            })
        });
    }
    g.finish();
}

fn inference(c: &mut Criterion<ThreadCpuTime>) {
    let net = network();
    // Real feature vectors: what the chain produced on simulated runs at 20 and 50 km/h.
    let mut features = Vec::new();
    for kmh in [20.0, 50.0] {
        let mut est = Estimator::new(net, &tire_dsp::ChainConfig::default()).unwrap();
        for r in simulated_counts(kmh, 10.0, 41) {
            if let Some(e) = est.push(to_sample(&r)) {
                features.push(e.features);
            }
        }
    }
    assert!(!features.is_empty());
    let mut g = c.benchmark_group("inference");
    g.throughput(Throughput::Elements(1));
    let mut i = 0usize;
    g.bench_function("single", |b| {
        b.iter(|| {
            // Wrap by compare, not `%`: a 64-bit division per call would be part of the figure.
            i += 1;
            if i == features.len() {
                i = 0;
            }
            net.predict(black_box(&features[i]))
        })
    });
    // The same prediction written straight from the definitions (divisions, libm tanh/exp):
    // the pre-fusion implementation, as a same-run baseline for `single`.
    let mut i = 0usize;
    g.bench_function("reference", |b| {
        b.iter(|| {
            i += 1;
            if i == features.len() {
                i = 0;
            }
            net.predict_reference(black_box(&features[i].to_array()))
        })
    });
    const BATCH: usize = 1024;
    let batch: Vec<FeatureVector> = features.iter().cycle().take(BATCH).copied().collect();
    let mut out = vec![Prediction::default(); BATCH];
    g.throughput(Throughput::Elements(BATCH as u64));
    g.bench_function(BenchmarkId::new("batch", BATCH), |b| {
        b.iter(|| {
            net.predict_batch(black_box(&batch), &mut out).unwrap();
            black_box(out[BATCH - 1].mu)
        })
    });
    g.finish();
}

fn decode(c: &mut Criterion<ThreadCpuTime>) {
    let counts = simulated_counts(50.0, BLOCK_S, 51);
    let frames = encode(&counts, 1, WheelPosition::FRONT_LEFT);
    let wire: Vec<u8> = frames.concat();
    let mut g = c.benchmark_group("decode");
    let run = |b: &mut criterion::Bencher<'_, ThreadCpuTime>| {
        b.iter_batched_ref(
            Decoder::default,
            |d| {
                let mut samples = 0usize;
                for f in d.feed(black_box(&wire)).flatten() {
                    samples += f.frame.samples().len();
                }
                assert_eq!(samples, counts.len());
                samples
            },
            BatchSize::SmallInput,
        )
    };
    g.throughput(Throughput::Elements(frames.len() as u64));
    g.bench_function("per_frame", &run);
    g.throughput(Throughput::Bytes(wire.len() as u64));
    g.bench_function("per_byte", &run);
    g.finish();
}

fn crc(c: &mut Criterion<ThreadCpuTime>) {
    let frame: Vec<u8> = (0..MAX_FRAME_LEN as u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8)
        .collect();
    let mut g = c.benchmark_group("crc32c");
    g.throughput(Throughput::Bytes(frame.len() as u64));
    g.bench_function("frame_crc", |b| b.iter(|| frame_crc(black_box(&frame))));
    g.bench_function("software", |b| {
        b.iter(|| FRAME_CRC.checksum(black_box(&frame)))
    });
    g.finish();
}

criterion_group! {
    name = stages;
    config = cpu_time::criterion();
    targets = savgol, derivative, edge_detector, feature_extractor, inference, decode, crc
}
criterion_main!(stages);
