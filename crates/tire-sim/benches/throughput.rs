//! Simulator throughput: samples per second of the streaming iterator (criterion reports
//! the median time per 8000-sample second of signal; throughput in elements/s).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use tire_sim::{Road, Scenario, Simulator, SurfaceKind, kmh_to_mps};

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("tire_sim");
    group.throughput(Throughput::Elements(8000));
    for (name, scenario) in [
        (
            "constant_50kmh_cement",
            Scenario::constant(kmh_to_mps(50.0), Road::uniform(SurfaceKind::Cement), 1.0, 1),
        ),
        ("paper_braking_35kmh", {
            let mut s = Scenario::paper_braking(35.0, 1);
            s.duration_s = 1.0;
            s
        }),
    ] {
        group.bench_function(name, |b| {
            b.iter(|| {
                let mut sim = Simulator::new(&scenario).unwrap();
                let mut acc = 0i64;
                for s in sim.by_ref() {
                    acc += i64::from(s.accel_counts[2]);
                }
                black_box((acc, sim.take_passes().len()))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
