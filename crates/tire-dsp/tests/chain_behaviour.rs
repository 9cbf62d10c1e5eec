//! FeatureChain behaviour on bad input and the feature definitions, on synthetic signals.

mod common;

use common::{FS, Shape, Synth, evaluate, generate, run_chain};
use tire_dsp::{ChainConfig, FeatureChain, Pass, PassFlags, Sample, SavGolCoeffs};

fn sample(r: f32) -> Sample {
    Sample {
        radial_mps2: r,
        strain_ue: 0.0,
        saturated: false,
        ..Default::default()
    }
}

fn synth(kmh: f64) -> (Synth, common::Run) {
    let s = Synth::new(kmh, Shape::Asymmetric);
    let run = generate(&s);
    (s, run)
}

#[test]
fn features_follow_their_documented_definitions() {
    // Recompute every feature from the raw samples with the scipy-checked f64 filter over the
    // documented pass window [entry − P, exit + P] and compare.
    let (_, run) = synth(30.0);
    let strain: Vec<f32> = (0..run.radial.len())
        .map(|i| 100.0 * ((i as f32) * 0.01).sin())
        .collect();
    let mut chain = FeatureChain::new(&ChainConfig::default()).unwrap();
    let mut passes = Vec::new();
    for (i, &r) in run.radial.iter().enumerate() {
        if let Some(p) = chain.push(Sample {
            radial_mps2: r,
            strain_ue: strain[i],
            saturated: false,
            ..Default::default()
        }) {
            passes.push(p);
        }
    }
    let sg = SavGolCoeffs::<f64>::new(51, 2).unwrap();
    let x: Vec<f64> = run.radial.iter().map(|&v| v as f64).collect();
    let mut y = vec![0.0; x.len() - 50];
    sg.smooth_valid(&x, &mut y);
    let smooth = |i: usize| y[i - 25];
    let checked = passes.iter().filter(|p| p.flags.trusted()).count();
    assert!(checked >= 10, "only {checked} trusted passes");
    for p in passes.iter().filter(|p| p.flags.trusted()) {
        let (e, xpos) = (p.patch.entry_s * FS, p.patch.exit_s * FS);
        let pw = (xpos - e).round() as usize;
        let a = e.floor() as usize - pw;
        let b = xpos.ceil() as usize + pw + 1;
        let (mut lo, mut hi, mut eps) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f32);
        let mut res = Vec::new();
        for i in a..b {
            lo = lo.min(smooth(i));
            hi = hi.max(smooth(i));
            eps = eps.max(strain[i].abs());
            res.push(x[i] - smooth(i));
        }
        let mean = res.iter().sum::<f64>() / res.len() as f64;
        let sigma = (res.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / res.len() as f64).sqrt();
        let period = p.patch.period_s.unwrap();
        let f = p.features;
        // Constant speed: the deceleration-aware speed equals circumference / period up to
        // the period jitter of the edge timing.
        let v = 1.99 / period;
        assert!(
            (f.speed_mps as f64 - v).abs() < 2e-3 * v,
            "V {} vs {v}",
            f.speed_mps
        );
        let w = (p.patch.exit_s - p.patch.entry_s) * f.speed_mps as f64;
        assert!((f.contact_length_m as f64 - w).abs() < 1e-6);
        assert!(
            (f.accel_pp_mps2 as f64 - (hi - lo)).abs() < 1e-3 * (hi - lo),
            "A_pp {} vs {}",
            f.accel_pp_mps2,
            hi - lo
        );
        assert!(
            (f.sigma_mps2 as f64 - sigma).abs() < 1e-3 * sigma,
            "sigma {} vs {sigma}",
            f.sigma_mps2
        );
        assert_eq!(f.strain_peak_ue, eps);
    }
}

#[test]
fn gravity_wobble_alone_makes_no_pass() {
    for kmh in [5.0, 10.0, 30.0, 60.0] {
        let v: f64 = kmh / 3.6;
        let c = v * v / common::RADIUS_M;
        let period = common::CIRCUMFERENCE_M / v;
        let mut rng = common::Rng::new(3);
        let radial: Vec<f32> = (0..(4.0 * FS) as usize)
            .map(|i| {
                let t = i as f64 / FS;
                (c + common::G * (2.0 * std::f64::consts::PI * t / period).cos()
                    + 3.0 * rng.normal()) as f32
            })
            .collect();
        assert!(
            run_chain(&radial, &ChainConfig::default()).is_empty(),
            "{kmh} km/h: pass from gravity alone"
        );
    }
}

#[test]
fn single_sample_spikes_neither_make_nor_break_passes() {
    let (s, mut run) = synth(30.0);
    let clean = evaluate(
        &run.truth,
        &run_chain(&run.radial, &ChainConfig::default()),
        s.duration_s,
    );
    let mut rng = common::Rng::new(11);
    for _ in 0..200 {
        let i = (rng.uniform() * run.radial.len() as f64) as usize;
        run.radial[i] += if rng.uniform() < 0.5 { -400.0 } else { 400.0 };
    }
    let st = evaluate(
        &run.truth,
        &run_chain(&run.radial, &ChainConfig::default()),
        s.duration_s,
    );
    assert_eq!((st.missed, st.spurious), (0, 0));
    assert_eq!(st.matched, clean.matched);
    let med = common::percentile(&st.errors, 0.5);
    assert!(med <= 1.0, "median edge error with spikes {med:.2} samples");
}

#[test]
fn clipped_and_saturated_passes_are_flagged() {
    let (_, run) = synth(50.0);
    let c = (50.0f64 / 3.6).powi(2) / common::RADIUS_M;
    // Clip just above the centripetal level: the edge pulses saturate.
    let clip = (c * 1.1) as f32;
    let config = ChainConfig {
        clip_level_mps2: clip,
        ..ChainConfig::default()
    };
    let mut chain = FeatureChain::new(&config).unwrap();
    let mut passes = Vec::new();
    for &r in &run.radial {
        let clipped = r.min(clip);
        if let Some(p) = chain.push(Sample {
            radial_mps2: clipped,
            strain_ue: 0.0,
            saturated: r > clip,
            ..Default::default()
        }) {
            passes.push(p);
        }
    }
    assert!(passes.len() > 10);
    for p in &passes {
        assert!(
            p.flags.contains(PassFlags::CLIPPED | PassFlags::SATURATED),
            "{:?}",
            p.flags
        );
        assert!(!p.flags.trusted());
    }
}

#[test]
fn a_gap_invalidates_only_the_revolution_it_touches() {
    let (_, run) = synth(30.0);
    let reference = run_chain(&run.radial, &ChainConfig::default());
    // Cut 200 samples out of the middle of the 10th pass, telling the chain.
    let (e, _) = (reference[9].patch.entry_s, reference[9].patch.exit_s);
    let cut = (e * FS) as usize + 20;
    let mut chain = FeatureChain::new(&ChainConfig::default()).unwrap();
    let mut passes: Vec<Pass> = Vec::new();
    for (i, &r) in run.radial.iter().enumerate() {
        if i == cut {
            chain.gap(200);
        }
        if (cut..cut + 200).contains(&i) {
            continue;
        }
        passes.extend(chain.push(sample(r)));
    }
    // Pass 9 is gone; pass 10's period spans the gap, so it has none; 11 on are as before.
    let near = |p: &Pass, q: &Pass| (p.patch.entry_s - q.patch.entry_s).abs() < 1e-3;
    assert!(
        !passes.iter().any(|p| near(p, &reference[9])),
        "the pass cut by the gap was emitted"
    );
    let p10 = passes
        .iter()
        .find(|p| near(p, &reference[10]))
        .expect("pass after the gap");
    assert!(p10.flags.contains(PassFlags::NO_PERIOD) && p10.patch.period_s.is_none());
    assert!(p10.flags.contains(PassFlags::NO_SPEED) && !p10.flags.trusted());
    for r in &reference[11..reference.len() - 1] {
        let p = passes
            .iter()
            .find(|p| near(p, r))
            .expect("later pass present");
        assert!(p.flags.trusted(), "{:?}", p.flags);
        assert!((p.features.speed_mps - r.features.speed_mps).abs() < 1e-3 * r.features.speed_mps);
    }
    for r in &reference[..9] {
        assert!(
            passes.iter().any(|p| near(p, r) && p == r),
            "passes before the gap unchanged"
        );
    }
}

#[test]
fn non_finite_input_is_flagged_not_propagated() {
    let (_, mut run) = synth(30.0);
    let reference = run_chain(&run.radial, &ChainConfig::default());
    let target = &reference[8];
    let i = ((target.patch.entry_s + target.patch.exit_s) * 0.5 * FS) as usize;
    run.radial[i] = f32::NAN;
    run.radial[i + 100] = f32::INFINITY;
    let passes = run_chain(&run.radial, &ChainConfig::default());
    assert_eq!(passes.len(), reference.len());
    for p in &passes {
        assert!(p.features.is_finite(), "{:?}", p.features);
        // The pass itself, and the next: its V is timed from the hit pass's entry.
        let hit = [target, &reference[9]]
            .iter()
            .any(|t| (p.patch.entry_s - t.patch.entry_s).abs() < 1e-3);
        assert_eq!(
            p.flags.contains(PassFlags::NON_FINITE),
            hit,
            "{:?}",
            p.flags
        );
    }
}

#[test]
fn any_f32_input_never_panics() {
    let mut chain = FeatureChain::new(&ChainConfig::default()).unwrap();
    let mut rng = common::Rng::new(5);
    let specials = [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::MAX,
        f32::MIN,
        f32::MIN_POSITIVE,
        -0.0,
        1e30,
    ];
    for i in 0..400_000u32 {
        let bits = rng.next_u64();
        let r = if i % 7 == 0 {
            specials[(bits % 8) as usize]
        } else {
            f32::from_bits(bits as u32)
        };
        let s = f32::from_bits((bits >> 32) as u32);
        if let Some(p) = chain.push(Sample {
            radial_mps2: r,
            strain_ue: s,
            saturated: bits & 1 == 1,
            ..Default::default()
        }) {
            assert!(!p.flags.trusted());
        }
        if i % 100_000 == 99_999 {
            chain.gap(u64::MAX / 4);
        }
    }
}

#[test]
fn external_speed_overrides_the_period() {
    let (_, run) = synth(20.0);
    let mut chain = FeatureChain::new(&ChainConfig::default()).unwrap();
    chain.set_external_speed(Some(5.0));
    let passes: Vec<Pass> = run
        .radial
        .iter()
        .filter_map(|&r| chain.push(sample(r)))
        .collect();
    assert!(passes.len() > 5);
    for p in &passes {
        assert_eq!(p.features.speed_mps, 5.0);
        assert!(p.flags.contains(PassFlags::EXTERNAL_SPEED));
        assert!(!p.flags.contains(PassFlags::NO_SPEED));
        let w = (p.patch.exit_s - p.patch.entry_s) * 5.0;
        assert!((p.features.contact_length_m as f64 - w).abs() < 1e-6);
    }
}

#[test]
fn first_pass_has_no_period_and_speed_comes_from_the_circumference() {
    let (s, run) = synth(40.0);
    let passes = run_chain(&run.radial, &ChainConfig::default());
    assert!(
        passes[0]
            .flags
            .contains(PassFlags::NO_PERIOD | PassFlags::NO_SPEED)
    );
    for p in &passes[1..] {
        let v = p.features.speed_mps as f64;
        assert!(
            (v / s.speed_mps - 1.0).abs() < 0.005,
            "V {v} vs {}",
            s.speed_mps
        );
    }
}

#[test]
fn invalid_configs_are_rejected_with_the_field() {
    use tire_dsp::ConfigError;
    let bad = |c: ChainConfig| FeatureChain::new(&c).err();
    let d = ChainConfig::default();
    assert_eq!(
        bad(ChainConfig {
            smoothing_window: 50,
            ..d
        }),
        Some(ConfigError::EvenWindow { window: 50 })
    );
    assert_eq!(
        bad(ChainConfig {
            smoothing_order: 51,
            ..d
        }),
        Some(ConfigError::OrderTooHigh {
            order: 51,
            window: 51
        })
    );
    assert!(matches!(
        bad(ChainConfig {
            sample_rate_hz: f32::NAN,
            ..d
        }),
        Some(ConfigError::SampleRate { .. })
    ));
    assert!(matches!(
        bad(ChainConfig {
            circumference_m: 0.0,
            ..d
        }),
        Some(ConfigError::Circumference { .. })
    ));
    assert!(matches!(
        bad(ChainConfig {
            smoothing_window: 257,
            ..d
        }),
        Some(ConfigError::WindowTooLarge { .. })
    ));
}

#[test]
fn every_setting_out_of_its_range_is_rejected_naming_its_path() {
    use tire_dsp::{ConfigError, EdgeConfig};
    let d = ChainConfig::default();
    let e = d.edges;
    let edges = |edges: EdgeConfig| ChainConfig { edges, ..d };
    let cases = [
        (
            ChainConfig {
                sample_rate_hz: -1.0,
                ..d
            },
            "sample_rate_hz",
        ),
        (
            ChainConfig {
                smoothing_window: 50,
                ..d
            },
            "smoothing_window",
        ),
        (
            ChainConfig {
                smoothing_order: 60,
                ..d
            },
            "smoothing_order",
        ),
        (
            ChainConfig {
                circumference_m: f32::INFINITY,
                ..d
            },
            "circumference_m",
        ),
        (
            ChainConfig {
                clip_level_mps2: 0.0,
                ..d
            },
            "clip_level_mps2",
        ),
        (
            ChainConfig {
                max_accel_mps2: f32::NAN,
                ..d
            },
            "max_accel_mps2",
        ),
        (
            edges(EdgeConfig {
                window_fraction: 0.0,
                ..e
            }),
            "edges.window_fraction",
        ),
        (
            edges(EdgeConfig {
                window_fraction: 1.5,
                ..e
            }),
            "edges.window_fraction",
        ),
        (
            edges(EdgeConfig {
                max_window: 254,
                ..e
            }),
            "edges.max_window",
        ),
        (edges(EdgeConfig { max_window: 5, ..e }), "edges.max_window"),
        (
            edges(EdgeConfig {
                max_window: 1025,
                ..e
            }),
            "edges.max_window",
        ),
        (
            edges(EdgeConfig {
                detect_fraction: 1.0,
                ..e
            }),
            "edges.detect_fraction",
        ),
        (
            edges(EdgeConfig {
                detect_fraction: f32::NAN,
                ..e
            }),
            "edges.detect_fraction",
        ),
        (
            edges(EdgeConfig {
                level_tau_fraction: -0.1,
                ..e
            }),
            "edges.level_tau_fraction",
        ),
    ];
    for (config, field) in cases {
        let err: ConfigError = config.validate().expect_err(field);
        assert_eq!(err.field(), field, "{err}");
        let from_new = FeatureChain::new(&config).err().map(|e| e.field());
        assert_eq!(from_new, Some(field), "FeatureChain::new checks the same");
        if field.starts_with("edges.") {
            assert!(err.to_string().starts_with(field), "{err}");
        }
    }
    // The bounds themselves are accepted.
    for config in [
        edges(EdgeConfig {
            window_fraction: 1.0,
            ..e
        }),
        edges(EdgeConfig { max_window: 7, ..e }),
        edges(EdgeConfig {
            max_window: tire_dsp::MAX_EDGE_WINDOW,
            ..e
        }),
        edges(EdgeConfig {
            level_tau_fraction: 1.0,
            ..e
        }),
    ] {
        assert_eq!(config.validate(), Ok(()), "{config:?}");
    }
}

/// The chain over `radial` with `mark(i, sample)` applied to each sample first.
fn run_marked(radial: &[f32], mut mark: impl FnMut(usize, &mut Sample)) -> Vec<Pass> {
    let mut chain = FeatureChain::new(&ChainConfig::default()).unwrap();
    radial
        .iter()
        .enumerate()
        .filter_map(|(i, &r)| {
            let mut s = sample(r);
            mark(i, &mut s);
            chain.push(s)
        })
        .collect()
}

#[test]
fn each_source_condition_in_a_window_flags_that_pass_and_the_next_only() {
    let (_, run) = synth(30.0);
    let reference = run_chain(&run.radial, &ChainConfig::default());
    let k = 8;
    let t = &reference[k];
    let inside = ((t.patch.entry_s + t.patch.exit_s) * 0.5 * FS) as usize;
    type Mark = fn(&mut Sample);
    let cases: [(Mark, PassFlags); 3] = [
        (|s| s.source_fault = true, PassFlags::SENSOR_FAULT),
        (|s| s.strain_clipped = true, PassFlags::CLIPPED),
        (|s| s.saturated = true, PassFlags::SATURATED),
    ];
    for (mark, flag) in cases {
        let passes = run_marked(&run.radial, |i, s| {
            if i == inside {
                mark(s);
            }
        });
        assert_eq!(passes.len(), reference.len());
        for (i, (p, r)) in passes.iter().zip(&reference).enumerate() {
            if i == k || i == k + 1 {
                assert!(
                    p.flags.contains(flag) && !p.flags.trusted(),
                    "{i}: {:?}",
                    p.flags
                );
            } else {
                assert!(!p.flags.contains(flag), "{i}: {:?}", p.flags);
                assert_eq!(p.flags.trusted(), r.flags.trusted(), "{i}: {:?}", p.flags);
            }
        }
    }
}

#[test]
fn a_condition_between_two_windows_flags_the_pass_whose_period_spans_it() {
    let (_, run) = synth(30.0);
    let reference = run_chain(&run.radial, &ChainConfig::default());
    let k = 8;
    // Half-way between passes k and k + 1: in no window, but inside pass k + 1's period.
    let between =
        ((reference[k].patch.exit_s + reference[k + 1].patch.entry_s) * 0.5 * FS) as usize;
    let passes = run_marked(&run.radial, |i, s| s.source_fault = i == between);
    for (i, p) in passes.iter().enumerate() {
        assert_eq!(p.flags.contains(PassFlags::SENSOR_FAULT), i == k + 1, "{i}");
    }
    // With an external speed, V does not rest on the period: only windows count.
    let mut chain = FeatureChain::new(&ChainConfig::default()).unwrap();
    chain.set_external_speed(Some(30.0 / 3.6));
    let external: Vec<Pass> = run
        .radial
        .iter()
        .enumerate()
        .filter_map(|(i, &r)| {
            let mut s = sample(r);
            s.source_fault = i == between;
            chain.push(s)
        })
        .collect();
    assert!(
        external
            .iter()
            .all(|p| !p.flags.contains(PassFlags::SENSOR_FAULT))
    );
}

#[test]
fn the_first_period_is_unverified_then_periods_are_checked() {
    let (_, run) = synth(40.0);
    let passes = run_chain(&run.radial, &ChainConfig::default());
    assert!(passes[0].flags.contains(PassFlags::NO_PERIOD));
    assert!(passes[1].flags.contains(PassFlags::UNVERIFIED_PERIOD));
    assert!(!passes[1].flags.trusted());
    for p in &passes[2..] {
        assert!(
            !p.flags
                .intersects(PassFlags::UNVERIFIED_PERIOD | PassFlags::IMPLAUSIBLE_PERIOD),
            "{:?}",
            p.flags
        );
    }
}

/// The passes of a synthetic run at `kmh`, and of the same run with pass `k` erased: the
/// signal held at its value before that pass's window through the window.
fn with_pass_missed(kmh: f64, k: usize) -> (Vec<tire_dsp::Pass>, Vec<tire_dsp::Pass>) {
    let (_, mut run) = synth(kmh);
    let reference = run_chain(&run.radial, &ChainConfig::default());
    let t = &reference[k];
    let (a, b) = (
        ((2.0 * t.patch.entry_s - t.patch.exit_s) * FS) as usize,
        ((2.0 * t.patch.exit_s - t.patch.entry_s) * FS) as usize,
    );
    let level = run.radial[a - 1];
    run.radial[a..b].fill(level);
    let passes = run_chain(&run.radial, &ChainConfig::default());
    (reference, passes)
}

#[test]
fn a_missed_pass_is_an_implausible_period_and_the_next_pair_re_anchors() {
    let k = 8;
    let (reference, passes) = with_pass_missed(40.0, k);
    assert_eq!(passes.len(), reference.len() - 1, "the pass is missed");
    let next = &passes[k];
    assert!((next.patch.entry_s - reference[k + 1].patch.entry_s).abs() < 1e-3);
    let ratio = next.patch.period_s.unwrap() / reference[k + 1].patch.period_s.unwrap();
    assert!((ratio - 2.0).abs() < 0.01, "two revolutions: {ratio}");
    assert!(next.flags.contains(PassFlags::IMPLAUSIBLE_PERIOD) && !next.flags.trusted());
    for p in &passes[k + 1..] {
        assert!(p.flags.trusted(), "re-anchored: {:?}", p.flags);
    }
}

/// At 20 km/h a missed pass halves V over two revolutions, which braking at 1.2 g could also
/// do, so the period check alone passes it; the edge detector's own judgement (the interval is
/// twice the last revolution period) must flag it, and the pass after it must take its speed
/// from its own period, not extrapolate from the halved one.
#[test]
fn a_missed_pass_at_20_kmh_is_flagged_and_the_next_speed_is_right() {
    let k = 6;
    let (reference, passes) = with_pass_missed(20.0, k);
    assert_eq!(passes.len(), reference.len() - 1, "the pass is missed");
    let next = &passes[k];
    assert!(
        next.flags.contains(PassFlags::IMPLAUSIBLE_PERIOD) && !next.flags.trusted(),
        "{:?}",
        next.flags
    );
    let after = &passes[k + 1];
    assert!(after.flags.trusted(), "{:?}", after.flags);
    let v_ref = reference[k + 2].features.speed_mps;
    assert!(
        (after.features.speed_mps - v_ref).abs() < 0.01 * v_ref,
        "V {} vs {v_ref}",
        after.features.speed_mps
    );
}
