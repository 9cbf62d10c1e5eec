//! The load-time ("fused") inference path against its readable reference and against the
//! libm functions it replaces: the rational tanh, the sigmoid built on it, and whole
//! predictions (μ, flags, confidence) on the oracle fixture model.

use std::path::PathBuf;

use proptest::prelude::*;
use tire_nn::Model;
use tire_nn::network::{sigmoid_approx, tanh_approx};

fn model() -> Model {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/oracle_model.json");
    Model::load(path).expect("fixture model loads")
}

#[test]
fn rational_tanh_and_sigmoid_are_within_1e7_of_libm_everywhere() {
    let (mut worst_t, mut worst_s) = (0.0f64, 0.0f64);
    let mut x = -30.0f64;
    while x <= 30.0 {
        let xf = x as f32;
        let t = f64::from(tanh_approx(xf));
        let s = f64::from(sigmoid_approx(xf));
        let xd = f64::from(xf);
        worst_t = worst_t.max((t - xd.tanh()).abs());
        worst_s = worst_s.max((s - 1.0 / (1.0 + (-xd).exp())).abs());
        assert!(
            (-1.0..=1.0).contains(&t) && (0.0..=1.0).contains(&s),
            "range at {x}"
        );
        x += 1.0 / 4096.0;
    }
    // f32 rounding of the result is 6e-8 at |tanh| ≈ 1; the fit adds ≤ 5.3e-8.
    assert!(worst_t <= 1e-7, "tanh: {worst_t:e}");
    assert!(worst_s <= 1e-7, "sigmoid: {worst_s:e}");
    assert_eq!(tanh_approx(0.0), 0.0);
    assert_eq!(tanh_approx(1e30), 1.0);
    assert_eq!(tanh_approx(-1e30), -1.0);
    assert_eq!(sigmoid_approx(1e30), 1.0);
    assert_eq!(sigmoid_approx(-1e30), 0.0);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn fused_prediction_equals_the_reference_within_1e6(
        u in prop::array::uniform5(0usize..1_000_000),
        special in prop::array::uniform5(0u8..16),
    ) {
        let m = model();
        let b = *m.network.bounds();
        // Per feature: a bound, NaN, +∞, −1e30, or anywhere from half a range below the
        // bounds to half a range above (bounds are only known at run time).
        let mut x = [0.0f32; 5];
        for i in 0..5 {
            let (lo, hi) = (b.min[i], b.max[i]);
            let f = u[i] as f32 / 1e6;
            x[i] = match special[i] {
                0 => lo,
                1 => hi,
                2 => f32::NAN,
                3 => f32::INFINITY,
                4 => -1e30,
                _ => lo + (hi - lo) * (2.0 * f - 0.5),
            };
        }
        let fast = m.network.predict_array(&x);
        let slow = m.network.predict_reference(&x);
        prop_assert!((fast.mu - slow.mu).abs() <= 1e-6, "mu {} vs {}", fast.mu, slow.mu);
        prop_assert_eq!(fast.out_of_domain, slow.out_of_domain);
        prop_assert_eq!(fast.clamped_features, slow.clamped_features);
        // Margin slope 2/h in μ̂ (h = half the class gap) plus rounding of the z-scores.
        let classes = m.network.confidence_model().classes();
        let h = 0.5 * (classes[1].mu - classes[0].mu);
        let tol = 1e-5 + 2.0 * 1e-6 / h;
        prop_assert!((fast.confidence - slow.confidence).abs() <= tol,
            "confidence {} vs {}", fast.confidence, slow.confidence);
        if slow.distance.is_finite() {
            prop_assert!((fast.distance - slow.distance).abs() <= 1e-4 * slow.distance.max(1.0));
        } else {
            prop_assert!(fast.distance.is_infinite() || fast.confidence == 0.0);
        }
        // Deterministic: the same input gives the same bits.
        prop_assert_eq!(m.network.predict_array(&x), fast);
    }
}
