//! Properties of both Savitzky–Golay paths: polynomials up to the order pass unchanged, the
//! impulse response is the coefficient vector, and the exact integer path agrees with the
//! floating-point direct form.

mod common;

use common::exact_outputs;
use proptest::prelude::*;
use tire_dsp::{IntSavGolCoeffs, SavGol, SavGolCoeffs};

fn poly(a: &[f64], t: f64) -> f64 {
    a.iter().rev().fold(0.0, |acc, c| acc * t + c)
}

fn dpoly(a: &[f64], t: f64) -> f64 {
    a.iter()
        .enumerate()
        .skip(1)
        .rev()
        .fold(0.0, |acc, (j, c)| acc * t + j as f64 * c)
}

/// (window, order) with odd window ≤ `max_w` and order < window, ≤ `max_p`.
fn window_order(max_w: usize, max_p: usize) -> impl Strategy<Value = (usize, usize)> {
    (0..=max_w / 2).prop_flat_map(move |half| {
        let w = 2 * half + 1;
        (Just(w), 0..=max_p.min(w - 1))
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn float_polynomial_up_to_the_order_passes_unchanged(
        (w, p) in window_order(101, 6),
        coeffs in prop::collection::vec(-3.0f64..3.0, 7),
        degree_pick in 0usize..7,
    ) {
        let degree = degree_pick.min(p);
        let a = &coeffs[..=degree];
        let c = SavGolCoeffs::<f64>::new(w, p).unwrap();
        // Scaled abscissa keeps values O(1) whatever the degree; slope is per sample.
        let scale = w as f64;
        let x: Vec<f64> = (0..3 * w).map(|i| poly(a, (i as f64 - 1.5 * w as f64) / scale)).collect();
        let mut y = vec![0.0; x.len() - w + 1];
        let mut s = vec![0.0; x.len() - w + 1];
        c.smooth_valid(&x, &mut y);
        c.slope_valid(&x, &mut s);
        let m = w / 2;
        for i in 0..y.len() {
            let t = ((i + m) as f64 - 1.5 * w as f64) / scale;
            prop_assert!((y[i] - poly(a, t)).abs() < 1e-9, "value at {i}: {} vs {}", y[i], poly(a, t));
            if p >= 1 {
                let want = dpoly(a, t) / scale;
                prop_assert!((s[i] - want).abs() < 1e-9, "slope at {i}: {} vs {want}", s[i]);
            }
        }
    }

    #[test]
    fn streaming_impulse_response_is_the_reversed_coefficient_vector((w, p) in window_order(101, 6)) {
        let c = SavGolCoeffs::<f64>::new(w, p).unwrap();
        let mut st = SavGol::new(&c);
        let mut out = Vec::new();
        for i in 0..3 * w {
            let x = if i == w { 1.0 } else { 0.0 };
            if let Some((v, s)) = st.push_with_slope(&c, x) {
                out.push((v, s));
            }
        }
        // Output j refers to input j + m; the impulse at input w is seen at outputs
        // w − 2m … w (a convolution), i.e. the weights in reverse.
        let m = w / 2;
        for k in 0..w {
            let (v, s) = out[w - m - m + k];
            prop_assert_eq!(v, c.smoothing()[w - 1 - k]);
            prop_assert_eq!(s, c.slope()[w - 1 - k]);
        }
    }

    #[test]
    fn integer_polynomial_up_to_the_order_is_reproduced_exactly(
        (w, p) in window_order(31, 5),
        raw in prop::collection::vec(-50i64..=50, 6),
        degree_pick in 0usize..6,
        origin in -3i64..3,
    ) {
        let degree = degree_pick.min(p);
        let n = 2 * w + 3;
        let centre0 = n as i64 / 2 + origin;
        // Integer coefficients shrunk per degree so the values stay 16-bit.
        let a: Vec<i64> = (0..=degree)
            .map(|j| raw[j] / (w as i64).pow(j as u32).clamp(1, 50))
            .collect();
        let val = |i: i64| -> i64 { a.iter().rev().fold(0, |acc, c| acc * (i - centre0) + c) };
        let dval = |i: i64| -> i64 {
            a.iter().enumerate().skip(1).rev().fold(0, |acc, (j, c)| acc * (i - centre0) + j as i64 * c)
        };
        let xs: Vec<i64> = (0..n as i64).map(val).collect();
        prop_assume!(xs.iter().all(|v| v.abs() <= i16::MAX as i64));
        let counts: Vec<i16> = xs.iter().map(|&x| x as i16).collect();
        for (k, out) in exact_outputs(w, p, &counts, 0).into_iter().enumerate() {
            {
                let c = out.index as i64;
                prop_assert_eq!(c, (k + w / 2) as i64);
                prop_assert_eq!(out.value.num, val(c) as i128 * out.value.den, "value at {}", c);
                if p >= 1 {
                    prop_assert_eq!(out.slope.num, dval(c) as i128 * out.slope.den, "slope at {}", c);
                }
            }
        }
    }

    #[test]
    fn integer_and_float_paths_agree_to_1e_12_after_scaling(
        (w, p) in window_order(255, 5),
        xs in prop::collection::vec(-2000i16..=2000, 300..600),
        start in any::<u64>(),
    ) {
        prop_assume!(xs.len() >= w);
        let fc = SavGolCoeffs::<f64>::new(w, p).unwrap();
        let xf: Vec<f64> = xs.iter().map(|&v| v as f64).collect();
        let mut yv = vec![0.0; xs.len() - w + 1];
        let mut ys = vec![0.0; xs.len() - w + 1];
        fc.smooth_valid(&xf, &mut yv);
        fc.slope_valid(&xf, &mut ys);
        // Any starting index, including ones that wrap u64 mid-stream.
        let mut j = 0;
        for out in exact_outputs(w, p, &xs, start) {
            {
                prop_assert_eq!(out.index, start.wrapping_add((j + w / 2) as u64));
                prop_assert!((out.value.to_f64() - yv[j]).abs() <= 1e-12 * 2000.0,
                    "value {j}: {} vs {}", out.value.to_f64(), yv[j]);
                prop_assert!((out.slope.to_f64() - ys[j]).abs() <= 1e-12 * 2000.0,
                    "slope {j}: {} vs {}", out.slope.to_f64(), ys[j]);
                j += 1;
            }
        }
        prop_assert_eq!(j, yv.len());
    }

    #[test]
    fn integer_impulse_response_is_the_exact_coefficient_vector((w, p) in window_order(255, 5)) {
        let fc = SavGolCoeffs::<f64>::new(w, p).unwrap();
        let impulse: Vec<i16> = (0..3 * w).map(|i| i16::from(i == w)).collect();
        let out = exact_outputs(w, p, &impulse, 0);
        let m = w / 2;
        for k in 0..w {
            let o = out[w - 2 * m + k];
            prop_assert!((o.value.to_f64() - fc.smoothing()[w - 1 - k]).abs() < 1e-15);
            prop_assert!((o.slope.to_f64() - fc.slope()[w - 1 - k]).abs() < 1e-15);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// `SavGol::extend` (the chain's block path) leaves the state one `append` per sample
    /// leaves: the whole ring, its position and fill, then the same outputs.
    #[test]
    fn extending_by_a_slice_is_appending_each_sample(
        half in 0usize..40,
        runs in prop::collection::vec(prop::collection::vec(-1e4f32..1e4, 0..200), 1..8),
    ) {
        let c = SavGolCoeffs::<f32>::new(2 * half + 1, 2.min(2 * half)).unwrap();
        let (mut one, mut block) = (SavGol::new(&c), SavGol::new(&c));
        for run in &runs {
            for &x in run {
                one.append(x);
            }
            block.extend(run);
            prop_assert_eq!(format!("{one:?}"), format!("{block:?}"));
        }
        for x in [1.0f32, -2.0, 3.5] {
            prop_assert_eq!(one.push(&c, x).map(f32::to_bits), block.push(&c, x).map(f32::to_bits));
        }
    }
}

#[test]
fn integer_weights_of_the_spec_filter_are_the_textbook_fractions() {
    // SG(51, 2): h_k = (1949 − 5k²)/44149 (centre 1949/44149, ends −24/901); slope k/11050.
    let c = IntSavGolCoeffs::new(51, 2).unwrap();
    assert_eq!(c.value_weights(), (&[1949i128, 0, -5][..], 44149));
    assert_eq!(c.slope_weights(), (&[0i128, 1, 0][..], 11050));
}

#[test]
fn every_window_up_to_255_and_order_up_to_5_has_exact_integer_weights() {
    for half in 0..=127usize {
        let w = 2 * half + 1;
        for p in 0..=tire_dsp::MAX_INT_ORDER.min(w - 1) {
            let c = IntSavGolCoeffs::new(w, p);
            assert!(c.is_ok(), "({w},{p}): {:?}", c.err());
        }
    }
    assert!(
        IntSavGolCoeffs::new(51, 6).is_err(),
        "order above MAX_INT_ORDER must be refused"
    );
}
