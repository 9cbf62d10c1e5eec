//! Calibration of the simulator against the paper's ratios (docs/method.md §4 and §5), measured the way the
//! product measures them: simulated radial acceleration and strain through
//! `tire_dsp::FeatureChain`, nuisance off. All data are simulated.
//!
//! `cargo test -p tire-friction --test calibration -- --nocapture` prints the table.

use tire_dsp::{ChainConfig, FeatureChain, Pass, PassFlags, Sample};
use tire_sim::{PassTruth, Road, Scenario, Simulator, SurfaceKind, kmh_to_mps};

/// A detected pass matched to the true pass it belongs to.
struct Matched {
    pass: Pass,
    truth: PassTruth,
}

/// Runs a scenario through the chain; matches every trusted detected pass to the true pass
/// whose [entry, exit] overlaps it.
fn run_chain(scenario: &Scenario) -> (Vec<Matched>, usize) {
    let mut sim = Simulator::new(scenario).expect("valid scenario");
    let config = ChainConfig {
        sample_rate_hz: scenario.sample_rate_hz as f32,
        circumference_m: scenario.tire.rolling_circumference_m as f32,
        ..ChainConfig::default()
    };
    let mut chain = FeatureChain::new(&config).expect("valid chain config");
    let mut detected = Vec::new();
    let mut truths = Vec::new();
    for s in sim.by_ref() {
        let sample = Sample {
            radial_mps2: s.accel_mps2[2],
            strain_ue: s.strain_ue,
            saturated: s.saturated,
            ..Default::default()
        };
        if let Some(p) = chain.push(sample) {
            detected.push(p);
        }
    }
    truths.extend(sim.take_passes());
    let mut matched = Vec::new();
    let mut untrusted = 0;
    for p in detected {
        if p.flags.intersects(PassFlags::UNTRUSTED) || p.flags.contains(PassFlags::NO_PERIOD) {
            untrusted += 1;
            continue;
        }
        if let Some(t) = truths
            .iter()
            .find(|t| p.patch.entry_s < t.exit_s && p.patch.exit_s > t.entry_s)
        {
            matched.push(Matched { pass: p, truth: *t });
        }
    }
    (matched, untrusted)
}

/// Means of the features over the passes of a steady run on one surface.
#[derive(Debug, Clone, Copy)]
struct Steady {
    sigma: f64,
    w_m: f64,
    a_pp: f64,
    eps: f64,
    w_true_m: f64,
    passes: usize,
}

fn steady(surface: SurfaceKind, speed_kmh: f64, seed: u64) -> Steady {
    let v = kmh_to_mps(speed_kmh);
    // Ten revolutions on one surface.
    let duration_s = 10.0 * 1.99 / v;
    let scenario =
        Scenario::constant(v, Road::uniform(surface), duration_s, seed).without_nuisance();
    let (m, _) = run_chain(&scenario);
    assert!(
        m.len() >= 6,
        "{surface} {speed_kmh} km/h: only {} passes",
        m.len()
    );
    let n = m.len() as f64;
    let mean = |f: &dyn Fn(&Matched) -> f64| m.iter().map(f).sum::<f64>() / n;
    Steady {
        sigma: mean(&|p| p.pass.features.sigma_mps2 as f64),
        w_m: mean(&|p| p.pass.features.contact_length_m as f64),
        a_pp: mean(&|p| p.pass.features.accel_pp_mps2 as f64),
        eps: mean(&|p| p.pass.features.strain_peak_ue as f64),
        w_true_m: mean(&|p| p.truth.contact_length_m as f64),
        passes: m.len(),
    }
}

fn table() -> Vec<(f64, Steady, Steady)> {
    [10.0, 20.0, 30.0, 40.0, 50.0]
        .into_iter()
        .map(|kmh| {
            let c = steady(SurfaceKind::Cement, kmh, 11);
            let s = steady(SurfaceKind::FreshSnow, kmh, 12);
            (kmh, c, s)
        })
        .collect()
}

fn print_table(rows: &[(f64, Steady, Steady)]) {
    println!(
        "km/h | sigma c / s (ratio) | W c / s mm (ratio) [true] | A_pp c / s (ratio) | eps c / s"
    );
    for (kmh, c, s) in rows {
        println!(
            "{kmh:4} | {:6.2} / {:5.2} ({:.3}) | {:6.1} / {:6.1} ({:.3}) [{:.1}/{:.1}] | {:7.1} / {:6.1} ({:.3}) | {:6.0} / {:5.0}  n={}/{}",
            c.sigma,
            s.sigma,
            s.sigma / c.sigma,
            c.w_m * 1e3,
            s.w_m * 1e3,
            s.w_m / c.w_m,
            c.w_true_m * 1e3,
            s.w_true_m * 1e3,
            c.a_pp,
            s.a_pp,
            s.a_pp / c.a_pp,
            c.eps,
            s.eps,
            c.passes,
            s.passes
        );
    }
}

#[test]
fn paper_ratios_hold_through_the_feature_chain() {
    let rows = table();
    print_table(&rows);
    let at = |kmh: f64| rows.iter().find(|r| r.0 == kmh).unwrap();
    let (_, c20, s20) = at(20.0);
    let (_, _, s10) = at(10.0);
    // Paper §3.1: sigma 60–70 % lower on snow at 20 km/h (15.4 vs 4.2); issue: 60–75 %.
    let reduction = 1.0 - s20.sigma / c20.sigma;
    assert!(
        (0.60..=0.75).contains(&reduction),
        "sigma reduction on snow at 20 km/h = {reduction:.3}"
    );
    // Paper: snow at 10 km/h below snow at 20 km/h (0.6 vs 4.2).
    assert!(
        s10.sigma < s20.sigma,
        "snow sigma 10 km/h {} !< 20 km/h {}",
        s10.sigma,
        s20.sigma
    );
    for (kmh, c, s) in &rows {
        // Paper §3.3: W on snow +105.8 % (×2.06); tolerance ±10 %.
        let w_ratio = s.w_m / c.w_m;
        assert!(
            (2.06 * 0.9..=2.06 * 1.1).contains(&w_ratio),
            "{kmh} km/h: W ratio {w_ratio:.3}"
        );
        // Paper §3.2/§4.2: A_pp on snow about 30 % of cement; band 25–40 %.
        let a_ratio = s.a_pp / c.a_pp;
        assert!(
            (0.25..=0.40).contains(&a_ratio),
            "{kmh} km/h: A_pp ratio {a_ratio:.3}"
        );
    }
}

#[test]
fn a_pp_collapses_within_one_revolution_at_snow_entry_when_braking_from_35_kmh() {
    // Paper §3.2, Fig. 7: 35 km/h braking, A_pp falls to about 30 % within one revolution.
    let mut ratios = Vec::new();
    for seed in 0..4 {
        let scenario = Scenario::paper_braking(35.0, 100 + seed).without_nuisance();
        let (m, _) = run_chain(&scenario);
        let cement: Vec<f64> = m
            .iter()
            .filter(|p| p.truth.surface == SurfaceKind::Cement && p.truth.footprint_m < 10.0)
            .map(|p| p.pass.features.accel_pp_mps2 as f64)
            .collect();
        let first_snow = m
            .iter()
            .find(|p| p.truth.surface == SurfaceKind::FreshSnow)
            .expect("a snow pass");
        let last_cement = *cement.last().expect("cement passes before the snow");
        let ratio = first_snow.pass.features.accel_pp_mps2 as f64 / last_cement;
        println!(
            "seed {seed}: last cement A_pp {last_cement:.1}, first snow {:.1} (x{ratio:.3}) at {:.3} s",
            first_snow.pass.features.accel_pp_mps2, first_snow.truth.entry_s
        );
        ratios.push(ratio);
    }
    for r in ratios {
        assert!(
            (0.2..=0.45).contains(&r),
            "first snow pass A_pp ratio {r:.3}"
        );
    }
}
