//! Exact SPEC figures for SG(51, 2): centre 1949/44149, ends −24/901, sum 1.
use tire_dsp::SavGolCoeffs;

#[test]
fn savgol_51_2_matches_spec_exact_fractions() {
    let c = SavGolCoeffs::<f64>::new(51, 2).unwrap();
    let h = c.smoothing();
    assert!((h[25] - 1949.0 / 44149.0).abs() < 1e-15, "{}", h[25]);
    assert!((h[0] + 24.0 / 901.0).abs() < 1e-15, "{}", h[0]);
    assert!((h[50] + 24.0 / 901.0).abs() < 1e-15);
    assert!((h.iter().sum::<f64>() - 1.0).abs() < 1e-14);
}
