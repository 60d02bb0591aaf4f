//! The renderer's path (directions in, `Evaluator::eval`) gives what
//! `ratbrdf eval` computes (coordinates in, `Evaluator::eval_coords`) at every
//! sample: same code after the parametrization map, so the difference is the
//! rounding of the map's round trip.

use ratbrdf::data::read_alta;
use ratbrdf::eval::{OutputUnit, Parametrization};
use std::path::Path;

fn max_difference(model_path: &Path, data_path: &Path) -> (f64, usize) {
    let m = ratbrdf::models::load(model_path).unwrap();
    let data = read_alta(data_path).unwrap();
    let native = data.to_param(Parametrization::Native);
    let fitp = data.to_param(m.parametrization);
    let ev = m.evaluator();
    let mut worst: f64 = 0.0;
    let mut n = 0;
    for i in 0..data.len() {
        if native.xi(i)[1] < 0.0 {
            continue; // the model was fitted on the retro half
        }
        let d = Parametrization::Native.to_dirs(native.xi(i));
        let mut fr = ev.eval(0, d.l, d.v);
        if m.output == OutputUnit::InvSteradianCosineFactor {
            fr *= d.v[2];
        }
        let f = ev.eval_coords(0, fitp.xi(i));
        worst = worst.max((fr - f).abs() / f.abs().max(1e-3));
        n += 1;
    }
    (worst, n)
}

#[test]
fn renderer_path_matches_eval_on_bundled_data() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (w, n) = max_difference(&root.join("data/reference-model.rbrdf"), &root.join("data/retro-3M-jaune.dat"));
    eprintln!("reference model: {n} samples, max relative difference {w:.3e}");
    assert_eq!(n, 2644);
    assert!(w < 1e-9, "{w:e}");
}

#[test]
fn renderer_path_matches_eval_on_yellow_dense() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let data = root.join("../shared/data/retro-3M-jaune-dense.dat");
    if !data.exists() {
        eprintln!("../shared/data absent: skipped");
        return;
    }
    let (w, n) = max_difference(&root.join("docs/examples/yellow-dense-back-dt0.5-N100.json"), &data);
    eprintln!("yellow dense N = 100: {n} samples, max relative difference {w:.3e}");
    assert_eq!(n, 34534);
    assert!(w < 1e-9, "{w:e}");
}
