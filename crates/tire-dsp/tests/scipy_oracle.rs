//! Savitzky–Golay against the scipy oracle (`scripts/savgol_oracle.py` →
//! `tests/data/savgol_oracle.json`).

mod common;

use common::exact_outputs;
use serde_json::Value;
use tire_dsp::{SavGol, SavGolCoeffs};

fn oracle() -> Value {
    common::savgol_oracle()
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn case(v: &Value) -> (usize, usize, u64) {
    (
        v["window"].as_u64().unwrap() as usize,
        v["order"].as_u64().unwrap() as usize,
        v["deriv"].as_u64().unwrap(),
    )
}

/// The (window, order) cases the scipy fixture holds, checked against scipy itself.
const FIXTURE_CASES: [(usize, usize); 4] = [(5, 2), (21, 4), (51, 2), (51, 3)];

#[test]
fn coefficients_equal_scipy_savgol_coeffs_within_1e_12() {
    let doc = oracle();
    let mut seen = 0;
    for c in doc["coeffs"].as_array().unwrap() {
        let (w, p, d) = case(c);
        if !FIXTURE_CASES.contains(&(w, p)) {
            continue;
        }
        seen += 1;
        let want = f64s(&c["coeffs"]);
        let got = SavGolCoeffs::<f64>::new(w, p).unwrap();
        let got = if d == 0 { got.smoothing() } else { got.slope() };
        assert_eq!(got.len(), want.len());
        let worst = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-12, "({w},{p}) deriv {d}: max |Δ| = {worst:e}");
    }
    assert_eq!(seen, 8, "fixture lost cases (4 windows × value/slope)");
}

/// Every case, including high orders where scipy's own lstsq drifts (up to 7e-5 at (101, 8)),
/// against the exact rational least-squares weights.
#[test]
fn coefficients_equal_exact_rational_weights_within_1e_13() {
    let doc = oracle();
    let cases = doc["coeffs"].as_array().unwrap();
    assert!(cases.len() >= 16, "fixture lost its cases");
    for c in cases {
        let (w, p, d) = case(c);
        let want = f64s(&c["exact"]);
        let got = SavGolCoeffs::<f64>::new(w, p).unwrap();
        let got = if d == 0 { got.smoothing() } else { got.slope() };
        let worst = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-13, "({w},{p}) deriv {d}: max |Δ| = {worst:e}");
    }
}

fn assert_close_rel(got: &[f64], want: &[f64], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (a, b)) in got.iter().zip(want).enumerate() {
        let err = (a - b).abs() / b.abs().max(1.0);
        assert!(err <= tol, "{what}[{i}]: {a} vs {b} (rel {err:e})");
    }
}

#[test]
fn block_interior_equals_savgol_filter_within_1e_9_relative() {
    let doc = oracle();
    for f in doc["filters"].as_array().unwrap() {
        let (w, p, d) = case(f);
        let coeffs = SavGolCoeffs::<f64>::new(w, p).unwrap();
        for input in ["walk", "counts"] {
            let x = f64s(&doc[input]);
            let want = f64s(&f[input]);
            let m = w / 2;
            let mut y = vec![0.0; x.len() - w + 1];
            let n = if d == 0 {
                coeffs.smooth_valid(&x, &mut y)
            } else {
                coeffs.slope_valid(&x, &mut y)
            };
            assert_eq!(n, y.len());
            assert_close_rel(
                &y,
                &want[m..x.len() - m],
                1e-9,
                &format!("{input} ({w},{p}) d{d}"),
            );
        }
    }
}

#[test]
fn streaming_output_is_the_block_output_delayed_by_half_a_window() {
    let doc = oracle();
    let x = f64s(&doc["walk"]);
    for (w, p) in [(5, 2), (21, 4), (51, 2), (51, 3)] {
        let coeffs = SavGolCoeffs::<f64>::new(w, p).unwrap();
        let mut block = vec![0.0; x.len() - w + 1];
        coeffs.smooth_valid(&x, &mut block);
        let mut state = SavGol::new(&coeffs);
        let mut streamed = Vec::new();
        for (k, &v) in x.iter().enumerate() {
            match state.push(&coeffs, v) {
                Some(y) => streamed.push(y),
                None => assert!(k + 1 < w, "no output after {} samples", k + 1),
            }
        }
        // Output number j (0-based) refers to input j + (W−1)/2.
        assert_eq!(streamed, block, "({w},{p})");
        let mut chunked = vec![0.0; x.len()];
        let mut s2 = SavGol::new(&coeffs);
        let mut written = 0;
        for chunk in x.chunks(37) {
            written += s2.block(&coeffs, chunk, &mut chunked[written..]);
        }
        assert_eq!(&chunked[..written], &block[..]);
    }
}

#[test]
fn streaming_slope_equals_savgol_filter_deriv_1() {
    let doc = oracle();
    let x = f64s(&doc["walk"]);
    for f in doc["filters"].as_array().unwrap() {
        let (w, p, d) = case(f);
        if d != 1 {
            continue;
        }
        let want = f64s(&f["walk"]);
        let coeffs = SavGolCoeffs::<f64>::new(w, p).unwrap();
        let mut state = SavGol::new(&coeffs);
        let mut got = Vec::new();
        for &v in &x {
            if let Some((_, s)) = state.push_with_slope(&coeffs, v) {
                got.push(s);
            }
        }
        let m = w / 2;
        assert_close_rel(
            &got,
            &want[m..x.len() - m],
            1e-9,
            &format!("slope ({w},{p})"),
        );
    }
}

#[test]
fn f32_path_tracks_scipy_to_single_precision() {
    let doc = oracle();
    let x64 = f64s(&doc["walk"]);
    let x: Vec<f32> = x64.iter().map(|&v| v as f32).collect();
    let scale = x64.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    for f in doc["filters"].as_array().unwrap() {
        let (w, p, d) = case(f);
        if d != 0 {
            continue;
        }
        let want = f64s(&f["walk"]);
        let coeffs = SavGolCoeffs::<f32>::new(w, p).unwrap();
        let mut y = vec![0.0f32; x.len() - w + 1];
        coeffs.smooth_valid(&x, &mut y);
        let m = w / 2;
        for (a, b) in y.iter().zip(&want[m..x.len() - m]) {
            assert!(
                ((*a as f64) - b).abs() <= 2e-6 * scale,
                "f32 ({w},{p}): {a} vs {b}"
            );
        }
    }
}

#[test]
fn integer_path_on_counts_equals_savgol_filter_to_1e_12_scaled() {
    let doc = oracle();
    let (counts, scale) = common::oracle_counts(&doc);
    for f in doc["filters"].as_array().unwrap() {
        let (w, p, d) = case(f);
        let want = f64s(&f["counts"]);
        for o in exact_outputs(w, p, &counts, 0) {
            {
                let got = if d == 0 { o.value } else { o.slope }.to_f64();
                let b = want[o.index as usize];
                assert!(
                    (got - b).abs() <= 1e-12 * scale,
                    "({w},{p}) d{d} @{}: {got} vs {b}",
                    o.index
                );
            }
        }
    }
}
