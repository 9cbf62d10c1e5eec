//! The fixed-window exact smoother (`SlidingSavGol`, `SlidingSavGolCoeffs`) against the
//! direct integer form and scipy (`tests/data/savgol_oracle.json`).

mod common;

use proptest::prelude::*;
use tire_dsp::{IntSavGolCoeffs, IntSmoothed, MAX_INT_ORDER, SlidingSavGol, SlidingSavGolCoeffs};

/// Value and slope numerators straight from the definition: `Σ_j n_j Σ_k k^j x[c+k]` in i128.
fn direct(c: &IntSavGolCoeffs, window: &[i16]) -> (i128, i128) {
    let h = (window.len() / 2) as i128;
    let (vw, _) = c.value_weights();
    let (sw, _) = c.slope_weights();
    let (mut v, mut s) = (0i128, 0i128);
    for (j, (a, b)) in vw.iter().zip(sw).enumerate() {
        let mj: i128 = window
            .iter()
            .enumerate()
            .map(|(i, &x)| (i as i128 - h).pow(j as u32) * i128::from(x))
            .sum();
        v += a * mj;
        s += b * mj;
    }
    (v, s)
}

/// Every output of the sliding smoother (streaming and block) equals the direct form; the
/// scaled block output equals num/den to 1 ulp-ish.
fn check<const P: usize>(w: usize, x: &[i16], first_index: u64) {
    let sc = SlidingSavGolCoeffs::<P>::new(w).unwrap();
    let ic = IntSavGolCoeffs::new(w, P).unwrap();
    let mut sliding = SlidingSavGol::<P>::starting_at(&sc, first_index).unwrap();
    let mut streamed: Vec<IntSmoothed> = Vec::new();
    for (k, &v) in x.iter().enumerate() {
        let a = sliding.push(&sc, v);
        assert_eq!(a.is_some(), k + 1 >= w, "W={w} P={P} sample {k}");
        if let Some(o) = a {
            let start = k + 1 - w;
            let (dv, ds) = direct(&ic, &x[start..=k]);
            assert_eq!((o.value.num, o.slope.num), (dv, ds), "direct, W={w} P={P}");
            assert_eq!(o.index, first_index.wrapping_add((start + w / 2) as u64));
            streamed.push(o);
        }
    }
    let mut nums = vec![(0i128, 0i128); x.len()];
    let n = sc.numerators_valid(x, &mut nums);
    assert_eq!(n, streamed.len());
    for (got, o) in nums.iter().zip(&streamed) {
        assert_eq!(*got, (o.value.num, o.slope.num));
    }
    let mut y = vec![0.0f64; x.len()];
    let mut d = vec![0.0f64; x.len()];
    assert_eq!(sc.value_valid(x, 1.0, &mut y), n);
    assert_eq!(sc.slope_valid(x, 1.0, &mut d), n);
    for ((a, b), o) in y.iter().zip(&d).zip(&streamed) {
        let (ev, es) = (o.value.to_f64(), o.slope.to_f64());
        assert!(
            (a - ev).abs() <= 4.0 * f64::EPSILON * ev.abs(),
            "{a} vs {ev}"
        );
        assert!(
            (b - es).abs() <= 4.0 * f64::EPSILON * es.abs(),
            "{b} vs {es}"
        );
    }
}

fn check_order(p: usize, w: usize, x: &[i16], first_index: u64) {
    match p {
        0 => check::<0>(w, x, first_index),
        1 => check::<1>(w, x, first_index),
        2 => check::<2>(w, x, first_index),
        3 => check::<3>(w, x, first_index),
        4 => check::<4>(w, x, first_index),
        5 => check::<5>(w, x, first_index),
        _ => unreachable!("MAX_INT_ORDER is 5"),
    }
}

/// Samples biased toward the extremes, where an overflow would show first.
fn sample() -> impl Strategy<Value = i16> {
    prop_oneof![any::<i16>(), Just(i16::MIN), Just(i16::MAX), -2048i16..2048,]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn sliding_equals_the_direct_form(
        half in 0usize..128,
        order in 0usize..=MAX_INT_ORDER,
        extra in 0usize..300,
        seed_x in prop::collection::vec(sample(), 0..600),
        first_index in prop_oneof![Just(0u64), Just(u64::MAX - 300), any::<u64>()],
    ) {
        let w = 2 * half + 1;
        prop_assume!(order < w);
        // At least one full window plus `extra` slides.
        let mut x = seed_x;
        x.resize(w + extra, 0);
        check_order(order, w, &x, first_index);
    }
}

#[test]
fn every_order_and_the_longest_window_stay_exact_at_full_scale() {
    // Full-scale square waves of every half-period maximise the moments' magnitudes and
    // their swings; W = 255 is the largest window, order 5 the largest moments (|M5| ~ 2^55).
    let mut x = Vec::new();
    for period in [1usize, 2, 7, 64, 127, 128, 255, 256, 1000] {
        for i in 0..2000 {
            x.push(if (i / period) % 2 == 0 {
                i16::MAX
            } else {
                i16::MIN
            });
        }
    }
    for w in [1usize, 3, 11, 51, 201, 255] {
        for p in 0..=MAX_INT_ORDER.min(w - 1) {
            check_order(p, w, &x, u64::MAX - 5000);
        }
    }
}

#[test]
fn long_runs_do_not_drift_the_state_is_the_true_window_moments() {
    // The state carries no absolute index and wrapping i64 is exact modulo 2^64, so after any
    // number of samples the moments must equal those of the last W samples computed afresh.
    // Two million adversarial samples (every slide at full scale) stand in for hours: the
    // recurrence is the same at every step, and nothing accumulates outside the moments.
    let sc = SlidingSavGolCoeffs::<5>::new(255).unwrap();
    let mut st = SlidingSavGol::<5>::new(&sc).unwrap();
    let mut ring = [0i16; 255];
    let mut rng = 0x9e37_79b9_7f4a_7c15u64;
    for k in 0..2_000_000u64 {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        let v = if rng.is_multiple_of(3) {
            i16::MIN
        } else {
            rng as i16 | 0x4000
        };
        ring[(k % 255) as usize] = v;
        st.push(&sc, v);
    }
    let oldest = (2_000_000 % 255) as usize;
    let window: Vec<i16> = (0..255).map(|i| ring[(oldest + i) % 255]).collect();
    let m = st.moments();
    for (r, got) in m.iter().enumerate().take(6) {
        let want: i128 = window
            .iter()
            .enumerate()
            .map(|(i, &x)| (i as i128 - 127).pow(r as u32) * i128::from(x))
            .sum();
        assert_eq!(i128::from(*got), want, "M{r}");
    }
}

#[test]
fn i64_evaluation_where_the_bound_allows_it_and_i128_otherwise() {
    // The chain's case (W = 51, order 2) and every order ≤ 3 evaluate in i64; the widest high-order fits need the
    // i128 fall-back (both paths are compared with the direct form by the tests above).
    for w in [11, 51, 201, 255] {
        assert!(SlidingSavGolCoeffs::<2>::new(w).unwrap().evaluates_in_i64());
        assert!(SlidingSavGolCoeffs::<3>::new(w).unwrap().evaluates_in_i64());
    }
    assert!(
        !SlidingSavGolCoeffs::<5>::new(255)
            .unwrap()
            .evaluates_in_i64()
    );
}

#[test]
fn streaming_reset_and_window_above_the_ring_are_handled() {
    let sc = SlidingSavGolCoeffs::<2>::new(51).unwrap();
    assert!(SlidingSavGol::<2, 32>::new(&sc).is_err());
    let mut st = SlidingSavGol::<2, 64>::new(&sc).unwrap();
    let x: Vec<i16> = (0..200).map(|i| (i * 37 % 211) as i16 - 100).collect();
    let first: Vec<_> = x.iter().filter_map(|&v| st.push(&sc, v)).collect();
    st.reset(0);
    let again: Vec<_> = x.iter().filter_map(|&v| st.push(&sc, v)).collect();
    assert_eq!(first, again);
    assert_eq!(first.len(), 200 - 50);
}

#[test]
fn block_output_on_counts_equals_scipy_savgol_filter_to_1e_12_scaled() {
    let doc = common::savgol_oracle();
    let (counts, scale) = common::oracle_counts(&doc);
    let mut seen = 0;
    for f in doc["filters"].as_array().unwrap() {
        let w = f["window"].as_u64().unwrap() as usize;
        let p = f["order"].as_u64().unwrap() as usize;
        let d = f["deriv"].as_u64().unwrap();
        let want: Vec<f64> = f["counts"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let mut y = vec![0.0f64; counts.len()];
        let n = match (p, d) {
            (2, 0) => SlidingSavGolCoeffs::<2>::new(w)
                .unwrap()
                .value_valid(&counts, 1.0, &mut y),
            (2, _) => SlidingSavGolCoeffs::<2>::new(w)
                .unwrap()
                .slope_valid(&counts, 1.0, &mut y),
            (3, 0) => SlidingSavGolCoeffs::<3>::new(w)
                .unwrap()
                .value_valid(&counts, 1.0, &mut y),
            (3, _) => SlidingSavGolCoeffs::<3>::new(w)
                .unwrap()
                .slope_valid(&counts, 1.0, &mut y),
            (4, 0) => SlidingSavGolCoeffs::<4>::new(w)
                .unwrap()
                .value_valid(&counts, 1.0, &mut y),
            (4, _) => SlidingSavGolCoeffs::<4>::new(w)
                .unwrap()
                .slope_valid(&counts, 1.0, &mut y),
            other => panic!("fixture case {other:?} not covered"),
        };
        assert_eq!(n, counts.len() - w + 1);
        let m = w / 2;
        for (i, (a, b)) in y[..n].iter().zip(&want[m..m + n]).enumerate() {
            assert!(
                (a - b).abs() <= 1e-12 * scale,
                "({w},{p}) d{d} @{}: {a} vs scipy {b}",
                i + m
            );
        }
        seen += 1;
    }
    assert_eq!(seen, 8, "fixture lost cases");
}
