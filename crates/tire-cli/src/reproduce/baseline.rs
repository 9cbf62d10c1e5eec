//! The vehicle-dynamics baseline: μ̂ = deceleration / g between consecutive passes, scored
//! against our network on the same dataset passes.

use std::fmt::Write as _;

use tire_nn::Network;
use tire_nn::train;

use crate::dataset::DatasetRow;

/// The deceleration baseline against our network, on the dataset's passes.
pub(super) struct Baseline {
    /// Passes whose true speed fell by more than 1 % since the previous pass.
    pub(super) braking_passes: usize,
    /// RMSE of deceleration / g from the ideal wheel speed, braking passes.
    pub(super) decel_rmse: f64,
    /// MAE of the same.
    decel_mae: f64,
    /// RMSE of deceleration / g from the tire's own V, braking passes.
    tire_decel_rmse: f64,
    /// RMSE of our network, braking passes.
    pub(super) ours_braking_rmse: f64,
    /// Constant-speed passes.
    pub(super) constant_passes: usize,
    /// RMSE of deceleration / g, constant-speed passes.
    decel_constant_rmse: f64,
    /// RMSE of our network, constant-speed passes.
    pub(super) ours_constant_rmse: f64,
}

/// Scores the baseline and `net` on consecutive passes of the dataset's runs.
pub(super) fn deceleration_baseline(rows: &[DatasetRow], net: &Network) -> Baseline {
    let g = tire_sim::STANDARD_GRAVITY_MPS2;
    // Each row is already expressed against its own installation's calibration
    // (`net_features`), so the net must not apply its default reference on top.
    let net = (*net).without_reference();
    let (mut braking, mut constant) = (Vec::new(), Vec::new());
    for pair in rows.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        if a.run_seed != b.run_seed || b.entry_s <= a.entry_s {
            continue;
        }
        // Ideal wheel speed: the simulator's true speed at the two passes.
        let decel =
            f64::from(a.true_speed_mps - b.true_speed_mps) / (b.true_entry_s - a.true_entry_s);
        let mu_decel = (decel / g).max(0.0) as f32;
        // The tire's own speed: V of the two passes (a revolution-mean, so it lags).
        let decel_tire =
            f64::from(a.features.speed_mps - b.features.speed_mps) / (b.entry_s - a.entry_s);
        let mu_tire = (decel_tire / g).max(0.0) as f32;
        let ours = net.predict(&b.net_features()).mu;
        let truly_braking = b.true_speed_mps < 0.99 * a.true_speed_mps;
        if truly_braking {
            braking.push((mu_decel, ours, b.mu, mu_tire));
        } else if b.condition == "constant" {
            constant.push((mu_decel, ours, b.mu, mu_tire));
        }
    }
    type Row = (f32, f32, f32, f32);
    let metric = |v: &[Row], pick: fn(&Row) -> f32| {
        let p: Vec<f32> = v.iter().map(pick).collect();
        let t: Vec<f32> = v.iter().map(|x| x.2).collect();
        train::Metrics::compute(&p, &t)
    };
    let d = metric(&braking, |x| x.0);
    Baseline {
        braking_passes: braking.len(),
        decel_rmse: d.rmse,
        decel_mae: d.mae,
        tire_decel_rmse: metric(&braking, |x| x.3).rmse,
        ours_braking_rmse: metric(&braking, |x| x.1).rmse,
        constant_passes: constant.len(),
        decel_constant_rmse: metric(&constant, |x| x.0).rmse,
        ours_constant_rmse: metric(&constant, |x| x.1).rmse,
    }
}

/// The section "Baseline: μ from the deceleration (vehicle dynamics)".
pub(super) fn section(w: &mut String, b: &Baseline) {
    let _ = writeln!(
        w,
        "## Baseline: μ from the deceleration (vehicle dynamics)\n"
    );
    let _ = writeln!(
        w,
        "A conventional estimator without slip: assume the tire is at its friction limit while \
         braking (ABS) and read μ̂ = −dV/dt / g, with dV/dt between consecutive passes of the \
         same run from an ideal wheel-speed sensor (the simulator's true speed). The \
         simulator brakes at exactly μ·g, which favours this baseline: its error comes only \
         from passes where the brake was applied part-way through the interval. Evaluated on \
         the {} dataset passes whose true speed fell by more than 1 % since the previous pass: \
         RMSE {:.4} (MAE {:.4}); with the tire's own revolution-mean speed V instead of the \
         ideal one, RMSE {:.4} (V lags by a revolution); our network on the same passes: \
         RMSE {:.4}. On the {} \
         constant-speed passes the deceleration is ≈ 0 and the baseline would report μ̂ ≈ 0 \
         (RMSE {:.4}): it has no information until the tire is pushed to its limit, which is the \
         paper's argument for sensing in the tire.\n",
        b.braking_passes,
        b.decel_rmse,
        b.decel_mae,
        b.tire_decel_rmse,
        b.ours_braking_rmse,
        b.constant_passes,
        b.decel_constant_rmse
    );
}
