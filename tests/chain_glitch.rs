//! One absurd radial value (far beyond the sensor's range: a corrupt number from a source
//! without a range check, e.g. an array handed to the Python package) costs the pass it
//! falls in and no other. Before `IMPOSSIBLE_CLIP_FACTOR`, a single 1e6 m/s² sample threw the
//! edge detector's level and noise trackers off for 6 s at 12 km/h (11 revolutions without a
//! pass). Simulated runs (tire-sim).

use tire_dsp::{ChainConfig, FeatureChain, Pass, PassFlags, Sample};
use tire_sim::{Road, Scenario, Simulator, SurfaceKind, kmh_to_mps};

/// (sample that completed the pass, pass) of a 12 s constant-speed run on cement, with
/// `radial` put in place of sample `at` when given.
fn passes(kmh: f64, glitch: Option<(usize, f32)>) -> Vec<(usize, Pass)> {
    let scenario = Scenario::constant(kmh_to_mps(kmh), Road::uniform(SurfaceKind::Cement), 12.0, 3);
    let mut chain = FeatureChain::new(&ChainConfig::default()).unwrap();
    let mut out = Vec::new();
    for (i, s) in Simulator::new(&scenario).unwrap().enumerate() {
        let mut x = Sample {
            radial_mps2: s.accel_mps2[2],
            strain_ue: s.strain_ue,
            saturated: s.saturated,
            ..Default::default()
        };
        if let Some((at, radial)) = glitch
            && i == at
        {
            x.radial_mps2 = radial;
        }
        if let Some(p) = chain.push(x) {
            out.push((i, p));
        }
    }
    out
}

#[test]
fn one_absurd_radial_value_costs_only_the_pass_it_falls_in() {
    let at = 32_000; // 4 s in
    for kmh in [12.0, 30.0] {
        let clean = passes(kmh, None);
        let clean_trusted = clean.iter().filter(|(_, p)| p.flags.trusted()).count();
        for radial in [1.0e6f32, -1.0e6, 1.0e30, f32::MAX, -f32::MAX] {
            let damaged = passes(kmh, Some((at, radial)));
            // The pass whose window holds the glitch is flagged clipped and not trusted...
            let hit: Vec<_> = damaged
                .iter()
                .filter(|(_, p)| p.flags.contains(PassFlags::CLIPPED))
                .collect();
            assert_eq!(
                hit.len(),
                1,
                "{kmh} km/h, {radial}: {} clipped passes",
                hit.len()
            );
            assert!(!hit[0].1.flags.trusted());
            // ...and every other pass is trusted as before: none is lost to the glitch.
            let trusted = damaged.iter().filter(|(_, p)| p.flags.trusted()).count();
            assert_eq!(
                trusted + 1,
                clean_trusted,
                "{kmh} km/h, {radial}: {trusted} trusted passes, {clean_trusted} without it"
            );
            // Passes that ended well before the glitch are untouched, bit for bit.
            let before = |v: &[(usize, Pass)]| -> Vec<String> {
                v.iter()
                    .filter(|(i, _)| *i + 2000 < at)
                    .map(|(i, p)| format!("{i} {p:?}"))
                    .collect()
            };
            assert_eq!(before(&damaged), before(&clean));
        }
    }
}
