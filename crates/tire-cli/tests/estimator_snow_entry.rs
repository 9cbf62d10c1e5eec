//! The committed model through `tire_nn::Estimator` on simulated runs: ~0.75 on cement,
//! ~0.23 on snow, and the estimate follows the cement→snow entry within the run.

use std::path::PathBuf;

use tire_cli::trace;
use tire_dsp::ChainConfig;
use tire_nn::Model;
use tire_sim::{Scenario, SurfaceKind};

fn model() -> Model {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/default.json");
    Model::load(path).expect("models/default.json loads")
}

#[test]
fn braking_into_snow_reads_cement_then_snow() {
    let model = model();
    for seed in [3, 4] {
        let scenario = Scenario::paper_braking(35.0, seed);
        let t = trace::run(&scenario, model.network, &ChainConfig::default()).expect("trace");
        let entry = t
            .surface_changes
            .iter()
            .find(|(_, s)| *s == SurfaceKind::FreshSnow)
            .map(|(t, _)| *t)
            .expect("the run reaches the snow");
        let valid: Vec<_> = t
            .points
            .iter()
            .filter(|p| p.estimate.flags.is_valid())
            .collect();
        let cement: Vec<f32> = valid
            .iter()
            .filter(|p| {
                p.estimate.time_s < entry
                    && p.truth.is_some_and(|t| t.surface == SurfaceKind::Cement)
            })
            .map(|p| p.estimate.mu)
            .collect();
        let snow: Vec<f32> = t
            .points
            .iter()
            .filter(|p| p.truth.is_some_and(|t| t.surface == SurfaceKind::FreshSnow))
            .map(|p| p.estimate.mu)
            .collect();
        assert!(
            cement.len() >= 2,
            "seed {seed}: {} valid cement estimates",
            cement.len()
        );
        assert!(
            snow.len() >= 2,
            "seed {seed}: {} snow estimates",
            snow.len()
        );
        for mu in &cement {
            assert!((mu - 0.75).abs() < 0.05, "seed {seed}: cement μ̂ {mu}");
        }
        for mu in &snow {
            assert!((mu - 0.23).abs() < 0.05, "seed {seed}: snow μ̂ {mu}");
        }
        let r = trace::entry_response(&t, SurfaceKind::FreshSnow, 0.75, 0.23, 1.99).expect("entry");
        let revs = r.first_lag_revs.expect("a first snow estimate");
        // A snow pass must start after the entry and complete, so the lag is positive and
        // at most about one revolution plus the pass window.
        assert!(
            revs > 0.0 && revs < 1.6,
            "seed {seed}: lag {revs} revolutions"
        );
    }
}

#[test]
fn constant_speed_on_each_surface_gives_its_mu() {
    let model = model();
    for (surface, mu) in [
        (SurfaceKind::Cement, 0.75f32),
        (SurfaceKind::FreshSnow, 0.23),
    ] {
        for kmh in [15.0, 45.0] {
            let scenario = Scenario::constant(
                kmh / 3.6,
                tire_sim::Road::uniform(surface),
                8.0 * 1.99 / (kmh / 3.6),
                77,
            );
            let t = trace::run(&scenario, model.network, &ChainConfig::default()).expect("trace");
            let valid: Vec<f32> = t
                .points
                .iter()
                .filter(|p| p.estimate.flags.is_valid())
                .map(|p| p.estimate.mu)
                .collect();
            assert!(
                valid.len() >= 4,
                "{surface} {kmh} km/h: {} valid",
                valid.len()
            );
            let mean = valid.iter().sum::<f32>() / valid.len() as f32;
            assert!(
                (mean - mu).abs() < 0.03,
                "{surface} {kmh} km/h: mean μ̂ {mean}"
            );
        }
    }
}
