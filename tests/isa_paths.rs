//! The chain on AVX2 (where this CPU has it) against the chain on the build's baseline
//! instruction set (`tire_dsp::isa::set_vector_extensions(false)`): the same passes and the
//! same estimates, bit for bit, on simulated runs (tire-sim, nuisance on) at low and high
//! speed, with snow patches and damaged samples. On a CPU without AVX2 both runs take the
//! baseline and the test says so.
//!
//! One test in this binary: the switch is process-wide (it changes no result by design, but
//! the comparison needs each run to take the path it names).

use tire_dsp::isa::{Isa, set_vector_extensions};
use tire_dsp::{ChainConfig, EdgeConfig, FeatureChain, Sample};
use tire_nn::{Estimator, Model};
use tire_sim::{Road, Scenario, Simulator, kmh_to_mps};

/// `seconds` at `kmh` on cement with a 5 m fresh-snow patch every 25 m, as chain samples;
/// every 7919th sample damaged in turn: NaN, +∞ strain, a 1e6 m/s² spike, saturated.
fn run(kmh: f64, seconds: f64, seed: u64) -> Vec<Sample> {
    let v = kmh_to_mps(kmh);
    let road = Road::snow_patches(10.0, 5.0, 25.0, v * seconds).unwrap();
    let scenario = Scenario::constant(v, road, seconds, seed);
    Simulator::new(&scenario)
        .unwrap()
        .enumerate()
        .map(|(i, s)| {
            let mut x = Sample {
                radial_mps2: s.accel_mps2[2],
                strain_ue: s.strain_ue,
                saturated: s.saturated,
                ..Default::default()
            };
            if i % 7919 == 7918 {
                match (i / 7919) % 4 {
                    0 => x.radial_mps2 = f32::NAN,
                    1 => x.strain_ue = f32::INFINITY,
                    2 => x.radial_mps2 = 1.0e6,
                    _ => x.saturated = true,
                }
            }
            x
        })
        .collect()
}

/// Every pass of the feature chain and every estimate, as text (`Debug` of each, with the
/// sample that completed it), in blocks of `block` samples, on the instruction set `isa`.
fn outputs(samples: &[Sample], config: &ChainConfig, block: usize, isa: bool) -> Vec<String> {
    set_vector_extensions(isa);
    let model = Model::builtin().unwrap();
    let mut chain = FeatureChain::new(config).unwrap();
    let mut estimator = Estimator::new(model.network, config).unwrap();
    let mut out = Vec::new();
    for (b, chunk) in samples.chunks(block).enumerate() {
        let at = b * block;
        chain.push_block(chunk, |j, p| out.push(format!("pass {} {p:?}", at + j)));
        estimator.push_block(chunk, |j, e| out.push(format!("estimate {} {e:?}", at + j)));
    }
    out
}

#[test]
fn avx2_and_the_baseline_give_the_same_passes_and_estimates_bit_for_bit() {
    let avx2 = set_vector_extensions(true);
    let radial_only = ChainConfig {
        edges: EdgeConfig {
            strain_edges: false,
            ..EdgeConfig::default()
        },
        ..ChainConfig::default()
    };
    let mut compared = 0;
    for (kmh, seconds, seed) in [(12.0, 12.0, 3), (50.0, 6.0, 4), (90.0, 4.0, 5)] {
        let samples = run(kmh, seconds, seed);
        for config in [ChainConfig::default(), radial_only] {
            for block in [74, 27, 500] {
                let fast = outputs(&samples, &config, block, true);
                let base = outputs(&samples, &config, block, false);
                assert!(fast.len() > 20, "{kmh} km/h: only {} outputs", fast.len());
                assert_eq!(fast, base, "{kmh} km/h, block {block}, {config:?}");
                compared += fast.len();
            }
        }
    }
    set_vector_extensions(true);
    eprintln!(
        "{compared} passes and estimates compared, {} against {}",
        avx2.name(),
        Isa::Baseline.name()
    );
}
