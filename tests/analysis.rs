//! The analysis tools: `ratbrdf::analysis` on synthetic data whose
//! generating model is known, and the `moments` and `compare` commands.

use ratbrdf::analysis::compare::{compare, CompareSettings, Fitted};
use ratbrdf::analysis::moments::{moments, MomentSettings, MomentStatus};
use ratbrdf::analysis::parametric::{Geometry, Lobe, ParametricModel, RetroCosine};
use ratbrdf::data::Dataset;
use ratbrdf::{NoProgress, Parametrization};
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ratbrdf"))
}

/// Native-coordinate samples of a model at three incidences, retro half
/// (`tv cos dphi >= 0`), on a regular grid of the file's coordinates.
fn synthetic(model: &ParametricModel, p: &[f64], step: f64) -> Dataset {
    let (mut x, mut y, mut lines) = (vec![], vec![], vec![]);
    for tl in [15f64, 30.0, 60.0].map(f64::to_radians) {
        let n = (1.3 / step).round() as usize;
        for i in 0..=n {
            for j in 0..=n {
                let u = i as f64 * step;
                let w = -0.65 + j as f64 * step;
                if u.hypot(w) > 1.35 {
                    continue;
                }
                let g = Geometry::new(&Parametrization::Native.to_dirs(&[tl, u, w]));
                x.extend_from_slice(&[tl, u, w]);
                y.push(model.eval(p, &g));
                lines.push(lines.len() + 1);
            }
        }
    }
    Dataset {
        source: PathBuf::from("synthetic-abc.dat"),
        param: Parametrization::Native,
        nout: 1,
        x,
        y,
        bounds: None,
        lines,
        param_out: None,
        meta: vec![],
    }
}

fn abc_back() -> (ParametricModel, Vec<f64>) {
    (
        ParametricModel { lobe: Lobe::Abc(RetroCosine::Back), fresnel: true, shadowing: true, diffuse: true },
        vec![15.0, 300.0, 0.8, 0.3, 0.3, 0.1],
    )
}

fn write_alta(d: &Dataset, path: &Path) {
    ratbrdf::data::write_alta(d, path).unwrap();
}

#[test]
fn compare_recovers_the_generating_model() {
    let (m, truth) = abc_back();
    let data = synthetic(&m, &truth, 0.05);
    let mut s = CompareSettings { rational: false, ..CompareSettings::default() };
    s.fit.selection.retro_half = true;
    let r = compare(&data, &s, &NoProgress).unwrap();
    assert_eq!(r.rows.len(), 4);
    let best = r.best_parametric().unwrap();
    assert_eq!(best.model, m, "smallest L2: {}", best.name);
    assert!(best.l2 < 1e-4, "{best:?}");
    for (a, b) in best.params.iter().zip(&truth) {
        assert!((a / b - 1.0).abs() < 0.02, "{:?} vs {truth:?}", best.params);
    }
    // Every other model is strictly worse.
    for row in &r.rows {
        for f in [&row.back, &row.light_view].into_iter().flatten() {
            if let Fitted::Parametric(p) = f {
                if p.model != m {
                    assert!(p.l2 > 10.0 * best.l2, "{} {}", p.name, p.l2);
                }
            }
        }
    }
    let md = r.markdown(true);
    assert!(md.contains("| ABC + Fresnel + Smith + kd |"), "{md}");
    assert!(r.paper.is_none());
}

#[test]
fn moments_on_the_bundled_data() {
    let data = ratbrdf::data::read_alta(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/retro-3M-jaune.dat")).unwrap();
    for p in [Parametrization::Back, Parametrization::LightView] {
        let r = moments(&data, &MomentSettings { parametrization: p, ..MomentSettings::default() }).unwrap();
        assert_eq!(r.incidences.len(), 3);
        for i in &r.incidences {
            assert_eq!(i.status, MomentStatus::Ok, "{p:?} {i:?}");
            let m = i.moments.as_ref().unwrap();
            assert!((0.0..=1.0).contains(&m.r_axis) && m.r_axis <= m.r_eig + 1e-12);
            // The retro peak is at the origin of both planes.
            assert!(m.mx.hypot(m.my) < 0.1, "{p:?} {m:?}");
        }
    }
}

#[test]
fn moments_command() {
    let dir = tempfile::tempdir().unwrap();
    let (m, p) = abc_back();
    let file = dir.path().join("lobe.dat");
    write_alta(&synthetic(&m, &p, 0.04), &file);
    let svg = dir.path().join("fig6.svg");
    let out = bin().arg("moments").arg(&file).args(["--param", "light-view", "--svg"]).arg(&svg).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("r_axis") && text.contains("light-view"), "{text}");
    let plot = std::fs::read_to_string(&svg).unwrap();
    assert!(plot.contains("<svg") && plot.contains("back") && plot.contains("light-view"));
    let out = bin().arg("moments").arg(&file).arg("--json").output().unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["incidences"].as_array().unwrap().len(), 3);
    assert!(v["incidences"][0]["moments"]["r_eig"].as_f64().is_some());
    let out = bin().arg("moments").arg(&file).args(["--threshold", "1.5"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("threshold"));
}

#[test]
fn compare_command() {
    let dir = tempfile::tempdir().unwrap();
    let (m, p) = abc_back();
    let file = dir.path().join("retro-3M-jaune-synthetic.dat");
    write_alta(&synthetic(&m, &p, 0.1), &file);
    let (md, js) = (dir.path().join("t.md"), dir.path().join("t.json"));
    let out = bin()
        .arg("compare")
        .arg(&file)
        .args(["--retro-half", "--paper", "--max-coeffs", "8", "--time-limit", "60", "--quiet", "--markdown"])
        .arg(&md)
        .arg("--json")
        .arg(&js)
        .output()
        .unwrap();
    // Up to 8 coefficients no rational fit exists here: the table is still
    // written, and the exit status says the comparison lacks its model.
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("no verified rational fit"), "{err}");
    let table = std::fs::read_to_string(&md).unwrap();
    assert!(table.contains("paper L2 yellow") && table.contains("0.443 (0.454)"), "{table}");
    assert!(table.contains("| Rational (dt 0.5) |"), "{table}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&js).unwrap()).unwrap();
    assert_eq!(v["rows"].as_array().unwrap().len(), 5);
    assert!(String::from_utf8_lossy(&out.stdout).contains("| Lafortune + kd |"));
}

/// Issue 13, items 13-14: off a terminal, `compare` prints a line per
/// finished parametric fit and per rational size, naming its parametrization.
#[test]
fn compare_progress_lines_name_what_finished() {
    let dir = tempfile::tempdir().unwrap();
    let (m, p) = abc_back();
    let file = dir.path().join("synthetic.dat");
    write_alta(&synthetic(&m, &p, 0.1), &file);
    let out = bin()
        .arg("compare")
        .arg(&file)
        .args(["--retro-half", "--max-coeffs", "4", "--starts", "1", "--patience", "5"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("parametric model 7/7 fitted"), "{err}");
    assert!(err.contains("rational (back) N =   4") && err.contains("rational (light-view) N =   4"), "{err}");
}
