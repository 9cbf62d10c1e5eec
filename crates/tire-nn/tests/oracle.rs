//! The Rust forward pass, clamping, out-of-domain flag and confidence against the numpy oracle
//! (`scripts/nn_oracle.py`, fixtures in `tests/data/`).

use std::path::PathBuf;

use tire_nn::Model;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

#[derive(serde::Deserialize)]
struct Row {
    features: [f32; 5],
    mu: f64,
    confidence: f64,
    out_of_domain: bool,
    clamped: u8,
}

#[derive(serde::Deserialize)]
struct Doc {
    vectors: Vec<Row>,
}

#[test]
fn forward_pass_and_confidence_match_numpy_within_1e6() {
    let model = Model::load(data("oracle_model.json")).expect("fixture model loads");
    let doc: Doc = serde_json::from_str(
        &std::fs::read_to_string(data("oracle_vectors.json")).expect("fixture vectors"),
    )
    .expect("vectors parse");
    assert!(doc.vectors.len() >= 100);
    // μ must agree within 1e-6. The confidence's margin term 1 − (Δμ/h)² has slope up to 2/h
    // in μ̂ (h = half the gap between the class μ, 0.26 here), so a μ̂ that is correct to
    // 1e-6 can move it by 2e-6/h: that, plus 1e-6, is the confidence tolerance.
    let classes = model.network.confidence_model().classes();
    let half_gap = 0.5 * f64::from(classes[1].mu - classes[0].mu);
    let conf_tol = 1e-6 + 2.0 * 1e-6 / half_gap;
    let mut worst_mu = 0.0f64;
    let mut worst_conf = 0.0f64;
    for (k, row) in doc.vectors.iter().enumerate() {
        let p = model.network.predict_array(&row.features);
        let dmu = (f64::from(p.mu) - row.mu).abs();
        let dconf = (f64::from(p.confidence) - row.confidence).abs();
        worst_mu = worst_mu.max(dmu);
        worst_conf = worst_conf.max(dconf);
        assert!(dmu <= 1e-6, "vector {k}: mu {} vs numpy {}", p.mu, row.mu);
        assert!(
            dconf <= conf_tol,
            "vector {k}: confidence {} vs numpy {}",
            p.confidence,
            row.confidence
        );
        assert_eq!(p.out_of_domain, row.out_of_domain, "vector {k}");
        assert_eq!(p.clamped_features, row.clamped, "vector {k}");
    }
    eprintln!("worst |Δμ| = {worst_mu:.2e}, worst |Δconfidence| = {worst_conf:.2e}");
}

#[test]
fn batch_form_equals_single_predictions() {
    let model = Model::load(data("oracle_model.json")).expect("fixture model loads");
    let doc: Doc = serde_json::from_str(
        &std::fs::read_to_string(data("oracle_vectors.json")).expect("fixture vectors"),
    )
    .expect("vectors parse");
    let features: Vec<_> = doc
        .vectors
        .iter()
        .map(|r| tire_dsp::FeatureVector::from_array(r.features))
        .collect();
    let mut out = vec![tire_nn::Prediction::default(); features.len()];
    model
        .network
        .predict_batch(&features, &mut out)
        .expect("equal lengths");
    for (f, p) in features.iter().zip(&out) {
        assert_eq!(*p, model.network.predict(f));
    }
}
