//! ALTA function files read back (issue 45): what ratbrdf's ALTA writer
//! writes, `ratbrdf_eval::alta` reads as a model that evaluates as the
//! original does, in both frames, for every class and parametrization the
//! writer knows; and `ratbrdf convert-model` on ALTA's own example files.
//! (The comparison with ALTA's `brdf2data` is
//! `crates/ratbrdf-eval/tests/alta_brdf2data.rs`.)

use proptest::prelude::*;
use ratbrdf::eval::alta::{parse, AltaFrame, ReadOptions};
use ratbrdf::eval::{Channel, ChannelStats, DomainMap, Model, OutputUnit, Poly};
use ratbrdf::output::alta_function::{alta_function_text, AltaOptions};
use ratbrdf::{Basis, Parametrization, Prefactor};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Round-trip tolerance, relative to the sum of the terms' magnitudes: the
/// reader divides by Q's constant (as ALTA does) and sums the terms in
/// ALTA's order, so the last bits differ; `1e-13` is a few hundred ulps.
const ROUND_TRIP_TOL: f64 = 1e-13;

/// A model with coefficients from `seed` on all terms of total degree <= 2
/// (Q's constant dominant, so Q > 0), over a box that is not centred.
fn model(param: Parametrization, basis: Basis, prefactor: Prefactor, channels: usize, seed: &[f64]) -> Model {
    let dim = param.dim();
    let indices = ratbrdf::eval::alta::alta_term_order(dim, 2);
    let mut k = 0;
    let mut next = || {
        k += 1;
        seed[k % seed.len()] * (1.0 + k as f64 * 0.01)
    };
    let chans = (0..channels)
        .map(|c| {
            let p = Poly { indices: indices.clone(), coeffs: indices.iter().map(|_| next()).collect() };
            let mut qc: Vec<f64> = indices.iter().map(|_| 0.1 * next()).collect();
            qc[0] = 5.0;
            Channel {
                name: format!("ch{c}"),
                p,
                q: Poly { indices: indices.clone(), coeffs: qc },
                stats: ChannelStats { linf: 0.0, l2: 0.0, samples: 0 },
            }
        })
        .collect();
    Model {
        parametrization: param,
        basis,
        prefactor,
        domain: DomainMap {
            min: (0..dim).map(|j| -0.3 - 0.1 * j as f64).collect(),
            max: (0..dim).map(|j| 0.9 + 0.05 * j as f64).collect(),
        },
        output: OutputUnit::InvSteradian,
        channels: chans,
        meta: vec![],
    }
}

/// The scale of rounding errors in `P / Q` at a point: `(sum |a| + |f| sum |b|) / |Q|`
/// bounds the terms' magnitudes, since every basis function (and the
/// prefactor) is at most 1 in magnitude on the box.
fn scale(m: &Model, c: usize, x: &[f64]) -> f64 {
    let ch = &m.channels[c];
    let sa: f64 = ch.p.coeffs.iter().map(|a| a.abs()).sum();
    let sb: f64 = ch.q.coeffs.iter().map(|b| b.abs()).sum();
    let (p, q) = m.evaluator().parts_coords(c, x);
    (sa + (p / q).abs() * sb) / q.abs()
}

const CASES: [(Parametrization, Basis, Prefactor); 6] = [
    (Parametrization::Back, Basis::Legendre, Prefactor::CosLCosV),
    (Parametrization::LightView, Basis::Chebyshev, Prefactor::None),
    (Parametrization::Native, Basis::Monomial, Prefactor::None),
    (Parametrization::Cartesian, Basis::Legendre, Prefactor::None),
    (Parametrization::Raw(2), Basis::Legendre, Prefactor::None),
    (Parametrization::Back, Basis::Chebyshev, Prefactor::None),
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
    #[test]
    fn written_then_read_evaluates_as_the_original(
        case in 0usize..CASES.len(),
        directions in any::<bool>(),
        seed in prop::collection::vec(-2.0f64..2.0, 3..9),
        u in prop::collection::vec(-1.0f64..1.0, 6),
    ) {
        let (param, basis, prefactor) = CASES[case];
        let m = model(param, basis, prefactor, 2, &seed);
        let frame = if directions { AltaFrame::Directions } else { AltaFrame::NativeData };
        let text = alta_function_text(&m, &AltaOptions { frame }).unwrap();
        // The file records its frame and channel names: the defaults read them.
        let back = parse(&text, &ReadOptions::default()).unwrap();
        prop_assert_eq!(back.parametrization, m.parametrization);
        prop_assert_eq!(back.basis, m.basis);
        prop_assert_eq!(back.prefactor, m.prefactor);
        prop_assert_eq!(&back.channels[1].name, "ch1");
        for j in 0..m.dim() {
            prop_assert!((back.domain.min[j] - m.domain.min[j]).abs() <= 1e-15);
            prop_assert!((back.domain.max[j] - m.domain.max[j]).abs() <= 1e-15);
        }
        let mut x = vec![0.0; m.dim()];
        m.domain.from_unit(&u[..m.dim()], &mut x);
        for c in 0..2 {
            let (a, b) = (m.eval_coords(c, &x), back.eval_coords(c, &x));
            prop_assert!((a - b).abs() <= ROUND_TRIP_TOL * scale(&m, c, &x), "{:?} {:?}: {} vs {}", param, frame, a, b);
        }
    }
}

/// Read in the frame it was not written for, a back-vector file is another
/// function: the frame is not a no-op.
#[test]
fn the_frame_changes_the_function() {
    let m = model(Parametrization::Back, Basis::Legendre, Prefactor::None, 1, &[0.7, -1.3, 0.4, 1.1]);
    let text = alta_function_text(&m, &AltaOptions { frame: AltaFrame::NativeData }).unwrap();
    let wrong = parse(&text, &ReadOptions { frame: Some(AltaFrame::Directions), ..ReadOptions::default() }).unwrap();
    let x = [0.5, 0.3, 0.6];
    assert!((wrong.eval_coords(0, &x) - m.eval_coords(0, &x)).abs() > 1e-3);
}

fn ratbrdf() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ratbrdf"))
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/alta").join(name)
}

#[test]
fn convert_model_says_what_it_read_and_whether_q_is_positive() {
    let dir = tempfile::tempdir().unwrap();
    // A ratbrdf-written ALTA file: Q > 0 proven, exit 0, the JSON is the same function.
    let out = dir.path().join("b.json");
    let o = ratbrdf().arg("convert-model").arg(fixture("back-legendre-cosine.brdf")).arg(&out).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("ALTA rational_function_cosine, SCHLICK_TL_TK_PROJ_DPHI (native-data frame)"), "{stdout}");
    assert!(stdout.contains("Q > 0 on the box: proven"), "{stdout}");
    let json = ratbrdf::eval::load(&out).unwrap();
    let alta = ratbrdf::eval::load(fixture("back-legendre-cosine.brdf")).unwrap();
    assert_eq!(json, alta);

    // ALTA's Kirby2 example: its Q changes sign inside its box; written, exit 1, said.
    let out = dir.path().join("k.rbrdf");
    let o = ratbrdf().arg("convert-model").arg(fixture("Kirby2.brdf")).arg(&out).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("Q > 0 on the box: NOT proven: Q/sum|b| = -"), "{stdout}");
    assert!(String::from_utf8_lossy(&o.stderr).contains("may have a pole"));
    assert_eq!(ratbrdf::eval::load(&out).unwrap().parametrization, Parametrization::Raw(1));

    // STARK_2D: refused with the reason (exit 2, nothing written), read with --raw-coords.
    let out = dir.path().join("r.json");
    let o = ratbrdf().arg("convert-model").arg(fixture("rational-example-01.brdf")).arg(&out).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("rational-example-01.brdf: ALTA function file, line 4: ALTA's STARK_2D"), "{stderr}");
    assert!(!out.exists());
    let o =
        ratbrdf().arg("convert-model").arg(fixture("rational-example-01.brdf")).arg(&out).arg("--raw-coords").output();
    let o = o.unwrap();
    assert!(out.exists(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(ratbrdf::eval::load(&out).unwrap().channels.len(), 3);

    // A nonlinear function: refused naming its classes.
    let o = ratbrdf().arg("convert-model").arg(fixture("nonlinear-example-01.brdf")).arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("nonlinear_function_diffuse, nonlinear_function_blinn"));
}

#[test]
fn eval_checks_an_alta_file_against_its_data() {
    // Kirby2 against the data it was fitted to: ALTA's own figures (#CMD
    // --L2 0.0279415 --Linf 0.27124) come back.
    let o = ratbrdf()
        .args(["eval"])
        .arg(fixture("Kirby2.brdf"))
        .arg(fixture("Kirby2.dat"))
        .args(["--dt", "0.3"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("Linf 2.7124e-1, L2 2.7941e-2"), "{stdout}");
    // Every value is within 0.3, but ALTA's Q is negative at half the
    // samples (P too, so P / Q fits): a sample with Q <= 0 counts as
    // outside, and Q > 0 is not proven. The check fails.
    assert!(stdout.contains("151 samples, 75 outside") && stdout.contains("Q > 0 on the box: NOT proven"), "{stdout}");
    assert_eq!(o.status.code(), Some(1));
}
