//! When the edge detector emits a pass. Its work is spread so that no push carries more than
//! one of the exit's timing, the exit's correction, the entry's correction and the emission
//! (`tire_dsp::edges`); a pass comes out on its window's last sample unless those steps, one
//! push each, end later than that. These tests pin what that costs on a steady surface at
//! 10–50 km/h, on simulated signals (tire-sim, nuisance on): nothing, every pass comes out
//! on its window's last sample, its window whole and held.

use tire_dsp::{ChainConfig, DetectedPass, EdgeConfig, EdgeDetector, History, SavGolCoeffs};
use tire_sim::{Road, Scenario, Simulator, SurfaceKind, kmh_to_mps};

/// Each detected pass with the index of the push that returned it. The stream is smoothed
/// and aligned the way `FeatureChain` aligns it (index `i` holds raw, smoothed and strain of
/// one instant), so the indices are the detector's own.
fn emissions(scenario: &Scenario) -> Vec<(u64, DetectedPass)> {
    let samples: Vec<_> = Simulator::new(scenario).expect("valid scenario").collect();
    let raw: Vec<f32> = samples.iter().map(|s| s.accel_mps2[2]).collect();
    let chain = ChainConfig::default();
    let coeffs = SavGolCoeffs::<f32>::new(chain.smoothing_window, chain.smoothing_order).unwrap();
    let m = coeffs.delay_samples();
    let mut smooth = vec![0.0f32; raw.len()];
    let k = coeffs.smooth_valid(&raw, &mut smooth);
    let mut det = EdgeDetector::new(
        EdgeConfig::default(),
        scenario.sample_rate_hz as f32,
        scenario.tire.rolling_circumference_m as f32,
    )
    .expect("default edge settings");
    let mut hist: Box<History> = Box::default();
    let mut out = Vec::new();
    for i in m..m + k {
        hist.record(i as u64, raw[i], smooth[i - m], samples[i].strain_ue);
        if let Some(p) = det.advance(&hist, i as u64) {
            out.push((i as u64, p));
        }
    }
    out
}

/// Samples between each pass's window end and its emission (0: on its last sample).
fn delays(scenario: &Scenario) -> Vec<u64> {
    emissions(scenario)
        .iter()
        .map(|(at, p)| {
            assert!(
                *at + 1 >= p.window_end,
                "a pass came out at {at}, before its window ended at {}",
                p.window_end
            );
            at + 1 - p.window_end
        })
        .collect()
}

#[test]
fn on_a_steady_surface_at_10_to_50_kmh_every_pass_comes_out_on_its_windows_last_sample() {
    for surface in [SurfaceKind::Cement, SurfaceKind::FreshSnow] {
        for kmh in [10.0, 20.0, 30.0, 40.0, 50.0] {
            let scenario =
                Scenario::constant(kmh_to_mps(kmh), Road::uniform(surface), 8.0, 3 + kmh as u64);
            let d = delays(&scenario);
            assert!(d.len() > 10, "{surface:?} {kmh} km/h: {} passes", d.len());
            assert!(
                d.iter().all(|&x| x == 0),
                "{surface:?} {kmh} km/h: delays {d:?}"
            );
        }
    }
}

#[test]
fn every_emitted_window_is_whole_and_was_held() {
    let v = kmh_to_mps(35.0);
    for (at, p) in emissions(&Scenario::constant(
        v,
        Road::uniform(SurfaceKind::Cement),
        6.0,
        9,
    )) {
        assert!(p.window_complete, "pass at {at}: window incomplete");
        assert!(p.window_start < p.window_end && p.window_end <= at + 1);
    }
}
