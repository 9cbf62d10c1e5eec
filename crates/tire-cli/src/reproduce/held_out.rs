//! Leave-one-tire-out: the retrained model on installations outside its training draws.

use std::fmt::Write as _;

use tire_nn::Model;
use tire_sim::Installation;

use super::render::verdict;
use crate::transfer::{self, TransferResult};

/// The section "Leave-one-tire-out": each held-out installation, calibrated and not, and the
/// model's calibration prior.
pub(super) fn section(w: &mut String, results: &[TransferResult], model: &Model) {
    let _ = writeln!(
        w,
        "## Leave-one-tire-out: installations the model never saw\n"
    );
    let _ = writeln!(
        w,
        "The model is trained on randomised installations (`InstallationSpread::default`, \
         docs/calibration.md), each expressed relative to its own simulated calibration drive. \
         Here it meets installations at or beyond the edge of those draws. Each drives 10 s at \
         15 and 10 s at 40 km/h on cement (its calibration, fitted by `Calibration::fit`), then the paper's \
         nine conditions on cement and on fresh snow; every run goes through two estimators, \
         one with that calibration and one on the model's default (the nominal tire's). Scored: \
         every pass the chain trusts (not the first two passes of a run: the first has no period, the second's period has nothing yet to be checked against) at \
         ≥ 9.5 km/h. Wrong side = VALID with μ̂ across the midpoint 0.49 from the true μ. \
         Simulated data.\n"
    );
    let _ = writeln!(
        w,
        "| installation | passes | calibrated: VALID | VALID within 0.15 | VALID wrong side | RMSE (VALID) | accuracy (VALID) | uncalibrated: VALID | VALID wrong side | RMSE (VALID) | RMSE, all passes, flags ignored | calibration drive on snow |"
    );
    let _ = writeln!(
        w,
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"
    );
    let (cal_all, unc_all) = transfer::totals(results);
    for r in results {
        let c = &r.calibrated;
        let u = &r.uncalibrated;
        let snow = match &r.snow_calibration {
            Err(e) => format!(
                "rejected: {}",
                e.split_once("): ").map_or(e.as_str(), |(_, m)| m)
            ),
            Ok(_) => "**accepted** (not detected)".to_owned(),
        };
        let cal_cols = if r.calibration.is_ok() {
            format!(
                "{:.1} % | {:.1} % | {} | {:.4} | {:.2} %",
                100.0 * c.share_valid(),
                100.0 * c.share_valid_within(),
                c.valid_wrong_side,
                c.rmse_valid(),
                100.0 * c.accuracy_valid()
            )
        } else {
            format!(
                "calibration failed: {} | – | – | – | –",
                r.calibration.as_ref().err().map_or("", |e| e.as_str())
            )
        };
        let _ = writeln!(
            w,
            "| {} | {} | {cal_cols} | {:.1} % | {} | {:.4} | {:.4} | {snow} |",
            r.name,
            u.passes,
            100.0 * u.share_valid(),
            u.valid_wrong_side,
            u.rmse_valid(),
            u.rmse_all(),
        );
    }
    let _ = writeln!(
        w,
        "| **all held-out** | {} | {:.1} % | {:.1} % | {} | {:.4} | {:.2} % | {:.1} % | {} | {:.4} | {:.4} | |\n",
        unc_all.passes,
        100.0 * cal_all.share_valid(),
        100.0 * cal_all.share_valid_within(),
        cal_all.valid_wrong_side,
        cal_all.rmse_valid(),
        100.0 * cal_all.accuracy_valid(),
        100.0 * unc_all.share_valid(),
        unc_all.valid_wrong_side,
        unc_all.rmse_valid(),
        unc_all.rmse_all(),
    );
    let _ = writeln!(
        w,
        "Targets: calibrated ≥ 90 % of passes VALID and within 0.15, 0 VALID \
         on the wrong side; uncalibrated 0 VALID on the wrong side. Measured: calibrated {:.1} % \
         VALID within 0.15 ({}), {} on the wrong side ({}); uncalibrated {} on the wrong side ({}).\n",
        100.0 * cal_all.share_valid_within(),
        verdict(cal_all.share_valid_within() >= 0.9),
        cal_all.valid_wrong_side,
        verdict(cal_all.valid_wrong_side == 0),
        unc_all.valid_wrong_side,
        verdict(unc_all.valid_wrong_side == 0),
    );
    if let Some(r) = &model.reference {
        let p = &r.prior;
        let _ = writeln!(
            w,
            "The model's calibration prior (from its training installations): speed exponents \
             eps_peak {:.2} ± {:.2}, W {:.2} ± {:.2}, A_pp {:.2} ± {:.2}, sigma {:.2} ± {:.2}; \
             W at 36 km/h {:.3}–{:.3} m; A_pp over the centripetal level at 36 km/h {:.2}–{:.2}. Default calibration: {}.\n",
            p.exponents[0],
            p.exponent_tolerance[0],
            p.exponents[1],
            p.exponent_tolerance[1],
            p.exponents[2],
            p.exponent_tolerance[2],
            p.exponents[3],
            p.exponent_tolerance[3],
            p.contact_length_m[0],
            p.contact_length_m[1],
            p.centripetal_ratio[0],
            p.centripetal_ratio[1],
            r.default_calibration.summary()
        );
    }
}

/// The section on installations drawn beyond the training ranges: where the guarantees of the
/// section above end (not a target).
pub(super) fn beyond_section(w: &mut String, beyond: &[(Installation, TransferResult)]) {
    if beyond.is_empty() {
        return;
    }
    let s = transfer::beyond_spread();
    let _ = writeln!(w, "### Beyond the training ranges on every axis\n");
    let _ = writeln!(
        w,
        "{} installations drawn at random from ranges that reach past both ends of every training \
         range (`tire_cli::transfer::beyond_spread`: circumference {:.2}–{:.2} m, load \
         ×{:.2}–{:.2}, strain gain ×{:.1}–{:.1}, snow kept curvature {:.2}–{:.2}, snow strain \
         ×{:.1}–{:.1}, snow contact ×{:.1}–{:.1}, and the vibration and edge ranges widened \
         likewise), one run per condition and surface, scored as above. Not a target: it shows \
         where the section above stops holding. Listed: every installation with a VALID pass on \
         the wrong side or a failed calibration. Simulated data.\n",
        beyond.len(),
        s.rolling_circumference_m[0],
        s.rolling_circumference_m[1],
        s.load_factor[0],
        s.load_factor[1],
        s.strain_gain[0],
        s.strain_gain[1],
        s.snow_curvature_retained[0],
        s.snow_curvature_retained[1],
        s.snow_strain_factor[0],
        s.snow_strain_factor[1],
        s.snow_contact_factor[0],
        s.snow_contact_factor[1],
    );
    let _ = writeln!(
        w,
        "| draw | circumference, m | load × | strain gain × | snow curvature kept | snow strain × | snow contact × | passes | calibrated: VALID within 0.15 | VALID wrong side | uncalibrated: VALID | VALID wrong side |"
    );
    let _ = writeln!(
        w,
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    );
    let (cal_all, unc_all) = transfer::totals(beyond.iter().map(|(_, r)| r));
    let (mut cal_bad, mut unc_bad, mut failed) = (0, 0, 0);
    for (k, (i, r)) in beyond.iter().enumerate() {
        cal_bad += usize::from(r.calibrated.valid_wrong_side > 0);
        unc_bad += usize::from(r.uncalibrated.valid_wrong_side > 0);
        failed += usize::from(r.calibration.is_err());
        let listed = r.calibrated.valid_wrong_side > 0
            || r.uncalibrated.valid_wrong_side > 0
            || r.calibration.is_err();
        if !listed {
            continue;
        }
        let cal = if r.calibration.is_ok() {
            format!(
                "{:.1} % | {}",
                100.0 * r.calibrated.share_valid_within(),
                r.calibrated.valid_wrong_side
            )
        } else {
            "calibration rejected | –".to_owned()
        };
        let _ = writeln!(
            w,
            "| {k} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {cal} | {:.1} % | {} |",
            i.rolling_circumference_m,
            i.load_factor,
            i.strain_gain,
            i.snow_curvature_retained,
            i.snow_strain_factor,
            i.snow_contact_factor,
            r.uncalibrated.passes,
            100.0 * r.uncalibrated.share_valid(),
            r.uncalibrated.valid_wrong_side,
        );
    }
    let _ = writeln!(
        w,
        "| **all {}** | | | | | | | {} | {:.1} % | {} | {:.1} % | {} |\n",
        beyond.len(),
        unc_all.passes,
        100.0 * cal_all.share_valid_within(),
        cal_all.valid_wrong_side,
        100.0 * unc_all.share_valid(),
        unc_all.valid_wrong_side,
    );
    let _ = writeln!(
        w,
        "Calibrated: {} VALID passes on the wrong side, on {cal_bad} of {} installations (calibration \
         drives rejected: {failed}); uncalibrated: {} of {} VALID passes on the wrong side, on \
         {unc_bad} installations. The confidence measures each feature's distance from a \
         training class on its own (docs/model-format.md), so a pass whose features each lie \
         within a few spreads of a class but disagree with one another (one reading like \
         cement, another like snow) can still be trusted.\n",
        cal_all.valid_wrong_side,
        beyond.len(),
        unc_all.valid_wrong_side,
        unc_all.valid,
    );
}
