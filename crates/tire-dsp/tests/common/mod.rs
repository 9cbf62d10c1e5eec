//! Helpers shared by the tire-dsp tests: synthetic in-tire radial signals with known edge
//! times, built from edge shapes that tire-sim does not use (raised cosine, linear ramp,
//! asymmetric raised cosine with Gaussian pulses), so the edge detector is not only tested on
//! the simulator it was tuned on; the exact smoother's outputs; the scipy oracle fixture.
#![allow(dead_code)]

/// Standard gravity, m/s².
pub const G: f64 = 9.80665;
/// Liner radius, m.
pub const RADIUS_M: f64 = 0.30;
/// Rolling circumference, m (ChainConfig default).
pub const CIRCUMFERENCE_M: f64 = 1.99;
/// Sample rate, Hz.
pub const FS: f64 = 8000.0;

/// Edge families.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Raised-cosine transition of half-width `w`; symmetric, steepest at the nominal edge.
    RaisedCosine,
    /// Linear ramp of half-width `w`; its slope is flat, the edge time is the ramp centre.
    LinearRamp,
    /// Raised cosine plus a Gaussian pulse just outside each edge (lead and trail differ):
    /// the asymmetric edge case of docs/method.md §3. Truth from the noise-free profile.
    Asymmetric,
}

/// One synthetic scenario.
#[derive(Debug, Clone, Copy)]
pub struct Synth {
    pub speed_mps: f64,
    pub contact_m: f64,
    pub transition_half_m: f64,
    /// Share of the liner curvature kept in the patch (0 rigid road, 0.7 soft snow).
    pub retained: f64,
    pub shape: Shape,
    pub noise_mps2: f64,
    pub seed: u64,
    pub duration_s: f64,
    pub quantise: bool,
    pub gravity: bool,
}

impl Synth {
    pub fn new(kmh: f64, shape: Shape) -> Self {
        Self {
            speed_mps: kmh / 3.6,
            contact_m: 0.12,
            transition_half_m: 0.010,
            retained: 0.0,
            shape,
            noise_mps2: 3.0,
            seed: 7,
            duration_s: 6.0,
            quantise: true,
            gravity: true,
        }
    }
}

/// Deterministic xorshift64* with Box–Muller normals.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// Gate 1 → 0 across an edge, `s` = outward distance from the nominal edge, m.
fn gate(shape: Shape, w: f64, s: f64) -> f64 {
    let u = (s / w).clamp(-1.0, 1.0);
    match shape {
        Shape::RaisedCosine | Shape::Asymmetric => {
            0.5 * (1.0 + (std::f64::consts::PI * (u + 1.0) / 2.0).cos())
        }
        Shape::LinearRamp => 0.5 * (1.0 - u),
    }
}

/// Normalised profile (1 off the patch) at x = distance ahead of the contact centre, m.
pub fn profile(s: &Synth, x: f64) -> f64 {
    let half = 0.5 * s.contact_m;
    let w = s.transition_half_m;
    let depth = 1.0 - s.retained;
    let g = gate(s.shape, w, x - half) * gate(s.shape, w, -x - half);
    let mut v = 1.0 - depth * g;
    if s.shape == Shape::Asymmetric {
        // Pulses outside the edges: lead taller and narrower than trail.
        let (al, sl) = (0.45 * depth, 0.6 * w);
        let (at, st) = (0.25 * depth, 0.9 * w);
        let lead = x - (half + 1.6 * w);
        let trail = -x - (half + 1.8 * w);
        v += al * (-0.5 * (lead / sl).powi(2)).exp() + at * (-0.5 * (trail / st).powi(2)).exp();
    }
    v
}

/// Position of the steepest fall (lead, x > 0) or rise (trail) of the noise-free profile, m
/// from the contact centre (positive number).
pub fn steepest_m(s: &Synth, lead: bool) -> f64 {
    let half = 0.5 * s.contact_m;
    if s.shape != Shape::Asymmetric {
        return half;
    }
    let w = s.transition_half_m;
    let dx = 1e-6;
    let (mut best, mut best_x) = (0.0, half);
    let mut x = half - 3.0 * w;
    while x < half + 3.0 * w {
        let pos = if lead { x } else { -x };
        // d/dt of the profile as the sensor moves from +x toward −x: −d/dx.
        let slope = -(profile(s, pos + dx) - profile(s, pos - dx)) / (2.0 * dx);
        let slope = if lead { -slope } else { slope };
        if slope > best {
            best = slope;
            best_x = x;
        }
        x += 1e-6;
    }
    best_x
}

/// In-patch strain step of the synthetic gauge, µε, and its noise, µε rms.
pub const STRAIN_STEP_UE: f64 = 400.0;
pub const STRAIN_NOISE_UE: f64 = 2.0;

/// A generated run: radial samples, a strain gauge following the same transition (a step of
/// [`STRAIN_STEP_UE`] at the gate, no pulses: its steepest points are the gate centres, not the
/// radial truth on the asymmetric shape), plus the true entry/exit times of every pass.
pub struct Run {
    pub radial: Vec<f32>,
    pub strain: Vec<f32>,
    pub truth: Vec<(f64, f64)>,
}

pub fn generate(s: &Synth) -> Run {
    let mut rng = Rng::new(s.seed);
    let n = (s.duration_s * FS) as usize;
    let v = s.speed_mps;
    let c = v * v / RADIUS_M;
    let period = CIRCUMFERENCE_M / v;
    let phase0 = rng.uniform() * period;
    let lead_m = steepest_m(s, true);
    let trail_m = steepest_m(s, false);
    let mut radial = Vec::with_capacity(n);
    let mut strain = Vec::with_capacity(n);
    let mut strain_rng = Rng::new(s.seed ^ 0x5151_5151);
    let (half, w) = (0.5 * s.contact_m, s.transition_half_m);
    for i in 0..n {
        let t = i as f64 / FS;
        // Distance rolled since the last contact-centre crossing, folded to ±C/2.
        let mut d = (t + phase0) * v % CIRCUMFERENCE_M;
        if d > 0.5 * CIRCUMFERENCE_M {
            d -= CIRCUMFERENCE_M;
        }
        let x = -d; // ahead of the centre before the crossing
        let mut a = c * profile(s, x);
        if s.gravity {
            a += G * (2.0 * std::f64::consts::PI * d / CIRCUMFERENCE_M).cos();
        }
        a += s.noise_mps2 * rng.normal();
        if s.quantise {
            a = (a / 0.980665).round() * 0.980665;
        }
        radial.push(a as f32);
        let g = gate(s.shape, w, x - half) * gate(s.shape, w, -x - half);
        strain.push((STRAIN_STEP_UE * g + STRAIN_NOISE_UE * strain_rng.normal()) as f32);
    }
    let mut truth = Vec::new();
    let mut k = 0.0f64;
    loop {
        let tc = k * period - phase0;
        k += 1.0;
        if tc < 0.0 {
            continue;
        }
        if tc > s.duration_s {
            break;
        }
        truth.push((tc - lead_m / v, tc + trail_m / v));
    }
    Run {
        radial,
        strain,
        truth,
    }
}

/// Percentile (nearest rank) of a copy of `v`.
pub fn percentile(v: &[f64], p: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.partial_cmp(b).unwrap());
    if s.is_empty() {
        return f64::NAN;
    }
    s[((s.len() - 1) as f64 * p).round() as usize]
}

use tire_dsp::{ChainConfig, FeatureChain, Pass, Sample};

/// Edge errors of one run, in samples, after matching passes to truth.
#[derive(Debug, Default)]
pub struct Stats {
    pub errors: Vec<f64>,
    pub matched: usize,
    pub missed: usize,
    pub spurious: usize,
    pub passes: Vec<Pass>,
}

/// The chain over a radial signal, no strain gauge (channel at 0).
pub fn run_chain(radial: &[f32], config: &ChainConfig) -> Vec<Pass> {
    run_chain_with_strain(radial, &vec![0.0; radial.len()], config)
}

/// The chain over a radial signal and a strain signal of the same length.
pub fn run_chain_with_strain(radial: &[f32], strain: &[f32], config: &ChainConfig) -> Vec<Pass> {
    let mut chain = FeatureChain::new(config).unwrap();
    radial
        .iter()
        .zip(strain)
        .filter_map(|(&r, &e)| {
            chain.push(Sample {
                radial_mps2: r,
                strain_ue: e,
                saturated: false,
                ..Default::default()
            })
        })
        .collect()
}

/// Matches passes to truth (entry within 30 % of the patch). Truth passes the chain cannot
/// complete — inside the smoothing warm-up at the start, or whose trailing pass window runs
/// past the end of the data — are neither required nor counted as spurious.
pub fn evaluate(truth: &[(f64, f64)], passes: &[Pass], duration_s: f64) -> Stats {
    let mut st = Stats {
        passes: passes.to_vec(),
        ..Stats::default()
    };
    let completable = |e: f64, x: f64| {
        let p = x - e;
        e - p > 0.01 && x + 1.5 * p + 0.04 < duration_s
    };
    let mut used = vec![false; passes.len()];
    for &(e, x) in truth {
        let tol = 0.3 * (x - e);
        let found = passes
            .iter()
            .position(|p| (p.patch.entry_s - e).abs() < tol);
        match found {
            Some(i) => {
                used[i] = true;
                st.matched += 1;
                st.errors.push((passes[i].patch.entry_s - e).abs() * FS);
                st.errors.push((passes[i].patch.exit_s - x).abs() * FS);
            }
            None if completable(e, x) => st.missed += 1,
            None => {}
        }
    }
    st.spurious = used.iter().filter(|u| !**u).count();
    st
}

/// Every output of the fixed-window exact smoother of order `p` over `xs`, the first sample at
/// index `first_index`.
pub fn exact_outputs(
    w: usize,
    p: usize,
    xs: &[i16],
    first_index: u64,
) -> Vec<tire_dsp::IntSmoothed> {
    fn run<const P: usize>(w: usize, xs: &[i16], first_index: u64) -> Vec<tire_dsp::IntSmoothed> {
        let c = tire_dsp::SlidingSavGolCoeffs::<P>::new(w).unwrap();
        let mut s = tire_dsp::SlidingSavGol::<P>::starting_at(&c, first_index).unwrap();
        xs.iter().filter_map(|&x| s.push(&c, x)).collect()
    }
    match p {
        0 => run::<0>(w, xs, first_index),
        1 => run::<1>(w, xs, first_index),
        2 => run::<2>(w, xs, first_index),
        3 => run::<3>(w, xs, first_index),
        4 => run::<4>(w, xs, first_index),
        5 => run::<5>(w, xs, first_index),
        _ => unreachable!("MAX_INT_ORDER is 5"),
    }
}

/// The scipy oracle fixture (`tests/data/savgol_oracle.json`: savgol_coeffs and
/// savgol_filter outputs for a random walk and for int16 counts).
pub fn savgol_oracle() -> serde_json::Value {
    serde_json::from_str(include_str!("../data/savgol_oracle.json"))
        .expect("oracle fixture is valid JSON")
}

/// The fixture's int16 counts, and their largest magnitude (at least 1): the scale the
/// tolerances on count inputs are relative to.
pub fn oracle_counts(doc: &serde_json::Value) -> (Vec<i16>, f64) {
    let counts: Vec<i16> = doc["counts"]
        .as_array()
        .expect("counts array")
        .iter()
        .map(|v| v.as_i64().expect("integer count") as i16)
        .collect();
    let scale = counts
        .iter()
        .map(|v| f64::from(v.unsigned_abs()))
        .fold(1.0, f64::max);
    (counts, scale)
}
