//! The renderer's paths (directions in: `Evaluator::eval`, and the SIMD
//! `Evaluator::eval_batch`, which must agree bit for bit) give what
//! `ratbrdf eval` computes (coordinates in, `Evaluator::eval_coords`) at every
//! sample: same code after the parametrization map, so the difference is the
//! rounding of the map's round trip.

use ratbrdf::data::read_alta;
use ratbrdf::eval::{OutputUnit, Parametrization};
use std::path::Path;

/// Largest differences between the renderer's paths (single calls and the
/// batch) and `ratbrdf eval`'s values: (max relative, max absolute, samples).
fn max_difference(model_path: &Path, data_path: &Path) -> (f64, f64, usize) {
    let m = ratbrdf::output::models::load(model_path).unwrap();
    let data = read_alta(data_path).unwrap();
    let native = data.to_param(Parametrization::Native);
    let fitp = data.to_param(m.parametrization);
    let ev = m.evaluator();
    let (mut wi, mut wo, mut reference, mut cosv) = (vec![], vec![], vec![], vec![]);
    for i in 0..data.len() {
        if native.xi(i)[1] < 0.0 {
            continue; // the model was fitted on the retro half
        }
        let d = Parametrization::Native.to_dirs(native.xi(i));
        wi.push(d.l);
        wo.push(d.v);
        cosv.push(d.v[2]);
        reference.push(ev.eval_coords(0, fitp.xi(i)));
    }
    let mut batch = vec![0.0; wi.len()];
    ev.eval_batch(0, &wi, &wo, &mut batch);
    let (mut rel, mut abs): (f64, f64) = (0.0, 0.0);
    for i in 0..wi.len() {
        let single = ev.eval(0, wi[i], wo[i]);
        assert_eq!(single.to_bits(), batch[i].to_bits(), "batch and single call differ at sample {i}");
        let fr = if m.output == OutputUnit::InvSteradianCosineFactor { single * cosv[i] } else { single };
        let f = reference[i];
        rel = rel.max((fr - f).abs() / f.abs().max(1e-3));
        abs = abs.max((fr - f).abs());
    }
    (rel, abs, wi.len())
}

#[test]
fn renderer_path_matches_eval_on_bundled_data() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (w, a, n) = max_difference(&root.join("data/reference-model.rbrdf"), &root.join("data/retro-3M-jaune.dat"));
    eprintln!("reference model: {n} samples, max relative difference {w:.3e}, max absolute {a:.3e}");
    assert_eq!(n, 2644);
    assert!(w < 1e-9 && a < 1e-9, "{w:e} {a:e}");
}

#[test]
fn renderer_path_matches_eval_on_yellow_dense() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let data = root.join("../shared/data/retro-3M-jaune-dense.dat");
    if !data.exists() {
        eprintln!("../shared/data absent: skipped");
        return;
    }
    let (w, a, n) = max_difference(&root.join("docs/examples/yellow-dense-back-dt0.5-N100.json"), &data);
    eprintln!("yellow dense N = 100: {n} samples, max relative difference {w:.3e}, max absolute {a:.3e}");
    assert_eq!(n, 34534);
    assert!(w < 1e-9 && a < 1e-9, "{w:e} {a:e}");
}
