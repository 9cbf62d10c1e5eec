//! The calibration file and the version-2 model file: round trips, errors naming file and
//! field, and version-1 (absolute) models still loading.

use std::path::Path;

use tire_dsp::FeatureVector;
use tire_nn::{
    Calibration, CalibrationPrior, CalibrationRecord, Model, NoReference, ReferenceSource,
};

/// Passes on exact power laws at two speeds (a rigid reference surface).
fn reference_passes() -> Vec<FeatureVector> {
    (0..40)
        .map(|i| {
            let v: f32 = if i % 2 == 0 { 5.0 } else { 12.0 };
            let x = v / 10.0;
            FeatureVector::from_array([
                v,
                500.0,
                0.12 * x.powf(0.05),
                630.0 * x.powf(1.8),
                40.0 * x.powf(2.2),
            ])
        })
        .collect()
}

fn record() -> CalibrationRecord {
    let cal = Calibration::fit(&reference_passes(), 1.99, &CalibrationPrior::default()).unwrap();
    let mut r = CalibrationRecord::new(cal, "cement", 1.99);
    r.wheel = "FL".into();
    r
}

#[test]
fn a_calibration_file_round_trips_bit_for_bit() {
    let r = record();
    let back = CalibrationRecord::from_json(&r.to_json(), Path::new("x.json")).unwrap();
    assert_eq!(back, r);
}

#[test]
fn a_bad_calibration_field_is_named_with_the_file() {
    let r = record();
    let mut v: serde_json::Value = serde_json::from_str(&r.to_json()).unwrap();
    v["features"][3]["scale"] = serde_json::json!(-1.0);
    let e = CalibrationRecord::from_json(&v.to_string(), Path::new("cal-FL.json")).unwrap_err();
    assert_eq!(e.field(), Some("features[3].scale"));
    assert!(
        e.to_string()
            .starts_with("cal-FL.json: field `features[3].scale`"),
        "{e}"
    );
    let e = CalibrationRecord::from_json("{\"format\": 1}", Path::new("cal.json")).unwrap_err();
    assert!(e.to_string().contains("cal.json"), "{e}");
}

#[test]
fn the_summary_says_what_was_fitted_from_how_many_passes() {
    let s = record().summary();
    assert!(s.contains("from 40 passes"), "{s}");
    assert!(s.contains("speed exponents fitted"), "{s}");
}

#[test]
fn a_version_1_model_loads_as_an_absolute_model_and_refuses_a_calibration() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/oracle_model.json");
    let m = Model::load(&path).unwrap();
    assert!(m.reference.is_none());
    assert!(m.network.reference().is_none());
    let cal = record().calibration;
    assert_eq!(m.network_for(Some(&cal)), Err(NoReference));
    // Saved again it is a version-2 file that says "absolute" and loads the same network.
    let again = Model::from_json(&m.to_json(), Path::new("again.json")).unwrap();
    assert_eq!(again.network, m.network);
    assert!(m.to_json().contains("\"inputs\": \"absolute\""));
}

#[test]
fn a_reference_relative_model_uses_its_default_until_given_a_calibration() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/oracle_model.json");
    let absolute = Model::load(&path).unwrap();
    let default = record();
    let m = absolute.with_reference(CalibrationPrior::default(), default.clone());
    let m = Model::from_json(&m.to_json(), Path::new("relative.json")).unwrap();
    assert!(matches!(
        m.network.reference(),
        Some((c, ReferenceSource::ModelDefault)) if *c == default.calibration
    ));
    let mut other = default.calibration;
    other.curves[0].scale *= 2.0;
    let n = m.network_for(Some(&other)).unwrap();
    assert!(matches!(n.reference(), Some((c, ReferenceSource::Installation)) if *c == other));
    // The relative net sees a pass at twice the strain of `other`'s reference as ratio 2.
    let f = FeatureVector::from_array([10.0, 2.0 * other.curves[0].at(10.0), 0.12, 630.0, 40.0]);
    assert!((n.inputs(&f)[1] - 2.0).abs() < 1e-5);
}

#[test]
fn a_relative_model_without_its_reference_section_is_rejected_naming_the_field() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/oracle_model.json");
    let m = Model::load(&path)
        .unwrap()
        .with_reference(CalibrationPrior::default(), record());
    let mut v: serde_json::Value = serde_json::from_str(&m.to_json()).unwrap();
    v.as_object_mut().unwrap().remove("reference");
    let e = Model::from_json(&v.to_string(), Path::new("m.json")).unwrap_err();
    assert_eq!(e.field(), Some("reference"), "{e}");
    let mut v: serde_json::Value = serde_json::from_str(&m.to_json()).unwrap();
    v["reference"]["default_calibration"]["features"][0]["scale"] = serde_json::json!(0.0);
    let e = Model::from_json(&v.to_string(), Path::new("m.json")).unwrap_err();
    assert!(
        e.to_string()
            .contains("reference.default_calibration.features[0].scale"),
        "{e}"
    );
}
