//! ALTA function files read by `ratbrdf_eval::alta` against ALTA's own
//! evaluator: `tests/fixtures/alta/` holds function files (ALTA's published
//! examples and files ratbrdf's writer made), the positions they were
//! evaluated at, and what ALTA's `brdf2data --data-file POSITIONS` wrote
//! there (see that folder's README for how). Every position is compared.

use ratbrdf_eval::alta::{parse, ReadOptions};
use ratbrdf_eval::{FormatError, Model, Parametrization};
use std::path::PathBuf;

/// Largest relative difference allowed, `|ours - alta| / max(|alta|, floor)`.
/// `brdf2data` prints 15 significant digits (a rounding of up to 5e-15
/// relative); the rest is evaluation order (ALTA sums `pow` products or
/// `cos(k acos u)` for Chebyshev, ours recurrences in another grouping),
/// amplified by cancellation, and for the 3-D files coordinates computed by
/// ALTA's maps (`acos`) and ours (`atan2`) from the same native positions.
/// Measured: 1.6e-11 for Kirby2 (a degree-9 monomial whose coefficients
/// reach 1.8e4 for values of 0.01: about six digits cancel), at most 7.7e-13
/// for the others. 1e-10 leaves room for another platform's `libm`; a wrong
/// sign or term shows as 1e-3 or more (`the_wrong_frame_disagrees_with_brdf2data`).
const REL_TOL: f64 = 1e-10;

/// Values smaller than this fraction of a channel's largest value are
/// compared against the floor instead of themselves: cancellation in `P`
/// near a zero of the function makes relative differences meaningless
/// there.
const FLOOR_FRACTION: f64 = 1e-6;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/alta").join(name)
}

/// Numeric rows of an ALTA text data file.
fn rows(name: &str) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(fixture(name)).unwrap();
    text.lines()
        .filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .map(|l| l.split_whitespace().map(|t| t.parse().unwrap()).collect())
        .collect()
}

fn read(name: &str, opts: &ReadOptions) -> Result<Model, FormatError> {
    parse(&std::fs::read_to_string(fixture(name)).unwrap(), opts)
}

/// Compares `model` at every position of `positions` (in `pos_param`, the
/// data file's own coordinates) with `brdf2data`'s output; returns the
/// largest relative and absolute differences.
fn compare(model: &Model, positions: &str, pos_param: Parametrization, alta: &str) -> (f64, f64, usize) {
    let pos = rows(positions);
    let out = rows(alta);
    assert_eq!(pos.len(), out.len(), "{alta}: brdf2data wrote one row per position");
    let nx = pos_param.dim();
    let ny = model.channels.len();
    let mut peak = vec![0f64; ny];
    for r in &out {
        for c in 0..ny {
            peak[c] = peak[c].max(r[nx + c].abs());
        }
    }
    let (mut rel, mut abs) = (0f64, 0f64);
    let mut x = vec![0.0; model.dim()];
    for (p, r) in pos.iter().zip(&out) {
        // brdf2data copies the positions (15 digits).
        for j in 0..nx {
            assert!((p[j] - r[j]).abs() <= 1e-14 * p[j].abs().max(1.0), "{alta}: position {p:?} against {r:?}");
        }
        if pos_param == model.parametrization {
            x.copy_from_slice(&p[..nx]);
        } else {
            pos_param.convert(model.parametrization, &p[..nx], &mut x);
        }
        for c in 0..ny {
            let ours = model.eval_coords(c, &x);
            let theirs = r[nx + c];
            let d = (ours - theirs).abs();
            let floor = FLOOR_FRACTION * peak[c];
            let e = d / theirs.abs().max(floor);
            assert!(
                e <= REL_TOL,
                "{alta} at {:?}, channel {c}: ours {ours:e}, brdf2data {theirs:e} ({e:e} relative)",
                p
            );
            rel = rel.max(e);
            abs = abs.max(d);
        }
    }
    println!(
        "{alta}: {} positions, {ny} channels, max relative difference {rel:.2e}, max absolute {abs:.2e}",
        pos.len()
    );
    (rel, abs, pos.len())
}

#[test]
fn kirby2_matches_brdf2data() {
    let m = read("Kirby2.brdf", &ReadOptions::default()).unwrap();
    assert_eq!(m.parametrization, Parametrization::Raw(1));
    assert_eq!(m.basis, ratbrdf_eval::Basis::Monomial);
    assert_eq!((m.channels[0].p.coeffs.len(), m.channels[0].q.coeffs.len()), (10, 10));
    let (_, _, n) = compare(&m, "Kirby2.dat", Parametrization::Raw(1), "brdf2data-Kirby2.dat");
    assert_eq!(n, 151);
}

#[test]
fn stark_2d_example_is_refused_unless_raw_coordinates_are_asked_for() {
    let e = read("rational-example-01.brdf", &ReadOptions::default()).unwrap_err();
    assert!(matches!(e, FormatError::AltaUnsupported { line: 4, .. }), "{e}");
    assert!(e.to_string().contains("STARK_2D"), "{e}");
    let m = read("rational-example-01.brdf", &ReadOptions { raw_coords: true, ..ReadOptions::default() }).unwrap();
    assert_eq!(m.parametrization, Parametrization::Raw(2));
    assert_eq!(m.basis, ratbrdf_eval::Basis::Chebyshev);
    assert_eq!(m.channels.len(), 3);
    compare(&m, "pos-stark-grid.dat", Parametrization::Raw(2), "brdf2data-rational-example-01.dat");
}

#[test]
fn nonlinear_example_is_refused_naming_its_classes() {
    let e = read("nonlinear-example-01.brdf", &ReadOptions::default()).unwrap_err();
    assert!(matches!(e, FormatError::AltaUnsupported { line: 2, .. }), "{e}");
    let s = e.to_string();
    assert!(s.contains("nonlinear_function_diffuse") && s.contains("nonlinear_function_blinn"), "{s}");
}

/// Files ratbrdf's writer made (fits of the bundled yellow tape's retro
/// half), evaluated by `brdf2data` at native samples inside their boxes:
/// ALTA converts each sample to the function's parametrization by its own
/// maps, the reader undoes the signs of those maps (the `native data files`
/// frame the files record), and ours converts by ours.
#[test]
fn writer_files_match_brdf2data_on_native_positions() {
    for (file, class, param, positions) in [
        ("back-legendre-cosine", "rational_function_cosine", Parametrization::Back, "pos-back.dat"),
        ("back-legendre", "rational_function_legendre", Parametrization::Back, "pos-back.dat"),
        ("light-view-chebyshev", "rational_function_chebychev", Parametrization::LightView, "pos-light-view.dat"),
        ("native-monomial", "rational_function", Parametrization::Native, "pos-native.dat"),
    ] {
        let m = read(&format!("{file}.brdf"), &ReadOptions::default()).unwrap();
        assert_eq!(m.parametrization, param, "{file}");
        assert!(m.meta.iter().any(|(k, v)| k == "alta_class" && v == class), "{file}: {:?}", m.meta);
        let (_, _, n) = compare(&m, positions, Parametrization::Native, &format!("brdf2data-{file}.dat"));
        assert!(n > 400, "{file}");
    }
}

/// The sign map matters: read in the other frame, a back-vector file
/// disagrees with ALTA on the same positions (so the comparison above can
/// fail).
#[test]
fn the_wrong_frame_disagrees_with_brdf2data() {
    let opts = ReadOptions { frame: Some(ratbrdf_eval::alta::AltaFrame::Directions), ..ReadOptions::default() };
    let m = read("back-legendre-cosine.brdf", &opts).unwrap();
    let pos = rows("pos-back.dat");
    let out = rows("brdf2data-back-legendre-cosine.dat");
    let mut x = [0.0; 3];
    let worst = pos
        .iter()
        .zip(&out)
        .map(|(p, r)| {
            Parametrization::Native.convert(Parametrization::Back, &p[..3], &mut x);
            (m.eval_coords(0, &x) - r[3]).abs() / r[3].abs()
        })
        .fold(0f64, f64::max);
    assert!(worst > 1e-3, "{worst}");
}
