//! `FeatureChain::push_block` and `Estimator::push_block` against the per-sample `push` they
//! replace in the daemon, the `tire` tool and the Python package: the same passes and the
//! same estimates, bit for bit, at the same sample, whatever the block sizes, on simulated
//! runs (tire-sim, nuisance on) damaged the way real streams are (non-finite samples,
//! saturation, clipped strain, source faults, gaps between blocks).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tire_dsp::{ChainConfig, FeatureChain, Sample, Values};
use tire_nn::{Estimator, Model};
use tire_sim::{Road, Scenario, Simulator, kmh_to_mps};

/// A cement road with a 6 m snow patch every 20 m, so passes on both surfaces and the change
/// between.
fn road(length_m: f64) -> Road {
    Road::snow_patches(12.0, 6.0, 20.0, length_m).unwrap()
}

/// One simulated run as chain samples, damaged at random places; and where gaps fall
/// (sample position, samples lost).
fn damaged_run(kmh: f64, seconds: f64, seed: u64) -> (Vec<Sample>, Vec<(usize, u64)>) {
    let v = kmh_to_mps(kmh);
    let scenario = Scenario::constant(v, road(v * seconds), seconds, seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xB10C);
    let samples: Vec<Sample> = Simulator::new(&scenario)
        .unwrap()
        .map(|s| {
            let mut x = Sample {
                radial_mps2: s.accel_mps2[2],
                strain_ue: s.strain_ue,
                saturated: s.saturated,
                ..Default::default()
            };
            match rng.random_range(0..30_000u32) {
                0 => x.radial_mps2 = f32::NAN,
                1 => x.strain_ue = f32::INFINITY,
                2 => x.saturated = true,
                3 => x.strain_clipped = true,
                4 => x.source_fault = true,
                5 => x.radial_mps2 = 1.0e6,
                // At or past the clip level but a reading the sensor can make: kept, flagged
                // CLIPPED (by the block ingest's fast path when nothing else is wrong).
                6 => x.radial_mps2 = -2500.0,
                7 => x.strain_ue = f32::NAN,
                _ => {}
            }
            x
        })
        .collect();
    let mut gaps = Vec::new();
    let mut at = rng.random_range(2000..12_000usize);
    while at < samples.len() {
        gaps.push((at, rng.random_range(1..3000u64)));
        at += rng.random_range(8000..30_000usize);
    }
    (samples, gaps)
}

/// Splits `0..len` into blocks of random sizes (1 to a few blocks of the chain's internal
/// size), cutting at every gap.
fn blocks(len: usize, gaps: &[(usize, u64)], seed: u64) -> Vec<(usize, usize)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut cuts: Vec<usize> = gaps.iter().map(|g| g.0).collect();
    let mut at = 0;
    while at < len {
        at += match rng.random_range(0..4u32) {
            0 => 1,
            1 => rng.random_range(1..64),
            2 => 64,
            _ => rng.random_range(65..400),
        };
        cuts.push(at.min(len));
    }
    cuts.sort_unstable();
    cuts.dedup();
    let mut out = Vec::new();
    let mut start = 0;
    for c in cuts {
        if c > start {
            out.push((start, c));
            start = c;
        }
    }
    out
}

fn gap_at(gaps: &[(usize, u64)], at: usize) -> Option<u64> {
    gaps.iter().find(|g| g.0 == at).map(|g| g.1)
}

#[test]
fn chain_blocks_give_the_passes_of_single_pushes_bit_for_bit() {
    let config = ChainConfig::default();
    let mut total = 0;
    for (k, (kmh, seconds)) in [(12.0, 16.0), (30.0, 4.0), (50.0, 4.0)].iter().enumerate() {
        let seed = 40 + k as u64;
        let (samples, gaps) = damaged_run(*kmh, *seconds, seed);
        let mut one = FeatureChain::new(&config).unwrap();
        let mut want = Vec::new();
        for (i, s) in samples.iter().enumerate() {
            if let Some(n) = gap_at(&gaps, i) {
                one.gap(n);
            }
            if let Some(p) = one.push(*s) {
                want.push(format!("{i} {p:?}"));
            }
        }
        let mut block = FeatureChain::new(&config).unwrap();
        let mut got = Vec::new();
        for (a, b) in blocks(samples.len(), &gaps, seed) {
            if let Some(n) = gap_at(&gaps, a) {
                block.gap(n);
            }
            block.push_block(&samples[a..b], |j, p| got.push(format!("{} {p:?}", a + j)));
        }
        assert!(want.len() > 10, "{kmh} km/h: only {} passes", want.len());
        assert_eq!(got, want, "{kmh} km/h");
        assert_eq!(block.sample_index(), one.sample_index());
        total += want.len();
    }
    assert!(total > 60);
}

#[test]
fn estimator_blocks_give_the_estimates_of_single_pushes_bit_for_bit() {
    let model = Model::builtin().unwrap();
    let config = ChainConfig::default();
    let (samples, gaps) = damaged_run(35.0, 5.0, 7);
    let mut one = Estimator::new(model.network, &config).unwrap();
    let mut want = Vec::new();
    for (i, s) in samples.iter().enumerate() {
        if let Some(n) = gap_at(&gaps, i) {
            one.gap(n);
        }
        if let Some(e) = one.push(*s) {
            want.push(format!("{i} {e:?}"));
        }
    }
    let mut block = Estimator::new(model.network, &config).unwrap();
    let mut got = Vec::new();
    let mut via_out = Vec::new();
    let mut third = Estimator::new(model.network, &config).unwrap();
    let mut out = [Default::default(); 4];
    for (a, b) in blocks(samples.len(), &gaps, 8) {
        if let Some(n) = gap_at(&gaps, a) {
            block.gap(n);
            third.gap(n);
        }
        block.push_block(&samples[a..b], |j, e| got.push(format!("{} {e:?}", a + j)));
        let n = third.block(&samples[a..b], &mut out);
        via_out.extend(out[..n].iter().map(|e| format!("{e:?}")));
    }
    assert!(want.len() > 10, "only {} estimates", want.len());
    assert_eq!(got, want);
    let bare: Vec<String> = want
        .iter()
        .map(|w| w.split_once(' ').unwrap().1.to_owned())
        .collect();
    assert_eq!(via_out, bare);
}

#[test]
fn value_arrays_give_the_passes_of_single_pushes_bit_for_bit() {
    // Two arrays of values (`Values`, the Python package's input) carry no flags: the run's
    // damage in them is the non-finite, absurd and clipped values alone.
    let config = ChainConfig::default();
    let (samples, _) = damaged_run(30.0, 6.0, 21);
    let radial: Vec<f64> = samples.iter().map(|s| f64::from(s.radial_mps2)).collect();
    let strain: Vec<f64> = samples.iter().map(|s| f64::from(s.strain_ue)).collect();
    let bare = |i: usize| Sample {
        radial_mps2: radial[i] as f32,
        strain_ue: strain[i] as f32,
        ..Default::default()
    };
    let mut one = FeatureChain::new(&config).unwrap();
    let want: Vec<String> = (0..samples.len())
        .filter_map(|i| one.push(bare(i)).map(|p| format!("{i} {p:?}")))
        .collect();
    let mut block = FeatureChain::new(&config).unwrap();
    let mut got = Vec::new();
    for (a, b) in blocks(samples.len(), &[], 22) {
        let values = Values {
            radial_mps2: &radial[a..b],
            strain_ue: &strain[a..b],
        };
        block.push_samples(&values, |j, p| got.push(format!("{} {p:?}", a + j)));
    }
    assert!(want.len() > 10, "only {} passes", want.len());
    assert_eq!(got, want);
    assert!(
        want.iter().any(|p| p.contains("NON_FINITE")) && want.iter().any(|p| p.contains("CLIPPED")),
        "the damage reaches the passes"
    );
}
