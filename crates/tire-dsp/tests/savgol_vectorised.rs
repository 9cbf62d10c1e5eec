//! The folded, blocked block form (`smooth_valid_vectorised`, `slope_valid_vectorised`)
//! against the dot-product block form and scipy (`tests/data/savgol_oracle.json`).

use proptest::prelude::*;
use tire_dsp::SavGolCoeffs;

fn f64s(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn equals_savgol_filter_within_1e_9_relative() {
    let doc: serde_json::Value =
        serde_json::from_str(include_str!("data/savgol_oracle.json")).unwrap();
    for f in doc["filters"].as_array().unwrap() {
        let w = f["window"].as_u64().unwrap() as usize;
        let p = f["order"].as_u64().unwrap() as usize;
        let d = f["deriv"].as_u64().unwrap();
        let c = SavGolCoeffs::<f64>::new(w, p).unwrap();
        for input in ["walk", "counts"] {
            let x = f64s(&doc[input]);
            let want = f64s(&f[input]);
            let mut y = vec![0.0; x.len() - w + 1];
            let n = if d == 0 {
                c.smooth_valid_vectorised(&x, &mut y)
            } else {
                c.slope_valid_vectorised(&x, &mut y)
            };
            assert_eq!(n, y.len());
            let m = w / 2;
            for (i, (a, b)) in y.iter().zip(&want[m..x.len() - m]).enumerate() {
                let err = (a - b).abs() / b.abs().max(1.0);
                assert!(err <= 1e-9, "{input} ({w},{p}) d{d} [{i}]: {a} vs {b}");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn equals_the_dot_product_form_to_rounding(
        half in 0usize..128,
        order in 0usize..8,
        len in 0usize..1500,
        seed in any::<u64>(),
        out_room in 0usize..1600,
    ) {
        let w = 2 * half + 1;
        prop_assume!(order < w);
        let c = SavGolCoeffs::<f64>::new(w, order).unwrap();
        let mut s = seed | 1;
        let x: Vec<f64> = (0..len)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s % 20001) as f64 / 100.0 - 100.0
            })
            .collect();
        let scale = x.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        // Output slices shorter than the valid part are filled as far as they go.
        let mut a = vec![0.0; out_room];
        let mut b = vec![0.0; out_room];
        let na = c.smooth_valid(&x, &mut a);
        let nb = c.smooth_valid_vectorised(&x, &mut b);
        prop_assert_eq!(na, nb);
        for (u, v) in a[..na].iter().zip(&b[..nb]) {
            prop_assert!((u - v).abs() <= 1e-12 * scale, "{} vs {}", u, v);
        }
        let na = c.slope_valid(&x, &mut a);
        let nb = c.slope_valid_vectorised(&x, &mut b);
        prop_assert_eq!(na, nb);
        for (u, v) in a[..na].iter().zip(&b[..nb]) {
            prop_assert!((u - v).abs() <= 1e-12 * scale, "{} vs {}", u, v);
        }
    }
}
