//! The committed reference model files (data/reference-model.*) must keep
//! decoding, to the same model, with sane values; so must the earlier
//! reference files (tests/fixtures/legacy/, written by the 2026-12-12
//! build, before the non-negativity proof), which readers may still have.

use std::path::Path;

fn path(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data").join(name)
}

#[test]
fn reference_files_decode_identically() {
    let j = ratbrdf_eval::load(path("reference-model.json")).expect("JSON reference decodes");
    let b = ratbrdf_eval::load(path("reference-model.rbrdf")).expect("binary reference decodes");
    assert_eq!(j, b);
    assert_eq!(j.parametrization, ratbrdf_eval::Parametrization::Back);
    assert_eq!(j.channels.len(), 1);
    assert_eq!(j.channels[0].coeff_count(), 48);
    // At the retro direction of the 30 degree incidence the yellow tape peaks.
    let t = 30f64.to_radians();
    let l = [t.sin(), 0.0, t.cos()];
    let f = j.eval(0, l, l);
    assert!(f.is_finite() && f > 1.0, "retro value {f}");
    // The binary form is compact.
    assert!(std::fs::metadata(path("reference-model.rbrdf")).unwrap().len() < 1024);
}

#[test]
fn legacy_reference_files_keep_decoding() {
    let legacy = |name: &str| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/legacy").join(name);
    let j = ratbrdf_eval::load(legacy("reference-model-2026-12-12.json")).expect("legacy JSON reference decodes");
    let b = ratbrdf_eval::load(legacy("reference-model-2026-12-12.rbrdf")).expect("legacy binary reference decodes");
    assert_eq!(j, b);
    assert_eq!(j.channels[0].coeff_count(), 48);
    assert!(!j.meta.iter().any(|(k, _)| k == "nonneg"), "written before the proof");
    assert_eq!(std::fs::metadata(legacy("reference-model-2026-12-12.rbrdf")).unwrap().len(), 830);
    let now = ratbrdf_eval::load(path("reference-model.json")).unwrap();
    assert!(now.meta.iter().any(|(k, v)| k == "nonneg" && v == "proven"));
}
