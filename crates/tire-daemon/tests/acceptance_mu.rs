//! Acceptance: the daemon binary runs on the built-in simulated sensor node (simulator →
//! frame encoder → pty master; daemon reads the pty slave through the serial path), and this
//! process subscribes over iceoryx2. Judged against the simulator's ground truth: μ on
//! cement, the first estimate on the snow, steady snow, and contiguous sequence numbers.
//! Data are simulated. Needs the trained `models/default.json`.

mod common;

use std::time::Duration;

use common::{Daemon, collect, matching_pass, truth_passes, unique_service};
use tire_daemon::config::SimScenario;
use tire_daemon::payload::{EstimatePayload, flags};
use tire_daemon::publish::EstimateSubscriber;
use tire_sim::SurfaceKind;

struct Wheel {
    index: u32,
    scenario: SimScenario,
    speed_kmh: f32,
    seed: u64,
}

const WHEELS: [Wheel; 2] = [
    // The paper's Fig. 7 run: braking from 35 km/h, brakes on 3.2 m before the snow.
    Wheel {
        index: 0,
        scenario: SimScenario::PaperBraking,
        speed_kmh: 35.0,
        seed: 101,
    },
    Wheel {
        index: 1,
        scenario: SimScenario::PaperConstant,
        speed_kmh: 30.0,
        seed: 202,
    },
];

fn scenario_name(s: SimScenario) -> &'static str {
    match s {
        SimScenario::PaperBraking => "paper-braking",
        SimScenario::PaperConstant => "paper-constant",
    }
}

#[test]
fn estimates_over_iceoryx2_follow_cement_snow_cement_with_nothing_lost() {
    let service = unique_service("mu");
    let node = common::test_node();
    // Subscribe before the daemon starts: nothing it publishes can be missed.
    let sub = EstimateSubscriber::new(&node, &service).unwrap();

    let dir = tempfile::tempdir().unwrap();
    let mut toml = common::model_and_publish_toml(&common::trained_model(), &service);
    for w in &WHEELS {
        toml += &format!(
            "\n[[wheel]]\nname = \"W{i}\"\nindex = {i}\nsource = {{ kind = \"sim\", scenario = \"{}\", speed_kmh = {:.1}, seed = {} }}\n",
            scenario_name(w.scenario),
            w.speed_kmh,
            w.seed,
            i = w.index
        );
    }
    let config = dir.path().join("daemon.toml");
    std::fs::write(&config, toml).unwrap();

    let truths: Vec<_> = WHEELS
        .iter()
        .map(|w| truth_passes(w.scenario, w.speed_kmh, w.seed))
        .collect();
    let daemon = Daemon::start(&config, &["--duration", "12"]);
    // Both runs are over once every truth pass has had its estimate (or after 20 s).
    let estimates = collect(&sub, Duration::from_secs(20), |got| {
        WHEELS
            .iter()
            .zip(&truths)
            .all(|(w, t)| got.iter().filter(|e| e.wheel == w.index).count() + 1 >= t.len())
    });
    daemon.terminate();
    let (status, stderr) = daemon.wait(Duration::from_secs(10));
    assert_eq!(status.and_then(|s| s.code()), Some(0), "daemon: {stderr}");

    for (w, truth) in WHEELS.iter().zip(&truths) {
        let mine: Vec<&EstimatePayload> = estimates.iter().filter(|e| e.wheel == w.index).collect();
        let seqs: Vec<u64> = mine.iter().map(|e| e.sequence).collect();
        let expected: Vec<u64> = (0..mine.len() as u64).collect();
        assert_eq!(
            seqs, expected,
            "wheel {}: sequence numbers not contiguous",
            w.index
        );
        assert!(
            mine.len() >= 6,
            "wheel {}: only {} estimates",
            w.index,
            mine.len()
        );

        let snow_start_s = truth
            .iter()
            .find(|p| p.surface == SurfaceKind::FreshSnow)
            .map(|p| p.entry_s)
            .expect("the run crosses the snow");
        let report: Vec<String> = mine
            .iter()
            .map(|e| {
                let p = matching_pass(e, truth);
                format!(
                    "  t {:.3} μ {:.3} conf {:.2} flags {:#x} truth {:?}",
                    e.sensor_time_s(),
                    e.mu,
                    e.confidence,
                    e.flags,
                    p.map(|p| (p.surface.name(), p.mu))
                )
            })
            .collect();
        let report = report.join("\n");

        // Cement before the snow: valid estimates near the reference 0.75.
        let cement: Vec<f32> = mine
            .iter()
            .filter(|e| e.is_valid())
            .filter(|e| {
                matching_pass(e, truth)
                    .is_some_and(|p| p.surface == SurfaceKind::Cement && p.entry_s < snow_start_s)
            })
            .map(|e| e.mu)
            .collect();
        // The wheels run on the model's default calibration (the nominal tire's). A wheel whose
        // nuisance draw puts its cement passes outside what that calibration covers must
        // withhold them, saying why (UNCALIBRATED), never publish them as VALID; otherwise
        // at least two VALID cement estimates near 0.75.
        let cement_passes: Vec<&&EstimatePayload> = mine
            .iter()
            .filter(|e| {
                matching_pass(e, truth)
                    .is_some_and(|p| p.surface == SurfaceKind::Cement && p.entry_s < snow_start_s)
            })
            .collect();
        let withheld_uncalibrated = !cement_passes.is_empty()
            && cement_passes
                .iter()
                .all(|e| !e.is_valid() && e.flags & flags::UNCALIBRATED != 0);
        assert!(
            cement.len() >= 2 || withheld_uncalibrated,
            "wheel {}: valid cement estimates {cement:?}\n{report}",
            w.index
        );
        for mu in &cement {
            assert!(
                (mu - 0.75).abs() <= 0.08,
                "wheel {}: cement μ {mu}\n{report}",
                w.index
            );
        }

        // The first estimate of a pass on the snow already reads low grip.
        let on_snow: Vec<&&EstimatePayload> = mine
            .iter()
            .filter(|e| {
                matching_pass(e, truth).is_some_and(|p| p.surface == SurfaceKind::FreshSnow)
            })
            .collect();
        let first = on_snow
            .first()
            .unwrap_or_else(|| panic!("wheel {}: no snow estimate\n{report}", w.index));
        assert!(
            first.mu <= 0.4,
            "wheel {}: first snow μ {}\n{report}",
            w.index,
            first.mu
        );
        assert_eq!(first.flags & flags::GAP, 0, "wheel {}\n{report}", w.index);

        // Steady snow (every later pass on the snow): 0.23 ± 0.03.
        let steady: Vec<f32> = on_snow.iter().skip(1).map(|e| e.mu).collect();
        assert!(
            !steady.is_empty(),
            "wheel {}: one snow pass only\n{report}",
            w.index
        );
        for mu in &steady {
            assert!(
                (mu - 0.23).abs() <= 0.03,
                "wheel {}: steady snow μ {mu}\n{report}",
                w.index
            );
        }
        eprintln!(
            "wheel {}: cement {cement:?}, first snow {:.3}, steady snow {steady:?}",
            w.index, first.mu
        );
    }
}
