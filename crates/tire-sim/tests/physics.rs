//! Physics and contract tests of the simulator, each against its own ground truth or a
//! closed-form law (v²/r, C/v, μg, road position).

use tire_sim::{
    BrakeStart, Installation, Road, RoadSegment, STANDARD_GRAVITY_MPS2, Scenario, SimRun,
    Simulator, SpeedProfile, StopBehaviour, SurfaceKind, kmh_to_mps, simulate,
};

const G: f64 = STANDARD_GRAVITY_MPS2;

/// A scenario with vibration and sensor noise switched off (deterministic signal).
fn quiet(mut s: Scenario) -> Scenario {
    s.vibration.radial_rms_ref_mps2 = 0.0;
    s.sensor.noise_density_g_per_rthz = 0.0;
    s.sensor.strain_noise_ue = 0.0;
    s.without_nuisance()
}

fn omega2r(s: &Scenario, v: f64) -> f64 {
    let big_r = s.tire.rolling_radius_m();
    (v / big_r).powi(2) * s.tire.liner_radius_m
}

#[test]
fn same_seed_gives_bit_identical_runs_and_another_seed_does_not() {
    let s = Scenario::paper_constant(30.0, 42);
    let a = simulate(&s).unwrap();
    let b = simulate(&s).unwrap();
    assert_eq!(a, b);
    let bits = |r: &SimRun| -> Vec<u32> { r.radial_mps2.iter().map(|x| x.to_bits()).collect() };
    assert_eq!(bits(&a), bits(&b));
    let c = simulate(&s.clone().with_seed(43)).unwrap();
    assert_ne!(a.accel_counts, c.accel_counts);
    assert_ne!(a.params, c.params);
}

#[test]
fn streaming_iterator_and_collected_run_agree() {
    let s = Scenario::paper_braking(40.0, 5);
    let run = simulate(&s).unwrap();
    let mut sim = Simulator::new(&s).unwrap();
    let mut n = 0;
    let mut passes = Vec::new();
    while let Some(x) = sim.next() {
        assert_eq!(x.accel_mps2[2], run.radial_mps2[n]);
        assert_eq!(x.strain_ue, run.strain_ue[n]);
        n += 1;
        passes.extend(sim.take_passes());
    }
    assert_eq!(n, run.len());
    assert_eq!(passes, run.passes);
}

#[test]
fn accelerations_are_whole_counts_of_100_mg_and_clip_at_200_g() {
    // 100 km/h: ω²r ≈ 235 g, above the range everywhere off the patch.
    let s = Scenario::constant(
        kmh_to_mps(100.0),
        Road::uniform(SurfaceKind::Cement),
        0.5,
        3,
    );
    let lsb = s.sensor.lsb_mps2;
    let run = simulate(&s).unwrap();
    let mut clipped = 0;
    for i in 0..run.len() {
        for (axis, value) in [
            run.tangential_mps2[i],
            run.lateral_mps2[i],
            run.radial_mps2[i],
        ]
        .into_iter()
        .enumerate()
        {
            let c = run.accel_counts[i][axis];
            assert!(c.abs() <= 2000);
            assert_eq!(value, (f64::from(c) * lsb) as f32);
        }
        let at_rail = run.accel_counts[i].iter().any(|c| c.abs() == 2000);
        if run.saturated[i] {
            assert!(at_rail, "saturated sample {i} is not at the rail");
            clipped += 1;
        }
    }
    assert!(
        clipped > run.len() / 2,
        "only {clipped} clipped samples at 100 km/h"
    );
    // At 20 km/h nothing clips.
    let s = Scenario::paper_constant(20.0, 3);
    assert!(!simulate(&s).unwrap().saturated.iter().any(|&x| x));
}

#[test]
fn quantisation_error_is_at_most_half_a_count() {
    let s = quiet(Scenario::paper_constant(30.0, 9));
    let half = 0.5 * s.sensor.lsb_mps2 + 1e-4;
    let run = simulate(&s).unwrap();
    for i in 0..run.len() {
        let e = f64::from(run.radial_mps2[i]) - f64::from(run.radial_clean_mps2[i]);
        assert!(e.abs() <= half, "sample {i}: error {e}");
    }
}

#[test]
fn mean_radial_over_whole_revolutions_is_omega_squared_r() {
    // An inextensible liner turns through 2π per revolution whatever the patch does, so the
    // mean of u²κ over a revolution is ω²r exactly; gravity averages out.
    for kmh in [10.0, 30.0, 50.0] {
        for surface in [SurfaceKind::Cement, SurfaceKind::FreshSnow] {
            let v = kmh_to_mps(kmh);
            let mut s = quiet(Scenario::constant(v, Road::uniform(surface), 3.0, 1));
            s.initial_angle_rad = Some(-3.0);
            let run = simulate(&s).unwrap();
            let period = s.tire.rolling_circumference_m / v;
            let n = ((period * 4.0) * s.sample_rate_hz).round() as usize;
            let mean: f64 = run.radial_clean_mps2[..n]
                .iter()
                .map(|&x| f64::from(x))
                .sum::<f64>()
                / n as f64;
            let expected = omega2r(&s, v);
            assert!(
                (mean / expected - 1.0).abs() < 0.01,
                "{kmh} km/h {surface}: mean {mean} vs ω²r {expected}"
            );
        }
    }
}

#[test]
fn off_patch_level_is_omega_squared_r_plus_the_gravity_projection() {
    let v = kmh_to_mps(40.0);
    let mut s = quiet(Scenario::constant(
        v,
        Road::uniform(SurfaceKind::Cement),
        1.0,
        2,
    ));
    // Sensor at the top of the wheel at t = 0: radial = level·ω²r − g.
    s.initial_angle_rad = Some(std::f64::consts::PI - 1e-9);
    let first = Simulator::new(&s).unwrap().next().unwrap();
    let level = (f64::from(first.radial_clean_mps2) + G) / omega2r(&s, v);
    // The closure share raises the free level by L/(C − L) · share ≈ 2.6 % on cement.
    assert!((1.0..1.04).contains(&level), "level {level}");
}

#[test]
fn gravity_turns_once_per_revolution_with_plus_minus_one_g() {
    // At 1 km/h the centripetal level is 0.03 g: the radial channel is gravity, +1 g at the
    // bottom (the axis is up) and −1 g at the top; tangential is g sin φ.
    let v = kmh_to_mps(1.0);
    let s = quiet(Scenario::constant(
        v,
        Road::uniform(SurfaceKind::Cement),
        8.0,
        4,
    ));
    let run = simulate(&s).unwrap();
    let max = run
        .radial_clean_mps2
        .iter()
        .cloned()
        .fold(f32::MIN, f32::max) as f64;
    let min = run
        .radial_clean_mps2
        .iter()
        .cloned()
        .fold(f32::MAX, f32::min) as f64;
    let a_c = omega2r(&s, v);
    assert!((min - (-G + a_c)).abs() < 0.05 * G, "min {min}");
    assert!(max < G + 2.5 * a_c && max > G, "max {max}");
    let tmax = run.tangential_mps2.iter().cloned().fold(f32::MIN, f32::max) as f64;
    assert!((tmax - G).abs() < 0.1 * G, "tangential max {tmax}");
}

#[test]
fn pass_period_is_circumference_over_speed() {
    for kmh in [10.0, 35.0, 60.0] {
        let v = kmh_to_mps(kmh);
        let s = Scenario::constant(v, Road::uniform(SurfaceKind::Cement), 2.0, 8);
        let run = simulate(&s).unwrap();
        let period = s.tire.rolling_circumference_m / v;
        assert!(run.passes.len() >= 3);
        for w in run.passes.windows(2) {
            let dt = w[1].entry_s - w[0].entry_s;
            // Per-pass contact-length jitter (nuisance on) moves the entry by ΔL/2.
            let slack = 0.02 * 0.2 / v;
            assert!((dt - period).abs() < slack, "{kmh} km/h: {dt} vs {period}");
            assert!(
                (w[1].footprint_m - w[0].footprint_m - s.tire.rolling_circumference_m).abs() < 1e-9
            );
        }
        for p in &run.passes {
            // Entry to exit is the contact length rolled at the pass speed.
            let w = (p.exit_s - p.entry_s) * v;
            assert!(
                (w - f64::from(p.contact_length_m)).abs() < 1e-6,
                "{w} vs {}",
                p.contact_length_m
            );
            assert!((f64::from(p.speed_mps) - v).abs() < 1e-5);
        }
    }
}

#[test]
fn true_entry_and_exit_are_the_slope_extrema_of_the_clean_radial() {
    for (kmh, surface) in [
        (10.0, SurfaceKind::Cement),
        (30.0, SurfaceKind::FreshSnow),
        (50.0, SurfaceKind::Cement),
    ] {
        let v = kmh_to_mps(kmh);
        let s = quiet(Scenario::constant(v, Road::uniform(surface), 1.5, 6));
        let fs = s.sample_rate_hz;
        let run = simulate(&s).unwrap();
        let x = &run.radial_clean_mps2;
        for p in &run.passes {
            // Central difference at t_i = i/fs; parabolic refinement of the extremum.
            let slope = |i: usize| f64::from(x[i + 1]) - f64::from(x[i - 1]);
            let find = |t: f64, sign: f64| {
                let c = (t * fs).round() as usize;
                let (lo, hi) = (c.saturating_sub(40).max(1), (c + 40).min(x.len() - 2));
                let i = (lo..=hi)
                    .max_by(|&a, &b| (sign * slope(a)).total_cmp(&(sign * slope(b))))
                    .unwrap();
                let (a, b, cc) = (sign * slope(i - 1), sign * slope(i), sign * slope(i + 1));
                let d = a - 2.0 * b + cc;
                let frac = if d.abs() > 0.0 {
                    0.5 * (a - cc) / d
                } else {
                    0.0
                };
                (i as f64 + frac) / fs
            };
            let entry = find(p.entry_s, -1.0);
            let exit = find(p.exit_s, 1.0);
            // The clean radial is stored as f32: allow 0.1 sample.
            assert!(
                (entry - p.entry_s).abs() < 0.1 / fs,
                "{kmh} {surface}: entry {entry} vs {}",
                p.entry_s
            );
            assert!(
                (exit - p.exit_s).abs() < 0.1 / fs,
                "{kmh} {surface}: exit {exit} vs {}",
                p.exit_s
            );
        }
    }
}

#[test]
fn braking_decelerates_at_mu_g_of_the_surface_under_the_tire() {
    let s = Scenario::paper_braking(50.0, 10).without_nuisance();
    let run = simulate(&s).unwrap();
    let fs = s.sample_rate_hz;
    let mut checked = [0usize; 2];
    // Speeds are f32: difference over 80 samples (10 ms) to stay clear of rounding.
    const K: usize = 80;
    for i in K + 1..run.len() {
        let a = (f64::from(run.speed_mps[i - K]) - f64::from(run.speed_mps[i])) * fs / K as f64;
        let braking = run.speed_mps[i - K] < run.speed_mps[i - K - 1];
        if !braking || run.surface[i] != run.surface[i - K] || run.speed_mps[i] <= 0.0 {
            continue;
        }
        let mu = s.surfaces.get(run.surface[i]).mu;
        assert!(
            (a / (mu * G) - 1.0).abs() < 1e-3,
            "sample {i}: {a} vs {}",
            mu * G
        );
        checked[(run.surface[i] == SurfaceKind::FreshSnow) as usize] += 1;
    }
    assert!(checked[0] > 1000 && checked[1] > 500, "{checked:?}");
    // Speed never goes negative and the run ends at standstill.
    assert!(run.speed_mps.iter().all(|&v| v >= 0.0));
    assert!(*run.speed_mps.last().unwrap() < 0.01);
    assert!(run.len() < s.max_samples() as usize);
}

#[test]
fn braking_from_a_time_holds_at_standstill_when_asked() {
    let mut s =
        Scenario::constant(0.0, Road::uniform(SurfaceKind::Cement), 3.0, 1).without_nuisance();
    s.speed = SpeedProfile::Braking {
        initial_mps: 5.0,
        start: BrakeStart::AtTime { time_s: 0.5 },
        ramp_s: 0.2,
    };
    s.on_stop = StopBehaviour::Hold;
    let run = simulate(&s).unwrap();
    assert_eq!(run.len() as u64, s.max_samples());
    let fs = s.sample_rate_hz as usize;
    assert_eq!(run.speed_mps[fs / 2 - 1], 5.0);
    // The brake force rises over 0.2 s: half the deceleration at 0.6 s.
    let i = (0.6 * fs as f64) as usize;
    let a = f64::from(run.speed_mps[i] - run.speed_mps[i + 1]) * fs as f64;
    assert!((a / (0.5 * 0.75 * G) - 1.0).abs() < 0.01, "{a}");
    assert_eq!(*run.speed_mps.last().unwrap(), 0.0);
    assert!(run.speed_mps.iter().all(|&v| v >= 0.0));
}

#[test]
fn surface_changes_at_the_road_position_whatever_the_wheel_phase() {
    let v = kmh_to_mps(30.0);
    let mut phases = Vec::new();
    for seed in 0..6 {
        let s = Scenario::paper_constant(30.0, seed);
        let run = simulate(&s).unwrap();
        for i in 0..run.len() {
            let x = v * run.time_s[i];
            assert_eq!(run.surface[i], s.road.surface_at(x), "sample {i} at {x} m");
        }
        let first_snow = run
            .passes
            .iter()
            .find(|p| p.surface == SurfaceKind::FreshSnow)
            .unwrap();
        assert!((10.0..10.0 + s.tire.rolling_circumference_m).contains(&first_snow.footprint_m));
        for p in &run.passes {
            assert_eq!(p.surface, s.road.surface_at(p.footprint_m));
            assert_eq!(p.mu, run.params.unwrap().mu[p.surface.index()] as f32);
        }
        phases.push(first_snow.footprint_m);
    }
    phases.sort_by(f64::total_cmp);
    phases.dedup_by(|a, b| (*a - *b).abs() < 1e-3);
    assert!(
        phases.len() >= 5,
        "the sensor meets the snow at random phases: {phases:?}"
    );
}

#[test]
fn contact_length_is_nominal_without_nuisance_and_varies_within_range_with_it() {
    let cem = Road::new(vec![RoadSegment {
        start_m: 0.0,
        surface: SurfaceKind::Cement,
    }])
    .unwrap();
    let s = Scenario::constant(8.0, cem.clone(), 1.0, 0).without_nuisance();
    for p in simulate(&s).unwrap().passes {
        assert!((f64::from(p.contact_length_m) - 0.12).abs() < 1e-6);
    }
    let mut lengths = Vec::new();
    for seed in 0..40 {
        let s = Scenario::constant(8.0, cem.clone(), 0.6, seed);
        lengths.extend(
            simulate(&s)
                .unwrap()
                .passes
                .iter()
                .map(|p| f64::from(p.contact_length_m)),
        );
    }
    let min = lengths.iter().cloned().fold(f64::MAX, f64::min);
    let max = lengths.iter().cloned().fold(f64::MIN, f64::max);
    // ±15 % contact, ±10 % load and pressure (exponent 0.7), ±1 % per pass.
    assert!(min > 0.12 * 0.70 && max < 0.12 * 1.35, "{min} {max}");
    assert!(
        max / min > 1.2,
        "nuisance should spread the contact length: {min} {max}"
    );
}

#[test]
fn strain_peaks_inside_the_patch() {
    for surface in [SurfaceKind::Cement, SurfaceKind::FreshSnow] {
        let s =
            Scenario::constant(kmh_to_mps(30.0), Road::uniform(surface), 1.0, 3).without_nuisance();
        let fs = s.sample_rate_hz;
        let run = simulate(&s).unwrap();
        for p in &run.passes {
            let (a, b) = ((p.entry_s * fs) as usize, (p.exit_s * fs) as usize);
            let span = b - a;
            let window = a.saturating_sub(span)..(b + span).min(run.len());
            let peak = window
                .clone()
                .max_by(|&i, &j| run.strain_ue[i].abs().total_cmp(&run.strain_ue[j].abs()))
                .unwrap();
            assert!(
                (a..=b).contains(&peak),
                "{surface}: strain peak at {peak} outside [{a}, {b}]"
            );
            assert!(run.strain_ue[peak] > 0.0);
        }
    }
}

#[test]
fn snow_strain_factor_scales_the_strain_and_leaves_the_radial_channel_alone() {
    // The installation's snow strain factor moves the snow/cement strain ratio apart from
    // the radial dip (A_pp's ratio): the strain of a snow pass scales by it, the radial
    // samples stay bit for bit, and cement (factor 1 in the table) is untouched.
    let run_with = |surface, factor: f64| {
        let mut s = quiet(Scenario::constant(
            kmh_to_mps(30.0),
            Road::uniform(surface),
            1.0,
            5,
        ));
        Installation {
            snow_strain_factor: factor,
            ..Installation::default()
        }
        .apply(&mut s);
        simulate(&s).unwrap()
    };
    let peak = |run: &SimRun| run.strain_ue.iter().fold(0.0f32, |m, x| m.max(*x));
    let snow_1 = run_with(SurfaceKind::FreshSnow, 1.0);
    let snow_half = run_with(SurfaceKind::FreshSnow, 0.5);
    assert_eq!(snow_1.radial_mps2, snow_half.radial_mps2);
    let ratio = peak(&snow_half) / peak(&snow_1);
    assert!((ratio - 0.5).abs() < 1e-4, "snow strain peak ratio {ratio}");
    let cement_1 = run_with(SurfaceKind::Cement, 1.0);
    let cement_half = run_with(SurfaceKind::Cement, 0.5);
    assert_eq!(cement_1.strain_ue, cement_half.strain_ue);
    assert_eq!(cement_1.radial_mps2, cement_half.radial_mps2);
}

#[test]
fn vibration_grows_with_speed_and_is_damped_on_snow() {
    let rms = |surface, kmh| {
        let s =
            Scenario::constant(kmh_to_mps(kmh), Road::uniform(surface), 2.0, 4).without_nuisance();
        let run = simulate(&s).unwrap();
        let (mut sum, mut n) = (0.0, 0usize);
        for i in 0..run.len() {
            if run.in_patch[i] {
                let e = f64::from(run.radial_mps2[i] - run.radial_clean_mps2[i]);
                sum += e * e;
                n += 1;
            }
        }
        (sum / n as f64).sqrt()
    };
    let c20 = rms(SurfaceKind::Cement, 20.0);
    let c40 = rms(SurfaceKind::Cement, 40.0);
    let s20 = rms(SurfaceKind::FreshSnow, 20.0);
    assert!(c40 > 2.0 * c20, "{c40} vs {c20}");
    assert!(s20 < 0.5 * c20, "{s20} vs {c20}");
}

#[test]
fn invalid_scenarios_are_rejected_with_the_field_named() {
    let mut s = Scenario::paper_constant(20.0, 1);
    s.tire.liner_radius_m = -0.3;
    let e = Simulator::new(&s).unwrap_err().to_string();
    assert!(e.contains("tire.liner_radius_m"), "{e}");
    let mut s = Scenario::paper_constant(20.0, 1);
    s.sample_rate_hz = f64::NAN;
    assert!(
        Simulator::new(&s)
            .unwrap_err()
            .to_string()
            .contains("sample_rate_hz")
    );
}

/// Hour-long soak (release: `cargo test --release -p tire-sim -- --ignored soak`): the stream
/// stays bounded and the revolution period after an hour is still C/v (no phase drift).
#[test]
#[ignore = "one simulated hour; run in release"]
fn soak_one_hour_at_50_kmh_keeps_period_and_bounded_memory() {
    let v = kmh_to_mps(50.0);
    let mut s =
        Scenario::constant(v, Road::uniform(SurfaceKind::Cement), 3600.0, 77).without_nuisance();
    s.pass_buffer = 16;
    let mut sim = Simulator::new(&s).unwrap();
    let mut n = 0u64;
    for _ in sim.by_ref() {
        n += 1;
    }
    assert_eq!(n, s.max_samples());
    let period = s.tire.rolling_circumference_m / v;
    let expected_passes = (3600.0 / period) as u64;
    let total = sim.passes_dropped() + sim.pending_passes().len() as u64;
    assert!(
        total + 2 >= expected_passes && total <= expected_passes + 1,
        "{total} vs {expected_passes}"
    );
    assert!(sim.pending_passes().len() <= 16);
    let last: Vec<_> = sim.take_passes();
    for w in last.windows(2) {
        assert!(((w[1].entry_s - w[0].entry_s) - period).abs() < 1e-6);
    }
}

#[test]
fn cement_edge_pulses_reach_the_200_g_rail_only_above_55_kmh() {
    let clipped = |kmh: f64| {
        let s = Scenario::constant(kmh_to_mps(kmh), Road::uniform(SurfaceKind::Cement), 1.0, 2)
            .without_nuisance();
        simulate(&s)
            .unwrap()
            .saturated
            .iter()
            .filter(|&&x| x)
            .count()
    };
    assert_eq!(clipped(50.0), 0);
    assert!(clipped(70.0) > 0);
}
