//! Markdown of docs/reproduction.md from a computed [`Reproduction`], one function per
//! section in page order.

use std::fmt::Write as _;

use tire_dsp::FEATURE_NAMES;
use tire_nn::EstimateFlags;
use tire_nn::train::FeatureAblation;

use super::compute::{COMPARED_INSTALLATIONS, CountStudy, Reproduction};
use super::entry::CLAIM_V0_KMH;
use super::stats::{max, mean, median};
use super::{baseline, entry, first_revolution, held_out};
use crate::dataset;
use crate::training;

/// The page: every section, in order.
pub fn render(r: &Reproduction) -> String {
    let mut s = String::new();
    let w = &mut s;
    header(w, r);
    setup(w, r);
    claims(w, r);
    held_out::section(w, &r.transfer, &r.outcome.model);
    held_out::beyond_section(w, &r.beyond);
    first_revolution::section(w, &r.first_revolution);
    baseline::section(w, &r.baseline);
    test_split(w, r);
    ablation(w, r);
    pearson(w, r);
    entry::section(w, &r.entry);
    s
}

/// Flag names separated by spaces, or a dash for none.
pub(super) fn flags_text(f: EstimateFlags) -> String {
    if f.is_empty() {
        "–".into()
    } else {
        f.iter_names().map(|(n, _)| n).collect::<Vec<_>>().join(" ")
    }
}

/// How a goal came out: "met", or "missed" in bold so a reader cannot miss it.
pub(super) fn verdict(met: bool) -> &'static str {
    if met { "met" } else { "**missed**" }
}

/// The title, the simulated-data warning and how to regenerate.
fn header(w: &mut String, r: &Reproduction) {
    let (config, tc) = (&r.config, &r.train);
    let _ = writeln!(
        w,
        "# Reproduction of the paper's results — on simulated data\n"
    );
    let _ = writeln!(
        w,
        "> **The data here are simulated.** There is no public in-tire recording, so every signal \
         below comes from `tire-sim` (a physics-based simulator calibrated to the paper's \
         ratios) and every feature from the real signal chain (`tire-dsp`). Agreement with the \
         paper shows that the method works on signals *like* the paper's, not that our \
         simulator is the paper's tire.\n"
    );
    let _ = writeln!(
        w,
        "Regenerate this page with `tire reproduce` (from the repository root; the same as \
         `cargo run --release -p tire-cli -- reproduce`). Everything is recomputed from seeds: \
         dataset seed {}, training seed {}, braking runs seeds {}–{}.\n",
        config.dataset.seed,
        tc.seed,
        config.entry_seeds.first().copied().unwrap_or(0),
        config.entry_seeds.last().copied().unwrap_or(0)
    );
}

/// The section "Setup": the recipe and the training run.
fn setup(w: &mut String, r: &Reproduction) {
    let (config, tc, t) = (&r.config, &r.train, &r.outcome.trained);
    let _ = writeln!(w, "## Setup\n");
    let _ = writeln!(w, "- Dataset (`tire dataset`): {}", r.dataset_summary);
    let _ = writeln!(
        w,
        "  balanced over the paper's nine conditions (constant 10–50 km/h, each run holding \
         its nominal speed within ±{:.0} % but not below {} km/h; braking from 35/40/45/50 km/h) × cement and fresh \
         snow; μ drawn per run from 0.75 ± 0.013 and 0.23 ± 0.011; nuisance parameters drawn \
         per run; passes below {} km/h dropped.",
        100.0 * dataset::HELD_SPEED_SPREAD,
        dataset::HELD_SPEED_MIN_KMH,
        config.dataset.min_speed_kmh
    );
    let _ = writeln!(
        w,
        "- Chain: Savitzky–Golay {}/{}, sample rate {} Hz, circumference {} m.",
        config.dataset.chain.smoothing_window,
        config.dataset.chain.smoothing_order,
        config.dataset.chain.sample_rate_hz,
        config.dataset.chain.circumference_m
    );
    let _ = writeln!(
        w,
        "- Training (`tire train`): {}.",
        tc.optimizer_description()
    );
    let _ = writeln!(
        w,
        "- Split {}/{}/{} (train/validation/test); {} epochs run (limit {}), weights of epoch {} kept{}.",
        t.split.train.len(),
        t.split.validation.len(),
        t.split.test.len(),
        t.fit.epochs_run(),
        tc.max_epochs,
        t.fit.kept_epoch,
        if t.fit.stopped_early {
            ", early stop fired"
        } else {
            ""
        }
    );
    let _ = writeln!(
        w,
        "- Retrained model bit-identical to `{}`: {}.\n",
        config.committed_model.display(),
        match r.identical {
            Some(true) => "**yes**",
            Some(false) => "**no** (the committed model is stale: run `tire train`)",
            None => "(committed model missing or unreadable)",
        }
    );
}

/// The claims table: each of the paper's claims beside ours.
fn claims(w: &mut String, r: &Reproduction) {
    let m = r.outcome.trained.test.overall;
    let f = &r.features;
    let cv = r.outcome.cross_validation.as_ref();
    let (drops, pearson) = (&r.entry.app_drops, &r.pearson);
    let _ = writeln!(
        w,
        "## The paper's claims, side by side (docs/method.md, section 4)\n"
    );
    let _ = writeln!(w, "| claim | paper | ours (simulated) | command |");
    let _ = writeln!(w, "|---|---|---|---|");
    let _ = writeln!(
        w,
        "| test RMSE | < 0.015 (≈ 0.012) | {:.4} | `tire train` |",
        m.rmse
    );
    let _ = writeln!(w, "| R² | > 0.96 | {:.4} | `tire train` |", m.r2);
    let _ = writeln!(
        w,
        "| identification accuracy 1 − mean(\\|μ̂ − μ\\|/μ) | 96.2 % | {:.2} % | `tire train` |",
        100.0 * m.accuracy
    );
    if let Some(cv) = cv {
        let _ = writeln!(
            w,
            "| 10-fold cross-validation | \"favorable stability\" (no figures) | {} (mean ± sample s.d. over folds) | `tire train` |",
            crate::training::cv_figures(cv)
        );
    }
    let (sc20, ss20, ss10) = (f.sigma_cement_20, f.sigma_snow_20, f.sigma_snow_10);
    let _ = writeln!(
        w,
        "| σ, cement vs snow, 20 km/h | 15.4 vs 4.2 (−73 %); snow at 10 km/h 0.6 | {sc20:.1} vs {ss20:.1} m/s² ({:+.0} %); snow at 10 km/h {ss10:.1} m/s² | `tire reproduce` (on the `tire dataset` vectors) |",
        100.0 * (ss20 / sc20 - 1.0)
    );
    let _ = writeln!(
        w,
        "| W on snow vs cement, same speed | +105.8 % | {:+.1} % (mean of 10–50 km/h; {}) | `tire reproduce` (on the `tire dataset` vectors) |",
        mean(f.w_gain_pct.iter().copied()),
        f.w_gain_pct
            .iter()
            .map(|g| format!("{g:+.0} %"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        w,
        "| A_pp at snow entry, 35 km/h braking | falls to ≈ 30 % within one revolution | first snow pass at {:.0} % of the last cement pass (median of {} runs; range {:.0}–{:.0} %) | `tire reproduce` |",
        100.0 * median(drops.clone()),
        drops.len(),
        100.0 * drops.iter().copied().fold(f64::INFINITY, f64::min),
        100.0 * drops.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    );
    let (l35, r35, first_mu35) = r
        .entry
        .speed(CLAIM_V0_KMH)
        .map_or((&[][..], &[][..], &[][..]), |s| {
            (&s.lag_ms[..], &s.lag_revs[..], &s.first_mu[..])
        });
    let _ = writeln!(
        w,
        "| μ trace at snow entry (35 km/h braking) | 0.75 → 0.23 within the first revolution | first estimate from a snow pass: μ = {:.3} (median of {} runs), available {:.0} ms = {:.2} revolutions after the contact centre reached the snow (median; max {:.0} ms = {:.2} rev) | `tire reproduce` |",
        median(first_mu35.to_vec()),
        l35.len(),
        median(l35.to_vec()),
        median(r35.to_vec()),
        max(l35),
        max(r35)
    );
    let order = ranked(r);
    let _ = writeln!(
        w,
        "| feature contributions (ablation) | W 32.7 % > sigma 24.1 % > A_pp 18.5 % > eps_peak 15.3 % > V 9.4 % | {} | `tire reproduce` |",
        order
            .iter()
            .map(|a| format!("{} {:.1} %", a.feature, a.contribution_pct))
            .collect::<Vec<_>>()
            .join(" > ")
    );
    let max_r = (0..5)
        .flat_map(|i| ((i + 1)..5).map(move |j| (i, j)))
        .map(|(i, j)| (pearson[i][j], i, j))
        .fold((0.0f64, 0, 0), |best, c| {
            if c.0.abs() > best.0.abs() { c } else { best }
        });
    let below = (0..5)
        .flat_map(|i| ((i + 1)..5).map(move |j| (i, j)))
        .filter(|&(i, j)| pearson[i][j].abs() < 0.6)
        .count();
    let _ = writeln!(
        w,
        "| pairwise Pearson correlation | all below 0.6 | {below} of 10 pairs below 0.6; largest {:+.2} ({}–{}) | `tire reproduce` |",
        max_r.0, FEATURE_NAMES[max_r.1], FEATURE_NAMES[max_r.2]
    );
    let _ = writeln!(
        w,
        "| pulse timing error | < 0.1 ms | entry: median {:.3} ms, 95th pct {:.3} ms; exit: median {:.3} ms, 95th pct {:.3} ms (chain vs simulator truth, all {} dataset passes) | `tire reproduce` (on the `tire dataset` vectors) |",
        f.entry_error_ms.0, f.entry_error_ms.1, f.exit_error_ms.0, f.exit_error_ms.1, f.passes
    );
    let _ = writeln!(
        w,
        "| traditional estimators (Pacejka, brush, slip-based) | RMSE > 0.035, need large slip | slip-based and brush models not reproduced (the simulator rolls without slip); a vehicle-dynamics baseline μ̂ = deceleration / g: RMSE {:.4} on {} passes while braking, from an ideal wheel-speed signal (ours on the same passes: {:.4}); at constant speed it has no excitation and cannot identify μ at all (ours: RMSE {:.4} on {} passes) — see below | `tire reproduce` |\n",
        r.baseline.decel_rmse,
        r.baseline.braking_passes,
        r.baseline.ours_braking_rmse,
        r.baseline.ours_constant_rmse,
        r.baseline.constant_passes
    );
}

/// The section "Test split, per surface and speed", with the cross-validation folds.
fn test_split(w: &mut String, r: &Reproduction) {
    let t = &r.outcome.trained;
    let cv = r.outcome.cross_validation.as_ref();
    let _ = writeln!(w, "## Test split, per surface and speed\n");
    let _ = writeln!(w, "{}", training::evaluation_table(&t.test));
    let _ = writeln!(
        w,
        "Within one surface the label varies only by the per-run μ draw (s.d. 0.013 cement, \
         0.011 snow), which no feature carries: an RMSE of about 0.012 is the floor, and the \
         per-surface R² would be ≤ 0 by construction, so it is not shown.\n"
    );
    if let Some(cv) = cv {
        let _ = writeln!(w, "### Cross-validation folds\n");
        let _ = writeln!(w, "| fold | n | RMSE | R² | accuracy | epochs |");
        let _ = writeln!(w, "|---:|---:|---:|---:|---:|---:|");
        for (k, (f, e)) in cv.folds.iter().zip(&cv.epochs).enumerate() {
            let _ = writeln!(
                w,
                "| {} | {} | {:.4} | {:.4} | {:.2} % | {} |",
                k + 1,
                f.count,
                f.rmse,
                f.r2,
                100.0 * f.accuracy,
                e
            );
        }
        let _ = writeln!(w, "\n{}\n", training::cv_line(cv));
        if let Some(d) = &r.extreme_draw {
            let _ = writeln!(
                w,
                "The most extreme label draw in the dataset: a {} run on {} at {} km/h with μ = {:.4} ({:+.1} σ of the paper's spread from the {} mean), {} vectors. The net cannot know a run's μ draw from its signals (it answers ≈ the surface mean), so a fold holding such a run shows a larger RMSE.\n",
                d.condition, d.surface, d.nominal_kmh, d.mu, d.sigmas, d.surface, d.vectors
            );
        }
    }
}

/// The section "Feature ablation".
fn ablation(w: &mut String, r: &Reproduction) {
    let _ = writeln!(w, "## Feature ablation\n");
    let seed = r.train.seed;
    let others: Vec<String> = r
        .ablation_other_seeds
        .iter()
        .map(|(s, _)| s.to_string())
        .collect();
    let _ = writeln!(
        w,
        "Each feature in turn is held at 0 (normalised) through training and test and the net \
         retrained under the same 10 folds; contribution = its RMSE increase over the full \
         model's CV RMSE ({:.4}), as a share of the summed positive increases. Training seed \
         {seed}; the contribution is repeated with training seeds {} (same folds, other \
         initialisation and shuffling), because it moves with them.\n",
        r.ablation_cv.rmse.mean,
        others.join(" and ")
    );
    let seed_cols: String = others.iter().map(|s| format!(" seed {s} |")).collect();
    let _ = writeln!(
        w,
        "| feature removed | CV RMSE | increase | contribution |{seed_cols} paper |"
    );
    let _ = writeln!(
        w,
        "|---|---:|---:|---:|{}---:|",
        "---:|".repeat(others.len())
    );
    let paper = [9.4, 15.3, 32.7, 18.5, 24.1];
    for (k, (a, p)) in r.ablation.iter().zip(paper).enumerate() {
        let other: String = r
            .ablation_other_seeds
            .iter()
            .map(|(_, ab)| format!(" {:.1} % |", ab[k].contribution_pct))
            .collect();
        let _ = writeln!(
            w,
            "| {} | {:.4} ± {:.4} | {:+.4} | {:.1} % |{other} {p} % |",
            a.feature, a.rmse.mean, a.rmse.std, a.rmse_increase, a.contribution_pct
        );
    }
    let top = ranked(r).first().copied();
    let gap = |k: usize| {
        let [c, s] = r.features.input_range[k];
        format!("cement {:.2}–{:.2}, snow {:.2}–{:.2}", c.0, c.1, s.0, s.1)
    };
    let sigma_slow = r.features.sigma_slow_range;
    let strain_factor = tire_sim::InstallationSpread::default().snow_strain_factor;
    let largest_other = r
        .ablation_other_seeds
        .iter()
        .flat_map(|(s, ab)| ab.iter().map(move |a| (*s, a)))
        .max_by(|a, b| a.1.contribution_pct.total_cmp(&b.1.contribution_pct));
    let worst = top.filter(|a| a.contribution_pct > 50.0);
    let worst_other = largest_other.filter(|(_, a)| a.contribution_pct > 50.0);
    // The same ablation on other draws of the dataset (training seed as above).
    let per_data: Vec<String> = r
        .ablation_other_data
        .iter()
        .map(|(s, ab)| format!("dataset seed {s}: {}", shares(ab)))
        .collect();
    let worst_data = r
        .ablation_other_data
        .iter()
        .flat_map(|(s, ab)| ab.iter().map(move |a| (*s, a)))
        .filter(|(_, a)| a.contribution_pct > 50.0)
        .max_by(|a, b| a.1.contribution_pct.total_cmp(&b.1.contribution_pct));
    if !per_data.is_empty() {
        let _ = writeln!(
            w,
            "\nThe same ablation on other draws of the dataset (new runs and installations, \
             training seed {seed}): {}.",
            per_data.join("; ")
        );
    }
    let _ = writeln!(
        w,
        "\nGoal (no feature above 50 %): {}.\n",
        match (worst, worst_other, worst_data) {
            (Some(a), _, _) => format!(
                "**missed**, {} carries {:.1} % (seed {seed})",
                a.feature, a.contribution_pct
            ),
            (None, Some((s, a)), _) => format!(
                "**missed** under seed {s}, where {} carries {:.1} % (met under seed {seed})",
                a.feature, a.contribution_pct
            ),
            (None, None, Some((s, a))) => format!(
                "**missed** on dataset seed {s}, where {} carries {:.1} % (met on dataset seed {})",
                a.feature, a.contribution_pct, r.config.dataset.seed
            ),
            (None, None, None) => format!(
                "{} under every training seed and every dataset seed",
                verdict(true)
            ),
        }
    );
    let _ = writeln!(
        w,
        "Why: the net's inputs are each feature over its installation's reference (1st–99th \
         percentile of the ratio over the dataset): eps_peak {}, W {}, A_pp {}, sigma {}. \
         Each input alone nearly separates the two surfaces, so a removed feature costs only \
         what the others cannot cover: the passes where they are ambiguous, measured in \
         thousandths above the RMSE floor of the per-run μ draw (about 0.012); increases \
         smaller than the ± column are fold-to-fold noise. eps_peak and A_pp both follow how far \
         the liner flattens in the patch, which on snow is set by the curvature the snow \
         leaves (`snow_curvature_retained`, docs/simulator.md); each installation also draws \
         the snow's strain apart from that curvature (`snow_strain_factor`, ×{:.2}–{:.2}), \
         yet the two inputs still move together (Pearson {:+.2}). sigma is the weakest separator: \
         at 10 km/h its ratio spans {:.2}–{:.2} on cement and {:.2}–{:.2} on snow, where the \
         tread vibration is near the accelerometer's noise and quantisation floor, which the \
         power-law reference (docs/calibration.md) does not model, and each run draws its own \
         vibration level and speed exponent around the calibration drive's. W, a length free \
         of every sensor gain and of the liner's curvature, covers the passes where the \
         others are ambiguous, so removing it costs the most. The paper's order comes from \
         field data whose gauge, snow and noise we do not know; ours measures the simulator's \
         redundancy, not the physical importance.\n",
        gap(1),
        gap(2),
        gap(3),
        gap(4),
        strain_factor[0],
        strain_factor[1],
        r.pearson[1][3],
        sigma_slow[0].0,
        sigma_slow[0].1,
        sigma_slow[1].0,
        sigma_slow[1].1,
    );
    if let Some(c) = &r.compared {
        compared_study(w, c);
    }
}

/// The paragraph on [`CountStudy`]: why a dataset draws as many installations as it does.
fn compared_study(w: &mut String, n: &CountStudy) {
    let largest = |ab: &[FeatureAblation]| {
        ab.iter()
            .max_by(|a, b| a.contribution_pct.total_cmp(&b.contribution_pct))
            .map_or(("none", 0.0), |a| (a.feature, a.contribution_pct))
    };
    let per_seed: Vec<String> = n
        .ablation
        .iter()
        .map(|(s, ab)| {
            let (f, pct) = largest(ab);
            format!("seed {s}: {f} {pct:.1} %")
        })
        .collect();
    let first = n
        .ablation
        .first()
        .map_or(String::new(), |(_, ab)| shares(ab));
    let ablation_met = n.ablation.iter().all(|(_, ab)| largest(ab).1 <= 50.0);
    let c = &n.calibrated;
    let transfer_met = c.share_valid_within() >= 0.9
        && c.valid_wrong_side == 0
        && n.uncalibrated.valid_wrong_side == 0;
    let _ = writeln!(
        w,
        "Why a dataset draws {} installations: the same recipe with {} (each then recurs over \
         about three runs) gives contributions (seed {}) {first}; largest per \
         training seed: {} (goal {}). Its model on the held-out installations above: \
         {:.1} % of passes VALID within 0.15 with their calibration, {} VALID on the wrong \
         side, uncalibrated {} on the wrong side (transfer goal {}). The increases behind \
         the shares are thousandths of RMSE, earned on the few passes where the other \
         features are ambiguous: with few installations those passes come from a handful of \
         draws, each repeated over several runs, so the shares measure those draws; with an \
         installation of its own for most runs they measure the spread. Simulated data.\n",
        dataset::DEFAULT_INSTALLATIONS,
        COMPARED_INSTALLATIONS,
        n.ablation.first().map_or(0, |(s, _)| *s),
        per_seed.join(", "),
        verdict(ablation_met),
        100.0 * c.share_valid_within(),
        c.valid_wrong_side,
        n.uncalibrated.valid_wrong_side,
        verdict(transfer_met),
    );
}

/// The section "Pearson correlation of the features (whole dataset)".
fn pearson(w: &mut String, r: &Reproduction) {
    let pearson = &r.pearson;
    let _ = writeln!(
        w,
        "## Pearson correlation of the features (whole dataset)\n"
    );
    let _ = writeln!(w, "| | {} |", FEATURE_NAMES.join(" | "));
    let _ = writeln!(w, "|---|{}", "---:|".repeat(5));
    for i in 0..5 {
        let _ = writeln!(
            w,
            "| {} | {} |",
            FEATURE_NAMES[i],
            (0..5)
                .map(|j| format!("{:+.2}", pearson[i][j]))
                .collect::<Vec<_>>()
                .join(" | ")
        );
    }
    let _ = writeln!(
        w,
        "\nWhy ours may differ: A_pp and σ both grow with speed (centripetal level ∝ V², tread \
         vibration ∝ V^k) on either surface, so over 10–50 km/h they correlate strongly with \
         each other and with V; eps_peak and W are both set mainly by the surface, so across a \
         two-surface dataset they anti-correlate. The paper does not say over which data its \
         coefficients were computed (per surface, per speed, or pooled); pooled over our \
         balanced dataset they are not all below 0.6.\n"
    );
}

/// Each feature's contribution in one ablation, in feature order: `V 4.1 %, eps_peak …`.
fn shares(ab: &[FeatureAblation]) -> String {
    ab.iter()
        .map(|a| format!("{} {:.1} %", a.feature, a.contribution_pct))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The ablations by contribution, largest first.
fn ranked(r: &Reproduction) -> Vec<&FeatureAblation> {
    let mut order: Vec<_> = r.ablation.iter().collect();
    order.sort_by(|a, b| b.contribution_pct.total_cmp(&a.contribution_pct));
    order
}
