//! Encoder and decoder throughput, both frame layouts. The decoder is compared with what four
//! wheels at 8 kHz put on the line (282 kB/s in layout 1, 106 kB/s in layout 2):
//! `cargo bench -p tire-io --bench codec`. Per layout, the time per second of four wheels is
//! the figure to compare (the bytes differ). The CRC paths are compared in benches/stages.rs
//! (`crc32c`).
//! `decode_stream` is the decode-speed figure of docs/performance.md: one simulated wheel
//! (tire-sim, 50 km/h, 1 s) in full frames of each layout, fed in one call, per byte; the
//! framer alone (no stream tracking, no copy of the frame out) is measured beside it:
//! `cargo bench -p tire-io --features sim --bench codec -- decode_stream`.

// Thread CPU time, as the workspace benches measure (the machine is shared).
#[path = "../../../benches/cpu_time/mod.rs"]
mod cpu_time;

use cpu_time::ThreadCpuTime;

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use tire_io::framer::Framer;
use tire_io::node::Pacing;
use tire_io::sim::sensor_node;
use tire_io::{Decoder, Encoder, EncoderConfig, Layout, RawSample, WheelPosition};
use tire_sim::{Scenario, Simulator};

/// One second of four interleaved wheels (8000 samples each), as wire bytes.
fn four_wheel_second(layout: Layout) -> Vec<u8> {
    let mut encoders: Vec<Encoder> = WheelPosition::CAR
        .iter()
        .map(|&wheel| {
            Encoder::new(EncoderConfig {
                wheel,
                ..EncoderConfig::full_frames(layout)
            })
            .unwrap()
        })
        .collect();
    let mut wire = Vec::new();
    for i in 0..8000u32 {
        for e in &mut encoders {
            let s = RawSample::from_si([1.0, -0.5, 300.0 + (i % 300) as f32], (i % 900) as f32);
            if let Some(f) = e.push(s) {
                wire.extend_from_slice(f.as_bytes());
            }
        }
    }
    for e in &mut encoders {
        if let Some(f) = e.flush() {
            wire.extend_from_slice(f.as_bytes());
        }
    }
    wire
}

fn decode(c: &mut Criterion<ThreadCpuTime>) {
    for (layout, name) in [
        (Layout::Full, "decode_4_wheels_1_s"),
        (Layout::Compact, "decode_4_wheels_1_s_layout2"),
    ] {
        decode_layout(c, layout, name);
    }
}

fn decode_layout(c: &mut Criterion<ThreadCpuTime>, layout: Layout, name: &str) {
    let wire = four_wheel_second(layout);
    let mut group = c.benchmark_group(name);
    group.throughput(Throughput::Bytes(wire.len() as u64));
    for chunk in [64usize, 4096] {
        group.bench_with_input(
            BenchmarkId::new("chunk_bytes", chunk),
            &chunk,
            |b, &chunk| {
                b.iter(|| {
                    let mut dec = Decoder::default();
                    let mut samples = 0usize;
                    for c in wire.chunks(chunk) {
                        for d in dec.feed(black_box(c)).flatten() {
                            samples += d.frame.samples().len();
                        }
                    }
                    assert_eq!(samples, 32_000);
                    samples
                })
            },
        );
    }
    group.finish();
}

/// One simulated second of one wheel at 50 km/h in full frames of `layout`, as wire bytes.
fn simulated_wire(layout: Layout) -> Vec<u8> {
    let mut scenario = Scenario::paper_constant(50.0, 11);
    scenario.duration_s = 1.0;
    let config = EncoderConfig::full_frames(layout);
    let mut wire = Vec::new();
    sensor_node(
        &mut wire,
        Pacing::Unpaced,
        [(config, Simulator::new(&scenario).unwrap())],
    )
    .unwrap()
    .run(None)
    .unwrap();
    wire
}

fn decode_stream(c: &mut Criterion<ThreadCpuTime>) {
    let mut group = c.benchmark_group("decode_stream");
    for (layout, name) in [(Layout::Full, "layout1"), (Layout::Compact, "layout2")] {
        let wire = simulated_wire(layout);
        group.throughput(Throughput::Bytes(wire.len() as u64));
        group.bench_function(BenchmarkId::new(name, "decoder"), |b| {
            b.iter_batched_ref(
                Decoder::default,
                |d| {
                    let mut samples = 0usize;
                    for f in d.feed(black_box(&wire)).flatten() {
                        samples += f.frame.samples().len();
                    }
                    assert_eq!(samples, 8000);
                    samples
                },
                BatchSize::SmallInput,
            )
        });
        group.bench_function(BenchmarkId::new(name, "framer"), |b| {
            b.iter_batched_ref(
                Framer::new,
                |framer| {
                    let mut samples = 0usize;
                    let mut rest = black_box(&wire[..]);
                    while !rest.is_empty() {
                        let (used, outcome) = framer.push(rest);
                        rest = &rest[used..];
                        if let Some(Ok(frame)) = outcome {
                            samples += frame.samples().len();
                        }
                    }
                    assert_eq!(samples, 8000);
                    samples
                },
                BatchSize::SmallInput,
            )
        });
    }
    group.finish();
}

fn encode(c: &mut Criterion<ThreadCpuTime>) {
    let mut group = c.benchmark_group("encode_1_wheel");
    group.throughput(Throughput::Elements(8000));
    group.bench_function("8000_samples", |b| {
        b.iter(|| {
            let mut enc = Encoder::new(EncoderConfig::default()).unwrap();
            let mut bytes = 0usize;
            for i in 0..8000u32 {
                let s = RawSample {
                    accel_counts: [1, -1, (i % 2000) as i16],
                    strain_counts: (i % 3000) as i16,
                };
                if let Some(f) = enc.push(black_box(s)) {
                    bytes += f.as_bytes().len();
                }
            }
            bytes
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = cpu_time::criterion();
    targets = decode_stream, decode, encode
}
criterion_main!(benches);
