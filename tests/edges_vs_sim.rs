//! Contact-patch edges and the `W`/`V` features of `tire_dsp::FeatureChain` against tire-sim
//! ground truth. All data are simulated (nuisance parameters on: contact length, edge widths,
//! pulse geometry, vibration spectrum, noise, gain are drawn per run).
//!
//! Truth convention, as documented on `tire_sim::PassTruth`: `entry_s`/`exit_s` are the
//! instants of steepest fall/rise of the *noise-free, vibration-free* radial acceleration at
//! the leading/trailing edge, and `contact_length_m` is the road distance rolled between
//! them. That is the edge definition of docs/method.md §3 applied to the clean signal; the chain applies it
//! to the measured one (noise, tread-block tone, quantisation). Errors are in samples
//! (1 sample = 0.125 ms at 8 kHz).
//!
//! Which truth passes count: every pass whose whole pass window (patch ± one patch length)
//! lies inside the run after the smoothing warm-up — the chain cannot emit a pass before it
//! has seen it. In braking runs only passes at ≥ 10 km/h are required (the tested range).
//!
//! `cargo test -p tire-friction --test edges_vs_sim -- --nocapture` prints the table, with the
//! signed errors (detected − true) of entries and exits apart, where a bias shows.
//!
//! Diagnostic switches (environment variables, read by the test only): `EDGES_DIAG=1` prints
//! every pass, the Cramér–Rao bound of one edge time under the run's white sensor noise, and
//! the steepest point of the noise-free signal against the truth (the truth convention
//! checked: < 0.02 samples at constant speed); `EDGES_CLEAN=1` feeds the chain the noise-free,
//! vibration-free radial signal (method bias alone); `EDGES_TONE=x` / `EDGES_VIB=x` set the
//! tread-tone share / vibration rms of the constant-speed runs; `EDGES_FRAC=x` the edge
//! derivative window fraction. The assertions hold for the default runs only.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use tire_dsp::{ChainConfig, EdgeConfig, FeatureChain, Pass, Sample};
use tire_sim::{PassTruth, Road, RoadSegment, Scenario, Simulator, SurfaceKind, kmh_to_mps};

const FS: f64 = 8000.0;

#[derive(Debug, Default)]
struct Outcome {
    label: String,
    /// Revolutions in the run at the nominal speed (constant-speed runs).
    expected: usize,
    errors_samples: Vec<f64>,
    /// Signed entry and exit errors (detected − true), samples: a bias shows here.
    entry_signed: Vec<f64>,
    exit_signed: Vec<f64>,
    required: usize,
    missed: usize,
    spurious: usize,
    w_err_pct: Vec<f64>,
    v_err_pct: Vec<f64>,
    /// |detected / true patch duration − 1|, %, every matched pass (W = duration × V).
    dur_err_pct: Vec<f64>,
    /// Time from the true exit to the sample whose push returned the pass, ms (input time
    /// axis: the smoothing lag is included).
    emit_after_exit_ms: Vec<f64>,
}

fn percentile(v: &[f64], p: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.partial_cmp(b).unwrap());
    if s.is_empty() {
        return f64::NAN;
    }
    s[((s.len() - 1) as f64 * p).round() as usize]
}

impl Outcome {
    fn median(&self) -> f64 {
        percentile(&self.errors_samples, 0.5)
    }
    fn p99(&self) -> f64 {
        percentile(&self.errors_samples, 0.99)
    }
    fn w_max(&self) -> f64 {
        percentile(&self.w_err_pct, 1.0)
    }
    fn v_max(&self) -> f64 {
        percentile(&self.v_err_pct, 1.0)
    }
    /// p99 of |edge error| over the passes after the first `skip`.
    fn p99_after(&self, skip: usize) -> f64 {
        percentile(
            &self.errors_samples[(2 * skip).min(self.errors_samples.len())..],
            0.99,
        )
    }
    fn dur_max(&self) -> f64 {
        percentile(&self.dur_err_pct, 1.0)
    }
    fn print(&self) {
        let stats = |v: &[f64]| {
            let n = v.len().max(1) as f64;
            let m = v.iter().sum::<f64>() / n;
            let sd = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n).sqrt();
            (m, sd)
        };
        let (em, es) = stats(&self.entry_signed);
        let (xm, xs) = stats(&self.exit_signed);
        println!(
            "{:<28} signed error (detected − true) entry mean {em:+.2} sd {es:.2} | exit mean {xm:+.2} sd {xs:.2} samples",
            self.label
        );
        println!(
            "{:<28} pass emitted after the true exit: median {:.1} ms, max {:.1} ms",
            self.label,
            percentile(&self.emit_after_exit_ms, 0.5),
            percentile(&self.emit_after_exit_ms, 1.0)
        );
        println!(
            "{:<28} passes {:>4} missed {} spurious {} | |edge err| median {:.2} p99 {:.2} samples | W err max {:.2} % | V err max {:.3} % | duration err max {:.2} %",
            self.label,
            self.required,
            self.missed,
            self.spurious,
            self.median(),
            self.p99(),
            self.w_max(),
            self.v_max(),
            self.dur_max()
        );
    }
}

/// What the chain's strain input is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum StrainInput {
    /// The simulated gauge.
    Simulated,
    /// No gauge: the channel reads 0.
    Absent,
    /// A dead gauge: white noise of this rms, µε, and no signal.
    NoiseOnly(f32),
    /// The simulated gauge, this many samples late (a slower amplifier than tire-sim's).
    Delayed(usize),
}

fn run(label: &str, scenario: &Scenario, min_speed_mps: f32) -> Outcome {
    run_with(label, scenario, min_speed_mps, StrainInput::Simulated)
}

fn run_with(label: &str, scenario: &Scenario, min_speed_mps: f32, strain: StrainInput) -> Outcome {
    let mut sim = Simulator::new(scenario).expect("valid scenario");
    let mut delay = std::collections::VecDeque::new();
    // Deterministic white noise for the dead-gauge input.
    let mut noise_rng = ChaCha8Rng::seed_from_u64(0x9E37_79B9);
    let config = ChainConfig {
        sample_rate_hz: scenario.sample_rate_hz as f32,
        circumference_m: scenario.tire.rolling_circumference_m as f32,
        edges: EdgeConfig {
            window_fraction: std::env::var("EDGES_FRAC")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(EdgeConfig::default().window_fraction),
            strain_edges: std::env::var_os("EDGES_RADIAL_ONLY").is_none(),
            ..EdgeConfig::default()
        },
        ..ChainConfig::default()
    };
    let mut chain = FeatureChain::new(&config).expect("valid chain config");
    let mut passes: Vec<Pass> = Vec::new();
    let mut emitted_s: Vec<f64> = Vec::new();
    let mut end_s = 0.0;
    let mut clean: Vec<f32> = Vec::new();
    for s in sim.by_ref() {
        end_s = s.time_s;
        clean.push(s.radial_clean_mps2);
        let sample = Sample {
            radial_mps2: if std::env::var_os("EDGES_CLEAN").is_some() {
                s.radial_clean_mps2
            } else {
                s.accel_mps2[2]
            },
            strain_ue: match strain {
                StrainInput::Simulated => s.strain_ue,
                StrainInput::Absent => 0.0,
                StrainInput::NoiseOnly(rms) => rms * noise_rng.sample::<f32, _>(StandardNormal),
                StrainInput::Delayed(n) => {
                    delay.push_back(s.strain_ue);
                    if delay.len() > n {
                        delay.pop_front().unwrap_or(0.0)
                    } else {
                        0.0
                    }
                }
            },
            saturated: s.saturated,
            ..Default::default()
        };
        if let Some(p) = chain.push(sample) {
            passes.push(p);
            emitted_s.push(s.time_s);
        }
    }
    if let Some(path) = std::env::var_os("EDGES_DUMP") {
        // Every detected pass, full precision, to compare two builds of the detector.
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .expect("dump file opens");
        for p in &passes {
            writeln!(
                f,
                "{label} {:.9} {:.9} {:.9} {:.9}",
                p.patch.entry_s,
                p.patch.exit_s,
                p.features.contact_length_m,
                p.features.accel_pp_mps2
            )
            .expect("dump file writes");
        }
    }
    let truth: Vec<PassTruth> = sim.take_passes();
    if std::env::var_os("EDGES_DIAG").is_some() {
        // Cramér–Rao bound of one edge time under white sensor noise alone: var = σ² / Σ f'²
        // over the edge (f = noise-free signal, per sample).
        let noise = sim.params().noise_rms_mps2 * sim.params().sensor_gain;
        let mut crb = Vec::new();
        for t in &truth {
            let p = (t.exit_s - t.entry_s) * FS;
            for e in [t.entry_s * FS, t.exit_s * FS] {
                let lo = (e - 0.4 * p).max(1.0) as usize;
                let hi = ((e + 0.4 * p) as usize).min(clean.len() - 1);
                let info: f64 = (lo..hi)
                    .map(|i| {
                        let d = 0.5 * (clean[i + 1] as f64 - clean[i - 1] as f64);
                        d * d
                    })
                    .sum();
                crb.push(noise / info.sqrt());
            }
        }
        // The truth convention checked on the noise-free signal itself: its own steepest
        // fall/rise (central difference, parabola vertex) against the simulator's edge times.
        let mut own = Vec::new();
        for t in &truth {
            let p = (t.exit_s - t.entry_s) * FS;
            for (e, sign) in [(t.entry_s * FS, -1.0), (t.exit_s * FS, 1.0)] {
                let lo = (e - 0.2 * p).max(2.0) as usize;
                let hi = ((e + 0.2 * p) as usize).min(clean.len() - 2);
                let d = |i: usize| sign * 0.5 * (clean[i + 1] as f64 - clean[i - 1] as f64);
                let best = (lo..hi).max_by(|&a, &b| d(a).total_cmp(&d(b))).unwrap();
                let (a, b, c) = (d(best - 1), d(best), d(best + 1));
                let den = a - 2.0 * b + c;
                let pos = best as f64 + if den < 0.0 { 0.5 * (a - c) / den } else { 0.0 };
                own.push(pos - e);
            }
        }
        let own_abs: Vec<f64> = own.iter().map(|x| x.abs()).collect();
        println!(
            "{label}: steepest point of the noise-free signal − truth: median |.| {:.3}, max {:.3} samples",
            percentile(&own_abs, 0.5),
            percentile(&own_abs, 1.0)
        );
        println!(
            "{label}: tread pitch {:.4} m, contact length {:.4} m: tone period {:.3} P",
            sim.params().tread_pitch_m,
            truth[truth.len() / 2].contact_length_m,
            sim.params().tread_pitch_m / truth[truth.len() / 2].contact_length_m as f64
        );
        println!(
            "{label}: white-noise CRB of one edge time, median {:.2} samples (noise {noise:.2} m/s²)",
            percentile(&crb, 0.5)
        );
    }
    assert_eq!(sim.passes_dropped(), 0, "truth buffer overflowed");
    let mut out = Outcome {
        label: label.to_string(),
        ..Outcome::default()
    };
    let mut used = vec![false; passes.len()];
    for t in &truth {
        let p = t.exit_s - t.entry_s;
        let tol = 0.3 * p;
        let found = passes
            .iter()
            .position(|d| (d.patch.entry_s - t.entry_s).abs() < tol);
        if let Some(i) = found {
            used[i] = true;
        }
        let completable = t.entry_s - p > 0.01 && t.exit_s + 1.5 * p + 0.04 < end_s;
        if !completable || t.speed_mps < min_speed_mps {
            continue;
        }
        out.required += 1;
        let Some(i) = found else {
            out.missed += 1;
            continue;
        };
        let d = &passes[i];
        let (e_err, x_err) = (
            (d.patch.entry_s - t.entry_s) * FS,
            (d.patch.exit_s - t.exit_s) * FS,
        );
        out.emit_after_exit_ms.push((emitted_s[i] - t.exit_s) * 1e3);
        out.dur_err_pct.push(
            ((d.patch.exit_s - d.patch.entry_s) / (t.exit_s - t.entry_s) - 1.0).abs() * 100.0,
        );
        out.entry_signed.push(e_err);
        out.exit_signed.push(x_err);
        if std::env::var_os("EDGES_DIAG").is_some() {
            println!(
                "  {label} t {:.3} s v {:.2} m/s {:?} P {:.1} samples: entry {e_err:+.2} exit {x_err:+.2}",
                t.entry_s,
                t.speed_mps,
                t.surface,
                p * FS
            );
        }
        out.errors_samples
            .push((d.patch.entry_s - t.entry_s).abs() * FS);
        out.errors_samples
            .push((d.patch.exit_s - t.exit_s).abs() * FS);
        if d.flags.trusted() {
            let w = d.features.contact_length_m as f64;
            out.w_err_pct
                .push((w / t.contact_length_m as f64 - 1.0).abs() * 100.0);
            let v = d.features.speed_mps as f64;
            out.v_err_pct
                .push((v / t.speed_mps as f64 - 1.0).abs() * 100.0);
        }
    }
    // A detected pass that matches no true pass at all is spurious (passes matched to
    // truths outside the required set are fine).
    out.spurious = used.iter().filter(|u| !**u).count();
    out.print();
    out
}

/// `EDGES_SEED=n` adds n to every run's seed (other nuisance draws, phases and noise).
fn seed_offset() -> u64 {
    std::env::var("EDGES_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

fn constant(surface: SurfaceKind, kmh: f64) -> Outcome {
    let mut scenario = Scenario::constant(
        kmh_to_mps(kmh),
        Road::uniform(surface),
        60.0,
        1000 + kmh as u64 + seed_offset(),
    );
    if let Some(v) = std::env::var("EDGES_TONE")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        scenario.vibration.tread_tone_share = v;
    }
    if let Some(v) = std::env::var("EDGES_VIB").ok().and_then(|v| v.parse().ok()) {
        scenario.vibration.radial_rms_ref_mps2 = v;
    }
    let mut o = run(&format!("{surface:?} {kmh} km/h const"), &scenario, 0.0);
    o.expected = (60.0 * kmh_to_mps(kmh) / scenario.tire.rolling_circumference_m) as usize;
    o
}

/// Detection, W and V at constant speed: no missed or spurious pass in 60 s, W within 5 %
/// of the true contact length and V within 1 % of the true speed on every trusted pass.
fn feature_failures(o: &Outcome) -> Vec<String> {
    let mut bad = Vec::new();
    if o.required < o.expected * 9 / 10 {
        bad.push(format!(
            "{}: only {} of ~{} passes",
            o.label, o.required, o.expected
        ));
    }
    if (o.missed, o.spurious) != (0, 0) {
        bad.push(format!(
            "{}: {} missed, {} spurious",
            o.label, o.missed, o.spurious
        ));
    }
    if o.w_err_pct.len() * 10 < o.required * 9 {
        bad.push(format!(
            "{}: only {} trusted of {}",
            o.label,
            o.w_err_pct.len(),
            o.required
        ));
    }
    if o.w_max() > 5.0 || o.v_max() > 1.0 {
        bad.push(format!(
            "{}: W error {:.2} % (max 5), V error {:.3} % (max 1)",
            o.label,
            o.w_max(),
            o.v_max()
        ));
    }
    bad
}

/// Edge timing against a bound: the target of docs/method.md §3 is median ≤ 1 sample, p99 ≤ 3.
fn timing_failures(o: &Outcome, median_max: f64, p99_max: f64) -> Vec<String> {
    if o.median() <= median_max && o.p99() <= p99_max {
        return Vec::new();
    }
    vec![format!(
        "{}: |edge error| median {:.2} (max {median_max}), p99 {:.2} (max {p99_max}) samples",
        o.label,
        o.median(),
        o.p99()
    )]
}

/// Runs every case, prints the whole table, then fails with every miss at once.
fn check(surface: SurfaceKind, cases: &[(f64, f64, f64)]) {
    let mut bad = Vec::new();
    for &(kmh, median_max, p99_max) in cases {
        let o = constant(surface, kmh);
        bad.extend(feature_failures(&o));
        bad.extend(timing_failures(&o, median_max, p99_max));
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// The strain edges must not be needed: without a gauge (channel at 0) or with a dead one
/// (noise, no signal) every edge is timed on the radial channel alone, and what the radial
/// channel does alone must still hold (it is the path the synthetic edge-shape tests in
/// tire-dsp cover). Also the opposite: a gauge slower than tire-sim's (its edges 4 samples
/// late) is calibrated against the radial channel over the passes.
#[test]
fn edges_without_a_usable_strain_gauge_and_with_a_late_one() {
    let mut bad = Vec::new();
    for (surface, kmh) in [(SurfaceKind::Cement, 30.0), (SurfaceKind::FreshSnow, 20.0)] {
        let scenario = Scenario::constant(
            kmh_to_mps(kmh),
            Road::uniform(surface),
            60.0,
            1000 + kmh as u64 + seed_offset(),
        );
        for input in [StrainInput::Absent, StrainInput::NoiseOnly(2.0)] {
            let mut o = run_with(
                &format!("{surface:?} {kmh} km/h, strain {input:?}"),
                &scenario,
                0.0,
                input,
            );
            o.expected = (60.0 * kmh_to_mps(kmh) / scenario.tire.rolling_circumference_m) as usize;
            bad.extend(feature_failures(&o));
            bad.extend(timing_failures(&o, 1.0, 3.0));
        }
        // Until a mean shape holds eight passes the offset is not measured and the strain
        // edge is taken as it is (here 4.3–4.7 samples late); two passes after that the
        // measured offset has caught up and the target holds.
        let mut o = run_with(
            &format!("{surface:?} {kmh} km/h, strain 4 samples late"),
            &scenario,
            0.0,
            StrainInput::Delayed(4),
        );
        o.expected = (60.0 * kmh_to_mps(kmh) / scenario.tire.rolling_circumference_m) as usize;
        bad.extend(feature_failures(&o));
        bad.extend(timing_failures(&o, 1.0, f64::INFINITY));
        if o.p99_after(10) > 3.0 {
            bad.push(format!(
                "{}: p99 after the first 10 passes {:.2} (max 3) samples",
                o.label,
                o.p99_after(10)
            ));
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// Surface changes in the middle of a long run: the mean shapes restart at each change, the
/// strain-to-radial offset they measured is carried over (the sensors' geometry, not the
/// surface's), so the passes right after a change are as good as the rest.
#[test]
fn surface_changes_at_constant_speed_keep_the_edges_on_target() {
    let mut bad = Vec::new();
    for kmh in [10.0, 20.0, 40.0] {
        let v = kmh_to_mps(kmh);
        // Cement for ~30 revolutions, 30 m of snow, cement again.
        let snow_at = 30.0 * 1.99;
        let road = Road::new(vec![
            RoadSegment {
                start_m: 0.0,
                surface: SurfaceKind::Cement,
            },
            RoadSegment {
                start_m: snow_at,
                surface: SurfaceKind::FreshSnow,
            },
            RoadSegment {
                start_m: snow_at + 30.0,
                surface: SurfaceKind::Cement,
            },
        ])
        .expect("valid road");
        let duration = (snow_at + 30.0 + 20.0 * 1.99) / v;
        let scenario = Scenario::constant(v, road, duration, 3000 + kmh as u64 + seed_offset());
        let o = run(&format!("cement/snow/cement {kmh} km/h"), &scenario, 0.0);
        if (o.missed, o.spurious) != (0, 0) {
            bad.push(format!(
                "{}: {} missed, {} spurious",
                o.label, o.missed, o.spurious
            ));
        }
        bad.extend(timing_failures(&o, 1.0, 3.0));
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// 10–50 km/h, each held to the docs/method.md §3 target: (km/h, median, p99 bound in samples).
const EVERY_SPEED_AT_TARGET: [(f64, f64, f64); 5] = [
    (10.0, 1.0, 3.0),
    (20.0, 1.0, 3.0),
    (30.0, 1.0, 3.0),
    (40.0, 1.0, 3.0),
    (50.0, 1.0, 3.0),
];

#[test]
fn cement_constant_speed_10_to_50_kmh_edges_and_features() {
    // The docs/method.md §3 target at every speed. Before the strain edges, 10 km/h missed it (1.86 / 5.70):
    // the tread-block tone scattered the radial edge times by ±2.2–2.5 samples per pass.
    // The strain channel carries no tread tone, and the offset the mean radial shape puts
    // on it averages the tone out over the passes.
    check(SurfaceKind::Cement, &EVERY_SPEED_AT_TARGET);
}

#[test]
fn fresh_snow_constant_speed_10_to_50_kmh_edges_and_features() {
    // The docs/method.md §3 target at every speed. On the radial channel alone 10 km/h cannot meet it: the
    // 7.7 m/s² snow dip spread over ~140 samples under the run's 3.4 m/s² sensor noise bounds
    // one edge time at 2.5 samples s.d. (Cramér–Rao, `EDGES_DIAG=1`; measured 2.88 / 10.88
    // with `EDGES_RADIAL_ONLY=1`). The strain edge (a ~390 µε step under 2 µε noise) is
    // timed to a fraction of a sample, and the radial definition is carried over as an offset
    // measured on the mean radial shape of the passes, which averages the noise.
    check(SurfaceKind::FreshSnow, &EVERY_SPEED_AT_TARGET);
}

#[test]
fn paper_braking_runs_over_cement_and_snow_detect_every_pass_above_10_kmh() {
    let mut bad = Vec::new();
    for v0 in [35.0, 40.0, 45.0, 50.0] {
        let scenario = Scenario::paper_braking(v0, 2000 + v0 as u64 + seed_offset());
        let o = run(
            &format!("paper braking from {v0} km/h"),
            &scenario,
            kmh_to_mps(10.0) as f32,
        );
        if o.required < 5 || (o.missed, o.spurious) != (0, 0) {
            bad.push(format!(
                "{}: {} passes, {} missed, {} spurious",
                o.label, o.required, o.missed, o.spurious
            ));
        }
        // The docs/method.md §3 target in every run. (On the radial channel alone p99 from 40 and 50 km/h was
        // 3.07 and 4.76: the last cement passes after the snow, where the restarted mean shape
        // held too few passes; strain-anchored passes need no mean shape to be timed.)
        bad.extend(timing_failures(&o, 1.0, 3.0));
        // W = duration × V. The duration comes from the edges alone and is held here (2 %:
        // at 50 km/h the patch is ~75 samples, so 1 sample on each edge is 2.7 %). The
        // tire's own V is a revolution mean carried forward with the last change in speed; at
        // the brake onset and the snow edges (deceleration steps from 0 to 0.75 g to 0.23 g)
        // it is off by up to ~10.5 % (measured), and W inherits that: a known limit that an
        // external wheel speed removes (W is then as good as at constant speed).
        if o.dur_max() > 2.0 {
            bad.push(format!(
                "{}: patch duration error {:.2} % (max 2)",
                o.label,
                o.dur_max()
            ));
        }
        if o.v_max() > 11.0 {
            bad.push(format!("{}: V error {:.2} % (max 11)", o.label, o.v_max()));
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// The runs whose every pass is recorded in `tests/data/chain_passes.json`: both surfaces at
/// low and high speed, a surface change, a braking run and the radial channel alone, so every
/// path of the edge detector (radial and strain anchors, template restarts, the edge-matched
/// derivative) is exercised.
fn recorded_runs() -> Vec<(String, Scenario, ChainConfig)> {
    let base = ChainConfig::default();
    let mut runs = Vec::new();
    for (surface, kmh) in [
        (SurfaceKind::Cement, 10.0),
        (SurfaceKind::Cement, 50.0),
        (SurfaceKind::FreshSnow, 10.0),
        (SurfaceKind::FreshSnow, 30.0),
    ] {
        let scenario = Scenario::constant(
            kmh_to_mps(kmh),
            Road::uniform(surface),
            20.0,
            7 + kmh as u64,
        );
        runs.push((format!("{surface:?} {kmh} km/h"), scenario, base));
    }
    let v = kmh_to_mps(20.0);
    let road = Road::new(vec![
        RoadSegment {
            start_m: 0.0,
            surface: SurfaceKind::Cement,
        },
        RoadSegment {
            start_m: 25.0,
            surface: SurfaceKind::FreshSnow,
        },
        RoadSegment {
            start_m: 45.0,
            surface: SurfaceKind::Cement,
        },
    ])
    .expect("increasing segment starts");
    runs.push((
        "cement/snow/cement 20 km/h".into(),
        Scenario::constant(v, road, 12.0, 11),
        base,
    ));
    runs.push((
        "paper braking from 40 km/h".into(),
        Scenario::paper_braking(40.0, 13),
        base,
    ));
    let radial = ChainConfig {
        edges: EdgeConfig {
            strain_edges: false,
            ..base.edges
        },
        ..base
    };
    let scenario = Scenario::constant(
        kmh_to_mps(30.0),
        Road::uniform(SurfaceKind::Cement),
        12.0,
        17,
    );
    runs.push(("radial only, cement 30 km/h".into(), scenario, radial));
    runs
}

/// Every value of every pass of one run, as f64 bit patterns (hex), with the index of the sample
/// whose push returned it.
fn pass_bits(scenario: &Scenario, config: &ChainConfig) -> Vec<Vec<String>> {
    let config = ChainConfig {
        sample_rate_hz: scenario.sample_rate_hz as f32,
        circumference_m: scenario.tire.rolling_circumference_m as f32,
        ..*config
    };
    let mut chain = FeatureChain::new(&config).expect("valid chain config");
    let mut out = Vec::new();
    for (n, s) in Simulator::new(scenario)
        .expect("valid scenario")
        .enumerate()
    {
        let sample = Sample {
            radial_mps2: s.accel_mps2[2],
            strain_ue: s.strain_ue,
            saturated: s.saturated,
            ..Default::default()
        };
        if let Some(p) = chain.push(sample) {
            let c = p.patch;
            let f = p.features;
            let values = [
                n as f64,
                c.entry_s,
                c.exit_s,
                c.entry_slope_mps3 as f64,
                c.exit_slope_mps3 as f64,
                c.entry_peak_mps2 as f64,
                c.exit_peak_mps2 as f64,
                c.min_mps2 as f64,
                c.period_s.unwrap_or(-1.0),
                f.speed_mps as f64,
                f.strain_peak_ue as f64,
                f.contact_length_m as f64,
                f.accel_pp_mps2 as f64,
                f.sigma_mps2 as f64,
                p.flags.bits() as f64,
            ];
            out.push(
                values
                    .iter()
                    .map(|v| format!("{:016x}", v.to_bits()))
                    .collect(),
            );
        }
    }
    out
}

/// The chain's output does not depend on how its code is organised or how its work is spread
/// over the samples: every pass of [`recorded_runs`] (the sample it comes out at, edge times,
/// slopes, levels, period, features and flags) equals, bit for bit, the passes recorded in
/// `tests/data/chain_passes.json`. `CHAIN_PASSES_WRITE=1` rewrites the file — only for a change
/// meant to alter the output, whose edges_vs_sim table is then checked anew.
#[test]
fn every_recorded_pass_comes_out_bit_identical() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/chain_passes.json");
    let got: Vec<(String, Vec<Vec<String>>)> = recorded_runs()
        .into_iter()
        .map(|(label, scenario, config)| {
            let bits = pass_bits(&scenario, &config);
            (label, bits)
        })
        .collect();
    if std::env::var_os("CHAIN_PASSES_WRITE").is_some() {
        let text = serde_json::to_string(&got).expect("serialises");
        std::fs::write(&path, text).expect("writes the recorded passes");
        return;
    }
    let text = std::fs::read_to_string(&path).expect("tests/data/chain_passes.json reads");
    let want: Vec<(String, Vec<Vec<String>>)> = serde_json::from_str(&text).expect("parses");
    assert_eq!(got.len(), want.len(), "number of recorded runs");
    let names = [
        "sample",
        "entry_s",
        "exit_s",
        "entry_slope",
        "exit_slope",
        "entry_peak",
        "exit_peak",
        "min",
        "period_s",
        "V",
        "eps_peak",
        "W",
        "A_pp",
        "sigma",
        "flags",
    ];
    for ((label, g), (wlabel, w)) in got.iter().zip(&want) {
        assert_eq!(label, wlabel);
        assert!(w.len() >= 10, "{label}: too few recorded passes");
        assert_eq!(g.len(), w.len(), "{label}: number of passes");
        for (k, (gp, wp)) in g.iter().zip(w).enumerate() {
            for (i, (a, b)) in gp.iter().zip(wp).enumerate() {
                let value = |h: &str| f64::from_bits(u64::from_str_radix(h, 16).expect("hex"));
                assert_eq!(
                    a,
                    b,
                    "{label}, pass {k}: {} is {} (recorded {})",
                    names[i],
                    value(a),
                    value(b)
                );
            }
        }
    }
}
