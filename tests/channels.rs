//! Several output channels are fitted channel by channel into one model;
//! selections (retro half, a box in the fitting parametrization) keep the
//! right samples; Cartesian fitting is refused with a clear error.

use ratbrdf::data::parse_alta;
use ratbrdf::fit::select;
use ratbrdf::{fit, FitSettings, NoProgress, Parametrization, Prefactor};
use std::path::Path;

fn rgb_data() -> String {
    let mut s = "#DIM 3 3\n#VS 0\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n#PARAM_OUT INV_STERADIAN\n".to_string();
    for i in 0..3 {
        let tl = 0.3 + 0.3 * i as f64;
        for j in 0..10 {
            for k in 0..5 {
                let tv = 1.1 * j as f64 / 9.0;
                let p = -1.4 + 2.8 * k as f64 / 4.0;
                let base = 1.0 + 0.4 * (tl * tv).cos();
                s += &format!("{tl} {} {} {} {} {}\n", tv * p.cos(), tv * p.sin(), base, 2.0 * base, 0.5 + tv * 0.1);
            }
        }
    }
    s
}

#[test]
fn rgb_channels_fit_into_one_model() {
    let data = parse_alta(&rgb_data(), Path::new("rgb.dat"), None).unwrap();
    assert_eq!(data.nout, 3);
    let mut s = FitSettings { prefactor: Prefactor::None, max_coeffs: 20, ..FitSettings::default() };
    s.tolerance.dt = 0.05;
    let r = fit(&data, &s, &NoProgress).unwrap();
    let m = r.model.as_ref().expect("all three channels fit");
    let names: Vec<&str> = m.channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["r", "g", "b"]);
    let v = r.verification.unwrap();
    assert_eq!(v.outside, 0);
    assert_eq!(v.linf.len(), 3);
    assert!(v.linf.iter().all(|&e| e <= 0.05));
    // Channels are independent fits: the doubled channel needs no more terms
    // than a different function would, and each has its own coefficients.
    assert_ne!(m.channels[0].p.coeffs, m.channels[1].p.coeffs);
}

#[test]
fn selections_keep_the_right_samples() {
    let data = parse_alta(&rgb_data(), Path::new("rgb.dat"), None).unwrap();
    let mut s = FitSettings::default();
    s.selection.retro_half = true;
    let sel = select(&data, &s).unwrap();
    let native = sel.data.to_param(Parametrization::Native);
    assert!((0..native.len()).all(|i| native.xi(i)[1] >= -1e-12));
    let expected = (0..data.len()).filter(|&i| data.xi(i)[1] >= 0.0).count();
    assert_eq!(sel.data.len(), expected);
    // A box in the fitting parametrization (back): tl <= 0.7 keeps two incidences.
    let mut s = FitSettings::default();
    s.selection.max = Some(vec![0.7, 10.0, 10.0]);
    let sel = select(&data, &s).unwrap();
    assert_eq!(sel.data.len(), 100);
    // A box that keeps nothing is an error naming the file.
    s.selection.max = Some(vec![0.0, 10.0, 10.0]);
    let e = select(&data, &s).unwrap_err().to_string();
    assert_eq!(e, "rgb.dat: the selection keeps no sample");
}

#[test]
fn cartesian_fitting_is_refused() {
    let data = parse_alta(&rgb_data(), Path::new("rgb.dat"), None).unwrap();
    let s = FitSettings { parametrization: Parametrization::Cartesian, ..FitSettings::default() };
    let e = fit(&data, &s, &NoProgress).unwrap_err().to_string();
    assert!(e.contains("Cartesian parametrization is not supported"), "{e}");
}

#[test]
fn separable_models_have_no_cross_terms() {
    let data = parse_alta(&rgb_data(), Path::new("rgb.dat"), None).unwrap();
    let mut s = FitSettings { prefactor: Prefactor::None, separable: true, max_coeffs: 24, ..FitSettings::default() };
    s.tolerance.dt = 0.1;
    let r = fit(&data, &s, &NoProgress).unwrap();
    let m = r.model.as_ref().expect("a separable fit exists at dt 0.1");
    for c in &m.channels {
        for k in c.p.indices.iter().chain(&c.q.indices) {
            assert!(k.iter().filter(|&&e| e > 0).count() <= 1, "cross term {k:?}");
        }
    }
    assert_eq!(r.verification.unwrap().outside, 0);
}

fn rgb_small() -> ratbrdf::data::Dataset {
    ratbrdf::data::read_data(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/rgb-small.dat")).unwrap()
}

/// Issue 12, item 4: degenerate settings are reported, not passed silently
/// (29 RGB samples whose values never exceed 0.039; channel b has zeros).
#[test]
fn degenerate_tolerances_are_warned_about() {
    let data = rgb_small();
    // The default dt 0.5 is wider than the values' spread: a constant passes.
    let r = fit(&data, &FitSettings::default(), &NoProgress).unwrap();
    for c in &r.channels {
        assert!(c.warnings.iter().any(|w| w.contains("even a constant passes")), "{}: {:?}", c.name, c.warnings);
    }
    // A relative tolerance at zero values gives zero-width segments: named, with the first sample's line.
    let mut s = FitSettings { max_coeffs: 6, ..FitSettings::default() };
    s.tolerance.dt = 0.1;
    s.tolerance.kind = ratbrdf::ToleranceKind::Relative;
    let r = fit(&data, &s, &NoProgress).unwrap();
    let b = &r.channels[2].warnings;
    assert!(
        b.iter().any(
            |w| w.starts_with("9 sample(s) have segments of zero width (first at") && w.contains("rgb-small.dat:5")
        ),
        "{b:?}"
    );
    assert!(r.channels[0].warnings.is_empty(), "{:?}", r.channels[0].warnings);
    // Fewer samples than coefficients.
    let mut s = FitSettings { mode: ratbrdf::SearchMode::Split(15, 15), ..FitSettings::default() };
    s.tolerance.dt = 0.001;
    let r = fit(&data, &s, &NoProgress).unwrap();
    assert!(r.channels[0].warnings.iter().any(|w| w.contains("fewer than the smallest coefficient count tried (30)")));
}

/// Issue 12, item 5: with `partial`, the channels that fit make a verified
/// model of their own; without it, none (all or nothing, as before).
#[test]
fn partial_models_keep_the_fitted_channels() {
    let data = rgb_small();
    // (r needs 13 coefficients with f >= 0 proven on the box, 12 without.)
    let mut s = FitSettings { prefactor: Prefactor::None, max_coeffs: 14, ..FitSettings::default() };
    s.tolerance.dt = 0.001;
    let r = fit(&data, &s, &NoProgress).unwrap();
    let fitted: Vec<&str> =
        r.channels.iter().filter(|c| c.status == ratbrdf::ChannelStatus::Fitted).map(|c| c.name.as_str()).collect();
    assert_eq!(fitted, ["r", "b"], "the fixture's g does not fit at dt 0.001 within 14 coefficients");
    assert!(r.model.is_none());
    s.partial = true;
    let r = fit(&data, &s, &NoProgress).unwrap();
    let m = r.model.expect("a partial model");
    assert_eq!(m.channels.iter().map(|c| c.name.as_str()).collect::<Vec<_>>(), ["r", "b"]);
    assert_eq!(r.missing_channels, ["g"]);
    let v = r.verification.unwrap();
    assert_eq!(v.outside, 0);
    assert_eq!(v.linf.len(), 2);
    assert!(v.linf.iter().all(|&e| e <= 0.001));
    // Each model channel is checked against its own column: b's model against b's values.
    let ev = m.evaluator();
    for i in 0..data.len() {
        let x = data.to_param(m.parametrization);
        let (p, q) = ev.parts_coords(1, x.xi(i));
        assert!((p / q - data.yi(i, 2)).abs() <= 0.001 + 1e-12);
    }
}
