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
    for (v0, seed) in [
        (35.0, 3),
        (35.0, 4),
        (35.0, 5),
        (40.0, 6),
        (45.0, 7),
        (50.0, 8),
    ] {
        let scenario = Scenario::paper_braking(v0, seed);
        let t = trace::run(&scenario, model.network, &ChainConfig::default()).expect("trace");
        let entry = t
            .surface_changes
            .iter()
            .find(|(_, s)| *s == SurfaceKind::FreshSnow)
            .map(|(t, _)| *t)
            .expect("the run reaches the snow");
        let listing: Vec<String> = t
            .points
            .iter()
            .map(|p| {
                format!(
                    "t={:.3} entry={:.3} mu={:.3} truth={:?} flags={:#x}",
                    p.estimate.time_s,
                    p.estimate.patch.entry_s,
                    p.estimate.mu,
                    p.truth.map(|t| (t.surface, t.entry_s)),
                    p.estimate.flags.bits()
                )
            })
            .collect();
        let listing = listing.join("\n");
        let on = |surface: SurfaceKind| {
            t.points
                .iter()
                .filter(move |p| p.truth.is_some_and(|t| t.surface == surface))
        };
        // Every estimate the estimator stands behind (VALID) reads its surface: ~0.75 on
        // cement, ~0.23 on snow. Estimates it does not stand behind may be anything, but
        // they must be flagged — that is the contract the daemon publishes.
        for (surface, mu) in [
            (SurfaceKind::Cement, 0.75f32),
            (SurfaceKind::FreshSnow, 0.23),
        ] {
            for p in on(surface).filter(|p| p.estimate.flags.is_valid()) {
                assert!(
                    (p.estimate.mu - mu).abs() < 0.05,
                    "v0 {v0} seed {seed}: VALID μ̂ {} on {surface}\n{listing}",
                    p.estimate.mu
                );
            }
        }
        let valid_cement = on(SurfaceKind::Cement)
            .filter(|p| p.estimate.flags.is_valid() && p.estimate.time_s < entry)
            .count();
        let valid_snow = on(SurfaceKind::FreshSnow)
            .filter(|p| p.estimate.flags.is_valid())
            .count();
        assert!(
            valid_cement >= 2,
            "v0 {v0} seed {seed}: {valid_cement} valid cement estimates before the snow\n{listing}"
        );
        assert!(
            valid_snow >= 1,
            "v0 {v0} seed {seed}: no valid estimate on the snow\n{listing}"
        );
        let r = trace::entry_response(&t, SurfaceKind::FreshSnow, 0.75, 0.23, 1.99).expect("entry");
        let revs = r.first_lag_revs.expect("a first snow estimate");
        // A snow pass must start after the entry and complete, so the lag is positive and
        // at most about one revolution plus the pass window.
        assert!(
            revs > 0.0 && revs < 1.6,
            "v0 {v0} seed {seed}: lag {revs} revolutions"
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
